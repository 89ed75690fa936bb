"""The paper's Table 1 impact (docs/guides/scenes.md, "Ball impact"): the headline events with the default
choices, the energy ledger, symmetry, snapshots, and a slow ball that just bounces off.

The 400 us Table 1 run is made once per module (fixture ``table1``) and every headline check
reads it; each check is against physics (conservation, symmetry) or against the docs' claim.
"""
import re
from pathlib import Path

import numpy as np
import pytest

from taichi_dem.studies.scenes import ball_impact
from taichi_dem.studies.scenes.ball_impact import TABLE1, table1_simulation

V0 = TABLE1["speed"]                       # 200 m/s
C = TABLE1["shape"][0] // 2                # the centre node (10, 10) of the 21 x 21 grid
EARLY_US = tuple(range(1, 21))             # a snapshot every microsecond up to 20 us
SNAP_US = EARLY_US + (41, 160)


def _at(res, t_us):
    """The snapshot kept for t_us (keys are the steps' actual times)."""
    key = min(res.snapshots, key=lambda t: abs(t - t_us * 1e-6))
    assert abs(key - t_us * 1e-6) < 1e-12
    return res.snapshots[key]


def _square_images(x, y=None):
    """The 8 images under the square's symmetries (the dihedral group D4 about the centre node) of
    a node field x, or of the joint fields (x, y) of the x and y joint families. The joints sit at
    the nodes, so the mirrors move a joint of either family to the mirrored node, and the diagonal
    (transpose) swaps the two families."""
    out = []
    for swap in (False, True):
        a, b = (x, y) if not swap else ((x.T, None) if y is None else (y.T, x.T))
        for fi in (1, -1):
            for fj in (1, -1):
                out.append(a[::fi, ::fj] if b is None else (a[::fi, ::fj], b[::fi, ::fj]))
    return out


def _scenes_page():
    """docs/guides/scenes.md, its whitespace runs made single spaces."""
    path = Path(__file__).resolve().parents[1] / "docs" / "guides" / "scenes.md"
    return re.sub(r"\s+", " ", path.read_text("utf-8"))


@pytest.fixture(scope="module")
def table1():
    sim = table1_simulation(V0)
    try:
        c = 0.5 * TABLE1["size"]
        res = sim.run(400e-6, samples=400, probes={"centre": (c, c)},
                      snapshots_at=[t * 1e-6 for t in SNAP_US])
        final = sim.snapshot()
        plate, ball = sim.plate, sim.ball
    finally:
        sim.close()
    return res, final, plate, ball


def test_energy_ledger_closes_to_the_scheme_order_and_the_page_figure(table1):
    """docs/guides/scenes.md: the ledger (kinetic, elastic, contact, plastic work, fracture energy against the
    ball's 448 J) closes to 0.0061 % over the whole run.

    The closure error of the leapfrog is its second-order discretisation error, so the same 400 us
    run at half the step closes 4x better: the observed order log2(e(dt) / e(dt/2)) is 2 (2.00
    measured over 400 us, 2.00 and 2.06 at 150 us for dt -> dt/2 -> dt/4). The page's 0.0061 %
    (6.145e-5 measured at dt = 1e-7 s) is read from the page and checked to its two digits: a
    regression value, deterministic on the CPU backend, trusted because the order check shows it is
    the scheme's own O(dt^2) error and not a loss or gain of the model."""
    res, _, _, ball = table1
    s = res.series
    assert s["kinetic_energy"][0] == pytest.approx(0.5 * ball.mass * V0**2, rel=1e-9)
    e1 = np.max(np.abs(s["energy_error"]))
    sim = table1_simulation(V0, dt=0.5 * TABLE1["dt"])
    try:
        e2 = np.max(np.abs(sim.run(400e-6, samples=400, progress=False).series["energy_error"]))
    finally:
        sim.close()
    order = np.log2(e1 / e2)
    print(f"ledger {e1:.4e} at dt, {e2:.4e} at dt/2: observed order {order:.3f}")
    assert 1.85 < order < 2.15
    page = _scenes_page()
    m = re.search(r"fracture, against the ball's initial 448 J\) closes to ([\d.]+) % over the whole run", page)
    assert m, "docs/guides/scenes.md no longer states the ledger's closure in the form this test reads"
    assert f"{100 * e1:.2g}" == m.group(1), (e1, m.group(1))
    # every term is used: the ball's energy went into plasticity, fracture and plate vibration
    assert s["plastic_work"][-1] > 0 and s["fracture_energy"][-1] > 0 and s["broken_joints"][-1] > 0
    assert np.all(np.diff(s["plastic_work"]) >= -1e-12) and np.all(np.diff(s["fracture_energy"]) >= 0)
    # the ledger's parts add up to the input (the balance written out from the public series)
    parts = (s["plate_kinetic_energy"] + s["ball_kinetic_energy"] + s["elastic_energy"] + s["contact_energy"]
             + s["plastic_work"] + s["fracture_energy"])
    assert np.allclose(s["kinetic_energy"], s["plate_kinetic_energy"] + s["ball_kinetic_energy"], rtol=1e-12)
    # (with the physical kinetic energy instead of the scheme's, the sum closes to the step's O(dt^2))
    assert np.max(np.abs(parts - s["kinetic_energy"][0] - s["external_work"])) < 1e-3 * s["kinetic_energy"][0]


