"""The paper's Table 1 impact: symmetry, energy ledger, and a slow ball that just bounces off."""
import numpy as np
import pytest

from taichi_dem.scenes.ball_impact import table1_simulation


def test_centre_impact_keeps_the_square_symmetries():
    sim = table1_simulation(200.0)
    try:
        sim.run(60e-6)
        s = sim.snapshot()
    finally:
        sim.close()
    w = s["w"]
    scale = np.abs(w).max()
    for mirror in (lambda a: a[::-1, :], lambda a: a[:, ::-1]):
        assert np.max(np.abs(w - mirror(w))) <= 1e-9 * scale
        assert np.array_equal(s["intact_x"], mirror(s["intact_x"]))
        assert np.array_equal(s["yielded"], mirror(s["yielded"]))
    # the diagonal swaps the x and y joint families
    assert np.max(np.abs(w - w.T)) <= 1e-9 * scale
    assert np.array_equal(s["intact_x"], s["intact_y"].T)
    tp = np.abs(s["theta_p_x"]).max()
    assert np.max(np.abs(s["theta_p_x"] - s["theta_p_y"].T)) <= 1e-9 * tp
    assert (~s["intact_x"]).any(), "the scene should have broken joints by 60 us"


def test_energy_ledger_closes_within_one_percent_at_200_m_s():
    sim = table1_simulation(200.0)
    try:
        res = sim.run(400e-6, samples=400)
    finally:
        sim.close()
    s = res.series
    assert np.max(np.abs(s["energy_error"])) < 0.01
    # every term is used: the ball's energy went into plasticity, fracture and plate vibration
    assert s["plastic_work"][-1] > 0 and s["fracture_energy"][-1] > 0 and s["broken_joints"][-1] > 0
    assert s["kinetic_energy"][0] == pytest.approx(0.5 * 0.0224 * 200.0**2, rel=1e-9)
    assert np.all(np.diff(s["plastic_work"]) >= -1e-12) and np.all(np.diff(s["fracture_energy"]) >= 0)


def test_slow_ball_bounces_off_without_plasticity_or_fracture():
    sim = table1_simulation(3.0)
    try:
        res = sim.run(150e-6, samples=300)
    finally:
        sim.close()
    s = res.series
    assert s["contact_force"].max() > 0                    # it did hit
    assert s["contact_force"][-1] == 0                     # and left
    assert s["plastic_work"][-1] == 0 and s["yielded_joints"][-1] == 0
    assert s["broken_joints"][-1] == 0 and s["fracture_energy"][-1] == 0
    vz = res.ball_velocity[:, 2]
    assert vz[-1] > 0 and vz[-1] <= 3.0                    # rebounds, losing energy to plate vibration
    assert np.max(np.abs(s["energy_error"])) < 1e-3


def test_table1_is_converged_in_the_time_step():
    """Halving the paper's dt = 1e-7 s changes neither the outcome nor the damage (a convergence
    check of the explicit scheme through plasticity, fracture and contact)."""
    out = []
    for dt in (1e-7, 5e-8):
        sim = table1_simulation(200.0, dt=dt)
        try:
            res = sim.run(150e-6, samples=150)
            out.append((res.series, res.ball_velocity[-1, 2], sim.snapshot()["intact_x"]))
        finally:
            sim.close()
    (s1, vz1, ix1), (s2, vz2, ix2) = out
    assert s1["broken_joints"][-1] == s2["broken_joints"][-1] > 0
    assert np.array_equal(ix1, ix2)                                  # the same joints broke
    assert s1["plastic_work"][-1] == pytest.approx(s2["plastic_work"][-1], rel=0.01)
    assert vz1 == pytest.approx(vz2, abs=0.02 * 200.0)
    # the ledger's closure error shrinks like dt^2
    e1, e2 = np.abs(s1["energy_error"]).max(), np.abs(s2["energy_error"]).max()
    assert e2 < 0.4 * e1


def test_element_mode_impact_closes_its_ledger_and_stays_symmetric():
    sim = table1_simulation(300.0, fracture_mode="element")
    try:
        res = sim.run(120e-6, samples=120)
        s = sim.snapshot()
    finally:
        sim.close()
    assert res.series["broken_joints"][-1] > 0
    assert np.abs(res.series["energy_error"]).max() < 1e-3
    assert np.array_equal(s["intact_x"], s["intact_x"][::-1, :])
    assert np.array_equal(s["intact_x"], s["intact_y"].T)
