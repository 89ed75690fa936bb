"""Von Karman mode with plasticity, fracture and the ball (issue 10, items 2-5): the links' layered
section points (sim.forces.membrane), fracture on the surface strain, 3D contact, stability.

- While no fibre yields and nothing breaks, the section points are exactly the elastic joints of
  von Karman mode (same motion to round-off): the assembly of moments and axial forces is right.
- Fracture on the surface strain reduces to eq. 14 when the membrane strain is negligible: the same
  joints break as in small mode; with membrane strain the criterion |eps| + h/2 |kappa| >= eps_d
  picks the points a NumPy evaluation of it picks, and their release is the energy they held.
- 3D contact: a free plate hit obliquely: the ball's and the plate's momentum (all three
  components) is conserved; the ledger closes.
- Stability: the Table 1 impact at 800 m/s on the automatic step.
"""
import numpy as np
import pytest

import taichi_dem as td
from conftest import raises_clearly
from taichi_dem.studies.scenes.ball_impact import outcome, table1_simulation

E, RHO = 70e9, 2700.0
SS = "simply_supported"


def _plate(mat, shape=(11, 9), edges=None):
    edges = edges or {"x0": "clamped", "x1": "free", "y0": SS, "y1": SS}
    return td.Plate(size=(0.1, 0.08), shape=shape, thickness=0.004, material=mat, edges=edges, inplane={"y1": "free"})


def _bump(x, y):
    return 0.006 * np.sin(np.pi * y / 0.08) * (x / 0.1) ** 2


@pytest.mark.parametrize("section", ["layered", "resultant"])
def test_sections_that_stay_elastic_are_the_elastic_joints(sim_factory, section):
    """A yield stress and a fracture strain never reached: the same motion as the elastic von Karman
    plate (w/h up to 1.5, clamped, simply supported and free edges, twist) to round-off, with the
    layered section points and with the resultant links (section="resultant")."""
    elastic = sim_factory(_plate(td.Material(young=E, density=RHO)), initial_deflection=_bump,
                          kinematics="von_karman", loads=[td.PointLoad(at=(0.06, 0.03), force=500.0)])
    sections = sim_factory(_plate(td.Material(young=E, density=RHO, yield_stress=1e14, fracture_strain=50.0)),
                           initial_deflection=_bump, kinematics="von_karman", dt=elastic.dt,
                           loads=[td.PointLoad(at=(0.06, 0.03), force=500.0)], section=section)
    n = 600
    re = elastic.run(n * elastic.dt, samples=50)
    rs = sections.run(n * elastic.dt, samples=50)
    a, b = elastic.snapshot(), sections.snapshot()
    scale = np.max(np.abs(a["w"]))
    assert scale > 0.003
    for key in ("w", "u", "v_inplane"):
        assert np.max(np.abs(a[key] - b[key])) < 1e-9 * scale, key
    assert np.allclose(re.series["elastic_energy"], rs.series["elastic_energy"], rtol=1e-8)
    assert np.allclose(re.series["membrane_energy"], rs.series["membrane_energy"], rtol=1e-8, atol=1e-12)
    assert rs.series["plastic_work"][-1] == 0.0 and not b["yielded"].any()
    assert b["intact_x"].all() and b["intact_y"].all()
    if section == "resultant":
        assert np.all(b["eps_p_x"] == 0.0) and np.all(b["eps_p_y"] == 0.0)
        assert np.all(b["link_weight_x"] == 1.0) and np.all(b["link_weight_y"] == 1.0)


def _beam(mat, n=21, inplane=None):
    return td.Plate(size=(0.5, 0.02), shape=(n, 1), thickness=0.01, material=mat,
                    edges={"x0": "clamped", "x1": "clamped"}, inplane=inplane)


