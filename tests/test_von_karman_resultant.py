"""Von Karman mode with section="resultant": the paper's moment-angle joints beside axial links
that are elastic-perfectly plastic in the membrane force and are cut an end at a time by broken
joints (sim.forces.membrane._axial_link, BendingJoints._breaks_now).

- While nothing yields or breaks it is exactly the elastic von Karman plate (to round-off:
  tests/test_von_karman_sections.py, beside the layered sections).
- Tension alone: every link returns to N_p = sigma_0 h b at once, its plastic strain is the
  excess strain, and the axial force never exceeds N_p while the bar rings; the ledger closes.
- Fracture: a joint breaks where |theta| + (2 dx / h) |eps| of the links at its node reaches
  theta_d (the layered points' surface strain |eps| + h/2 |kappa| = eps_d, evaluated in NumPy), a
  link's weight is 1 - (cut ends) / 2, and a link end at a node without a joint breaks on
  |eps| >= eps_d alone.
- The impact: square symmetries of a centre hit, the ledger, and bad input refused.
"""
import numpy as np
import pytest

import taichi_dem as td
from conftest import raises_clearly
from taichi_dem.studies.scenes.ball_impact import table1_case

E, RHO = 70e9, 2700.0
SS = "simply_supported"


def _plate(mat, shape=(11, 9)):
    edges = {"x0": "clamped", "x1": "free", "y0": SS, "y1": SS}
    return td.Plate(size=(0.1, 0.08), shape=shape, thickness=0.004, material=mat, edges=edges, inplane={"y1": "free"})


def _bar(mat, n=21):
    return td.Plate(size=(0.5, 0.02), shape=(n, 1), thickness=0.01, material=mat, edges={"x0": SS, "x1": SS},
                    inplane={"x0": "free", "x1": "free"})


def test_tension_yields_at_the_plastic_axial_force_and_never_exceeds_it():
    """A straight bar, free in-plane, started stretched uniformly to three times its yield strain:
    every link returns at once to N_p = sigma_0 h b with plastic strain eps_0 - sigma_0 / E; while
    the bar recoils and rings (and yields again in compression) |N| <= N_p everywhere. The ledger
    (plastic work N_p |d eps_p| per return) closes to the step's order: its error falls with the
    step (measured 2.8e-3, 1.2e-3, 2.6e-4 at 0.9, 0.45, 0.225 of the critical step; elastic, the
    same bar closes to 1e-15)."""
    sig0 = 200e6
    mat = td.Material(young=E, density=RHO, yield_stress=sig0)
    plate = _bar(mat)
    h, b, L = plate.thickness, plate.size[1], plate.size[0]
    eps0 = 3 * sig0 / E
    errors = []
    for safety in (0.9, 0.225):
        sim = td.Simulation(plate, initial_u=lambda x, y: eps0 * x, kinematics="von_karman", section="resultant",
                            safety=safety)
        try:
            s = sim.snapshot()
            assert np.allclose(s["eps_p_x"][:-1, 0], eps0 - sig0 / E, rtol=1e-12)
            assert np.allclose(s["N_x"][:, 0], sig0 * h, rtol=1e-12)
            peak, series = 0.0, []
            for t in np.linspace(0.25, 1.0, 4) * 2e-4:
                series.append(sim.run(t, samples=100).series)
                peak = max(peak, np.max(np.abs(sim.snapshot()["N_x"])))
            assert peak <= sig0 * h * (1 + 1e-12)
            wp = series[-1]["plastic_work"][-1]
            assert wp >= sig0 * h * b * (eps0 - sig0 / E) * L * (1 + 1e-3)   # the first return, and more
            errors.append(max(abs(x["energy_error"]).max() for x in series))
        finally:
            sim.close()
    assert errors[0] < 5e-3 and errors[1] < errors[0] / 4