def test_first_fracture_is_at_the_centre_within_20_us(table1):
    """docs/guides/scenes.md, 18 us: the centre element has failed (first fracture at the centre)."""
    res, _, _, _ = table1
    broken = res.series["broken_joints"]
    assert broken.max() > 0
    assert res.t[np.argmax(broken > 0)] < 13e-6          # about 11 us measured
    # the first snapshot with a broken joint: every broken joint is one of the centre node's
    first = next(_at(res, t) for t in EARLY_US if not (_at(res, t)["intact_x"].all() and _at(res, t)["intact_y"].all()))
    where = {tuple(ij) for ij in np.argwhere(~first["intact_x"])} | {tuple(ij) for ij in np.argwhere(~first["intact_y"])}
    assert where == {(C, C)}
    at18 = _at(res, 18)
    assert not at18["intact_x"][C, C] and not at18["intact_y"][C, C]


def test_the_counts_at_18_and_41_us_come_in_the_square_symmetry_orbits(table1):
    """A centre impact on a square plate with the same edges all round is invariant under the 8
    symmetries of the square, so the broken joints and the yielded nodes are unions of whole orbits.
    A joint orbit has 8 members, or 4 on the axes and the diagonals, except the centre node's two
    joints (one of each family), an orbit of 2; a node orbit has 8, or 4, except the centre's 1. So
    the number of broken joints is 2 (mod 4) with the centre's joints broken, 0 (mod 4) without, and
    the number of yielded nodes is 1 (mod 4) with the centre yielded. Checked on the per-joint
    fields of the snapshots, and the series' count is the snapshot's.

    docs/guides/scenes.md's counts (6 broken joints at 18 us; 205 yielded nodes and 14 broken joints
    at 41 us, read from the page) are regression values: deterministic on the CPU backend (the
    same counts at dt / 2 and dt / 4 as at the paper's dt = 1e-7 s, measured: a spread of 0, hence
    exact), trusted because the patterns pass the symmetry checks above and the run at half the
    step breaks the same joints (test_table1_is_converged_in_the_time_step)."""
    res, _, _, _ = table1
    broken = res.series["broken_joints"]
    page = _scenes_page()
    m18 = re.search(r"first fracture at the centre at about \d+ us, (\d+) broken joints at 18 us", page)
    m41 = re.search(r"\| 41 us \|[^|]*\| yes: (\d+) yielded nodes, (\d+) broken joints \|", page)
    assert m18 and m41, "docs/guides/scenes.md no longer states the 18 and 41 us counts in the form this test reads"
    page_counts = {18: (int(m18.group(1)), None), 41: (int(m41.group(2)), int(m41.group(1)))}

    for t_us in (18, 41):
        snap = _at(res, t_us)
        ix, iy, yielded = snap["intact_x"], snap["intact_y"], snap["yielded"]
        assert ix.shape == iy.shape == yielded.shape == (2 * C + 1, 2 * C + 1)
        for jx, jy in _square_images(ix, iy):
            assert np.array_equal(jx, ix) and np.array_equal(jy, iy), t_us
        for image in _square_images(yielded):
            assert np.array_equal(image, yielded), t_us
        n_broken = int((~ix).sum() + (~iy).sum())
        n_yielded = int(yielded.sum())
        in_series = broken[int(np.argmin(np.abs(res.t - t_us * 1e-6)))]
        print(f"{t_us} us: broken joints {n_broken} (series {in_series:.0f}), yielded nodes {n_yielded}")
        assert in_series == n_broken > 0
        assert ix[C, C] == iy[C, C]                        # the centre's orbit of 2: both or neither
        assert n_broken % 4 == (0 if ix[C, C] else 2)
        assert n_yielded % 4 == int(yielded[C, C])
        doc_broken, doc_yielded = page_counts[t_us]
        assert n_broken == doc_broken, (t_us, n_broken, doc_broken)
        if doc_yielded is not None:
            assert n_yielded == doc_yielded, (t_us, n_yielded, doc_yielded)