def test_fracture_reduces_to_eq14_when_the_membrane_strain_is_negligible(sim_factory):
    """eps_d = 1e-7: joints break at slopes ~1e-6, where w'^2/2 is 1e-5 of eps_d. From a rough
    initial deflection the same joints break at the first pass as in small mode (|theta| >= theta_d,
    eq. 14), and in the motion that follows the first fracture events come at the same steps (later
    ones may part: a joint within 1e-5 of its limit can go either way, and then the motions differ)."""
    mat = td.Material(young=E, density=RHO, fracture_strain=1e-7)
    rng = np.random.default_rng(3)
    w0 = np.zeros((21, 1))
    w0[1:-1, 0] = 4e-9 * rng.standard_normal(19)     # |theta| ~ theta_d = 5e-7
    v0 = lambda x, y: 1e-3 * np.exp(-((x - 0.2) / 0.03) ** 2)   # noqa: E731
    vk = sim_factory(_beam(mat), initial_deflection=w0, initial_velocity=v0, kinematics="von_karman")
    small = sim_factory(_beam(mat), initial_deflection=w0, initial_velocity=v0, dt=vk.dt)   # the in-plane step binds
    first_small, first_vk = ~small.snapshot()["intact_x"][:, 0], ~vk.snapshot()["intact_x"][:, 0]
    theta_d = 2 * 1e-7 * small.plate.dx / small.plate.thickness
    assert 2 <= first_small.sum() <= 15
    assert np.array_equal(first_small, np.abs(small.snapshot()["theta_x"][:, 0]) >= theta_d)
    assert np.array_equal(first_small, first_vk)
    t = 3000 * small.dt
    rs = small.run(t, samples=3000)
    rv = vk.run(t, samples=3000)
    bs, bv = rs.series["broken_joints"], rv.series["broken_joints"]
    n0 = first_small.sum()
    assert bs[-1] >= n0 + 3
    upto = np.flatnonzero(bs >= n0 + 3)[0]      # the first three fracture events of the motion
    assert np.array_equal(bs[:upto + 1], bv[:upto + 1])
    assert abs(rv.series["energy_error"]).max() < 1e-6


@pytest.mark.parametrize("eps_part, bend_part", [(0.6, 0.5), (0.6, 0.0), (0.0, 0.5), (0.3, 0.75)])
def test_surface_strain_criterion_and_released_energy(sim_factory, eps_part, bend_part):
    """A hinged beam free in-plane, started with a uniform link strain eps_0 = eps_part eps_d and a
    sine deflection whose largest h/2 |kappa| is bend_part eps_d. The section points whose
    |eps| + h/2 |kappa| reaches eps_d (evaluated here in NumPy from the discrete strains) break at
    the first pass, releasing the energy they held, 1/2 (EA eps^2 + EI kappa^2) dx/2 each."""
    eps_d = 0.01
    mat = td.Material(young=E, density=RHO, fracture_strain=eps_d)
    L, h, b, n = 0.5, 0.01, 0.02, 21
    plate = td.Plate(size=(L, b), shape=(n, 1), thickness=h, material=mat, edges={"x0": SS, "x1": SS},
                     inplane={"x0": "free", "x1": "free"})
    x = plate.x
    dx = plate.dx
    kmax = bend_part * eps_d / (h / 2)
    lam = (2 - 2 * np.cos(np.pi * dx / L)) / dx**2        # discrete curvature of sin(pi x / L) per unit A
    amp = kmax / lam
    w = amp * np.sin(np.pi * x / L)
    # u makes every link's strain eps_0: u' = eps_0 - w'^2 / 2 link by link
    u = np.concatenate([[0.0], np.cumsum(eps_part * eps_d * dx - 0.5 * np.diff(w) ** 2 / dx)])
    sim = sim_factory(plate, initial_deflection=w[:, None], initial_u=u[:, None], kinematics="von_karman")
    snap = sim.snapshot()
    # the discrete strains, in NumPy
    s = np.diff(w) / dx
    eps = np.diff(u) / dx + 0.5 * s**2
    kappa = np.zeros(n)
    kappa[1:-1] = (w[2:] - 2 * w[1:-1] + w[:-2]) / dx**2      # simply supported ends: no joint there
    strain = np.stack([np.abs(eps) + h / 2 * np.abs(kappa[:-1]), np.abs(eps) + h / 2 * np.abs(kappa[1:])])
    breaks = strain >= eps_d * (1 - 1e-12)
    expected_broken_joint = np.zeros(n, bool)
    expected_broken_joint[:-1] |= breaks[0]
    expected_broken_joint[1:] |= breaks[1]
    intact = snap["intact_x"][:, 0]
    assert np.array_equal(~intact, expected_broken_joint)
    released = sim.energies()["fracture_energy"]
    ei, ea = E * b * h**3 / 12, E * b * h
    held = 0.5 * (ea * np.stack([eps, eps]) ** 2 + ei * np.stack([kappa[:-1], kappa[1:]]) ** 2) * dx / 2
    assert released == pytest.approx(held[breaks].sum(), rel=1e-10, abs=1e-300)
    assert np.allclose(eps, eps_part * eps_d, rtol=1e-9, atol=1e-15)
    assert breaks.any() == (eps_part + bend_part >= 1)