@pytest.mark.parametrize("eps_part, bend_part", [(0.6, 0.5), (0.6, 0.0), (0.0, 0.5), (1.2, 0.0), (0.3, 0.75)])
def test_joints_break_on_the_surface_strain_and_cut_the_links_at_their_ends(sim_factory, eps_part, bend_part):
    """A hinged beam free in-plane, started with a uniform link strain eps_part eps_d and a sine
    deflection whose largest h/2 |kappa| is bend_part eps_d. The joints that break at once are
    those where |theta| + (2 dx / h) max|eps| of their links reaches theta_d (in NumPy); each
    link's weight is 1 - (cut ends) / 2; at the hinged ends (no joint) the link's end is cut where
    |eps| >= eps_d."""
    eps_d = 0.01
    mat = td.Material(young=E, density=RHO, fracture_strain=eps_d)
    L, h, n = 0.5, 0.01, 21
    plate = _bar(mat, n)
    x, dx = plate.x, plate.dx
    kmax = bend_part * eps_d / (h / 2)
    lam = (2 - 2 * np.cos(np.pi * dx / L)) / dx**2
    w = kmax / lam * np.sin(np.pi * x / L)
    u = np.concatenate([[0.0], np.cumsum(eps_part * eps_d * dx - 0.5 * np.diff(w) ** 2 / dx)])
    sim = sim_factory(plate, initial_deflection=w[:, None], initial_u=u[:, None], kinematics="von_karman",
                      section="resultant")
    snap = sim.snapshot()
    eps = np.diff(u) / dx + 0.5 * (np.diff(w) / dx) ** 2
    theta = np.zeros(n)
    theta[1:-1] = (w[2:] - 2 * w[1:-1] + w[:-2]) / dx
    big = np.zeros(n)
    big[:-1] = np.abs(eps)
    big[1:] = np.maximum(big[1:], np.abs(eps))
    theta_d = 2 * eps_d * dx / h
    joint = np.zeros(n, bool)
    joint[1:-1] = True                      # simply supported ends: no joint there
    broken = joint & (np.abs(theta) + 2 * dx / h * big >= theta_d * (1 - 1e-12))
    assert np.array_equal(~snap["intact_x"][:, 0] & joint, broken)
    end_cut = np.abs(eps) >= eps_d * (1 - 1e-12)
    cut0 = np.where(joint[:-1], broken[:-1], end_cut)
    cut1 = np.where(joint[1:], broken[1:], end_cut)
    assert np.array_equal(snap["link_weight_x"][:-1, 0], 1.0 - 0.5 * (cut0.astype(float) + cut1))
    assert broken.any() == (eps_part + bend_part >= 1)
    # a cut link carries its weight's share of the force (N_x is the mean of the links at a node)
    n_link = snap["link_weight_x"][:-1, 0] * E * h * eps
    n_node = np.concatenate([[n_link[0]], 0.5 * (n_link[1:] + n_link[:-1]), [n_link[-1]]])
    assert np.allclose(snap["N_x"][:, 0], n_node, rtol=1e-9, atol=1e-6 * E * h * eps_d)


def test_elastic_and_breakable_it_is_the_layered_model():
    """Without a yield stress the resultant links and the layered section points are the same
    model (axial force and moment of an elastic section, the joint broken on its points' surface
    strain, a link halved per cut end, the energy held released): a struck beam breaking at three
    joints gives the same motion, cracks and released energy from the two implementations
    (sim.forces.membrane's section points and its resultant links). (Where one point of a joint
    meets the rule a step before the other, the layered joint's second point breaks a step
    later, the resultant joint at once; the Table 1 plate at 300 m/s parts that way.)"""
    runs = {}
    for section in ("layered", "resultant"):
        plate = _bar(td.Material(young=E, density=RHO, fracture_strain=0.01), 41)
        v0 = lambda x, y: 60.0 * np.exp(-((x - 0.25) / 0.02) ** 2)   # noqa: E731
        sim = td.Simulation(plate, initial_velocity=v0, dt=2e-6, kinematics="von_karman", section=section)
        try:
            runs[section] = (sim.run(3000 * sim.dt, samples=100), sim.snapshot())
        finally:
            sim.close()
    (ra, a), (rb, b) = runs["layered"], runs["resultant"]
    assert rb.series["broken_joints"][-1] >= 3
    assert np.array_equal(ra.series["broken_joints"], rb.series["broken_joints"])
    assert np.allclose(ra.series["fracture_energy"], rb.series["fracture_energy"], rtol=1e-8, atol=1e-12)
    for key in ("w", "u"):
        assert np.max(np.abs(a[key] - b[key])) <= 1e-8 * np.max(np.abs(a[key])), key
    assert np.array_equal(a["intact_x"], b["intact_x"])


def test_on_a_plate_joints_break_where_the_layered_points_break_eq14_limit(sim_factory):
    """eps_d = 1e-7 on a plate (clamped, hinged and free edges): joints break at angles ~1e-6,
    where the membrane strains are 1e-5 of eps_d, so both points of a joint meet the rule at the
    same step. From a rough initial deflection the x, y joints and twist cells that break at the
    first pass, and the first fracture events of the motion, are the layered model's."""
    mat = td.Material(young=E, density=RHO, fracture_strain=1e-7)
    rng = np.random.default_rng(5)
    w0 = np.zeros((11, 9))
    w0[1:, 1:-1] = 2e-9 * rng.standard_normal((10, 7))
    v0 = lambda x, y: 1e-3 * np.exp(-(((x - 0.05) / 0.02) ** 2 + ((y - 0.04) / 0.02) ** 2))   # noqa: E731
    sims = {sec: sim_factory(_plate(mat), initial_deflection=w0, initial_velocity=v0, kinematics="von_karman",
                             section=sec) for sec in ("layered", "resultant")}
    first = {sec: sim.snapshot() for sec, sim in sims.items()}
    for key in ("intact_x", "intact_y", "intact_twist"):
        assert np.array_equal(first["layered"][key], first["resultant"][key]), key
    assert 2 <= (~first["resultant"]["intact_x"]).sum() + (~first["resultant"]["intact_y"]).sum()
    t = 2000 * sims["layered"].dt
    runs = {sec: sim.run(t, samples=2000) for sec, sim in sims.items()}
    bl, br = runs["layered"].series["broken_joints"], runs["resultant"].series["broken_joints"]
    n0 = bl[0]
    assert bl[-1] >= n0 + 3
    upto = np.flatnonzero(bl >= n0 + 3)[0]
    assert np.array_equal(bl[:upto + 1], br[:upto + 1])


