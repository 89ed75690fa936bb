"""Recorded histories of a run and their CSV export."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

# units of every series a run may record
UNITS = {
    "kinetic_energy": "J", "elastic_energy": "J", "plastic_work": "J", "fracture_energy": "J",
    "contact_energy": "J", "external_work": "J", "energy_error": "1", "broken_joints": "count",
    "yielded_joints": "count", "contact_force": "N", "plate_kinetic_energy": "J",
    "ball_kinetic_energy": "J", "membrane_energy": "J",
}


@dataclass
class Result:
    """What :meth:`Simulation.run` recorded.

    t:       times [s], shape (T,).
    probes:  name -> deflection w [m] at the grid node nearest the probe point, shape (T,).
    series:  name -> shape (T,) arrays (energies [J], energy_error [-], counters, contact force [N]).
    ball_position, ball_velocity: (T, 3) arrays [m], [m/s] when the scene has a ball, else None.
    snapshots: time [s] -> :meth:`Simulation.snapshot` dict, for the times asked in ``snapshots_at``.
    info:    run facts (dt, steps, wall time, critical dt, ...).
    """

    t: np.ndarray
    probes: Dict[str, np.ndarray]
    series: Dict[str, np.ndarray]
    ball_position: Optional[np.ndarray] = None
    ball_velocity: Optional[np.ndarray] = None
    snapshots: Dict[float, dict] = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def columns(self) -> Dict[str, np.ndarray]:
        """Every recorded quantity as one column, names with units."""
        cols = {"t [s]": self.t}
        for name, arr in self.probes.items():
            cols[f"w_{name} [m]"] = arr
        for name, arr in self.series.items():
            cols[f"{name} [{UNITS.get(name, '1')}]"] = arr
        if self.ball_position is not None:
            for k, ax in enumerate("xyz"):
                cols[f"ball_{ax} [m]"] = self.ball_position[:, k]
            for k, ax in enumerate("xyz"):
                cols[f"ball_v{ax} [m/s]"] = self.ball_velocity[:, k]
        return cols

    def to_csv(self, path) -> None:
        """Write one column per series and probe (header with units), atomically."""
        from .export import atomic_write

        cols = self.columns()
        header = ",".join(cols)
        data = np.column_stack(list(cols.values()))
        with atomic_write(path, newline="") as fh:
            fh.write(header + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")