def test_oblique_ball_on_a_free_plate_conserves_momentum_in_three_components(sim_factory):
    """No support, nothing held in-plane: the ball's momentum goes into the plate's u, v and w; the
    total (ball + nodes) is conserved to round-off, and the in-plane part is not zero."""
    mat = td.Material(young=E, density=RHO)
    free = {e: "free" for e in ("x0", "x1", "y0", "y1")}
    plate = td.Plate(size=(0.1, 0.1), shape=(11, 11), thickness=0.004, material=mat, edges=free)
    ball = td.RigidBall(radius=0.01, mass=0.02, center=(0.052, 0.047, 0.0105 + 0.005),
                        velocity=(30.0, -20.0, -60.0))
    sim = sim_factory(plate, ball=ball, kinematics="von_karman")
    m = sim.case.masses()
    p0 = ball.mass * np.array(ball.velocity)
    res = sim.run(150e-6, samples=200)
    assert res.series["contact_force"].max() > 0
    snap = sim.snapshot()
    plate_p = np.array([(m * snap["u_velocity"]).sum(), (m * snap["v_inplane_velocity"]).sum(), (m * snap["v"]).sum()])
    total = ball.mass * snap["ball_velocity"] + plate_p
    assert np.allclose(total, p0, rtol=0, atol=1e-10 * np.abs(p0).max())
    assert abs(plate_p[0]) > 1e-3 * abs(p0[0]) and abs(plate_p[1]) > 1e-3 * abs(p0[1])
    assert abs(res.series["energy_error"]).max() < 1e-3


