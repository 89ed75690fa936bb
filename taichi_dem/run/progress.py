"""Progress of long runs on stderr, in a terminal and in a log alike.

- In a terminal: "compiling / first launch ..." until the first launch returns (a cold first launch
  compiles the kernels, tens of seconds for the heavy scenes), then a tqdm bar (steps done,
  simulated time, steps/s, time left) whose clock starts there, so its estimate is the stepping's
  own and not the compilation's.
- Piped, redirected or in CI (stderr not a terminal): a start line once the run has taken
  ``start_delay`` seconds without finishing its first launch (so a cold compile is announced while
  it runs, as far as Taichi lets another thread print, and a study of many short warm runs stays
  quiet), a line every ``line_interval`` seconds (while the first launch compiles: how long it has
  been running; then steps done, simulated time, time left) and a closing line after a start line. Nothing when the "taichi_dem" logger is set to errors only
  (``taichi-dem -q``).

``enabled``: None (default: a bar in a terminal, lines otherwise), True (the same), False (nothing).
"""
from __future__ import annotations

import logging
import sys
import threading
import time

#: seconds between two progress lines when stderr is not a terminal
LINE_INTERVAL = 5.0
#: seconds without a finished first launch before the start line is printed (stderr not a terminal)
START_DELAY = 1.0
_STATUS = "taichi_dem: compiling / first launch ..."


def _quiet() -> bool:
    """True when the taichi_dem logger lets only errors through (taichi-dem -q)."""
    return not logging.getLogger("taichi_dem").isEnabledFor(logging.WARNING)


def _fmt_s(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.1f} s"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s"


class Progress:
    """Progress of ``total_steps`` steps of ``dt`` from ``t_start``; see the module docstring."""

    def __init__(self, total_steps: int, t_start: float, dt: float, enabled=None, min_interval: float = 0.5,
                 line_interval: float = LINE_INTERVAL, stream=None, start_delay: float = START_DELAY):
        self.stream = sys.stderr if stream is None else stream
        self.total = int(total_steps)
        self.t_start = t_start
        self.dt = dt
        self.done = 0
        self.bar = None
        self.min_interval = min_interval
        self.line_interval = float(line_interval)
        self.mode = None
        if enabled is not False and self.total > 0 and not _quiet():
            tty = bool(getattr(self.stream, "isatty", lambda: False)())
            self.mode = "bar" if tty else "lines"
        self.enabled = self.mode is not None
        self._t0 = time.perf_counter()
        self._first = None          # seconds until the first launch returned
        self._last_line = self._t0
        self._lines = 0
        self._status = False
        self._announced = False
        self._lock = threading.Lock()
        self._stop = None
        self.start_delay = float(start_delay)
        if self.mode == "bar":
            self.stream.write(_STATUS)
            self.stream.flush()
            self._status = True
        elif self.mode == "lines":
            self._stop = threading.Event()
            if self.start_delay <= 0:
                self._announce()
            else:
                self._start_watch()

    # ------------------------------------------------------------------ output
    def _say(self, text: str) -> None:
        with self._lock:
            self.stream.write(text + "\n")
            self.stream.flush()

    def _start_watch(self) -> None:
        """A daemon thread: the start line after start_delay, then a line per line_interval while the
        first launch (the compilation) still runs. Taichi holds the GIL for parts of a compile, so
        these lines may come late; the first launch's end says what it took in any case."""
        threading.Thread(target=self._watch, name="taichi_dem-progress", daemon=True).start()

    def _watch(self) -> None:
        if self._stop.wait(self.start_delay):
            return
        self._announce()
        while not self._stop.wait(self.line_interval):
            with self._lock:
                if self._first is not None or self.mode != "lines":
                    return
            self._say(f"taichi_dem: the first launch is still running after {_fmt_s(time.perf_counter() - self._t0)} "
                      f"(compiling the kernels)")

    def _announce(self, first_launch=None) -> None:
        """The start line (from the timer thread while the first launch runs, or at its end)."""
        with self._lock:
            if self._announced or self.mode != "lines":
                return
            self._announced = True
        what = "compiling the kernels unless they are cached" if first_launch is None else \
            f"the first launch, with any compiling, took {_fmt_s(first_launch)}"
        self._say(f"taichi_dem: running {self.total} step{'' if self.total == 1 else 's'} of dt = {self.dt:.4g} s "
                  f"from t = {self.t_start:.4g} s ({what})")

    def _clear_status(self) -> None:
        if self._status:
            self.stream.write("\r" + " " * len(_STATUS) + "\r")
            self.stream.flush()
            self._status = False

    def _t(self, done: int) -> float:
        return self.t_start + done * self.dt

    # ------------------------------------------------------------------ updates
    def update(self, done: int):
        if self.mode is None or done <= self.done:
            return
        now = time.perf_counter()
        if self._first is None:
            self._first = now - self._t0
            self._t_first, self._done_first = now, done
            if self._stop is not None:
                self._stop.set()
            if self.mode == "lines" and self._first >= self.start_delay and not self._announced:
                self._announce(self._first)     # the timer could not print during the launch
                self._last_line = now
            if self.mode == "bar":
                self._clear_status()
                from tqdm.auto import tqdm

                # the bar starts here: its rate and estimate are the stepping's, not the compilation's
                self.bar = tqdm(total=self.total, initial=done, unit="step", file=self.stream,
                                mininterval=self.min_interval, dynamic_ncols=True, leave=True)
                self.bar.set_postfix_str(f"t = {self._t(done):.4g} s")
        elif self.mode == "bar":
            self.bar.set_postfix_str(f"t = {self._t(done):.4g} s", refresh=False)
            self.bar.update(done - self.done)
        self.done = done
        if self.mode == "lines" and now - self._last_line >= self.line_interval and done < self.total:
            self._last_line = now
            self._lines += 1
            self._say(f"taichi_dem: {done}/{self.total} steps ({100.0 * done / self.total:.0f} %), "
                      f"t = {self._t(done):.4g} s, {_fmt_s(now - self._t0)} elapsed{self._left(now, done)}")

    def _left(self, now: float, done: int) -> str:
        steps = done - self._done_first
        if steps <= 0 or now <= self._t_first:
            return f" (first launch {_fmt_s(self._first)})"
        rate = steps / (now - self._t_first)
        return f", about {_fmt_s((self.total - done) / rate)} left"

    def close(self):
        if self._stop is not None:
            self._stop.set()
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self._clear_status()
        if self.mode == "lines" and self._first is not None and (self._announced or self._lines):
            wall = time.perf_counter() - self._t0
            self._say(f"taichi_dem: {self.done}/{self.total} steps in {_fmt_s(wall)} "
                      f"(first launch, with any compiling, {_fmt_s(self._first)})")
        with self._lock:
            self.mode = None
