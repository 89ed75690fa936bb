"""Plates of any outline: points supported wherever they lie (Plate.supports) and the clamped
circular aperture of a test rig (Plate.disc), held to Timoshenko's closed forms for the clamped
circular plate, with the grid convergence the staircase rim allows."""
import math

import numpy as np
import pytest

import taichi_dem as td
from conftest import raises_clearly

E, RHO, H, DIAM = 193e9, 8000.0, 0.71e-3, 0.1       # a 0.71 mm steel sheet, 100 mm aperture
MAT = td.Material(young=E, density=RHO, poisson=0.0)
D_RIG = E * H**3 / 12.0
A = DIAM / 2


def _centre_deflections(n):
    """Centre deflection / Timoshenko's under a central load P (P a^2 / (16 pi D)) and under a
    uniform pressure q (q a^4 / (64 D)), nu = 0, on the disc of n points across."""
    plate = td.Plate.disc(DIAM, n, H, MAT)
    centre = (plate.size[0] / 2, plate.size[1] / 2)
    P, q = 10.0, 1000.0
    out = []
    for load, exact in ((td.PointLoad(at=centre, force=P), P * A**2 / (16 * math.pi * D_RIG)),
                        (td.PressureLoad(pressure=q), q * A**4 / (64 * D_RIG))):
        sim = td.Simulation(plate, loads=[load])
        w = sim.static_deflection()
        sim.close()
        assert np.all(w[plate.fixed_mask()] == 0.0)
        assert np.argmax(w) == np.ravel_multi_index((plate.nx // 2, plate.ny // 2), w.shape)
        out.append(w.max() / exact)
    return out


def _order_and_limit(ns, ratios):
    """Observed order p of the error from three grids n, 2n - 1, 4n - 3 (spacing halved each time)
    and the first-order Richardson extrapolation of the two finest, 2 r3 - r2. (The staircase rim's
    error is first order but not smooth in n, as the circle meets the grid differently on each
    grid: an extrapolation with the observed p, 0.86 on 11 / 21 / 41, overshoots by 2 %.)"""
    r1, r2, r3 = ratios
    p = math.log((r1 - r2) / (r2 - r3)) / math.log(2.0)
    return p, 2.0 * r3 - r2


@pytest.mark.parametrize("ns, tol_point, tol_pressure, pressure_order", [
    # measured: 0.3 % and 1.1 % off after extrapolation; the pressure's observed order is 0.50 from
    # 11 points on (11 points are not yet asymptotic for it), so it is checked on the finer grids only
    ((11, 21, 41), 0.01, 0.033, False),
    pytest.param((21, 41, 81), 0.002, 0.013, True, marks=pytest.mark.slow),   # measured 0.05 % and 0.44 %
])
def test_clamped_disc_converges_at_first_order_to_timoshenko(ns, tol_point, tol_pressure, pressure_order):
    """The rim is a staircase of supported points, so the clamp sits within a spacing of the
    circle: the error falls as dx (measured: 30 / 15.5 / 7.6 / 3.8 % under the point load on 11 / 21
    / 41 / 81 points), from above (the effective radius is larger), and the first-order Richardson
    extrapolation of three grids lands on Timoshenko's value."""
    point, pressure = zip(*(_centre_deflections(n) for n in ns))
    for ratios, tol, order in ((point, tol_point, True), (pressure, tol_pressure, pressure_order)):
        assert ratios[0] > ratios[1] > ratios[2] > 1.0, ratios   # monotone, from above
        p, limit = _order_and_limit(ns, ratios)
        if order:
            assert 0.8 < p < 1.25, (p, ratios)   # measured: point 0.86 (11-41), 1.04 (21-81); pressure 0.93 (21-81)
        assert abs(limit - 1.0) < tol, (limit, ratios)
    # the rim's error is a radius error: (a + e)^2 for the point load, (a + e)^4 under pressure
    e_point = math.sqrt(point[-1]) - 1.0
    e_pressure = pressure[-1] ** 0.25 - 1.0
    assert abs(e_point - e_pressure) < 0.25 * e_point, (e_point, e_pressure)


def test_disc_geometry_is_the_aperture_with_a_ring_of_supports():
    n = 21
    plate = td.Plate.disc(DIAM, n, H, MAT)
    assert plate.shape == (n + 2, n + 2) and math.isclose(plate.dx, DIAM / (n - 1))
    x = np.arange(n + 2) * plate.dx - plate.size[0] / 2
    r = np.hypot(x[:, None], x[None, :])
    free = ~plate.fixed_mask()
    assert r[free].max() < A <= r[~free].min() + 1e-12 * A
    # every free point's four neighbours exist: the supported ring is at least two points deep
    i, j = np.nonzero(free)
    assert i.min() >= 2 and j.min() >= 2 and i.max() <= n - 1 and j.max() <= n - 1
    assert np.array_equal(free, free.T) and np.array_equal(free, free[::-1])
    u, v = plate.inplane_fixed()
    assert np.array_equal(u, ~free) and np.array_equal(v, ~free)


def test_supports_given_as_points_or_as_a_mask_are_the_same_plate():
    mask = np.zeros((7, 7), dtype=bool)
    mask[0, :] = mask[:, 0] = True
    mask[3, 3] = True
    a = td.Plate(size=(0.1, 0.1), shape=(7, 7), thickness=H, material=MAT, supports=mask)
    b = td.Plate(size=(0.1, 0.1), shape=(7, 7), thickness=H, material=MAT,
                 supports=[(i, j) for i, j in zip(*np.nonzero(mask))][::-1])
    assert a == b and np.array_equal(a.fixed_mask(), mask)


@pytest.mark.slow   # (~40 s: the impact's physics compiled for this test alone)
def test_a_disc_struck_at_its_centre_keeps_its_symmetries_and_its_ledger():
    """A ball at the centre of a 21-point disc, plastic with fracture allowed, both kinematics:
    the supported points never move, w keeps the square grid's eight symmetries, the ledger
    closes (measured 2.3e-3 small, 1.3e-3 von Karman)."""
    mat = td.Material(young=E, density=RHO, poisson=0.0, yield_stress=310e6, fracture_strain=0.3)
    plate = td.Plate.disc(DIAM, 21, H, mat)
    cx, cy = plate.size[0] / 2, plate.size[1] / 2
    ball = td.RigidBall(radius=6.35e-3, mass=8.3e-3, center=(cx, cy, 6.35e-3 + 3e-3), velocity=(0.0, 0.0, -100.0))
    for kin in ("small", "von_karman"):
        sim = td.Simulation(plate, ball=ball, kinematics=kin)
        res = sim.run(100e-6, samples=50)
        s = sim.snapshot()
        sim.close()
        w = s["w"]
        assert np.array_equal(s["supported"], plate.fixed_mask())
        assert np.all(w[s["supported"]] == 0.0) and w.min() < -1e-3
        if kin == "von_karman":
            assert np.all(s["u"][s["supported"]] == 0.0) and np.all(s["v_inplane"][s["supported"]] == 0.0)
        scale = np.abs(w).max()
        for image in (w.T, w[::-1], w[:, ::-1]):
            assert np.abs(w - image).max() <= 1e-12 * scale
        assert np.max(np.abs(res.series["energy_error"])) < 7e-3
        assert res.series["plastic_work"][-1] > 0


def test_a_disc_run_saves_and_loads_bit_for_bit(tmp_path):
    mat = td.Material(young=E, density=RHO, poisson=0.0, yield_stress=310e6)
    plate = td.Plate.disc(DIAM, 11, H, mat)
    centre = (plate.size[0] / 2, plate.size[1] / 2)
    straight = td.Simulation(plate, loads=[td.PointLoad(at=centre, force=200.0)], dt=2e-7)
    straight.run(60e-6)
    split = td.Simulation(plate, loads=[td.PointLoad(at=centre, force=200.0)], dt=2e-7)
    split.run(30e-6)
    path = split.save(tmp_path / "disc.npz")
    split.close()
    again = td.load(path)
    assert again.plate == plate and again.plate.supports == plate.supports
    again.run(60e-6)
    a, b = straight.snapshot(), again.snapshot()
    assert np.array_equal(a["w"], b["w"]) and np.array_equal(a["v"], b["v"]) and np.array_equal(a["supported"], b["supported"])


@pytest.mark.parametrize("kw, parameter, value, allowed", [
    (dict(edge="simply_supported"), "edge", "'simply_supported'", "allowed: 'clamped'"),
    (dict(shape=4), "Plate.disc(shape)", "4", ">= 5"),
    (dict(shape=(21, 31)), "Plate.disc(shape=(21, 31))", "(21, 31)", "the same number of points along x and y"),
    (dict(diameter=-0.1), "Plate.disc(diameter)", "-0.1", "> 0"),
])
def test_a_bad_disc_is_refused_before_any_work(kw, parameter, value, allowed):
    args = dict(diameter=DIAM, shape=21, thickness=H, material=MAT) | kw
    with raises_clearly(ValueError, parameter=parameter, value=value, allowed=allowed):
        td.Plate.disc(**args)


@pytest.mark.parametrize("supports, parameter, value, allowed", [
    (np.zeros((6, 7), dtype=bool), "Plate.supports", "(6, 7)", "the grid's shape (7, 7)"),
    ([(7, 0)], "Plate.supports", "(7, 0)", "0 <= i < 7"),
    ([[0.5, 1.0]], "Plate.supports", "float64", "(i, j) integer grid indices"),
])
def test_bad_supports_are_refused(supports, parameter, value, allowed):
    with raises_clearly(ValueError, parameter=parameter, value=value, allowed=allowed):
        td.Plate(size=(0.1, 0.1), shape=(7, 7), thickness=H, material=MAT, supports=supports)