@pytest.mark.slow
def test_table1_impact_at_800_m_s_is_stable_on_the_automatic_step():
    """The ball at 800 m/s through the von Karman plate (plasticity, fracture, 3D contact) on the
    automatic step: no instability, perforation, the ledger closed to the docs' 2.4e-3.

    - The step is 0.9 of the documented estimate, computed here from closed forms
      (taichi_dem/run/stability.py, ensemble.py, docs/stability.md): the simply supported plate's
      bending lambda_max is that of its (n-2, n-2) sine mode, D/(rho h) (s_x/dx^2 + s_y/dy^2)^2 with
      s = 4 sin^2((n-2) pi / (2 (n-1))); it exceeds the in-plane one (at rest the operator is block
      diagonal, so lambda_max is the larger), which the impact's VK_IMPACT_STIFFENING (2.1, slopes up
      to 1) multiplies; the Hertz contact adds k_t (1/m_node + n_contacts/m_ball) (m_node the
      lightest free node's mass, n_contacts the nodes within reach of the ball), k_t = 3/2 K
      delta^1/2 at the indentation delta that holds the ball's whole energy, (2/5) K delta^(5/2) =
      m v^2 / 2, K = 4/3 E* sqrt(R*). (5.709e-7 s measured.)
    - The residual speed follows from the energy the plate took: 1/2 m v_r^2 = 1/2 m v0^2 - (plate
      kinetic + elastic + contact + plastic work + fracture energy), to the ledger's closure; and it
      is below the speed that plastic work and fracture alone would leave.
    - The residual speed itself, 581.4 m/s (docs/theory/large_deflections.md's 581), is a
      regression value: measured 581.37 / 581.69 / 580.36 m/s at safety 0.9 / 0.8 / 0.7 (a spread
      of 1.33 m/s over the step), so it is held to +-4 m/s (3x that spread); trusted because the
      energy balance above gives the same speed and the step's spread is small."""
    import math

    from taichi_dem.run import stability
    from taichi_dem.run.ensemble import VK_IMPACT_STIFFENING

    sim = table1_simulation(800.0, dt=None, kinematics="von_karman")
    try:
        p, ball = sim.plate, sim.ball
        assert sim.dt == pytest.approx(sim.case.safety * sim.critical_dt)
        # the documented estimate, from closed forms
        assert p.edges == {e: SS for e in ("x0", "x1", "y0", "y1")} and p.material.poisson == 0.0
        nx, ny = p.shape
        sx = 4.0 * math.sin((nx - 2) * math.pi / (2 * (nx - 1))) ** 2
        sy = 4.0 * math.sin((ny - 2) * math.pi / (2 * (ny - 1))) ** 2
        lam_bend = p.rigidity / (p.material.density * p.thickness) * (sx / p.dx**2 + sy / p.dy**2) ** 2
        assert lam_bend > stability.inplane_lambda_max(p)           # bending binds at rest on this plate
        r_e = sim.case.element_radius
        e_star = ball.contact_modulus if ball.contact_modulus is not None else p.material.young
        k_hertz = 4.0 / 3.0 * e_star * math.sqrt(ball.radius * r_e / (ball.radius + r_e))
        delta = (2.5 * 0.5 * ball.mass * 800.0**2 / k_hertz) ** 0.4
        n_contacts = int(math.pi * ((ball.radius + r_e) / p.dx + 1) * ((ball.radius + r_e) / p.dy + 1)) + 1
        m_node = p.material.density * p.thickness * p.dx * p.dy   # the lightest free node: an interior one
        assert m_node == pytest.approx(p.masses()[~p.fixed_mask()].min(), rel=1e-12)   # (the edges are held)
        lam_contact = 1.5 * k_hertz * math.sqrt(delta) * (1.0 / m_node + n_contacts / ball.mass)
        expected_dt = 0.9 * 2.0 / math.sqrt(VK_IMPACT_STIFFENING * lam_bend + lam_contact)
        assert f"{expected_dt:.1e}" == "5.7e-07"     # docs/theory/large_deflections.md: the closed form's step
        res = sim.run(80e-6, samples=400)
        o = outcome(res, sim)
        s = res.series
        ledger = abs(s["energy_error"]).max()
        print(f"800 m/s: dt {sim.dt:.4e} s (closed form {expected_dt:.4e} s), residual {o['residual_speed']:.2f} m/s, "
              f"ledger {ledger:.2e}")
        assert sim.dt == pytest.approx(expected_dt, rel=1e-6)
        assert o["outcome"] == "perforation"
        # the residual speed from the energy the plate took
        e0 = 0.5 * ball.mass * 800.0**2
        taken = (s["plate_kinetic_energy"][-1] + s["elastic_energy"][-1] + s["contact_energy"][-1]
                 + s["plastic_work"][-1] + s["fracture_energy"][-1])
        v_r = o["residual_speed"]
        assert 0.5 * ball.mass * v_r**2 == pytest.approx(e0 - taken, abs=3e-3 * e0)
        assert v_r < math.sqrt(800.0**2 - 2 * (s["plastic_work"][-1] + s["fracture_energy"][-1]) / ball.mass)
        assert v_r == pytest.approx(581.4, abs=4.0)         # regression value (see the docstring)
        assert np.all(np.isfinite(s["elastic_energy"]))
        assert ledger < 3e-3                                # 2.35e-3 measured
        snap = sim.snapshot()
        assert snap["yielded"].any() and not snap["intact_x"].all()
    finally:
        sim.close()


def test_static_solve_refuses_path_dependent_materials(sim_factory):
    mat = td.Material(young=E, density=RHO, fracture_strain=1e-7)
    sim = sim_factory(_beam(mat), kinematics="von_karman")
    for solve in (sim.static_state, sim.static_deflection):
        with raises_clearly(ValueError, parameter=("kinematics='von_karman'", "this material"),
                            value=("yield_stress = None", "fracture_strain = 1e-07"),
                            allowed=("solve the elastic equilibrium", "or use an elastic material")):
            solve()


