"""taichi_dem.run.progress: a bar that starts after the first launch in a terminal; start and periodic
lines when stderr is a pipe, a file or CI; nothing when switched off or when -q asks for errors only."""
import io
import logging

import pytest

from taichi_dem.run.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def warnings_level():
    """The taichi_dem logger at its default (warnings shown), restored afterwards."""
    logger = logging.getLogger("taichi_dem")
    level = logger.level
    logger.setLevel(logging.WARNING)
    yield logger
    logger.setLevel(level)


def test_piped_progress_prints_a_start_line_then_a_line_per_interval_and_a_closing_line(warnings_level):
    out = io.StringIO()
    p = Progress(total_steps=400, t_start=0.0, dt=1e-7, stream=out, line_interval=0.0, start_delay=0.0)
    lines = out.getvalue().splitlines()
    assert lines == ["taichi_dem: running 400 steps of dt = 1e-07 s from t = 0 s "
                     "(compiling the kernels unless they are cached)"]
    p.update(100)     # the first launch returned
    p.update(250)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[1].startswith("taichi_dem: 100/400 steps (25 %), t = 1e-05 s, ") and "first launch" in lines[1]
    assert lines[2].startswith("taichi_dem: 250/400 steps (62 %), t = 2.5e-05 s, ") and "left" in lines[2]
    assert lines[3].startswith("taichi_dem: 250/400 steps in ") and "first launch, with any compiling" in lines[3]
    assert len(lines) == 4 and "\r" not in out.getvalue()


def test_piped_progress_is_quiet_between_intervals(warnings_level):
    out = io.StringIO()
    p = Progress(total_steps=1, t_start=0.0, dt=1e-7, stream=out, line_interval=3600.0, start_delay=0.0)
    p.update(1)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "taichi_dem: running 1 step of dt = 1e-07 s from t = 0 s (compiling the kernels unless they are cached)"
    assert len(lines) == 2 and lines[1].startswith("taichi_dem: 1/1 steps in ")


def test_a_quick_piped_run_prints_nothing(warnings_level):
    """A warm run whose first launch returns before start_delay (a study of many short runs) is silent."""
    out = io.StringIO()
    p = Progress(total_steps=100, t_start=0.0, dt=1e-7, stream=out, start_delay=3600.0)
    p.update(50)
    p.update(100)
    p.close()
    assert out.getvalue() == ""


def test_a_long_first_launch_is_announced_when_it_returns_if_the_thread_could_not_print(warnings_level,
                                                                                        monkeypatch):
    """Taichi may hold the GIL while it compiles: then the start line comes with the first launch's time."""
    import time

    monkeypatch.setattr(Progress, "_start_watch", lambda self: None)     # a thread that never gets to run
    out = io.StringIO()
    p = Progress(total_steps=100, t_start=0.0, dt=1e-7, stream=out, start_delay=0.01, line_interval=3600.0)
    time.sleep(0.02)
    p.update(10)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("taichi_dem: running 100 steps of dt = 1e-07 s from t = 0 s (the first launch, "
                               "with any compiling, took ")
    assert len(lines) == 2 and lines[1].startswith("taichi_dem: 10/100 steps in ")


def test_the_start_line_and_compiling_lines_come_from_the_thread_while_the_first_launch_runs(warnings_level):
    import time

    out = io.StringIO()
    p = Progress(total_steps=100, t_start=0.0, dt=1e-7, stream=out, start_delay=0.01, line_interval=0.05)
    deadline = time.monotonic() + 10.0
    while len(out.getvalue().splitlines()) < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    p.update(100)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("taichi_dem: running 100 steps") and "compiling the kernels" in lines[0]
    assert lines[1].startswith("taichi_dem: the first launch is still running after ") and \
        lines[1].endswith("(compiling the kernels)")
    assert lines[-1].startswith("taichi_dem: 100/100 steps in ")
    n = len(lines)
    time.sleep(0.2)
    assert len(out.getvalue().splitlines()) == n        # the thread has stopped with the first launch


def test_terminal_says_compiling_until_the_first_launch_then_the_bar_starts_there(warnings_level):
    out = Terminal()
    p = Progress(total_steps=4000, t_start=0.0, dt=1e-7, stream=out)
    assert out.getvalue() == "taichi_dem: compiling / first launch ..."
    assert p.bar is None                      # no bar (and no rate estimate) during the compilation
    p.update(180)
    assert p.bar is not None and p.bar.n == 180
    assert p.bar.format_dict["initial"] == 180     # its rate counts only the steps after the first launch
    p.update(4000)
    p.close()
    text = out.getvalue()
    assert "\r" + " " * len("taichi_dem: compiling / first launch ...") + "\r" in text   # the status is wiped
    assert "4000/4000" in text and "t = 0.0004 s" in text


def test_no_output_when_switched_off_quiet_or_empty(warnings_level):
    for kwargs in ({"enabled": False}, {"total_steps": 0}):
        out = Terminal()
        p = Progress(**{"total_steps": 10, "t_start": 0.0, "dt": 1.0, "stream": out, **kwargs})
        p.update(5)
        p.close()
        assert out.getvalue() == "" and not p.enabled
    warnings_level.setLevel(logging.ERROR)      # taichi-dem -q
    for stream in (io.StringIO(), Terminal()):
        p = Progress(total_steps=10, t_start=0.0, dt=1.0, stream=stream, line_interval=0.0, start_delay=0.0)
        p.update(5)
        p.close()
        assert stream.getvalue() == ""
