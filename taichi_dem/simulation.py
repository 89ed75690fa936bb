"""Simulation: set-up checks, the critical time step, the run loop and snapshots."""
from __future__ import annotations

import logging
import math
import numbers
import time as _time
from typing import Mapping, Optional, Sequence

import numpy as np

from ._checks import require_int, require_real
from .ball import RigidBall
from .loads import PointLoad
from .plate import Plate
from .results import Result

log = logging.getLogger("taichi_dem")

FRACTURE_MODES = ("joint", "element")
MAX_CHUNK = 4096          # steps per load-table upload / between checks
# CPU: up to this many nodes all steps between two samples run in one serial launch (stepping="fused");
# above it, one parallel launch per step. Measured on 2-core VMs (scenarios/benchmark.py): a parallel
# loop costs 35-120 us to start there, so the serial loop won up to 641 x 641 nodes.
FUSED_MAX_NODES = 500_000
RUNAWAY_ERROR = 0.5       # |energy_error| above this is treated as a runaway
# stored (elastic + contact) energy above this many times the energy put in (initial energy + |external
# work|) is a runaway too. Needed because the leapfrog conserves its modified energy exactly on a linear
# model even when dt is above the limit (its kinetic part turns negative), so energy_error stays ~1e-16
# while w grows 1e13-fold every 50 steps. A stable run stores at most ~1 / (1 - (dt/critical_dt)^2) times
# its input. (Not the kinetic energy: with synchronous velocities it runs ahead of the ledger's external
# work in the first step of a load that starts from zero.)
RUNAWAY_FACTOR = 1e6


class InstabilityError(RuntimeError):
    """The explicit integration blew up (non-finite values or runaway energy)."""

    def __init__(self, message, *, step, time):
        super().__init__(message)
        self.step = step
        self.time = time