def test_the_ball_is_stopped_and_pushed_back_up(table1):
    """docs/guides/scenes.md, 315 us: not perforated. The ball loses 97 % of its speed in the first 110 us
    (it then drifts down at a few m/s, off contact) and is moving back up at the end.

    The contact force is the only force on the ball (no gravity in the model), so: it is zero until
    the ball has closed its gap to the centre element's sphere (gap / V0), the ball's momentum
    changes by the force's impulse, and while it drifts off contact it flies in a straight line at
    a constant speed, until the plate comes back and pushes it up (contact again)."""
    res, _, plate, ball = table1
    t, z, vz = res.t, res.ball_position[:, 2], res.ball_velocity[:, 2]
    f = res.series["contact_force"]
    assert z.min() > 0.0                                   # its centre never reaches the mid-surface
    slow = (t >= 110e-6) & (vz <= 0)
    assert slow.sum() > 100 and np.max(np.abs(vz[slow])) < 0.03 * V0
    assert vz[-1] > 0 and z[-1] > z[np.argmax(vz > 0)]     # moving up, and has risen since it turned
    # first contact when the gap is closed, not before; a force (and a slower ball) right after
    gap = ball.center[2] - ball.radius - 0.5 * plate.dx
    t_contact = gap / V0
    assert gap > 0 and np.all(f[t < t_contact] == 0.0) and np.all(vz[t < t_contact] == -V0)
    first = int(np.argmax(f > 0))
    assert t[first - 1] < t_contact <= t[first] and vz[first] > -V0
    # momentum: m (vz - V0) is the impulse of the contact force (trapezoids on the 1 us samples)
    impulse = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    assert np.max(np.abs(ball.mass * (vz - vz[0]) - impulse)) < 0.01 * ball.mass * V0
    # the drift from 110 us: off contact until the plate comes back (a contact again, which turns
    # the ball up), and in free flight there
    k0 = int(np.searchsorted(t, 110e-6 - 1e-12))
    back = k0 + int(np.argmax(f[k0:] > 0))
    assert f[back] > 0 and back - k0 > 10 and np.all(f[k0:back] == 0.0)
    assert vz[back - 1] < 0 < vz[-1]
    drift_v = vz[k0:back]
    assert np.all(np.abs(drift_v - drift_v[0]) <= 1e-12 * V0)
    assert np.allclose(z[k0:back], z[k0] + drift_v[0] * (t[k0:back] - t[k0]), rtol=0, atol=1e-12 * z[k0])


