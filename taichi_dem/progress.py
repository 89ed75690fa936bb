"""A small progress bar on stderr for long runs (simulated time, steps/s, time left)."""
from __future__ import annotations

import sys
import time


class Progress:
    """Shown only when ``enabled`` is True, or when None and stderr is a terminal."""

    def __init__(self, total_steps: int, t_start: float, dt: float, enabled=None, min_interval: float = 0.5):
        if enabled is None:
            enabled = sys.stderr.isatty()
        self.enabled = bool(enabled) and total_steps > 0
        self.total = total_steps
        self.t_start = t_start
        self.dt = dt
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.min_interval = min_interval

    def update(self, done: int):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < self.min_interval and done < self.total:
            return
        self.last = now
        el = now - self.t0
        rate = done / el if el > 0 else 0.0
        left = (self.total - done) / rate if rate > 0 else float("nan")
        frac = done / self.total
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r[{bar:<30}] t = {self.t_start + done * self.dt:.4g} s  "
                         f"{rate:,.0f} steps/s  {left:5.1f} s left ")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
