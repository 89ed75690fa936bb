"""The stress-resultant section (section="stress_resultant", taichi_dem.sim.forces.stress_resultant):
one yield surface in (N, M) per section point instead of 16 fibres. Held against closed forms
(the rectangle's pure-bending backbone, uniaxial tension with hardening and with the rate law, the
exact fully plastic section under a proportional strain path), against the layered section (the
transition under combined loading, which it only approximates) and in a plate (the Table 1 impact
beside the layered sections; checkpoints; both steppings)."""
import numpy as np
import pytest

import taichi_dem as td
from conftest import raises_clearly

E, S0, H, B = 70e9, 300e6, 0.002, 1.0
KY = 2.0 * S0 / (E * H)          # first-yield curvature
EY = S0 / E                      # yield strain
NP, MP, M0 = S0 * B * H, S0 * B * H * H / 4.0, S0 * B * H * H / 6.0


def paths():
    from taichi_dem.sim.forces.section import section_path
    from taichi_dem.sim.forces.stress_resultant import resultant_path

    def run(eps, kappa, **kw):
        args = dict(young=E, yield_stress=S0, thickness=H, width=B, **kw)
        return resultant_path(eps, kappa, **args), section_path(eps, kappa, **args)

    return run


@pytest.fixture(scope="module")
def run():
    td.init()
    return paths()


T = np.linspace(0.0, 1.0, 401)


def test_pure_bending_follows_the_rectangles_backbone(run):
    """M / M0 = 3/2 - 1/2 (kappa_y / kappa)^2 past first yield (the paper's eq. 12): the transition g
    is built from it, so the section follows it to round-off (measured 1.1e-12 M0); the layered
    section to its layers' resolution (0.52 % of M0)."""
    kappa = 10.0 * KY * T
    res, lay = run(0.0 * kappa, kappa)
    x = np.maximum(kappa / KY, 1e-12)
    exact = np.where(x <= 1.0, x, 1.5 - 0.5 / x**2) * M0
    assert np.max(np.abs(res["M"] - exact)) < 1e-10 * M0
    assert np.max(np.abs(lay["M"] - exact)) < 0.01 * M0
    assert np.all(res["N"] == 0.0)


def test_pure_tension_yields_at_the_full_section_and_hardens_as_a_fibre(run):
    eps = 6.0 * EY * T
    res, _ = run(eps, 0.0 * eps)
    assert np.allclose(res["N"], np.minimum(E * eps, S0) * B * H, rtol=1e-12, atol=1e-9 * NP)
    hmod = 2e9   # linear hardening: sigma = (sigma_0 + H eps) / (1 + H / E) past yield
    res, lay = run(eps, 0.0 * eps, hardening=td.LinearHardening(hmod))
    sigma = np.where(E * eps <= S0, E * eps, (S0 + hmod * eps) / (1.0 + hmod / E))
    assert np.max(np.abs(res["N"] - sigma * B * H)) < 1e-9 * NP
    assert np.max(np.abs(lay["N"] - sigma * B * H)) < 1e-9 * NP


def test_steady_flow_under_the_rate_law_is_cowper_symonds(run):
    """Tension at a constant strain rate r long after yield: all of it plastic, so the yield stress
    is sigma_0 (1 + (r / D)^(1/q)); measured within 2e-4 of it after 40 yield strains."""
    law = td.CowperSymonds(100.0, 5.0)
    rate, n = 500.0, 4000
    dt = 40.0 * EY / rate / n
    eps = rate * dt * np.arange(n + 1)
    res, _ = run(eps, 0.0 * eps, rate=law, dt=dt)
    expect = S0 * (1.0 + (rate / law.D) ** (1.0 / law.q)) * B * H
    assert abs(res["N"][-1] / expect - 1.0) < 1e-3