def test_the_scenes_page_s_other_readings_of_the_table1_run(table1):
    """docs/guides/scenes.md's other readings of the Table 1 run, read from the page and checked to
    the digits it gives (regression values of the deterministic CPU run, each trusted through the
    checks of the tests above: the ball's momentum, the detached piece, the ledger's order): the
    critical step (9.0e-7 s), the chart's node, the nearest the centre still attached ((72, 60) mm),
    how far the broken-out piece has fallen by 400 us (-167 mm), and the ball's return: pushed back
    up from about 275 us (the first contact after its drift, to 5 us), +45 m/s at 400 us."""
    res, final, plate, ball = table1
    page = _scenes_page()
    m = re.search(r"\(critical ([\d.]+e-\d+) s\)", page)
    named = re.search(r"named in its legend \(\((\d+), (\d+)\) mm at 200 m/s\)", page)
    fall = re.search(r"fall away \(to (-\d+) mm by 400 us\)", page)
    back = re.search(r"pushes it back up from about (\d+) us: \+(\d+) m/s at 400 us\)", page)
    assert m and named and fall and back, "docs/guides/scenes.md no longer states these readings in the form this test reads"
    sim = table1_simulation(V0)
    try:
        assert f"{sim.critical_dt:.1e}" == m.group(1).replace("e-", "e-0"), (sim.critical_dt, m.group(1))
    finally:
        sim.close()
    pick = next(pt for pt in ball_impact.probes_near_centre(plate).values()
                if not final["detached"][plate.nearest_node(pt)])
    assert (round(1e3 * pick[0]), round(1e3 * pick[1])) == (int(named.group(1)), int(named.group(2))), pick
    assert final["detached"].any()
    assert round(1e3 * final["w"][final["detached"]].min()) == int(fall.group(1)), final["w"][final["detached"]].min()
    t, vz, f = res.t, res.ball_velocity[:, 2], res.series["contact_force"]
    k0 = int(np.searchsorted(t, 110e-6 - 1e-12))
    t_back = t[k0 + int(np.argmax(f[k0:] > 0))]
    assert abs(t_back - 1e-6 * int(back.group(1))) <= 5e-6, t_back
    assert round(vz[-1]) == int(back.group(2)), vz[-1]

def test_the_plastic_zone_is_longer_along_the_axes_than_the_diagonals_at_160_us(table1):
    """docs/guides/scenes.md, 160 us: the plastic zone is a cross along the plate's axes (Fig. 10). Measured as
    the mean plastic angle on the four axis half-lines against the four diagonal half-lines, at
    the nodes 2 dx < r <= 8 dx from the centre (outside the fractured centre, clear of the
    supported edges at 10 dx): the same range of distances on both."""
    res, _, plate, _ = table1
    snap = _at(res, 160)
    P = np.maximum(np.abs(snap["theta_p_x"]), np.abs(snap["theta_p_y"]))
    axis, diag = [], []
    for k in range(1, C + 1):
        if 2 < k <= 8:
            axis += [P[C + k, C], P[C - k, C], P[C, C + k], P[C, C - k]]
        if 2 < k * np.sqrt(2) <= 8:
            diag += [P[C + k, C + k], P[C - k, C - k], P[C + k, C - k], P[C - k, C + k]]
    ratio = np.mean(axis) / np.mean(diag)
    assert np.mean(diag) > 0 and ratio > 2.5, ratio        # about 3 measured
    assert ball_impact.axis_to_diagonal_ratio(snap) == pytest.approx(ratio, rel=1e-12)   # what the scene reports


def test_centre_elements_are_detached_and_fly_down(table1):
    """docs/guides/scenes.md, 315 us: the broken centre elements fly downward, as in the paper."""
    res, final, plate, ball = table1
    det = final["detached"]
    assert det[C, C] and det.sum() >= 1
    i, j = np.nonzero(det)
    c = 0.5 * TABLE1["size"]
    r = np.hypot(plate.x[i] - c, plate.y[j] - c)
    assert r.max() < ball.radius                           # only the elements under the ball
    assert np.all(final["v"][det] < 0) and np.all(final["w"][det] < 0)
    assert np.all(final["w"][det] < final["ball_center"][2] - ball.radius)   # below the ball, too


def test_centre_impact_keeps_the_square_symmetries(table1):
    res, _, _, _ = table1
    s = _at(res, 41)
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
    assert (~s["intact_x"]).any(), "the scene should have broken joints by 41 us"