class Simulation:
    """An explicit DEM simulation of one plate (and optionally a rigid ball).

    plate:    a :class:`Plate`.
    loads:    sequence of :class:`PointLoad` (applied at the nearest node).
    ball:     a :class:`RigidBall` or None.
    dt:       time step [s]; None picks ``safety * critical_dt``. A dt above ``critical_dt``
              raises ValueError unless ``allow_unstable=True`` (for stability studies).
    fracture_mode: "joint" (default: a joint breaks on its own, eq. 14) or "element"
              (the first joint of a node to reach theta_d fails the whole element: every joint
              that involves the node breaks). Used only when the material has a fracture strain.
    initial_deflection, initial_velocity: (nx, ny) arrays [m], [m/s] or callables f(x, y) on the
              grid (broadcast over the node coordinates); zero on supported edges.
    stepping: "auto", "fused" (many steps per kernel launch, serial; CPU only) or "per_step" (one
              parallel launch per step). Both give identical results (to round-off); "auto" picks
              "fused" on the CPU up to FUSED_MAX_NODES nodes, else "per_step".
    """

    def __init__(self, plate: Plate, loads: Sequence[PointLoad] = (), ball: Optional[RigidBall] = None,
                 dt: Optional[float] = None, *, safety: float = 0.9, allow_unstable: bool = False,
                 fracture_mode: str = "joint", initial_deflection=None, initial_velocity=None,
                 stepping: str = "auto"):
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
        if stepping not in ("auto", "fused", "per_step"):
            raise ValueError(f"stepping = {stepping!r}; allowed: 'auto', 'fused', 'per_step'")
        if dt is not None:
            dt = require_real("dt", dt, positive=True)
        from .case import Case

        self._case = Case(plate, loads, ball, dt, safety=safety, allow_unstable=allow_unstable,
                          fracture_mode=fracture_mode, initial_deflection=initial_deflection,
                          initial_velocity=initial_velocity)
        self.plate = plate
        self.loads = loads
        self.ball = ball
        self.fracture_mode = fracture_mode
        fixed = plate.fixed_mask()
        self._fixed = fixed
        self._load_nodes = []
        for k, ld in enumerate(loads):
            i, j = plate.nearest_node(ld.at, what=f"loads[{k}].at")
            if fixed[i, j]:
                raise ValueError(f"loads[{k}].at = {ld.at!r} falls on node ({i}, {j}) of a supported edge, "
                                 f"where w = 0 and a load does nothing; move it inside the plate")
            self._load_nodes.append((i, j))
        w0 = self._grid_input("initial_deflection", initial_deflection)
        v0 = self._grid_input("initial_velocity", initial_velocity)
        if ball is not None:
            self._check_ball_start(ball, w0)

        from .backend import ensure_initialized
        from .solver import PlateSolver

        self.arch = ensure_initialized()
        if stepping == "auto":
            stepping = "fused" if (self.arch == "cpu" and plate.nx * plate.ny <= FUSED_MAX_NODES) else "per_step"
        elif stepping == "fused" and self.arch != "cpu":
            # one GPU thread would run the whole grid; Mesa's lavapipe also miscomputes launches of
            # more than ~60 such steps (Taichi 1.7.4, Mesa 22.3)
            raise ValueError(f"stepping='fused' runs on the CPU backend only (this Simulation runs on "
                             f"{self.arch!r}); use stepping='auto' or 'per_step'")
        self.stepping = stepping
        self._mass = plate.masses()
        # the solver is compiled with a provisional dt; dt is a compile-time constant, so the
        # solver is rebuilt below once the critical step is known
        self._solver = PlateSolver(plate, load_nodes=self._load_nodes, ball=ball,
                                   fracture_mode=fracture_mode, chunk=MAX_CHUNK, dt=1.0)
        self._solver.w.from_numpy(w0)
        self.critical_dt = self._critical_dt()
        if dt is None:
            dt = self.safety * self.critical_dt
        elif dt > self.critical_dt and not allow_unstable:
            raise ValueError(f"dt = {dt:.6g} s is above the critical time step {self.critical_dt:.6g} s of this "
                             f"model (ratio {dt / self.critical_dt:.4g}); the explicit scheme would diverge. "
                             f"Use dt=None for an automatic step, or allow_unstable=True for stability studies")
        self.dt = float(dt)
        self._solver.destroy()
        self._solver = PlateSolver(plate, load_nodes=self._load_nodes, ball=ball,
                                   fracture_mode=fracture_mode, chunk=MAX_CHUNK, dt=self.dt)
        s = self._solver
        s.w.from_numpy(w0)
        s.v.from_numpy(v0)
        if ball is not None:
            s.ball_x[None] = ball.center
            s.ball_v[None] = ball.velocity
        self.step_count = 0
        self._started = False
        # step loads only: their table is the same for every chunk and is uploaded once
        self._loads_constant = all(ld.is_step for ld in self.loads)
        self._constant_loads_uploaded = False
        self._e0 = None
        self._scale = 0.0
        self._closed = False

    # ------------------------------------------------------------------ set-up helpers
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
        arr[self._fixed] = 0.0
        return arr

    def _check_ball_start(self, ball, w0):
        p = self.plate
        x, y, z = ball.center
        lx, ly = p.size
        if not (0.0 <= x <= lx and (p.is_beam or 0.0 <= y <= ly)):
            raise ValueError(f"ball.center = {ball.center!r} must lie above or below the plate: "
                             f"0 <= x <= {lx} and 0 <= y <= {ly} (metres)")
        r_e = ball.element_radius if ball.element_radius is not None else 0.5 * p.dx
        X, Y = np.meshgrid(p.x, p.y, indexing="ij")
        d = np.sqrt((X - x) ** 2 + (Y - y) ** 2 + (w0 - z) ** 2)
        if np.min(d) < ball.radius + r_e:
            raise ValueError(f"ball.center = {ball.center!r} starts overlapping the plate's element spheres "
                             f"(closest distance {np.min(d):.4g} m < ball radius + element radius "
                             f"{ball.radius + r_e:.4g} m); start it clear of the plate")

    def _critical_dt(self) -> float:
        """2/omega_max from the assembled operator (Lanczos) plus a bound for the contact."""
        from .stability import contact_lambda_bound, lanczos_lambda_max

        free = ~self._fixed
        inv_sqrt_m = 1.0 / np.sqrt(self._mass[free])
        stiffness = self._stiffness_operator()
        lam = lanczos_lambda_max(lambda u: stiffness(u * inv_sqrt_m) * inv_sqrt_m, int(free.sum()))
        self._lambda_plate = lam
        self._lambda_contact = 0.0
        s = self._solver
        if self.ball is not None:
            b = self.ball
            speed = float(np.linalg.norm(b.velocity))
            reach = s.ball_radius + s.r_e
            n_contacts = int(math.pi * (reach / self.plate.dx + 1) * (reach / self.plate.dy + 1)) + 1
            self._lambda_contact = contact_lambda_bound(s.k_contact, s.hertz, b.mass, max(speed, 1.0),
                                                        float(self._mass[free].min()), n_contacts)
        total = lam + self._lambda_contact
        return float(2.0 / math.sqrt(total)) if total > 0 else math.inf

    def _stiffness_operator(self):
        """u -> K u on the free nodes, applied by the solver's own linear-elastic force kernel."""
        s = self._solver
        free = ~self._fixed
        buf = np.zeros(self.plate.shape)

        def apply(u):
            w_saved = s.w.to_numpy()
            buf[free] = u
            s.w.from_numpy(buf)
            s.elastic_force()
            out = -s.force.to_numpy()[free]
            s.w.from_numpy(w_saved)
            return out

        return apply

    def static_deflection(self, *, rtol: float = 1e-10, max_iter: int | None = None) -> np.ndarray:
        """Linear-elastic static solution K w = F for the loads' values at the current time.

        Solved by conjugate gradients with the solver's own stiffness operator (needs at least
        one supported edge so that K is positive definite). Returns w [m] with shape (nx, ny);
        the simulation state is not changed.
        """
        free = ~self._fixed
        if not free.any() or self._fixed.sum() == 0:
            raise ValueError("static_deflection needs a supported plate (some clamped or simply supported edge)")
        rhs = np.zeros(self.plate.shape)
        for ld, (i, j) in zip(self.loads, self._load_nodes):
            rhs[i, j] += float(ld.values(np.array([self.time]))[0])
        b = rhs[free]
        apply = self._stiffness_operator()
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

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        """Current time t [s]."""
        return float(self.step_count * self.dt)   # a Python float (step_count may be a NumPy integer)

    @property
    def x(self) -> np.ndarray:
        return self.plate.x

    @property
    def y(self) -> np.ndarray:
        return self.plate.y

    def _upload_loads(self, n0: int, k_steps: int):
        if not self.loads:
            return
        # a constant table is uploaded once (the upload is a kernel launch, which would otherwise
        # cost every sample and chunk ~0.2 ms)
        constant = self._loads_constant
        if constant and self._constant_loads_uploaded:
            return
        if constant:
            k_steps = MAX_CHUNK
        t = (n0 + np.arange(k_steps + 1)) * self.dt
        table = np.zeros((MAX_CHUNK + 1, len(self.loads)))
        for l, ld in enumerate(self.loads):
            table[: k_steps + 1, l] = ld.values(t)
        self._solver.load_values.from_numpy(table)
        self._constant_loads_uploaded = constant

    def _start(self):
        if not self._started:
            self._upload_loads(self.step_count, 0)
            self._solver.start()
            self._started = True

    def _diagnose(self) -> dict:
        from . import solver as S

        self._start()
        self._upload_loads(self.step_count, 0)
        if self.stepping == "fused":
            self._solver.diagnose_serial()
        else:
            self._solver.diagnose()
        d = self._solver.diag.to_numpy()
        e_kin_mod = d[S.KE_MOD] + d[S.BALL_KE_MOD]
        stored = d[S.ELASTIC] + d[S.CONTACT_E]
        dissipated = d[S.PLASTIC_WORK] + d[S.FRACTURE]
        total = e_kin_mod + stored + dissipated - d[S.EXT_WORK]
        if self._e0 is None:
            self._e0 = total
        self._scale = max(self._scale, abs(self._e0) + abs(d[S.EXT_WORK]),
                          abs(e_kin_mod) + abs(stored) + abs(dissipated))
        err = (total - self._e0) / self._scale if self._scale > 0 else 0.0
        out = {
            "kinetic_energy": d[S.KE] + d[S.BALL_KE],
            "elastic_energy": d[S.ELASTIC],
            "external_work": d[S.EXT_WORK],
            "energy_error": err,
        }
        if self.plate.material.plastic:
            out["plastic_work"] = d[S.PLASTIC_WORK]
            out["yielded_joints"] = d[S.YIELDED]
        if self.plate.material.breakable:
            out["fracture_energy"] = d[S.FRACTURE]
            out["broken_joints"] = d[S.BROKEN]
        if self.ball is not None:
            out["plate_kinetic_energy"] = d[S.KE]
            out["ball_kinetic_energy"] = d[S.BALL_KE]
            out["contact_energy"] = d[S.CONTACT_E]
            out["contact_force"] = d[S.CONTACT_FORCE]
        return out

    def energies(self) -> dict:
        """Energy ledger at the current time [J] (and energy_error, the balance's relative closure)."""
        return self._diagnose()

    def _check_finite(self, diag):
        bad = int(self._solver.bad_step[None])
        from .solver import NO_BAD_STEP

        if bad != NO_BAD_STEP:
            self._raise_unstable(bad + 1, "the deflection became non-finite")
        vals = np.array(list(diag.values()), dtype=float)
        if not np.all(np.isfinite(vals)):
            self._raise_unstable(self.step_count, "an energy became non-finite")
        if abs(diag["energy_error"]) > RUNAWAY_ERROR:
            self._raise_unstable(self.step_count, f"the energy balance ran away (relative error "
                                                  f"{diag['energy_error']:.3g})")
        held = diag.get("elastic_energy", 0.0) + diag.get("contact_energy", 0.0)
        put_in = abs(self._e0 or 0.0) + abs(diag.get("external_work", 0.0))
        if held > RUNAWAY_FACTOR * put_in:
            self._raise_unstable(self.step_count, f"the energy ran away (stored energy {held:.3g} J, more than "
                                                  f"{RUNAWAY_FACTOR:.0e} x the initial energy + |external "
                                                  f"work|, {put_in:.3g} J)")

    def _raise_unstable(self, step, what):
        ratio = self.dt / self.critical_dt
        if ratio > 1.0:
            cause = (f"the time step dt = {self.dt:.6g} s is {ratio:.4g} x the critical step "
                     f"{self.critical_dt:.6g} s (allowed only with allow_unstable=True); use dt=None")
        else:
            cause = (f"dt = {self.dt:.6g} s is below the estimated critical step {self.critical_dt:.6g} s, so "
                     f"the likely cause is a stiffening not covered by the estimate (e.g. a contact much "
                     f"stiffer or deeper than the ball's energy allows) or a bad initial state")
        raise InstabilityError(f"simulation unstable at step {step} (t = {step * self.dt:.6g} s): {what}. "
                               f"Likely cause: {cause}", step=step, time=step * self.dt)

    def _advance(self, n_steps: int):
        """Advance n_steps, in chunks of at most MAX_CHUNK steps."""
        s = self._solver
        self._start()
        done = 0
        while done < n_steps:
            k = min(MAX_CHUNK, n_steps - done)
            self._upload_loads(self.step_count, k)
            if self.stepping == "fused":
                s.advance_fused(0, k, self.step_count)
            else:
                for q in range(k):
                    s.advance_one(q, self.step_count + q)
            self.step_count += k
            done += k
            if int(s.bad_step[None]) != 2**31 - 1:
                self._check_finite({"energy_error": 0.0})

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
        t_end is rounded up to a whole number of steps; calling run again continues.
        """
        t_end = require_real("t_end", t_end)
        now = self.time
        if t_end < now - 1e-12 * max(1.0, abs(now)):
            raise ValueError(f"t_end = {t_end!r} s is before the current time {now!r} s; "
                             f"run() only moves forward (t_end >= current time)")
        frames = require_int("frames", frames, low=0)
        if frames > 0 and out_dir is None:
            raise ValueError(f"frames = {frames} needs out_dir (a folder for the VTU frames and the .pvd)")
        if probes is None:
            probes = {}
        if not isinstance(probes, Mapping):
            raise TypeError(f"probes must be a dict {{name: (x, y)}}, got {probes!r}")
        probe_nodes = {str(name): self.plate.nearest_node(pt, what=f"probes[{name!r}]")
                       for name, pt in probes.items()}
        n_total = int(math.ceil((t_end - now) / self.dt - 1e-9)) if t_end > now else 0
        if samples is None:
            samples = min(max(n_total, 1), 1000)
        samples = require_int("samples", samples, low=1)
        rec_steps = set(np.rint(np.linspace(0, n_total, min(samples, max(n_total, 1)) + 1)).astype(int))
        frame_steps = set()
        if frames > 0:
            frame_steps = set(np.rint(np.linspace(0, n_total, frames + 1)).astype(int))
        snap_steps = set()
        for k, ts in enumerate(snapshots_at):
            ts = require_real(f"snapshots_at[{k}]", ts)
            if not now <= ts <= now + n_total * self.dt + 1e-12:
                raise ValueError(f"snapshots_at[{k}] = {ts!r} s is outside this run [{now!r}, {t_end!r}] s")
            snap_steps.add(int(round((ts - now) / self.dt)))
        if stop is not None and not callable(stop):
            raise TypeError(f"stop must be a callable stop(state) -> bool or None, got {stop!r}")
        stops = sorted(rec_steps | frame_steps | snap_steps)

        writer = None
        if frames > 0:
            writer = self._writer(out_dir, overwrite)
        from .progress import Progress

        bar = Progress(total_steps=n_total, t_start=now, dt=self.dt, enabled=progress)
        n0 = self.step_count
        times, series, probe_hist, ball_x, ball_v = [], {}, {k: [] for k in probe_nodes}, [], []
        snapshots = {}
        wall0 = _time.perf_counter()
        try:
            for at in stops:
                self._advance(n0 + at - self.step_count)
                bar.update(self.step_count - n0)
                diag = self._diagnose()
                self._check_finite(diag)
                if at in rec_steps:
                    times.append(self.time)
                    for key, val in diag.items():
                        series.setdefault(key, []).append(val)
                    for name, (i, j) in probe_nodes.items():
                        probe_hist[name].append(self._solver.w[i, j])
                    if self.ball is not None:
                        ball_x.append(self._solver.ball_x.to_numpy().copy())
                        ball_v.append(self._ball_velocity())
                    if stop is not None:
                        state = dict(diag, t=self.time, step=self.step_count, case=self._case,
                                     ball_position=ball_x[-1] if self.ball is not None else None,
                                     ball_velocity=ball_v[-1] if self.ball is not None else None)
                        if stop(state):
                            break
                if at in snap_steps:
                    snapshots[self.time] = self.snapshot(_diagnosed=True)
                if at in frame_steps and writer is not None and \
                        (writer.n_frames == 0 or self.time > writer.plate.times[-1]):
                    snap = self.snapshot(_diagnosed=True)
                    writer.write_frame(self.time, snap,
                                       ball_center=snap.get("ball_center"),
                                       ball_radius=self.ball.radius if self.ball is not None else None)
        finally:
            bar.close()
        wall = _time.perf_counter() - wall0
        res = Result(
            t=np.array(times),
            probes={k: np.array(v) for k, v in probe_hist.items()},
            series={k: np.array(v) for k, v in series.items()},
            ball_position=np.array(ball_x) if self.ball is not None else None,
            ball_velocity=np.array(ball_v) if self.ball is not None else None,
            snapshots=snapshots,
            info={"dt": self.dt, "critical_dt": self.critical_dt, "steps": n_total, "wall_time_s": wall,
                  "stepping": self.stepping, "arch": self.arch,
                  "out_dir": str(out_dir) if out_dir is not None else None},
        )
        log.info("ran %d steps (dt = %.3g s) in %.3f s", n_total, self.dt, wall)
        return res

    def _writer(self, out_dir, overwrite):
        """The frame writer for ``out_dir``: a later run() into the same folder continues its series."""
        import os

        from .export import SimulationWriter

        key = os.path.realpath(os.fspath(out_dir))
        writers = self.__dict__.setdefault("_writers", {})
        if key not in writers:
            writers[key] = SimulationWriter(out_dir, self.plate.x, self.plate.y, with_ball=self.ball is not None,
                                            overwrite=overwrite)
        return writers[key]

    def _ball_velocity(self):
        s = self._solver
        return s.ball_v.to_numpy() + 0.5 * self.dt * s.ball_f.to_numpy() / self.ball.mass

    # ------------------------------------------------------------------ snapshot
    def snapshot(self, _diagnosed: bool = False) -> dict:
        """Current state as NumPy arrays, grid-shaped (nx, ny) unless noted.

        "w" [m], "v" [m/s] (synchronous with w), "theta_x", "theta_y" [rad] (bending angles),
        "theta_twist" [rad] (shape (nx-1, ny-1), per cell, c/dy), and with plasticity
        "theta_p_x", "theta_p_y", "yielded"; with fracture "intact_x", "intact_y",
        "intact_twist" (cells), "detached"; with a ball "ball_center", "ball_velocity" (3,).
        """
        s = self._solver
        if not _diagnosed:
            self._diagnose()
        p = self.plate
        nx, ny = p.shape
        w = s.w.to_numpy()
        f = s.force.to_numpy()
        v = s.v.to_numpy() + 0.5 * self.dt * f / self._mass
        tx = np.zeros((nx, ny))
        ty = np.zeros((nx, ny))
        tt = np.zeros((max(nx - 1, 1), max(ny - 1, 1)))
        s.joint_angles(tx, ty, tt)
        snap = {"w": w, "v": v, "theta_x": tx}
        if not p.is_beam:
            snap["theta_y"] = ty
            snap["theta_twist"] = tt
        mat = p.material
        if mat.plastic:
            snap["theta_p_x"] = s.thp_x.to_numpy()
            yielded = s.thb_x.to_numpy() > s.theta0_x
            if not p.is_beam:
                snap["theta_p_y"] = s.thp_y.to_numpy()
                yielded |= s.thb_y.to_numpy() > s.theta0_y
            snap["yielded"] = yielded
        if mat.breakable:
            ix = s.intact_x.to_numpy().astype(bool)
            snap["intact_x"] = ix
            if not p.is_beam:
                iy = s.intact_y.to_numpy().astype(bool)
                it = s.intact_t.to_numpy().astype(bool)
                snap["intact_y"] = iy
                snap["intact_twist"] = it
            else:
                iy = it = None
            snap["detached"] = self._detached(ix, iy, it)
        if self.ball is not None:
            snap["ball_center"] = s.ball_x.to_numpy().copy()
            snap["ball_velocity"] = self._ball_velocity()
        return snap

    def _detached(self, ix, iy, it):
        """Free nodes with no intact joint that involves them (they move freely)."""
        p = self.plate
        nx, ny = p.shape
        has_x = np.broadcast_to(p.joint_weights_x()[:, None] > 0, (nx, ny))
        live_x = ix & has_x
        touch = np.zeros((nx, ny), dtype=bool)
        touch |= live_x
        touch[1:, :] |= live_x[:-1, :]
        touch[:-1, :] |= live_x[1:, :]
        if iy is not None:
            has_y = np.broadcast_to(p.joint_weights_y()[None, :] > 0, (nx, ny))
            live_y = iy & has_y
            touch |= live_y
            touch[:, 1:] |= live_y[:, :-1]
            touch[:, :-1] |= live_y[:, 1:]
            touch[:-1, :-1] |= it
            touch[1:, :-1] |= it
            touch[:-1, 1:] |= it
            touch[1:, 1:] |= it
        return ~touch & ~self._fixed

    def close(self):
        """Free the Taichi fields of this simulation."""
        if not self._closed:
            self._solver.destroy()
            self._closed = True