def test_centre_impact_keeps_the_square_symmetries_with_membrane_action():
    """Table 1 at 200 m/s, von Karman, 41 us (joints yielded and broken): w is even under both
    mirrors and the diagonal, u odd under x -> lx - x, and u, v swap under the diagonal."""
    sim = table1_simulation(200.0, kinematics="von_karman")
    try:
        sim.run(41e-6, samples=10)
        s = sim.snapshot()
    finally:
        sim.close()
    w, u, v = s["w"], s["u"], s["v_inplane"]
    scale, us = np.abs(w).max(), np.abs(u).max()
    assert us > 1e-6 and (~s["intact_x"]).any() and s["yielded"].any()
    for mirror in (lambda a: a[::-1, :], lambda a: a[:, ::-1]):
        assert np.max(np.abs(w - mirror(w))) <= 1e-9 * scale
        assert np.array_equal(s["intact_x"], mirror(s["intact_x"]))
        assert np.array_equal(s["yielded"], mirror(s["yielded"]))
    assert np.max(np.abs(u + u[::-1, :])) <= 1e-9 * us and np.max(np.abs(u - u[:, ::-1])) <= 1e-9 * us
    assert np.max(np.abs(w - w.T)) <= 1e-9 * scale
    assert np.max(np.abs(u - v.T)) <= 1e-9 * us
    assert np.array_equal(s["intact_x"], s["intact_y"].T)
    assert np.max(np.abs(s["theta_p_x"] - s["theta_p_y"].T)) <= 1e-9 * np.abs(s["theta_p_x"]).max()


@pytest.mark.parametrize("law", ["perfectly_plastic",
                                 pytest.param("steel_cowper_symonds", marks=pytest.mark.slow)])   # (~40 s: its own physics)
def test_a_broken_joint_breaks_as_a_whole_and_detached_nodes_fly_free(law):
    """After a perforation (von Karman, layered sections, joint fracture), every section point of
    a broken bending joint has broken: a crack through a joint carries neither moment nor, through
    its points, axial force. So the nodes snapshot()["detached"] reports (no intact joint involves
    them) carry no force at all: the plug keeps its velocity, all three components, step after
    step. Before this rule a plug could hang on links whose points at cracked joints survived, at
    slopes the step does not cover (mild steel with its strain rate at 267 m/s went unstable at
    1.7 ms): the steel case runs to 1 ms with the ledger closed (2e-3; 1.2e-3 at the default step)."""
    from taichi_dem.studies.scenes.ball_impact import table1_case

    if law == "perfectly_plastic":
        case, t_end = table1_case(300.0, dt=None, shape=(21, 21), kinematics="von_karman"), 150e-6
    else:
        case = table1_case(267.4, dt=None, shape=(21, 21), kinematics="von_karman", safety=0.5)
        p = case.plate
        mat = td.Material(young=210e9, density=7850.0, yield_stress=250e6, fracture_strain=0.09,
                          rate=td.CowperSymonds(D=40.4, q=5.0))
        case = case.replace(plate=td.Plate(size=p.size, shape=p.shape, thickness=p.thickness, material=mat,
                                           edges=p.edges), safety=0.5)
        t_end = 1.0e-3
    sim = td.Simulation.from_case(case)
    try:
        res = sim.run(t_end, samples=200)
        assert abs(res.series["energy_error"]).max() < 2e-3
        if law != "perfectly_plastic":     # the plug that once ran away perforates (51 m/s measured)
            o = outcome(res, sim)
            print(f"steel at 267.4 m/s: {o['outcome']}, residual {o['residual_speed']:.1f} m/s")
            assert o["outcome"] == "perforation" and 46.0 < o["residual_speed"] < 56.0
        s0 = sim.snapshot()
        det = s0["detached"]
        assert det.sum() >= 4, "the scene should punch out a plug"
        nx, ny = det.shape
        hf = sim._group.prog.read("hf", sim._group.slots[sim._k], (nx, ny)).astype(int)
        for i, j in zip(*np.nonzero(~s0["intact_x"])):
            pts = ([hf[i - 1, j, 1]] if i > 0 else []) + ([hf[i, j, 0]] if i < nx - 1 else [])
            assert all(f & 1 for f in pts), f"x joint ({i}, {j}) broken with an intact point"
        for i, j in zip(*np.nonzero(~s0["intact_y"])):
            pts = ([hf[i, j - 1, 3]] if j > 0 else []) + ([hf[i, j, 2]] if j < ny - 1 else [])
            assert all(f & 1 for f in pts), f"y joint ({i}, {j}) broken with an intact point"
        sim.run(sim.time + 20 * sim.dt)
        s1 = sim.snapshot()
        free = det & (s0["contact_force"] == 0) & (s1["contact_force"] == 0)
        assert free.sum() >= 4
        for k in ("v", "u_velocity", "v_inplane_velocity"):
            a, b = s0[k][free], s1[k][free]
            assert np.max(np.abs(b - a)) <= 1e-9 * np.max(np.abs(a)), k
    finally:
        sim.close()