def test_a_breaking_plastic_beam_keeps_its_ledger_to_the_steps_order():
    """A hinged beam, free in-plane, pre-stretched to 0.8 eps_d, yielding and struck in its middle:
    joints break and cut their links during the motion; the ledger's error falls with the step
    (measured 9.7e-3, 1.6e-3, 5.1e-4 at 0.9, 0.45, 0.225 of the critical step, the same 19 joints
    broken at each)."""
    eps_d = 0.01
    mat = td.Material(young=E, density=RHO, fracture_strain=eps_d, yield_stress=400e6)
    plate = _bar(mat, 41)
    v0 = lambda x, y: 60.0 * np.exp(-((x - 0.25) / 0.02) ** 2)   # noqa: E731
    errors, broken = [], []
    for safety in (0.9, 0.225):
        sim = td.Simulation(plate, initial_u=lambda x, y: 0.8 * eps_d * x, initial_velocity=v0,
                            kinematics="von_karman", section="resultant", safety=safety)
        try:
            res = sim.run(6e-3, samples=300)
            snap = sim.snapshot()
            assert res.series["fracture_energy"][-1] > 0 and res.series["plastic_work"][-1] > 0
            assert (snap["link_weight_x"][:-1, 0] < 1).sum() >= 2
            errors.append(abs(res.series["energy_error"]).max())
            broken.append(res.series["broken_joints"][-1])
        finally:
            sim.close()
    assert broken[0] == broken[1] >= 2
    assert errors[0] < 2e-2 and errors[1] < errors[0] / 4


def test_centre_impact_keeps_the_square_symmetries():
    """The Table 1 impact at the centre on 21 x 21 with resultant links: the deflection, the
    plastic angles and the broken joints keep the square's symmetries (x <-> y, mirror images)
    through yield, fracture and perforation, and the ledger closes as in the layered model."""
    case = table1_case(300.0, dt=None, shape=(21, 21), kinematics="von_karman", section="resultant")
    sim = td.Simulation.from_case(case)
    try:
        res = sim.run(150e-6, samples=150)
        s = sim.snapshot()
        w = s["w"]
        scale = np.max(np.abs(w))
        assert res.series["broken_joints"][-1] > 8 and res.series["plastic_work"][-1] > 0
        assert np.max(np.abs(w - w.T)) < 1e-9 * scale
        assert np.max(np.abs(w - w[::-1, :])) < 1e-9 * scale
        assert np.array_equal(s["intact_x"], s["intact_y"].T)
        assert np.array_equal(s["intact_x"], s["intact_x"][::-1, :])
        assert np.allclose(s["eps_p_x"][:-1, :], s["eps_p_y"][:, :-1].T, rtol=1e-6, atol=1e-12)
        assert abs(res.series["energy_error"]).max() < 2e-3
    finally:
        sim.close()


@pytest.mark.parametrize("change, says", [
    (dict(kinematics="small"), ("kinematics='von_karman'", "(got 'small'")),
    (dict(poisson=0.3), ("Poisson's ratio 0 on a plate", "(got 0.3")),
    (dict(hardening=td.LinearHardening(1e9)), ("perfect plasticity", "got hardening=LinearHardening(modulus=1000000000.0)")),
    (dict(fracture_toughness=2e4), ("the paper's strain rule", "got fracture_toughness=20000.0")),
    (dict(fracture_mode="element"), ("fracture_mode='joint'", "(got 'element')")),
    (dict(plastic=False, breakable=False), ("a material with a yield_stress or a fracture strain",
                                            "got yield_stress=None, fracture_strain=None")),
])
def test_what_resultant_links_need_is_refused_before_any_work(change, says):
    kw = dict(kinematics="von_karman", section="resultant")
    kw.update(change)
    needs, got = says
    with raises_clearly(ValueError, parameter="section", value=("section = 'resultant'", got),
                        allowed=(f"needs {needs}", "allowed otherwise: section='layered'")):
        table1_case(250.0, **kw)
    with raises_clearly(ValueError, parameter="section", value="'layers'", allowed="allowed: ['layered', 'stress_resultant', 'resultant']"):
        table1_case(250.0, kinematics="von_karman", section="layers")
