"""The progress bar of long runs on stderr (tqdm): steps done, simulated time, steps/s, time left."""
from __future__ import annotations

import sys


class Progress:
    """Shown only when ``enabled`` is True, or when None and stderr is a terminal."""

    def __init__(self, total_steps: int, t_start: float, dt: float, enabled=None, min_interval: float = 0.5):
        if enabled is None:
            enabled = sys.stderr.isatty()
        self.enabled = bool(enabled) and total_steps > 0
        self.total = total_steps
        self.t_start = t_start
        self.dt = dt
        self.done = 0
        self.bar = None
        if self.enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total_steps, unit="step", file=sys.stderr, mininterval=min_interval,
                            dynamic_ncols=True, leave=True)

    def update(self, done: int):
        if self.bar is None:
            return
        if done > self.done:
            self.bar.set_postfix_str(f"t = {self.t_start + done * self.dt:.4g} s", refresh=False)
            self.bar.update(done - self.done)
            self.done = done

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None
