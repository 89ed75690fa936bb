"""What a scene says about its run: a t_end below one step is named and rounded up, outcomes only
for balls that met the plate, "-" for events that did not happen, a Fig. 10 section that says
why it is empty; the main chart plots the attached plate, not the element that broke free."""
import logging
from types import SimpleNamespace

import numpy as np
import pytest

from taichi_dem import cli
from taichi_dem.io.results import Result
from taichi_dem.studies.scenes import _common as C
from taichi_dem.studies.scenes import ball_impact


@pytest.fixture(autouse=True)
def _restore_logging():
    """cli.main() configures the taichi_dem logger for its process; undo that after each test."""
    yield
    for name in ("taichi_dem", "py.warnings"):
        logger = logging.getLogger(name)
        for h in list(logger.handlers):
            if getattr(h, "_taichi_dem_cli", False):
                logger.removeHandler(h)
        logger.setLevel(logging.NOTSET)
        logger.propagate = True
    logging.captureWarnings(False)


# ------------------------------------------------------------------------------- less than one step
def test_steps_for_names_the_step_it_rounds_a_short_t_end_up_to(caplog):
    with caplog.at_level(logging.INFO, logger="taichi_dem"):
        assert C.steps_for("t_end", 1e-8, 1e-7) == 1
    [rec] = caplog.records
    assert rec.levelno == logging.WARNING
    assert rec.getMessage() == ("t_end = 1e-08 s is less than one time step (dt = 1e-07 s): rounded up to 1 step, "
                                "so the run ends at t = 1e-07 s")
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="taichi_dem"):
        assert C.steps_for("t_end", 400e-6, 1e-7) == 4000        # a whole number of steps: nothing said
        assert caplog.records == []
        assert C.steps_for("t_end", 2.5e-7, 1e-7) == 3
    [rec] = caplog.records
    assert rec.levelno == logging.INFO and "rounded up to 3 steps (t = 3e-07 s)" in rec.getMessage()


def test_a_run_shorter_than_one_step_says_so_and_reports_no_contact(tmp_path, capsys):
    assert cli.main(["run", "ball_impact", "--out", str(tmp_path), "--t-end", "1e-8", "--frames", "0",
                     "--no-progress"]) == 0
    cap = capsys.readouterr()
    assert ("t_end = 1e-08 s is less than one time step (dt = 1e-07 s): rounded up to 1 step, so the run ends "
            "at t = 1e-07 s") in cap.err
    assert "1 step to t = 0.1 us" in cap.out
    assert "events: first contact -, first yield -, first fracture -" in cap.out
    assert "outcome: no contact (the ball has not reached the plate by t = 0.1 us" in cap.out
    assert "against the paper's Fig. 10: nothing to compare: its times (18, 41, 160, 315 us) all lie after" in cap.out
    assert "None" not in cap.out and "embedded" not in cap.out
    data = np.loadtxt(tmp_path / "ball_impact.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 2 and data[-1, 0] == pytest.approx(1e-7, rel=1e-12)


# ------------------------------------------------------------------------------------ outcome labels
def _fake(z, vz, force, detached=None):
    """A Result and a Simulation stand-in with the ball's height z [m], velocity v_z and contact force."""
    z, vz, force = (np.asarray(a, float) for a in (z, vz, force))
    n = len(z)
    pos = np.zeros((n, 3))
    vel = np.zeros((n, 3))
    pos[:, 2], vel[:, 2] = z, vz
    res = Result(t=np.arange(n) * 1e-6, probes={}, series={"contact_force": force}, ball_position=pos,
                 ball_velocity=vel)
    snap = {"w": np.zeros((3, 3)), "detached": np.zeros((3, 3), bool) if detached is None else detached}
    sim = SimpleNamespace(ball=SimpleNamespace(radius=0.01), plate=SimpleNamespace(thickness=0.006),
                          snapshot=lambda: snap)
    return res, sim


@pytest.mark.parametrize("z, vz, force, kind", [
    ([0.013, 0.012, 0.011], [-200.0, -200.0, -200.0], [0.0, 0.0, 0.0], "no contact"),       # still on its way
    ([0.013, 0.010, 0.011], [-200.0, -50.0, 20.0], [0.0, 0.0, 0.0], "stopped"),   # touched between two samples
    ([0.013, 0.005, 0.006], [-200.0, -10.0, 5.0], [0.0, 3e4, 0.0], "stopped"),
    ([0.013, 0.0, -0.03], [-200.0, -120.0, -110.0], [0.0, 2e4, 0.0], "perforation"),
    ([0.013, 0.006, 0.004], [-200.0, -60.0, -40.0], [0.0, 2e4, 1e4], "embedded"),
])
def test_outcomes_are_given_only_for_balls_that_met_the_plate(z, vz, force, kind):
    res, sim = _fake(z, vz, force)
    out = ball_impact.outcome(res, sim)
    assert out["outcome"] == kind
    assert out["residual_speed"] == (110.0 if kind == "perforation" else 0.0)


def test_missing_event_times_print_as_a_dash():
    assert ball_impact._us(None) == "-" and ball_impact._us(11.04) == "11.0 us"


def test_the_ledger_closure_reads_the_same_in_the_title_and_the_console():
    assert ball_impact.closure_text(6.1234e-5) == "0.0061 %"
    assert ball_impact.closure_text(1.0e-4) == "0.01 %"


# -------------------------------------------------------------------------- the chart's plate node
def test_the_chart_plots_the_attached_node_nearest_the_centre(taichi_cpu):
    sim = ball_impact.table1_simulation()
    try:
        probes = ball_impact.probes_near_centre(sim.plate)
        assert list(probes)[:3] == ["centre", "centre+1dx", "centre+1dx+1dy"]
        assert probes["centre"] == pytest.approx((0.06, 0.06)) and probes["centre+1dx"] == pytest.approx((0.066, 0.06))
        detached = np.zeros(sim.plate.shape, bool)
        detached[10, 10] = detached[11, 10] = True          # the centre and its +x neighbour broke free
        fake = SimpleNamespace(plate=sim.plate, snapshot=lambda: {"detached": detached})
        pick = ball_impact.plate_probe(None, fake, probes)
        assert pick["name"] == "centre+1dx+1dy" and pick["detached_nearer"] == ["centre", "centre+1dx"]
        fake = SimpleNamespace(plate=sim.plate, snapshot=lambda: {"detached": np.zeros(sim.plate.shape, bool)})
        assert ball_impact.plate_probe(None, fake, probes)["name"] == "centre"     # nothing broke: the centre
    finally:
        sim.close()