@pytest.mark.parametrize("ratio", [0.2, 0.5, 1.0, 2.0, 5.0])
def test_a_proportional_path_ends_at_the_exact_fully_plastic_section(run, ratio):
    """Strain eps = r t, curvature kappa = c t: a rectangle's fully plastic stress is +-sigma_y either
    side of the axis z0 = -eps/kappa, so (n, m) -> (2 eps / (kappa h), 1 - n^2) as t grows. The
    associated flow on n^2 + |m| = 1 reaches that point (the surface's normal at it is the strain
    ratio): the section comes within 1e-3 of it at 400 yield strains; the layered section within its
    layers' resolution (its axis falls in one of 16 fibres: 1/16 of N_p, 1/8 in M_p)."""
    eps = 400.0 * EY * T
    kappa = ratio * 400.0 * KY * T
    res, lay = run(eps, kappa)
    n_exact = 2.0 * eps[-1] / (kappa[-1] * H)
    if abs(n_exact) >= 1.0:
        n_exact, m_exact = np.sign(n_exact), 0.0
    else:
        m_exact = 1.0 - n_exact**2
    assert abs(res["N"][-1] / NP - n_exact) < 1e-3
    assert abs(res["M"][-1] / MP - m_exact) < 1e-3
    assert abs(lay["N"][-1] / NP - n_exact) <= 1.0 / 16 + 1e-3
    assert abs(lay["M"][-1] / MP - m_exact) <= 1.0 / 8 + 1e-3
    assert abs((res["N"][-1] / NP) ** 2 + abs(res["M"][-1]) / MP - 1.0) < 1e-3


def test_the_transition_under_combined_loading_stays_near_the_layered_section(run):
    """Between first yield and the fully plastic state the surface is an approximation (first yield
    under combined N and M lies outside the exact |n| + 3/2 |m| = 1): along proportional paths to 20
    yield strains the resultants differ from the layered section's by at most 5.4 % of N_p and 6.0 %
    of M_p (measured); held at 0.15 (2.5x the largest measured)."""
    worst = 0.0
    for ratio in (0.2, 0.5, 1.0, 2.0, 5.0):
        res, lay = run(20.0 * EY * T, ratio * 20.0 * KY * T)
        worst = max(worst, np.max(np.abs(res["N"] - lay["N"])) / NP, np.max(np.abs(res["M"] - lay["M"])) / MP)
    assert 0.0 < worst < 0.15


def test_unloading_is_elastic_and_a_cycle_closes_its_energy_ledger(run):
    """Work done on the section (trapezoid of N deps + M dkappa) = stored energy + plastic work at
    every entry of a cycle (measured 8e-16 of the plastic work); unloading from a plastic state
    takes the elastic slopes E b h and E b h^3 / 12."""
    eps = 2.0 * EY * np.sin(2.0 * np.pi * 3.0 * T)
    kappa = 5.0 * KY * np.sin(2.0 * np.pi * 2.0 * T)
    for kw in ({}, dict(hardening=td.PowerHardening(500e6, 0.5)), dict(rate=td.CowperSymonds(100.0, 5.0), dt=1e-6)):
        res, _ = run(eps, kappa, **kw)
        work = np.concatenate([[0.0], np.cumsum(0.5 * (res["N"][1:] + res["N"][:-1]) * np.diff(eps)
                                                + 0.5 * (res["M"][1:] + res["M"][:-1]) * np.diff(kappa))])
        assert res["plastic_work"][-1] > 0.0
        assert np.max(np.abs(work - res["energy"] - res["plastic_work"])) < 1e-12 * res["plastic_work"][-1], kw
    # unloading: 5 kappa_y, then back by 1 kappa_y (less than the elastic range 2 g M_p / EI)
    kappa = np.concatenate([np.linspace(0.0, 5.0 * KY, 200), np.linspace(5.0 * KY, 4.0 * KY, 50)])
    res, _ = run(0.0 * kappa, kappa)
    slope = np.diff(res["M"][200:]) / np.diff(kappa[200:])
    assert np.allclose(slope, E * B * H**3 / 12.0, rtol=1e-9)


