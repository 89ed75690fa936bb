"""Simulation: one scene, the one-case view of the ensemble machinery (taichi_dem.run.ensemble)."""
from __future__ import annotations

import logging
import warnings
from typing import Mapping, Optional, Sequence

import numpy as np

from .._checks import require_int, require_real
from ..model.ball import RigidBall
from ..model.case import FRACTURE_MODES, Case  # noqa: F401  (FRACTURE_MODES: part of this module's API)
from .ensemble import (FUSED_MAX_NODES, RUNAWAY_ERROR, RUNAWAY_FACTOR, Ensemble,  # noqa: F401
                       InstabilityError, check_run_inputs, probe_nodes_of)
from ..model.loads import PointLoad
from ..model.plate import Plate
from ..model.structure import MAX_CHUNK  # noqa: F401
from ..io.results import Result
from .statics import solve_von_karman

log = logging.getLogger("taichi_dem")


class Simulation:
    """An explicit DEM simulation of one plate (and optionally a rigid ball).

    plate:    a :class:`Plate`.
    loads:    sequence of :class:`PointLoad` (applied at the nearest node) and at most one
              :class:`PressureLoad` (on the whole plate).
    ball:     a :class:`RigidBall` or None.
    dt:       time step [s]; None picks ``safety * critical_dt``. A dt above ``critical_dt``
              raises ValueError unless ``allow_unstable=True`` (for stability studies).
    fracture_mode: "joint" (default: a joint breaks on its own, eq. 14) or "element"
              (the first joint of a node to reach theta_d fails the whole element: every joint
              that involves the node breaks). Used only when the material has a fracture strain.
    initial_deflection, initial_velocity: (nx, ny) arrays [m], [m/s] or callables f(x, y) on the
              grid (broadcast over the node coordinates); zero on supported edges.
    kinematics: "small" (default, the paper's model) or "von_karman" (membrane action, with
              layered elastic-plastic sections where the material yields or breaks; see
              :class:`Case`); initial_u, initial_v: its initial in-plane displacements [m];
              section: "layered" (default), "stress_resultant" or "resultant", how its links yield and break (see
              :class:`Case`).
    element_mass, failed_elements, twisting: readings of the paper it leaves open (see
              :class:`Case`): "tributary" / "sphere" node masses; whether a failed element
              "meet_ball"s or "vanish"es; "elastic" / "plastic" twisting joints. The defaults are
              the model as it was before these options existed.
    stepping: "auto", "fused" (many steps per kernel launch, serial; CPU only) or "per_step" (one
              parallel launch per step). Both give identical results (to round-off); "auto" picks
              "fused" on the CPU up to FUSED_MAX_NODES nodes, else "per_step".

    A Simulation is a one-case :class:`Ensemble`: a second Simulation of a structure already run
    in the process compiles nothing; it uploads its parameters into the same program.
    """

    def __init__(self, plate: Plate, loads: Sequence[PointLoad] = (), ball: Optional[RigidBall] = None,
                 dt: Optional[float] = None, *, safety: float = 0.9, allow_unstable: bool = False,
                 fracture_mode: str = "joint", initial_deflection=None, initial_velocity=None,
                 stepping: str = "auto", kinematics: str = "small", initial_u=None, initial_v=None,
                 element_mass: str = "tributary", failed_elements: str = "meet_ball", twisting: str = "elastic",
                 section: str = "layered"):
        case = Case(plate, loads, ball, dt, safety=safety, allow_unstable=allow_unstable,
                    fracture_mode=fracture_mode, initial_deflection=initial_deflection,
                    initial_velocity=initial_velocity, kinematics=kinematics, initial_u=initial_u,
                    initial_v=initial_v, element_mass=element_mass, failed_elements=failed_elements,
                    twisting=twisting, section=section)
        self._init_case(case, stepping)

    @classmethod
    def from_case(cls, case: Case, *, stepping: str = "auto") -> "Simulation":
        """The Simulation of a :class:`Case`."""
        if not isinstance(case, Case):
            raise TypeError(f"case must be a taichi_dem.Case, got {case!r}")
        sim = cls.__new__(cls)
        sim._init_case(case, stepping)
        return sim

    def _init_case(self, case, stepping, ens=None):
        self.case = case
        self.plate = case.plate
        self.loads = list(case.loads)
        self.ball = case.ball
        self.fracture_mode = case.fracture_mode
        self.element_mass = case.element_mass
        self.failed_elements = case.failed_elements
        self.twisting = case.twisting
        self.section = case.section
        self.safety = case.safety
        self._attach(ens if ens is not None else Ensemble([case], stepping=stepping))

    @classmethod
    def _of_ensemble(cls, ens) -> "Simulation":
        """The Simulation of a one-case Ensemble (a loaded checkpoint)."""
        sim = cls.__new__(cls)
        sim._init_case(ens.cases[0], None, ens)
        return sim

    def _attach(self, ens):
        self._ens = ens
        self._group, self._k = self._ens._where[0]
        self.arch = self._ens.arch
        self.stepping = self._group.structure.stepping
        st = self._group.states[0]
        self.critical_dt = st.critical_dt
        self.dt = st.dt

    @property
    def program(self):
        """The compiled :class:`~taichi_dem.sim.program.Program` this simulation runs on."""
        return self._group.prog

    # ------------------------------------------------------------------ state
    @property
    def step_count(self) -> int:
        return self._group.states[self._k].step_count

    @property
    def time(self) -> float:
        """Current time t [s]."""
        return self._group.states[self._k].time

    @property
    def x(self) -> np.ndarray:
        return self.plate.x

    @property
    def y(self) -> np.ndarray:
        return self.plate.y

    def _stiffness_operator(self):
        """u -> K u on the free nodes, applied by the program's own linear-elastic force kernel."""
        return self._group.stiffness_operator(self._k)

    def static_deflection(self, *, rtol: float = 1e-10, max_iter: int | None = None) -> np.ndarray:
        """Static deflection w [m], shape (nx, ny), under the loads' values at the current time.

        kinematics="small": the linear-elastic solution K w = F, by conjugate gradients with the
        solver's own stiffness operator; rtol is CG's relative residual, max_iter its iterations
        (default 10 n + 100).
        kinematics="von_karman": the nonlinear static equilibrium of the same discrete model
        (bending, twisting and membrane joints; w, u, v), see :meth:`static_state`, whose "w" this
        returns.

        Needs at least one supported edge (K positive definite). The simulation state is not changed.
        """
        if self.case.kinematics == "von_karman":
            return self.static_state(rtol=rtol, max_iter=max_iter)["w"]
        rtol, max_iter = self._static_inputs(rtol, max_iter)
        return self._linear_static(rtol, max_iter)

    def static_state(self, *, rtol: float = 1e-10, max_iter: int | None = None) -> dict:
        """The static equilibrium under the loads' values at the current time, as grid arrays (nx, ny).

        kinematics="small": {"w"} from the linear solve of :meth:`static_deflection`.
        kinematics="von_karman": zero net force on every free node for w, u and v, the forces being
        the solver's own (its diagnostics pass: bending, twisting, membrane joints, point loads and
        pressure); solved by Newton's method with the exact tangent stiffness of the same energy and
        a line search (``taichi_dem.run.statics``), converged when the net forces on the free degrees of
        freedom satisfy ||R||_2 <= rtol ||F||_2 (F the load vector [N]; 1 N for a load-free case),
        RuntimeError if that is not reached in max_iter Newton iterations (default 100). Returns
        "w", "u", "v_inplane" [m] (a beam's v is zero), the membrane force resultants "N_x", "N_y",
        "N_xy" [N/m] (as in :meth:`snapshot`), and "newton_iterations", "relative_residual".
        Without an edge held in-plane, the rigid in-plane motions are fixed by zero mean translation
        and rotation. The start is the flat plate (w = u = v = 0).

        rtol: in (0, 1); max_iter: an integer >= 1 or None. The simulation state is not changed.
        Von Karman mode solves elastic plates only (no yield stress, no fracture strain).
        """
        rtol, max_iter = self._static_inputs(rtol, max_iter)
        if self.case.kinematics != "von_karman":
            return {"w": self._linear_static(rtol, max_iter)}
        mat = self.plate.material
        if mat.plastic or mat.breakable:
            raise ValueError(f"static_state / static_deflection with kinematics='von_karman' solve the elastic "
                             f"equilibrium; this material has yield_stress = {mat.yield_stress!r}, fracture_strain = "
                             f"{mat.fracture_strain!r} (a path-dependent law: run the dynamics, e.g. under a slow "
                             f"ramp, or use an elastic material)")
        self._check_supported()
        return solve_von_karman(self._group, self._k, self.time, rtol, max_iter or 100)

    @staticmethod
    def _static_inputs(rtol, max_iter):
        rtol = require_real("rtol", rtol, low=0.0, high=1.0, low_open=True, high_open=True)
        if max_iter is not None:
            max_iter = require_int("max_iter", max_iter, low=1)
        return rtol, max_iter

    def _check_supported(self):
        fixed = self.case.fixed
        if not (~fixed).any() or fixed.sum() == 0:
            raise ValueError(f"static_deflection needs a supported plate (some clamped or simply supported edge, or "
                             f"Plate.supports) and some free point; got edges {dict(self.case.plate.edges)!r}")
        self._ens._check_open()

    def _linear_static(self, rtol, max_iter):
        """K w = F by conjugate gradients (kinematics="small")."""
        self._check_supported()
        free = ~self.case.fixed
        rhs = np.zeros(self.plate.shape)
        for ld, (i, j) in zip(self.loads, self.case.load_nodes):
            rhs[i, j] += float(ld.values(np.array([self.time]))[0])
        if self.case.pressure is not None:
            p = float(self.case.pressure.values(np.array([self.time]))[0])
            rhs += p * np.outer(self.plate.tributary_x(), self.plate.tributary_y())
        b = rhs[free]
        apply = self._group.stiffness_operator(self._k)
        x = np.zeros_like(b)
        r = b.copy()
        p = r.copy()
        rr = r @ r
        bnorm = np.sqrt(rr) or 1.0
        for _ in range(max_iter or 10 * b.size + 100):
            if np.sqrt(rr) <= rtol * bnorm:
                break
            q = apply(p)
            alpha = rr / (p @ q)
            x += alpha * p
            r -= alpha * q
            rr_new = r @ r
            p = r + (rr_new / rr) * p
            rr = rr_new
        else:
            raise RuntimeError(f"static_deflection: conjugate gradients did not reach rtol={rtol} "
                               f"(residual {np.sqrt(rr) / bnorm:.2e})")
        w = np.zeros(self.plate.shape)
        w[free] = x
        return w

    def energies(self) -> dict:
        """Energy ledger at the current time [J] (and energy_error, the balance's relative closure)."""
        return self._ens.energies(0)

    # ------------------------------------------------------------------ run
    def run(self, t_end: float, probes: Optional[Mapping[str, Sequence[float]]] = None, frames: int = 0,
            out_dir=None, *, samples: Optional[int] = None, overwrite: bool = False,
            progress: Optional[bool] = None, snapshots_at: Sequence[float] = (), stop=None) -> Result:
        """Advance from the current time to ``t_end`` [s] and return the recorded histories.

        probes:  {name: (x, y)}: record w at the node nearest each point.
        frames:  K > 0 writes K+1 evenly spaced VTU frames (t = now and t_end included) with a .pvd
                 index into ``out_dir``.
        samples: number of recorded intervals (default: every step, at most 1000 samples).
        snapshots_at: times [s] within the run at which to keep a full :meth:`snapshot`
                 (in ``res.snapshots``, keyed by the step's actual time).
        stop:    callable stop(state) -> bool (see taichi_dem.run.stop), evaluated at every sample;
                 the run ends at the first sample where it returns True.
        t_end is rounded up to a whole number of steps; calling run again continues.
        """
        self._ens._check_open()
        t_end = require_real("t_end", t_end)
        now = self.time
        if t_end < now - 1e-12 * max(1.0, abs(now)):
            raise ValueError(f"t_end = {t_end!r} s is before the current time {now!r} s; "
                             f"run() only moves forward (t_end >= current time)")
        t_end, frames, samples, snaps = check_run_inputs(t_end, frames, out_dir, samples, stop, snapshots_at)
        if now < t_end < now + self.dt * (1.0 - 1e-9):
            warnings.warn(f"t_end = {t_end:.6g} s is less than one time step past the current time {now:.6g} s "
                          f"(dt = {self.dt:.6g} s): rounded up to 1 step, so the run ends at t = {now + self.dt:.6g} s",
                          stacklevel=2)
        for k, ts in enumerate(snaps):
            if not now <= ts <= max(t_end, now) + self.dt:
                raise ValueError(f"snapshots_at[{k}] = {ts!r} s is outside this run [{now!r}, {t_end!r}] s")
        probe_nodes = probe_nodes_of(self.plate, probes)
        try:
            res = self._ens._run(t_end, [probe_nodes], samples, stop, frames, [out_dir], overwrite, snaps, progress)
        except InstabilityError as err:
            raise InstabilityError(str(err), step=err.step, time=err.time) from None
        r = res[0]
        log.info("ran %d steps (dt = %.3g s) in %.3f s", r.info["steps"], self.dt, r.info["wall_time_s"])
        return r

    # ------------------------------------------------------------------ snapshot
    def snapshot(self) -> dict:
        """Current state as NumPy arrays, grid-shaped (nx, ny) unless noted.

        "w" [m], "v" [m/s] (synchronous with w), "theta_x", "theta_y" [rad] (bending angles),
        "theta_twist" [rad] (shape (nx-1, ny-1), per cell, c/dy), and with plasticity
        "theta_p_x", "theta_p_y", "yielded" (and with twisting="plastic" the cells' "theta_p_twist"
        [rad, c_p/dy] and "yielded_twist"); with fracture "failed" (element mode), "intact_x", "intact_y",
        "intact_twist" (cells), "detached"; with a ball "ball_center", "ball_velocity" (3,) and
        "contact_force" [N], the ball's force on each node (z) at this state; on a plate with
        supports (Plate.supports, Plate.disc) "supported", True at the points held at w = 0;
        with kinematics="von_karman" the in-plane displacements "u", "v_inplane" [m] and their
        velocities "u_velocity", "v_inplane_velocity" [m/s] (a beam's v is zero), and the membrane
        force resultants per unit width "N_x", "N_y", "N_xy" [N/m] at the nodes (nu = 0:
        N_x = E h eps_x, N_y = E h eps_y, N_xy = G h gamma; each node the mean of the axial joints,
        or shear cells, that touch it: see ``resultants.membrane_resultants``; a beam's N_y, N_xy are zero);
        with layered sections whose fibres keep their accumulated plastic strain (hardening, or
        Material.fracture_plastic_strain) "plastic_strain", its largest value over the fibres of
        the section points at each node; with section="resultant" the links' plastic strains
        "eps_p_x", "eps_p_y" and, with fracture, their weights "link_weight_x", "link_weight_y"
        (1 intact, 1/2 cut at one end, 0 at both), each at the link's first node (the x link
        (i, j)-(i+1, j) at [i, j]; the last row, or column, holds no link and reads 0, or 1).
        """
        return self._ens.snapshot(0)

    def save(self, path) -> str:
        """Write this simulation's state to ``path`` (a NumPy .npz file, written whole or not at
        all) with its case's definition, so that the file opens without the script that made it:
        ``sim = taichi_dem.load(path)`` continues the run bit for bit (same backend and
        stepping), also in another process. File format: :mod:`taichi_dem.io.checkpoint`. Loads
        given as Python callables cannot be saved (give them as (t, value) tables). Returns the
        path."""
        return self._ens._save(path, "Simulation")

    def close(self):
        """Give this simulation's slot back (the compiled program stays for later simulations)."""
        self._ens.close()
