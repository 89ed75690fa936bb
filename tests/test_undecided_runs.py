"""Runs still undecided at t_end (the ball neither through the plate nor moving back) continue
from where they are until decided, up to max_t_end: real Table 1 impacts (21 x 21), compared
with the same cases run straight with a long t_end."""
import re
from pathlib import Path

import numpy as np
import pytest

import taichi_dem as td
from taichi_dem import ballistic, sweep
from taichi_dem.studies.ballistic import table1_row

DT = 1e-7                  # Table 1's time step
SAMPLES = 25               # per first window: a sample every 20 steps (2 us)
T_SHORT = 500 * DT         # 50 us: every impact below is still undecided there


class CountingEnsemble(td.Ensemble):
    """td.Ensemble that notes every ensemble made and every run: (time of each case, t_end)."""

    made, runs = [], []

    def __init__(self, cases, **kw):
        super().__init__(cases, **kw)
        type(self).made.append(len(cases))

    def run(self, t_end, *args, **kw):
        type(self).runs.append((list(self.time), t_end))
        return super().run(t_end, *args, **kw)


def straight(speed, t_end, samples):
    """The case run once from t = 0 to t_end, stopped once decided."""
    case = table1_row(speed)
    with td.Ensemble([case]) as ens:
        (res,) = ens.run(t_end, samples=samples, stop=td.stop.ball_decided)
    return case, res


def test_an_undecided_run_is_continued_and_equals_the_straight_run_to_its_decision():
    """150 m/s (stopped at ~105 us) and 320 m/s (through at ~285 us), both undecided at 50 us:
    one ensemble, continued in windows to 100, 200, 400 us, each case from the time it reached.
    Each row equals the same case run straight with t_end = 400 us on the same sample grid: the
    outcome, the decision time, the ball's velocity (to round-off)."""
    CountingEnsemble.made.clear()
    CountingEnsemble.runs.clear()
    rows = sweep.run(table1_row, sweep.grid(speed=[150.0, 320.0]), t_end=T_SHORT, samples=SAMPLES,
                     ensemble=CountingEnsemble, progress=False)
    assert CountingEnsemble.made == [2]
    ends = [t for _, t in CountingEnsemble.runs]
    assert ends == [T_SHORT, 2 * T_SHORT, 4 * T_SHORT, 8 * T_SHORT]
    for (before, _), end in zip(CountingEnsemble.runs[1:], ends):
        assert before[1] == pytest.approx(end, rel=1e-12)    # the 320 m/s case went on from where it was
    slow, fast = rows
    assert slow["outcome"] == "stopped" and fast["outcome"] == "perforation"
    assert 2 * T_SHORT < slow["t"] <= 4 * T_SHORT and 4 * T_SHORT < fast["t"] <= 8 * T_SHORT
    for row in rows:
        case, ref = straight(row["speed"], 8 * T_SHORT, 8 * SAMPLES)
        state = sweep.final_state(ref, case)
        assert ref.info["stopped"] and td.stop.ball_outcome(state) == row["outcome"]
        assert row["t"] == pytest.approx(ref.t[-1], abs=1e-3 * DT)
        v = ref.ball_velocity[-1]
        got = np.array([row["ball_vx"], row["ball_vy"], row["ball_vz"]])
        assert np.abs(got - v).max() <= 1e-9 * np.abs(v).max()
        assert row["ball_z"] == pytest.approx(ref.ball_position[-1, 2], rel=1e-9)
        if row["outcome"] == "perforation":
            assert row["residual_speed"] == pytest.approx(np.linalg.norm(v), rel=1e-9)
        # the run was undecided at 50 us: the straight run's sample there is still embedded
        k = int(np.searchsorted(ref.t, T_SHORT - 1e-3 * DT))
        at = {**state, "ball_position": ref.ball_position[k], "ball_velocity": ref.ball_velocity[k],
              "contact_force": ref.series["contact_force"][k]}
        assert td.stop.ball_outcome(at) == "embedded"


def test_a_cap_too_short_to_decide_leaves_the_run_embedded_at_the_cap_and_limit_says_so():
    """320 m/s goes through at ~285 us: with max_t_end = 150 us it is still embedded, its row at
    t = 150 us (its straight run is embedded there too); in ballistic.limit it bounds nothing and
    the note counts it."""
    cap = 1500 * DT
    (row,) = sweep.run(table1_row, [{"speed": 320.0}], t_end=T_SHORT, samples=SAMPLES, max_t_end=cap,
                       progress=False)
    assert row["outcome"] == "embedded" and row["t"] == pytest.approx(cap, abs=1e-3 * DT)
    case, ref = straight(320.0, cap, 3 * SAMPLES)
    assert not ref.info["stopped"] and td.stop.ball_outcome(sweep.final_state(ref, case)) == "embedded"
    assert row["ball_vz"] == pytest.approx(ref.ball_velocity[-1, 2], rel=1e-9)
    lim = ballistic.limit(table1_row, speeds=(150.0, 320.0), t_end=T_SHORT, samples=SAMPLES, max_t_end=cap,
                          per_round=2, max_rounds=0, progress=False)
    assert lim["bracket"] == [150.0, None] and lim["v_bl"] is None
    assert [r["outcome"] for r in lim["runs"]] == ["stopped", "embedded"]
    assert f"1 run(s) undecided at the cap max_t_end = {cap:g} s, still embedded (at 320.0 m/s)" in lim["note"]


def test_the_search_at_600_us_brackets_to_tol_and_agrees_with_the_search_at_1_2_ms():
    """ballistic.limit on the 21 x 21 Table 1 plate with t_end = 600 us (runs just below the limit
    are still embedded there) brackets v_bl to tol = 1 m/s, the runs still embedded at 600 us
    continued; its v_bl agrees within tol with the same search at t_end = 1.2 ms."""
    short = ballistic.limit(table1_row, speeds=(100.0, 800.0), tol=1.0, t_end=600e-6, progress=False)
    assert short["note"] is None
    lo, hi = short["bracket"]
    assert hi - lo <= 2.0
    assert any(r["t"] > 600e-6 and r["outcome"] != "embedded" for r in short["runs"])   # decided by continuing
    assert not any(r["outcome"] == "embedded" for r in short["runs"])
    long = ballistic.limit(table1_row, speeds=(100.0, 800.0), tol=1.0, t_end=1.2e-3, progress=False)
    assert long["note"] is None and abs(short["v_bl"] - long["v_bl"]) <= 1.0
    # docs/guides/sweeps.md's reading of this search, read from the page: its limit and bracket, to
    # the digit typed (a regression value of the deterministic CPU runs, trusted through the
    # agreement with the 1.2 ms search above)
    page = " ".join((Path(__file__).resolve().parents[1] / "docs" / "guides" / "sweeps.md").read_text("utf-8").split())
    m = re.search(r"t_end=600e-6` gives ([\d.]+) m/s in a ([\d.]+) m/s bracket, as t_end = 1.2 ms does", page)
    assert m, "docs/guides/sweeps.md no longer states this search's result in the form this test reads"
    assert (f"{short['v_bl']:.1f}", f"{hi - lo:.1f}") == m.groups(), (short["v_bl"], short["bracket"])
    # each bracket end is what the other search saw at that speed, where it ran it
    seen = {r["speed"]: r["outcome"] for r in long["runs"]}
    for v, outcome in ((lo, "stopped"), (hi, "perforation")):
        assert seen.get(v, outcome) == outcome