@pytest.mark.slow
def test_the_impact_with_membrane_action_against_the_step_at_rest(monkeypatch):
    """docs/stability.md: the von Karman Table 1 impact on 21 x 21 at 231 m/s, to 600 us, at 0.9,
    0.7, 0.5 and 0.3 of the critical step at rest and at the default step (0.9 of the estimate
    with the impact's stiffening, 0.62 of the step at rest): the largest ledger error of each (to
    the page's digits), the same perforation and broken joints, the plastic work's range; read
    from the page. Run past the energy-balance check, so that each run's own error is seen."""
    import math
    import re
    from pathlib import Path

    from taichi_dem.run import ensemble

    page = re.sub(r"\s+", " ", (Path(__file__).resolve().parents[1] / "docs" / "stability.md").read_text("utf-8"))
    m = re.search(r"its \$\\lambda_\{\\max\}\$ times ([\d.]+), .*? the default 0\.9 is ([\d.]+) of the step at rest\. "
                  r"On 21 x 21 at 231 m/s, to 600 us, the largest ledger error is ([\d.]+) % at 0\.9 of the step at "
                  r"rest, ([\d.]+) % at 0\.7, ([\d.]+) % at the default 0\.62, ([\d.]+) % at 0\.5 and ([\d.]+) % at "
                  r"0\.3, every run perforating with the same (\d+) broken joints and a plastic work of (\d+)-(\d+) J", page)
    assert m, "docs/stability.md no longer states the membrane-action runs in the form this test reads"
    stiffening, default_fraction = float(m.group(1)), float(m.group(2))
    errors = dict(zip((0.9, 0.7, None, 0.5, 0.3), m.group(3, 4, 5, 6, 7)))
    broken, wp_low, wp_high = int(m.group(8)), int(m.group(9)), int(m.group(10))
    assert ensemble.VK_IMPACT_STIFFENING == stiffening
    monkeypatch.setattr(ensemble, "RUNAWAY_ERROR", math.inf)
    probe = table1_simulation(231.0, dt=None, kinematics="von_karman")
    at_rest = probe.critical_dt * math.sqrt(stiffening)
    assert round(probe.dt / at_rest, 2) == default_fraction
    work = []
    for fraction, error in errors.items():
        sim = table1_simulation(231.0, dt=None if fraction is None else fraction * at_rest,
                                kinematics="von_karman", allow_unstable=True)
        res = sim.run(600e-6, samples=600, progress=False)
        got = 100 * np.abs(res.series["energy_error"]).max()
        assert f"{got:.{len(error.replace('0.', '').lstrip('0'))}g}" == error, (fraction, got, error)
        assert outcome(res, sim)["outcome"] == "perforation"
        assert res.series["broken_joints"][-1] == broken
        work.append(res.series["plastic_work"][-1])
    assert (round(min(work)), round(max(work))) == (wp_low, wp_high)
