"""Fracture in the solver (eq. 14), detached points, and the rigid-ball contact."""
import numpy as np
import pytest

import taichi_dem as td
from taichi_dem import exact

SS = {e: "simply_supported" for e in ("x0", "x1", "y0", "y1")}


def three_point_beam(sim_factory, theta, velocity=0.0, **kw):
    """Simply supported beam with 3 points: one joint (middle) with angle theta = -2 w1 / dx."""
    mat = td.Material(young=70e9, density=2700.0, fracture_strain=0.05)
    plate = td.Plate(size=(0.2, 0.01), shape=(3, 1), thickness=0.004, material=mat,
                     edges={"x0": "simply_supported", "x1": "simply_supported"})
    theta_d = 2 * 0.05 * plate.dx / 0.004
    w0 = np.zeros((3, 1))
    w0[1, 0] = -0.5 * theta * theta_d * plate.dx
    v0 = np.zeros((3, 1))
    v0[1, 0] = velocity
    return sim_factory(plate, initial_deflection=w0, initial_velocity=v0, **kw), theta_d


def test_joint_just_below_the_fracture_angle_stays_intact(sim_factory):
    sim, _ = three_point_beam(sim_factory, 0.999)
    snap = sim.snapshot()
    assert snap["intact_x"][1, 0] and not snap["detached"][1, 0]
    assert sim.energies()["fracture_energy"] == 0.0


def test_joint_at_the_fracture_angle_breaks_and_carries_no_moment(sim_factory):
    sim, theta_d = three_point_beam(sim_factory, 1.0 + 1e-9)
    e_stored = 0.5 * (sim.plate.rigidity * sim.plate.size[1] / sim.plate.dx) * theta_d**2
    snap = sim.snapshot()
    assert not snap["intact_x"][1, 0]
    assert snap["detached"][1, 0]
    en = sim.energies()
    assert en["elastic_energy"] == 0.0
    assert en["fracture_energy"] == pytest.approx(e_stored, rel=1e-6)
    # no moment: the middle point feels no force, so from rest it stays where it is
    w_before = snap["w"].copy()
    sim.run(20 * sim.dt, samples=1)
    after = sim.snapshot()
    assert np.array_equal(after["w"], w_before)
    assert np.all(after["v"] == 0.0)


def test_element_mode_fails_the_whole_element_and_releases_what_its_joints_held(sim_factory):
    """fracture_mode="element": the middle point's joint reaches theta_d, so every joint that
    involves that point (its own and its two neighbours') breaks at once and it is detached."""
    mat = td.Material(young=70e9, density=2700.0, fracture_strain=0.05)
    plate = td.Plate(size=(0.4, 0.01), shape=(5, 1), thickness=0.004, material=mat,
                     edges={"x0": "simply_supported", "x1": "simply_supported"})
    dx = plate.dx
    theta_d = 2 * 0.05 * dx / 0.004
    w0 = np.zeros((5, 1))
    w0[2, 0] = -0.5 * (1.0 + 1e-9) * theta_d * dx      # theta at node 2: -2 w2/dx = theta_d (+)
    theta = np.zeros(5)
    theta[1:4] = (w0[2:5, 0] - 2 * w0[1:4, 0] + w0[0:3, 0]) / dx
    k = plate.rigidity * plate.size[1] / dx
    held = 0.5 * k * np.sum(theta[1:4] ** 2)            # joints 1, 2, 3 (joints 1 and 3 below theta_d)
    assert abs(theta[1]) < theta_d and abs(theta[3]) < theta_d
    sim = sim_factory(plate, initial_deflection=w0, fracture_mode="element")
    snap = sim.snapshot()
    assert not snap["intact_x"][1:4, 0].any()
    assert snap["detached"][2, 0]
    en = sim.energies()
    assert en["elastic_energy"] == 0.0
    assert en["fracture_energy"] == pytest.approx(held, rel=1e-9)
    # joint mode breaks the middle joint only
    joint = sim_factory(plate, initial_deflection=w0, fracture_mode="joint").snapshot()["intact_x"][:, 0]
    assert list(joint[1:4]) == [True, False, True]


def test_detached_point_moves_ballistically(sim_factory):
    sim, _ = three_point_beam(sim_factory, 1.5, velocity=-3.0)
    w_start = sim.snapshot()["w"][1, 0]
    res = sim.run(500 * sim.dt, probes={"mid": (0.1, 0.005)})
    assert np.allclose(res.probes["mid"], w_start - 3.0 * res.t, rtol=0, atol=1e-12)
    assert np.allclose(res.series["energy_error"], 0.0, atol=1e-12)


def hertz_drop(sim_factory, v0=1.0):
    """A ball dropped on a very stiff, very heavy plate: only the centre element sphere is touched."""
    mat = td.Material(young=7e16, density=1e9)
    plate = td.Plate(size=(0.24, 0.24), shape=(5, 5), thickness=0.006, material=mat, edges=SS)
    R, m, E_star = 0.01, 0.0224, 71.6e9
    r_e = 0.5 * plate.dx
    ref = exact.hertz_sphere_on_flat(mass=m, radius_eff=R * r_e / (R + r_e), modulus_eff=E_star, v0=v0)
    ball = td.RigidBall(radius=R, mass=m, center=(0.12, 0.12, R + r_e + 1e-7), velocity=(0, 0, -v0),
                        contact_modulus=E_star)
    dt = ref.contact_time / 3000
    sim = sim_factory(plate, ball=ball, dt=dt)
    return sim, ref


def test_ball_on_rigid_flat_rebounds_with_hertz_duration_and_no_energy_loss(sim_factory):
    sim, ref = hertz_drop(sim_factory, v0=1.0)
    res = sim.run(1.3 * ref.contact_time, samples=int(1.3 * 3000))
    force = res.series["contact_force"]
    in_contact = force > 0
    duration = in_contact.sum() * sim.dt
    assert duration == pytest.approx(ref.contact_time, rel=2e-3)
    assert force.max() == pytest.approx(ref.force_max, rel=2e-3)
    assert res.ball_velocity[-1, 2] == pytest.approx(1.0, rel=1e-4)       # rebound speed = impact speed
    assert np.max(np.abs(res.series["energy_error"])) < 1e-4


def test_automatic_step_accounts_for_the_contact_stiffness(sim_factory):
    """A much stiffer contact lowers critical_dt; the plate alone would allow a larger step."""
    mat = td.Material(young=71.6e9, density=2700.0)
    plate = td.Plate(size=(0.12, 0.12), shape=(11, 11), thickness=0.006, material=mat, edges=SS)
    alone = sim_factory(plate).critical_dt
    dts = []
    for e_star in (71.6e9, 71.6e12):
        ball = td.RigidBall(radius=0.01, mass=0.0224, center=(0.06, 0.06, 0.02), velocity=(0, 0, -200),
                            contact_modulus=e_star)
        dts.append(sim_factory(plate, ball=ball).critical_dt)
    assert dts[0] <= alone and dts[1] < 0.5 * dts[0]
