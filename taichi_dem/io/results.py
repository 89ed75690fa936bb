"""Recorded histories of a run and their CSV export."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np

# units of every series a run may record ("1": dimensionless; "count": a whole number)
UNITS = {
    "kinetic_energy": "J", "elastic_energy": "J", "plastic_work": "J", "fracture_energy": "J",
    "contact_energy": "J", "external_work": "J", "energy_error": "1", "broken_joints": "count",
    "yielded_joints": "count", "contact_force": "N", "plate_kinetic_energy": "J",
    "ball_kinetic_energy": "J", "membrane_energy": "J",
}


#: what each column of a run's CSV (Result.to_csv) holds, for the README and outputs/README.md
COLUMNS = {
    "t [s]": "simulated time of the sample (t = 0 at the start of the first run of the simulation)",
    "w_<probe> [m]": "deflection w (z up) at the grid node nearest the probe point",
    "kinetic_energy [J]": "kinetic energy of the plate and the ball",
    "plate_kinetic_energy [J]": "kinetic energy of the plate (w, and u, v in von Karman mode)",
    "ball_kinetic_energy [J]": "kinetic energy of the ball",
    "elastic_energy [J]": "energy stored in the joints (bending, twisting; membrane in von Karman mode)",
    "membrane_energy [J]": "the membrane part of elastic_energy (von Karman mode)",
    "contact_energy [J]": "energy stored in the ball-plate contact springs",
    "external_work [J]": "work done by the loads since the start",
    "plastic_work [J]": "work dissipated by plastic joints (and section points) since the start",
    "fracture_energy [J]": "energy released by the joints that broke since the start",
    "energy_error [1]": "closure of the energy balance: (kinetic + stored + dissipated - work of the loads) minus "
                        "its value at the start, relative to the largest energy of the run so far (initial "
                        "energy plus the loads' work, or the ledger's sum if larger); > 0: the ledger gains energy",
    "yielded_joints [count]": "joints (and plastic twist cells) that have yielded",
    "broken_joints [count]": "joints that have broken",
    "contact_force [N]": "total force between the ball and the plate (> 0 while they touch, 0 otherwise)",
    "ball_x [m], ball_y [m], ball_z [m]": "position of the ball's centre",
    "ball_vx [m/s], ball_vy [m/s], ball_vz [m/s]": "velocity of the ball",
}


def csv_cell(value, count: bool = False) -> str:
    """One CSV cell: "" for an absent value (None), a whole number for a count, otherwise the
    shortest text that reads back as the same float (repr): 0.06, not 0.059999999999999998."""
    if value is None:
        return ""
    v = float(value)
    if count and v.is_integer():
        return str(int(v))
    return repr(v)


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
        """Write one column per series and probe, atomically: a header of names with units
        ("t [s]", "w_centre [m]", "energy_error [1]", ...; :data:`COLUMNS` says what each holds),
        then one line per sample, each number in the shortest form that reads back exactly."""
        from .export import atomic_write

        cols = self.columns()
        header = ",".join(cols)
        counts = [name.endswith("[count]") for name in cols]
        values = [np.asarray(v, dtype=float).tolist() for v in cols.values()]
        with atomic_write(path, newline="") as fh:
            fh.write(header + "\n")
            for row in zip(*values):
                fh.write(",".join(csv_cell(v, c) for v, c in zip(row, counts)) + "\n")
