"""Fracture with a length in metres (Material.fracture_length): the joints' surface strains averaged
over a neighbourhood fixed in metres, a joint breaking where the average reaches eps_d.

Checked here: the kernels' average (separable sums, weights by recurrence, blocks skipped where no
strain is near eps_d) is the direct 2D average of the same strains, on both drivers and with the
resultant links; at l <= dx the rule is the paper's; the measure of a smooth deflection converges
to its continuum value with the grid, at second order; the ledger of an impact closes at the
leapfrog's order; a checkpoint carries the rule's state; bad input is refused before any work."""
import math

import numpy as np
import pytest

import taichi_dem as td
from conftest import raises_clearly
from taichi_dem.run.fracture_measure import joints_exist, nonlocal_average
from taichi_dem.sim.forces.fracture_length import BLOCK
from taichi_dem.studies.scenes.ball_impact import table1_case

from _checkpoint_split import assert_same_state, split_run

E, RHO, H, EPS_D = 70e9, 2700.0, 0.004, 0.05


def _gated(strains, reach_x, reach_y):
    """Where the kernels compute the average: a block of BLOCK columns of row i whose
    neighbourhood (rows i +- reach_x, the blocks within reach_y columns) holds a strain >= 1."""
    nx, ny = strains.shape
    nb = -(-ny // BLOCK)
    bmax = np.array([[strains[i, b * BLOCK:(b + 1) * BLOCK].max() for b in range(nb)] for i in range(nx)])
    rb = -(-reach_y // BLOCK)
    on = np.zeros((nx, ny), bool)
    for i in range(nx):
        for b in range(nb):
            m = bmax[max(i - reach_x, 0):i + reach_x + 1, max(b - rb, 0):b + rb + 1].max()
            on[i, b * BLOCK:(b + 1) * BLOCK] = m >= 1.0 - 1e-12
    return on


def _kernel_average(sim, ax):
    c = sim._group.slots[sim._k]
    return sim.program.read(f"fm{ax}", c, sim.plate.shape)


@pytest.mark.parametrize("stepping,kinematics", [("fused", "small"), ("per_step", "small"),
                                                 ("fused", "von_karman")])
def test_the_kernels_average_is_the_direct_average_of_the_strains(stepping, kinematics):
    """Table 1 at 350 m/s on 31 points, l = 2.6 dx, 80 us (joints have broken): wherever the
    kernels computed the average it is the direct 2D sum to round-off, and wherever they skipped it
    the direct average is below 1 (nothing there could break)."""
    n = 31
    dx = 0.12 / (n - 1)
    extra = dict(kinematics="von_karman", section="resultant") if kinematics == "von_karman" else {}
    sim = td.Simulation.from_case(table1_case(350.0, shape=(n, n), dt=None, fracture_length=2.6 * dx, **extra),
                                  stepping=stepping)
    try:
        sim.run(80e-6, progress=False)
        snap = sim.snapshot()
        assert (~snap["intact_x"]).sum() > 0
        for ax in "xy":
            s = snap[f"fracture_strain_{ax}"]
            host = snap[f"nonlocal_strain_{ax}"]
            on = _gated(s, 2, 2) & joints_exist(sim.plate)["xy".index(ax)]
            assert on.sum() > 20 and (~on).sum() > 20
            kern = _kernel_average(sim, ax)
            assert np.abs(kern - host)[on].max() <= 1e-13 * max(1.0, host.max())
            assert host[~on].max() < 1.0
            # a broken joint's average reached 1 at the step it broke; every intact one is below
            assert host[snap[f"intact_{ax}"] & joints_exist(sim.plate)["xy".index(ax)]].max() < 1.0 + 1e-9
        # the ParaView frame carries both, as point data
        from taichi_dem.io.export import plate_mesh

        mesh = plate_mesh(sim.x, sim.y, snap)
        for key in ("fracture_strain_x", "nonlocal_strain_y"):
            assert np.array_equal(mesh.point_data[key], snap[key].reshape(-1))
    finally:
        sim.close()


def test_at_or_below_the_spacing_it_is_the_papers_rule():
    """l = dx (every neighbour's weight is 0): the same joints break at the same steps as with the
    paper's rule, and the histories agree to round-off."""
    out = []
    for kw in ({}, {"fracture_length": 0.12 / 20}):
        sim = td.Simulation.from_case(table1_case(320.0, dt=None, **kw))
        try:
            res = sim.run(150e-6, samples=150, progress=False)
            out.append((res, sim.snapshot()))
        finally:
            sim.close()
    (r0, s0), (r1, s1) = out
    assert s0["intact_x"].sum() < s0["intact_x"].size - 20
    assert np.array_equal(r0.series["broken_joints"], r1.series["broken_joints"])
    for ax in "xy":
        assert np.array_equal(s0[f"intact_{ax}"], s1[f"intact_{ax}"])
    assert np.allclose(s0["w"], s1["w"], rtol=0, atol=1e-12 * np.abs(s0["w"]).max())


def _phi(length, k, d=None):
    """sum (or integral) of g(s) cos(k s) over sum of g, g(s) = exp(-2 s^2/l^2) - exp(-2) on |s| < l:
    the factor by which the weight scales a cosine of wavenumber k at its crest (d: the spacing
    of the sum; None: the integral)."""
    if d is None:
        s = np.linspace(-length, length, 400_001)
    else:
        m = math.ceil(length / d * (1 - 1e-12)) - 1
        s = d * np.arange(-m, m + 1)
    g = np.exp(-2.0 * (s / length) ** 2) - math.exp(-2.0)
    return float(np.sum(g * np.cos(k * s)) / np.sum(g))


def test_the_measure_of_a_smooth_deflection_converges_at_second_order():
    """w = A sin(pi x / L) sin(pi y / L) on a simply supported square (elastic, breakable), l = L/5:
    at the centre the kernels' measure is the centre joint's strain s_0 times Phi_d^2, Phi_d the
    weights' discrete cosine sum (to round-off, on each grid), and Phi_d tends to the continuum's
    Phi (the weight's integral) at second order: the rule's neighbourhood is the same in metres
    on every grid. (l / dx is a whole number here; otherwise the error is still O(dx^2), with a
    constant that jumps as the grid's points cross l.)"""
    L, length = 0.2, 0.04
    k = math.pi / L
    kappa0 = 1.5 * 2 * EPS_D / H            # the centre's curvature: 1.5 times the fracture strain's
    amp = kappa0 / k**2
    phi2 = _phi(length, k) ** 2
    errs = []
    for n in (21, 41, 81):
        dx = L / (n - 1)
        mat = td.Material(young=E, density=RHO, fracture_strain=EPS_D, fracture_length=length)
        plate = td.Plate(size=(L, L), shape=(n, n), thickness=H, material=mat,
                         edges={e: "simply_supported" for e in ("x0", "x1", "y0", "y1")})
        sim = td.Simulation(plate, initial_deflection=lambda x, y: amp * np.sin(k * x) * np.sin(k * y))
        try:
            snap = sim.snapshot()
            kern = _kernel_average(sim, "x")
        finally:
            sim.close()
        c = n // 2
        s0 = snap["fracture_strain_x"][c, c]
        assert s0 == pytest.approx(amp * (2 - 2 * math.cos(k * dx)) / dx**2 * H / (2 * EPS_D), rel=1e-12)
        assert kern[c, c] == pytest.approx(s0 * _phi(length, k, dx) ** 2, rel=1e-12)
        assert kern[c, c] == pytest.approx(snap["nonlocal_strain_x"][c, c], rel=1e-13)
        errs.append(abs(kern[c, c] / s0 - phi2))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print("errors", errs, "orders", orders)
    assert errs[-1] < 2e-4 * phi2
    assert np.all((orders > 1.9) & (orders < 2.1))


def test_an_impact_closes_its_ledger_at_the_leapfrogs_order():
    """Table 1 at 380 m/s on 41 points, l = 6 mm, dt and dt/2: the same joints break, and the
    ledger's closure error falls as dt^2 (the scheme's own), as with the paper's rule."""
    out = []
    for dt in (4e-8, 2e-8):
        sim = td.Simulation.from_case(table1_case(380.0, shape=(41, 41), dt=dt, fracture_length=6e-3))
        try:
            res = sim.run(100e-6, samples=100, progress=False)
            out.append((res.series, sim.snapshot()))
        finally:
            sim.close()
    (a, sa), (b, sb) = out
    assert a["broken_joints"][-1] > 20 and a["fracture_energy"][-1] > 0
    assert abs(a["broken_joints"][-1] - b["broken_joints"][-1]) <= 0.02 * a["broken_joints"][-1]
    e1, e2 = np.abs(a["energy_error"]).max(), np.abs(b["energy_error"]).max()
    print(f"ledger {e1:.2e} / {e2:.2e}, order {np.log2(e1 / e2):.2f}")
    assert e1 < 1e-3
    assert 1.7 < np.log2(e1 / e2) < 2.3


def test_a_checkpoint_carries_the_rules_state(tmp_path):
    """A run split by save/load continues bit for bit (the broken joints' frozen strains are state)."""
    case = table1_case(350.0, shape=(21, 21), dt=None, fracture_length=0.015)
    straight, back = split_run(case, 120e-6, tmp_path / "fl.npz")
    try:
        assert (~straight.snapshot(0)["intact_x"]).sum() > 0
        assert_same_state(straight, back)
    finally:
        straight.close()
        back.close()


def test_the_direct_average_of_a_constant_is_the_constant_up_to_the_edges():
    """nonlocal_average (the host's): weights normalised over the joints that exist, so a constant
    strain averages to itself everywhere, at the edges too; no joint, no average."""
    x = np.linspace(0, 0.1, 26)
    y = np.linspace(0, 0.08, 21)
    exists = np.ones((26, 21), bool)
    exists[0, :] = exists[-1, :] = False
    got = nonlocal_average(np.full((26, 21), 0.7), exists, x, y, 0.013)
    assert np.allclose(got[exists], 0.7, rtol=1e-14) and np.all(got[~exists] == 0)


def test_bad_fracture_lengths_are_refused_before_any_work():
    with raises_clearly(ValueError, parameter="Material.fracture_length", value="-0.001", allowed="> 0"):
        td.Material(young=E, density=RHO, fracture_strain=EPS_D, fracture_length=-1e-3)
    with raises_clearly(ValueError, parameter="Material.fracture_length", value="fracture_strain=None",
                        allowed="it needs fracture_strain"):
        td.Material(young=E, density=RHO, fracture_length=1e-3)
    with raises_clearly(ValueError, parameter="Material.fracture_length", value="fracture_toughness=2000.0",
                        allowed="neither fracture_toughness nor fracture_plastic_strain"):
        td.Material(young=E, density=RHO, yield_stress=300e6, fracture_strain=EPS_D, fracture_toughness=2e3,
                    fracture_length=1e-3)
    with raises_clearly(ValueError, parameter="Material.fracture_length=0.006",
                        value=("kinematics='von_karman'", "section='layered'"),
                        allowed="the paper's moment-angle joints"):
        table1_case(300.0, fracture_length=6e-3, kinematics="von_karman")
    with raises_clearly(ValueError, parameter="Material.fracture_length=0.006", value="got 'element'",
                        allowed="fracture_mode='joint'"):
        table1_case(300.0, fracture_length=6e-3, fracture_mode="element")
    with raises_clearly(ValueError, parameter="Material.fracture_length=0.006", value="Poisson's ratio 0.3",
                        allowed="the paper's moment-angle joints"):
        table1_case(300.0, fracture_length=6e-3, poisson=0.3)
