"""Ensemble: many cases stepped together (PROVISIONAL: runs them one after another)."""
from __future__ import annotations

from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from .case import Case


class Ensemble:
    """Cases run together; ``run`` returns one :class:`Result` per case, in case order."""

    def __init__(self, cases: Sequence[Case], *, stepping: str = "auto"):
        try:
            cases = list(cases)
        except TypeError:
            raise TypeError(f"cases must be a list of taichi_dem.Case, got {cases!r}") from None
        if not cases:
            raise ValueError("cases is empty: an Ensemble needs at least one taichi_dem.Case")
        for k, c in enumerate(cases):
            if not isinstance(c, Case):
                raise TypeError(f"cases[{k}] must be a taichi_dem.Case, got {c!r}")
        from .simulation import Simulation

        self.cases = cases
        self._sims = [Simulation(c.plate, c.loads, c.ball, c.dt, safety=c.safety, allow_unstable=c.allow_unstable,
                                 fracture_mode=c.fracture_mode, initial_deflection=c.initial_deflection,
                                 initial_velocity=c.initial_velocity, stepping=stepping) for c in cases]
        self.critical_dt = np.array([s.critical_dt for s in self._sims])
        self.dt = np.array([s.dt for s in self._sims])

    def __len__(self):
        return len(self.cases)

    def run(self, t_end: float, probes: Optional[Mapping[str, Sequence[float]]] = None,
            samples: Optional[int] = None, stop: Optional[Callable] = None, **kwargs):
        return [s.run(t_end, probes=probes, samples=samples, stop=stop, **kwargs) for s in self._sims]

    def snapshot(self, k: int) -> dict:
        return self._sims[k].snapshot()

    def close(self):
        for s in self._sims:
            s.close()