def test_the_surface_plastic_strain_bounds_the_outer_fibres(run):
    """Fracture on plastic strain reads sum (|d eps_p| + h/2 |d kappa_p|), the plastic strain of
    the outer fibre if the plastic increments kept their signs: in pure bending past 10 kappa_y it
    is h/2 kappa_p, close to the outer fibre's own (h/2 (kappa - kappa_y) asymptotically)."""
    kappa = 10.0 * KY * T
    res, _ = run(0.0 * kappa, kappa)
    kp = kappa[-1] - res["M"][-1] / (E * B * H**3 / 12.0)
    assert res["surface_plastic_strain"][-1] == pytest.approx(0.5 * H * kp, rel=1e-12)
    assert 0.5 * H * (kappa[-1] - KY) * 0.9 < res["surface_plastic_strain"][-1] < 0.5 * H * (kappa[-1] - KY)


def test_the_section_needs_von_karman_and_a_yield_or_fracture_law():
    from taichi_dem.studies.scenes.ball_impact import table1_case

    with raises_clearly(ValueError, parameter="section = 'stress_resultant'", value="got 'small'",
                        allowed="allowed otherwise: section='layered'"):
        table1_case(250.0, shape=(11, 11), section="stress_resultant")
    with raises_clearly(ValueError, parameter="section = 'stress_resultant'", value="got 0.3",
                        allowed="allowed otherwise: section='layered'"):
        table1_case(250.0, shape=(11, 11), kinematics="von_karman", section="stress_resultant", poisson=0.3)
    with raises_clearly(ValueError, parameter="section", value="'fibres'", allowed="stress_resultant"):
        table1_case(250.0, shape=(11, 11), kinematics="von_karman", section="fibres")


def _impact(section, speed=250.0, stepping="auto", shape=(21, 21)):
    from taichi_dem.studies.scenes.ball_impact import table1_case

    return td.Simulation.from_case(table1_case(speed, shape=shape, kinematics="von_karman", section=section),
                                   stepping=stepping)


@pytest.mark.slow
def test_the_table1_impact_beside_the_layered_sections():
    """Table 1 at 250 m/s on 21 x 21, the first 60 us (the ball through): the same joints broken (30),
    the ball's speed after within 0.3 % of the layered sections' (measured -153.13 against -153.57
    m/s), the plastic work within 3 % (123.3 against 119.7 J); the ledger closes to 2e-5 (the
    layered: 4e-5)."""
    got = {}
    for section in ("stress_resultant", "layered"):
        sim = _impact(section)
        try:
            r = sim.run(60e-6, samples=20)
            got[section] = (r.ball_velocity[-1, 2], r.series["broken_joints"][-1], r.series["plastic_work"][-1],
                            np.max(np.abs(r.series["energy_error"])))
        finally:
            sim.close()
    res, lay = got["stress_resultant"], got["layered"]
    assert res[1] == lay[1] > 0
    assert abs(res[0] / lay[0] - 1.0) < 0.01
    assert abs(res[2] / lay[2] - 1.0) < 0.09
    assert res[3] < 1e-4


@pytest.mark.slow   # (about a minute: three programs of this physics, compiled cold)
def test_a_checkpoint_continues_the_run_bit_for_bit_and_both_steppings_agree(tmp_path):
    """Stopped at 20 us, saved and loaded, the run to 40 us equals the run straight through (the
    points' plastic state is in the checkpoint); per-step stepping gives the same state to 1e-10."""
    straight = _impact("stress_resultant", shape=(13, 13))
    split = _impact("stress_resultant", shape=(13, 13))
    per_step = _impact("stress_resultant", shape=(13, 13), stepping="per_step")
    try:
        straight.run(40e-6, samples=2)
        split.run(20e-6, samples=2)
        back = td.load(split.save(tmp_path / "sr.npz"))
        back.run(40e-6, samples=2)
        per_step.run(40e-6, samples=2)
        a, b, p = straight.snapshot(), back.snapshot(), per_step.snapshot()
        assert straight.step_count == back.step_count
        for key in ("w", "v", "u", "v_inplane", "theta_p_x", "intact_x"):
            assert np.array_equal(a[key], b[key]), key
        scale = np.max(np.abs(a["w"]))
        assert scale > 0 and np.max(np.abs(a["w"] - p["w"])) <= 1e-10 * scale
        assert np.array_equal(a["intact_x"], p["intact_x"])
    finally:
        for s in (straight, split, per_step):
            s.close()