def test_snapshots_at_are_the_states_of_a_run_stopped_there(table1):
    """run(snapshots_at=[...]) keeps the state at the asked times: the same as stopping a run at
    each of those times and calling snapshot() (keys: the steps' actual times)."""
    res, _, _, _ = table1
    sim = table1_simulation(V0)
    try:
        for t_us in (18, 41):
            sim.run(t_us * 1e-6, samples=1)
            assert sim.time == pytest.approx(t_us * 1e-6, abs=1e-15)
            stopped, kept = sim.snapshot(), _at(res, t_us)
            assert set(stopped) == set(kept)
            for key in stopped:
                a, b = np.asarray(stopped[key]), np.asarray(kept[key])
                if a.dtype == bool:
                    assert np.array_equal(a, b), key
                else:
                    assert np.max(np.abs(a - b)) <= 1e-12 * max(np.max(np.abs(b)), 1e-300), key
    finally:
        sim.close()
    # a time between two steps is kept at the step nearest to it, keyed by that step's time
    sim = table1_simulation(V0)
    try:
        got = sim.run(10 * sim.dt, snapshots_at=[3.4 * sim.dt, 7.6 * sim.dt]).snapshots
        assert sorted(got) == pytest.approx([3 * sim.dt, 8 * sim.dt], rel=1e-12)
    finally:
        sim.close()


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
    e1, e2 = np.abs(s1["energy_error"]).max(), np.abs(s2["energy_error"]).max()
    print(f"plastic work {s1['plastic_work'][-1]:.3f} / {s2['plastic_work'][-1]:.3f} J, ball v_z {vz1:+.3f} / "
          f"{vz2:+.3f} m/s, ledger {e1:.2e} / {e2:.2e}")
    assert s1["plastic_work"][-1] == pytest.approx(s2["plastic_work"][-1], rel=5e-3)
    assert vz1 == pytest.approx(vz2, abs=0.5)
    # the ledger's closure error is the leapfrog's second-order error: halving dt divides it by 4,
    # an observed order log2(e1 / e2) of 2 (2.002 measured: 5.30e-5 -> 1.32e-5)
    order = np.log2(e1 / e2)
    print(f"observed order of the ledger's error {order:.3f}")
    assert 1.85 < order < 2.15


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


def test_the_table1_impact_keeps_its_outcome_at_the_automatic_step():
    """docs/stability.md: Table 1 at the automatic step (0.9 critical, "8e-7 s") instead of the
    paper's 1e-7 s keeps its outcome and broken joints at 200 and 400 m/s (to 400 us), with the
    plastic work lower by the percentages the page gives (read from it, to 0.1 %)."""
    page = re.sub(r"\s+", " ", (Path(__file__).resolve().parents[1] / "docs" / "stability.md").read_text("utf-8"))
    m = re.search(r"Table 1 run at the automatic step \(0\.9 critical, \$8 \\times 10\^\{-7\}\$ s\) instead of the "
                  r"paper's \$10\^\{-7\}\$ s keeps its outcome and broken joints at 200 and 400 m/s \(to 400 us\), "
                  r"with the plastic work lower by ([\d.]+) % and ([\d.]+) %", page)
    assert m, "docs/stability.md no longer states the automatic step's Table 1 runs in the form this test reads"
    for speed, lower in zip((200.0, 400.0), (float(m.group(1)), float(m.group(2)))):
        runs = {}
        for dt in (TABLE1["dt"], None):
            sim = table1_simulation(speed, dt=dt)
            res = sim.run(400e-6, samples=400, progress=False)
            runs[dt] = (sim, res, ball_impact.outcome(res, sim)["outcome"])
        (ref_sim, ref, ref_outcome), (auto_sim, auto, auto_outcome) = runs[TABLE1["dt"]], runs[None]
        assert ref_sim.dt == 1e-7 and auto_sim.dt == pytest.approx(0.9 * auto_sim.critical_dt)
        assert f"{auto_sim.dt:.0e}" == "8e-07", auto_sim.dt
        assert auto_outcome == ref_outcome, (speed, auto_outcome, ref_outcome)
        assert auto.series["broken_joints"][-1] == ref.series["broken_joints"][-1]
        wp_ref, wp_auto = ref.series["plastic_work"][-1], auto.series["plastic_work"][-1]
        assert round(100 * (1 - wp_auto / wp_ref), 1) == lower, (speed, wp_auto, wp_ref)
