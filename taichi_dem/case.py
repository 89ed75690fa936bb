"""Case: everything one scene is made of, checked at construction (plain Python/NumPy; no Taichi).

A :class:`Case` holds what a :class:`~taichi_dem.Simulation` takes, under the same names. Many
cases run together in an :class:`~taichi_dem.Ensemble`; a Simulation is the one-case view of the
same machinery. Every input error is raised here, before any Taichi work starts.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ._checks import require_real
from .ball import RigidBall
from .loads import PointLoad
from .plate import Plate

FRACTURE_MODES = ("joint", "element")


def default_element_radius(plate: Plate) -> float:
    """Radius r [m] of the plate's element spheres when the ball does not set it: half the spacing
    (the smaller one of a plate; a beam's dx)."""
    return 0.5 * (plate.dx if plate.is_beam else min(plate.dx, plate.dy))


class Case:
    """One scene: a plate, its loads, an optional ball, the time step and the initial state.

    plate:    a :class:`Plate`.
    loads:    sequence of :class:`PointLoad` (applied at the nearest node), or one PointLoad.
    ball:     a :class:`RigidBall` or None.
    dt:       time step [s]; None picks ``safety * critical_dt``. A dt above the critical step is
              refused (when the case is set up) unless ``allow_unstable=True``.
    safety:   0 < safety <= 1, the fraction of the critical step used when dt is None.
    fracture_mode: "joint" (a joint breaks on its own, eq. 14) or "element" (the first joint of a
              node to reach theta_d fails the whole element). Used only with a fracture strain.
    initial_deflection, initial_velocity: (nx, ny) arrays [m], [m/s] or callables f(x, y) on the
              grid; zero on supported edges.

    The attributes carry the names above; ``load_nodes``, ``w0`` and ``v0`` are derived.
    """

    def __init__(self, plate: Plate, loads: Sequence[PointLoad] = (), ball: Optional[RigidBall] = None,
                 dt: Optional[float] = None, *, safety: float = 0.9, allow_unstable: bool = False,
                 fracture_mode: str = "joint", initial_deflection=None, initial_velocity=None):
        if not isinstance(plate, Plate):
            raise TypeError(f"plate must be a taichi_dem.Plate, got {plate!r}")
        if isinstance(loads, PointLoad):
            loads = [loads]
        try:
            loads = list(loads)
        except TypeError:
            raise TypeError(f"loads must be a list of taichi_dem.PointLoad, got {loads!r}") from None
        for k, ld in enumerate(loads):
            if not isinstance(ld, PointLoad):
                raise TypeError(f"loads[{k}] must be a taichi_dem.PointLoad, got {ld!r}")
        if ball is not None and not isinstance(ball, RigidBall):
            raise TypeError(f"ball must be a taichi_dem.RigidBall or None, got {ball!r}")
        self.safety = require_real("safety", safety, low=0.0, high=1.0, low_open=True)
        if fracture_mode not in FRACTURE_MODES:
            raise ValueError(f"fracture_mode = {fracture_mode!r}; allowed: {list(FRACTURE_MODES)}")
        if dt is not None:
            dt = require_real("dt", dt, positive=True)
        if not isinstance(allow_unstable, (bool, np.bool_)):
            raise TypeError(f"allow_unstable must be True or False, got {allow_unstable!r}")
        self.plate = plate
        self.loads = tuple(loads)
        self.ball = ball
        self.dt = dt
        self.allow_unstable = bool(allow_unstable)
        self.fracture_mode = fracture_mode
        self.initial_deflection = initial_deflection
        self.initial_velocity = initial_velocity
        fixed = plate.fixed_mask()
        self.fixed = fixed
        nodes = []
        for k, ld in enumerate(self.loads):
            i, j = plate.nearest_node(ld.at, what=f"loads[{k}].at")
            if fixed[i, j]:
                raise ValueError(f"loads[{k}].at = {ld.at!r} falls on node ({i}, {j}) of a supported edge, "
                                 f"where w = 0 and a load does nothing; move it inside the plate")
            nodes.append((i, j))
        self.load_nodes = tuple(nodes)
        self.w0 = self._grid_input("initial_deflection", initial_deflection)
        self.v0 = self._grid_input("initial_velocity", initial_velocity)
        if ball is not None:
            self._check_ball_start()

    @property
    def element_radius(self) -> Optional[float]:
        """Radius of the plate's element spheres for the contact [m] (None without a ball)."""
        if self.ball is None:
            return None
        r = self.ball.element_radius
        return float(r) if r is not None else default_element_radius(self.plate)

    @property
    def breaks_elements(self) -> bool:
        """True when a failing joint fails its whole element (fracture_mode='element' with fracture)."""
        return self.plate.material.breakable and self.fracture_mode == "element"

    def _grid_input(self, name, value):
        p = self.plate
        if value is None:
            return np.zeros(p.shape)
        if callable(value):
            X, Y = np.meshgrid(p.x, p.y, indexing="ij")
            arr = np.asarray(value(X, Y), dtype=float)
            arr = np.broadcast_to(arr, p.shape).copy()
        else:
            arr = np.asarray(value, dtype=float)
            if arr.shape != p.shape:
                raise ValueError(f"{name} must have the grid shape {p.shape}, got {arr.shape}")
            arr = arr.copy()
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite everywhere")
        arr[self.fixed] = 0.0
        return arr

    def _check_ball_start(self):
        p, ball = self.plate, self.ball
        x, y, z = ball.center
        lx, ly = p.size
        if not (0.0 <= x <= lx and (p.is_beam or 0.0 <= y <= ly)):
            raise ValueError(f"ball.center = {ball.center!r} must lie above or below the plate: "
                             f"0 <= x <= {lx} and 0 <= y <= {ly} (metres)")
        r_e = self.element_radius
        X, Y = np.meshgrid(p.x, p.y, indexing="ij")
        d = np.sqrt((X - x) ** 2 + (Y - y) ** 2 + (self.w0 - z) ** 2)
        if np.min(d) < ball.radius + r_e:
            raise ValueError(f"ball.center = {ball.center!r} starts overlapping the plate's element spheres "
                             f"(closest distance {np.min(d):.4g} m < ball radius + element radius "
                             f"{ball.radius + r_e:.4g} m); start it clear of the plate")

    def __repr__(self):
        parts = [f"plate={self.plate!r}"]
        if self.loads:
            parts.append(f"loads={list(self.loads)!r}")
        if self.ball is not None:
            parts.append(f"ball={self.ball!r}")
        parts.append(f"dt={self.dt!r}")
        if self.plate.material.breakable:
            parts.append(f"fracture_mode={self.fracture_mode!r}")
        return f"Case({', '.join(parts)})"
