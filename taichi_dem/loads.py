"""External loads: point forces on the plate (z up; a positive force pushes the plate up)."""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import require_real, require_vector


@dataclass(frozen=True)
class PointLoad:
    """A point force at ``at`` = (x, y) [m], applied to the nearest grid node.

    force: one of
      - a number F [N]: a step load F H(t) from t = 0 (the paper's scenes);
      - a callable ``F(t) -> float`` [N] of the time t [s];
      - a table of (t, F) rows (t increasing), interpolated linearly and held constant
        beyond its ends.
    """

    at: tuple
    force: Any

    def __post_init__(self):
        object.__setattr__(self, "at", require_vector("PointLoad.at", self.at, 2))
        f = self.force
        if isinstance(f, numbers.Real) and not isinstance(f, bool):
            object.__setattr__(self, "force", require_real("PointLoad.force", f))
        elif callable(f):
            try:
                v0 = float(f(0.0))
            except Exception as exc:  # noqa: BLE001 - report the user's error clearly
                raise ValueError(f"PointLoad.force is a callable but F(0.0) failed: {exc!r}") from exc
            if not math.isfinite(v0):
                raise ValueError(f"PointLoad.force(0.0) must be finite, got {v0!r}")
        else:
            try:
                table = np.asarray(f, dtype=float)
            except (TypeError, ValueError):
                raise TypeError("PointLoad.force must be a number [N], a callable F(t) or a table of (t, F) "
                                f"rows, got {f!r}") from None
            if table.ndim != 2 or table.shape[1] != 2 or table.shape[0] < 1:
                raise ValueError(f"PointLoad.force table must have shape (n, 2) of (t, F) rows, got shape {table.shape}")
            if not np.all(np.isfinite(table)):
                raise ValueError("PointLoad.force table must contain only finite numbers")
            if np.any(np.diff(table[:, 0]) <= 0):
                raise ValueError("PointLoad.force table times (first column) must be strictly increasing")
            object.__setattr__(self, "force", table)

    @property
    def is_step(self) -> bool:
        """True for a number: a step load, the same force at every t >= 0."""
        return isinstance(self.force, float)

    def values(self, t) -> np.ndarray:
        """Force [N] at the times ``t`` (array)."""
        t = np.asarray(t, dtype=float)
        f = self.force
        if self.is_step:
            return np.full(t.shape, f)
        if callable(f):
            out = np.array([float(f(float(ti))) for ti in t.ravel()]).reshape(t.shape)
        else:
            out = np.interp(t, f[:, 0], f[:, 1])
        if not np.all(np.isfinite(out)):
            bad = float(t[~np.isfinite(out)].ravel()[0])
            raise ValueError(f"PointLoad.force returned a non-finite value at t = {bad!r} s")
        return out
