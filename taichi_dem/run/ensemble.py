"""Ensemble: many cases stepped together, one launch for all the cases of a structure.

Cases that share a :class:`~taichi_dem.model.structure.Structure` (physics and grid) run in one group
on slots of one compiled :class:`~taichi_dem.sim.program.Program`; cases of other structures go into
groups of their own, transparently, and groups of the same physics share one Program (grid,
edges and loads are run-time data). A :class:`~taichi_dem.Simulation` is the one-case view of the same machinery.
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import time as _time
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from . import stability
from .progress import Progress
from .fracture_measure import joints_exist, nonlocal_average
from .resultants import program_membrane_resultants
from .._checks import require_int, require_real
from ..backend import current_arch, ensure_initialized, precision
from ..io import checkpoint
from ..model.case import Case
from ..io.results import Result
from ..model.structure import (BALL_M, DY, MAX_CHUNK, MAX_PROBES, TH0T, TH0X, TH0Y, contact_constant, parameters,
                               structure_of)
from ..sim import ledger as L
from ..sim.ledger import N_DIAG, NO_BAD_STEP

log = logging.getLogger("taichi_dem")

# CPU: up to this many nodes all steps between two samples run in one serial launch per case
# (stepping="fused"); above it, one parallel launch per step. Measured on 2-core VMs
# (scenarios/benchmark.py): a parallel loop costs 35-120 us to start there, so the serial loop won
# up to 641 x 641 nodes.
FUSED_MAX_NODES = 500_000
# |energy_error| above this is treated as a runaway. The error is the ledger's drift over the largest
# energy seen, so a run that has made energy e from nothing shows e / (e + its energy): 0.1 is a run
# that created a ninth of what it was given. Sound runs close to 5e-3 or better (the studies' data: the
# impacts with fracture at the automatic step 1e-4 to 3e-3, the stiffest contact of the stability map
# 5e-3); at 0.5 a von Karman impact on 161 x 161 points that had made about its own energy in a
# strip turned steep ran on to a perforation with |energy_error| 0.496.
RUNAWAY_ERROR = 0.1
# stored (elastic + contact) energy above this many times the energy put in (initial energy + |external
# work|) is a runaway too. Needed because the leapfrog conserves its modified energy exactly on a linear
# model even when dt is above the limit (its kinetic part turns negative), so energy_error stays ~1e-16
# while w grows 1e13-fold every 50 steps. A stable run stores at most ~1 / (1 - (dt/critical_dt)^2) times
# its input. (Not the kinetic energy: with synchronous velocities it runs ahead of the ledger's external
# work in the first step of a load that starts from zero.)
RUNAWAY_FACTOR = 1e6
# von Karman kinematics with a ball: the critical step's lambda_max (bending and in-plane, at rest) is
# multiplied by this, the stiffening by tension of a plate whose slopes reach 1 (1 + w_x^2 + eps)
VK_IMPACT_STIFFENING = 2.1
DEFAULT_SAMPLES = 1000
CHUNK_WORK = 40_000_000   # node-updates of a fused launch under constant loads (a progress bar still moves)


class InstabilityError(RuntimeError):
    """The explicit integration blew up (non-finite values or runaway energy).

    step, time: where it was seen; case: the index of the (first) unstable case (in an Ensemble);
    results: the Results of the run's cases (None for the unstable ones) and errors: each case's
    own InstabilityError (None for the others), when raised by a run.
    """

    def __init__(self, message, *, step, time, case=None, results=None, errors=None):
        super().__init__(message)
        self.step = step
        self.time = time
        self.case = case
        self.results = results
        self.errors = errors


def stepping_for(arch: str, plate, stepping: str) -> str:
    if stepping not in ("auto", "fused", "per_step"):
        raise ValueError(f"stepping = {stepping!r}; allowed: 'auto', 'fused', 'per_step'")
    if stepping == "auto":
        return "fused" if (arch == "cpu" and plate.nx * plate.ny <= FUSED_MAX_NODES) else "per_step"
    if stepping == "fused" and arch != "cpu":
        # one GPU thread would run the whole grid; Mesa's lavapipe also miscomputes launches of
        # more than ~60 such steps (Taichi 1.7.4, Mesa 22.3)
        raise ValueError(f"stepping='fused' runs on the CPU backend only (Taichi runs on {arch!r}); "
                         f"use stepping='auto' or 'per_step'")
    return stepping


def _series_names(case) -> list:
    names = ["kinetic_energy", "elastic_energy", "external_work", "energy_error"]
    mat = case.plate.material
    if mat.plastic:
        names += ["plastic_work", "yielded_joints"]
    if mat.breakable:
        names += ["fracture_energy", "broken_joints"]
    if case.ball is not None:
        names += ["plate_kinetic_energy", "ball_kinetic_energy", "contact_energy", "contact_force"]
    if case.kinematics == "von_karman":
        names += ["membrane_energy"]
    return names


def _energy_totals(d):
    """Modified kinetic, stored and dissipated energy, external work and their balance of the
    diagnostics vectors d[r] (the energy ledger of sim.ledger)."""
    e_kin_mod = d[:, L.KE_MOD] + d[:, L.BALL_KE_MOD]
    stored = d[:, L.ELASTIC] + d[:, L.CONTACT_E]
    dissipated = d[:, L.PLASTIC_WORK] + d[:, L.FRACTURE]
    ext = d[:, L.EXT_WORK]
    return e_kin_mod, stored, dissipated, ext, e_kin_mod + stored + dissipated - ext


def energy_floor(case) -> float:
    """The energy [J] below which the ledger's checks read round-off: 1e-12 of the bending energy
    of the plate deflected by its own thickness over its span, 1/2 D lx ly (h / L^2)^2 (L the
    longer side). The ledger's scale and the runaway checks' reference are at least this, so a run
    that holds no energy but round-off (a mechanism at rest, e.g. a beam pinned at one end turned
    rigidly) is not called unstable for comparing round-off with round-off; a real instability
    grows from round-off through it within a few dozen steps, and a non-finite state is caught
    whatever its size."""
    p = case.plate
    lx, ly = p.size
    span = max(lx, ly)
    return 1e-12 * 0.5 * p.rigidity * lx * ly * (p.thickness / span**2) ** 2


class _CaseState:
    """What Python keeps of one case between launches: its step count and energy reference."""

    def __init__(self, case, dt, critical_dt):
        self.case = case
        self.dt = dt
        self.critical_dt = critical_dt
        self.step_count = 0
        self.e0 = None
        self.scale = 0.0
        self.floor = energy_floor(case)
        self.loads_constant = all(ld.is_step for ld in case.loads) and \
            (case.pressure is None or case.pressure.is_step)
        self.loads_t0 = None          # step of the uploaded load table's row 0 (None: none yet)
        self.writers = {}

    @property
    def time(self) -> float:
        return float(self.step_count * self.dt)


class _Group:
    """Cases of one structure on slots of one Program."""

    def __init__(self, cases: Sequence[Case], structure, arch: str):
        from ..sim import program as P   # (Taichi: not imported with taichi_dem)

        self.arch = arch
        self.structure = structure
        self.cases = list(cases)
        self.lease = P.lease(structure, len(self.cases))
        self.prog = self.lease.program
        self.slots = self.lease.slots
        self.started = False
        self._holding = False       # inside _state_kept
        self._provisional = False   # parameters (with dt = 1) uploaded for a Lanczos estimate
        try:
            self.states = []
            for k, case in enumerate(self.cases):
                crit = self._critical_dt(k, case)
                dt = case.dt
                if dt is None:
                    dt = case.safety * crit
                elif dt > crit and not case.allow_unstable:
                    raise ValueError(f"dt = {dt:.6g} s is above the critical time step {crit:.6g} s of this "
                                     f"model (ratio {dt / crit:.4g}); the explicit scheme would diverge. "
                                     f"Use dt=None for an automatic step, or allow_unstable=True for stability "
                                     f"studies")
                self.states.append(_CaseState(case, float(dt), crit))
            self._upload(np.array([parameters(case, st.dt) for case, st in zip(self.cases, self.states)]))
        except BaseException:
            self.lease.release()
            raise

    # ------------------------------------------------------------------ set-up
    def _upload(self, prm):
        n = len(self.cases)
        nx, ny = self.structure.shape
        w0 = np.array([c.w0 for c in self.cases]).reshape(n, nx, ny)
        v0 = np.array([c.v0 for c in self.cases]).reshape(n, nx, ny)
        ball = np.zeros((n, 6))
        loads = np.full((n, max(1, self.prog.load_slots), 2), -1, dtype=np.int32)   # unused slots: no node
        for k, c in enumerate(self.cases):
            if c.ball is not None:
                ball[k, :3], ball[k, 3:] = c.ball.center, c.ball.velocity
            for l, ij in enumerate(c.load_nodes):
                loads[k, l] = ij
        uv0 = np.zeros((n, 2, nx, ny))
        for k, c in enumerate(self.cases):
            if c.kinematics == "von_karman":
                uv0[k, 0] = c.u0
                uv0[k, 1] = c.uv0
        self.prog.reset_slots(np.array(self.slots, dtype=np.int32), w0, v0, np.ascontiguousarray(prm), ball, loads,
                              uv0)
        if self.structure.supports:   # the points held at w = 0 wherever they lie (Plate.supports)
            mask = np.array([c.plate.support_mask() for c in self.cases], dtype=np.int32).reshape(n, nx, ny)
            self.prog.set_supports(np.array(self.slots, dtype=np.int32), mask)

    def _critical_dt(self, k, case) -> float:
        """2/omega_max: the plate's operator (one Lanczos estimate per structure, scaled) plus a
        bound for the contact's stiffening."""
        plate = case.plate
        free = ~case.fixed
        mass = case.masses()

        def estimate():
            if not self._provisional:   # the operator kernel reads the cases' parameters (not dt)
                self._upload(np.array([parameters(c, 1.0) for c in self.cases]))
                self._provisional = True
            # Lanczos on M^-1/2 K M^-1/2 over the whole grid with the fixed nodes' entries kept zero
            # (the operator's spectrum on the free nodes, plus zeros): masks instead of gathers and
            # scatters, a third of the cost of an iteration at 1281 x 1281
            scale = np.where(free, 1.0 / np.sqrt(np.where(free, mass, 1.0)), 0.0)
            prog = self.prog

            def matvec(u):
                out = np.empty(plate.shape)
                prog.activate([self.slots[k]])
                prog.apply_stiffness(u.reshape(plate.shape), scale, out)
                return out.ravel()

            if int(free.sum()) > stability.REORTHOGONALISE_MAX:
                # large grids: start from the checkerboard (about half the iterations of a random start)
                start = (stability.checkerboard(plate) * np.sqrt(mass)).ravel()
            else:
                start = np.random.default_rng(0).standard_normal(plate.nx * plate.ny)
            return stability.lanczos_lambda_max(matvec, plate.nx * plate.ny, start=start * (scale > 0).ravel())

        lam = stability.plate_lambda_max(plate, estimate,
                                         node_mass=case.sphere_mass if case.element_mass == "sphere" else None)
        if case.kinematics == "von_karman":
            # the in-plane operator (axial waves, dx / sqrt(E / rho), bind on coarse grids); at rest the
            # tangent operator is block diagonal, so the larger of the two is lambda_max. Tension
            # stiffens the deformed plate by a factor of about 1 + w_x^2 + eps: the automatic step's
            # safety 0.9 covers 1 / 0.81 = 1.23, i.e. slopes up to about 0.45 (docs/theory/large_deflections.md)
            lam = max(lam, stability.inplane_lambda_max(plate))
            if case.ball is not None:
                # an impact bends the plate far beyond slopes of 0.45, at the ball and at the cracks:
                # bound the tangent for slopes up to 1 (1 + w_x^2 + eps <= 2.1). Measured on the
                # Table 1 impact, 21 x 21, 231 m/s, at 0.9 / 0.7 / 0.5 of the at-rest step: ledger
                # error 13 % / 0.25 % / 0.11 %, plastic work 280 / 194 / 188 J (docs/stability.md)
                lam *= VK_IMPACT_STIFFENING
        lam_contact = 0.0
        if case.ball is not None:
            b = case.ball
            speed = float(np.linalg.norm(b.velocity))
            reach = b.radius + case.element_radius
            n_contacts = int(math.pi * (reach / plate.dx + 1) * (reach / plate.dy + 1)) + 1
            lam_contact = stability.contact_lambda_bound(contact_constant(case), b.contact_law == "hertz", b.mass,
                                                         max(speed, 1.0), float(mass[free].min()), n_contacts)
        total = lam + lam_contact
        return float(2.0 / math.sqrt(total)) if total > 0 else math.inf

    def stiffness_operator(self, k: int, keep_state: bool = True):
        """u -> K u on the free nodes of case k, applied by the program's own linear-elastic kernel."""
        case = self.cases[k]
        free = ~case.fixed
        shape = case.plate.shape
        prog = self.prog
        buf = np.zeros(shape)
        out = np.zeros(shape)
        ones = np.ones(shape)

        def apply(u):
            slot = self.slots[k]   # read at each call: the case may have moved to slot 0
            prog.activate([slot])
            saved = prog.read("w", slot, shape) if keep_state else None
            buf[free] = u
            prog.apply_stiffness(buf, ones, out)
            if saved is not None:
                prog.apply_stiffness(saved, ones, np.zeros(shape))   # puts w back (the force pass is harmless)
            return out[free].copy()

        return apply

    # ------------------------------------------------------------------ launches
    def _activate(self, idx):
        self.prog.activate([self.slots[k] for k in idx])

    def _start(self):
        if self.started:
            return
        idx = list(range(len(self.cases)))
        self._upload_loads(idx, force=True)
        self._activate(idx)
        self.prog.start()
        self.started = True

    def _upload_loads(self, idx, targets=None, force=False):
        """Load tables of the cases idx for their steps from the current one to targets[q] (the
        current one when None); a constant table is uploaded once (t0 = -1: row 0 at every step)."""
        n_cols = self.prog.n_cols   # the point-load slots, then the pressure
        if not n_cols:
            return
        todo = []
        for q, k in enumerate(idx):
            st = self.states[k]
            if st.loads_constant:
                if force or st.loads_t0 is None:
                    todo.append((k, 0))
            else:
                tgt = st.step_count if targets is None else int(targets[q])
                if force or st.loads_t0 != (st.step_count, tgt):
                    todo.append((k, tgt - st.step_count))
        if not todo:
            return
        table = np.zeros((len(todo), MAX_CHUNK + 1, n_cols))
        t0 = np.zeros(len(todo), dtype=np.int32)
        for q, (k, n_steps) in enumerate(todo):
            st = self.states[k]
            if st.loads_constant:
                t0[q] = -1
                st.loads_t0 = (-1, -1)
                for l, ld in enumerate(st.case.loads):
                    table[q, :, l] = ld.force
                if st.case.pressure is not None:
                    table[q, :, self.prog.load_slots] = st.case.pressure.pressure
            else:
                t0[q] = st.step_count
                t = (st.step_count + np.arange(n_steps + 1)) * st.dt
                for l, ld in enumerate(st.case.loads):
                    table[q, : n_steps + 1, l] = ld.values(t)
                if st.case.pressure is not None:
                    table[q, : n_steps + 1, self.prog.load_slots] = st.case.pressure.values(t)
                st.loads_t0 = (st.step_count, st.step_count + n_steps)
        self.prog.set_loads(np.array([self.slots[k] for k, _ in todo], dtype=np.int32), table, t0)

    @contextlib.contextmanager
    def _state_kept(self, idx):
        """Diagnostics-only passes inside leave the state of the cases idx as they found it: with
        a joint law that has memory (plasticity, fracture), a second return map at the same state
        is not idempotent to round-off and the moments last applied would change, so a run would
        depend on where it was sampled, split or saved. Nested uses hold once."""
        if not self.prog.history or self._holding:
            yield
            return
        self._start()   # the start's own pass is part of the run, not of the diagnostics
        self._activate(idx)
        self.prog.hold(0)
        self._holding = True
        try:
            yield
        finally:
            self._holding = False
            self._activate(idx)
            self.prog.hold(1)

    def diagnostics(self, k: int) -> np.ndarray:
        """The diagnostics vector of case k at its current state (the state is left as it was)."""
        self._start()
        self._upload_loads([k])
        with self._state_kept([k]):
            self._activate([k])
            self.prog.diagnose(0)
            out = np.zeros((1, N_DIAG))
            self.prog.read_diag(out)
        return out[0]

    def ledger(self, k: int, d: np.ndarray, update: bool = True) -> dict:
        """The named ledger of case k from its diagnostics vector (energy_error against its reference)."""
        return {name: v[0] for name, v in self.ledger_series(k, np.asarray(d)[None, :], update).items()}

    def ledger_series(self, k: int, d: np.ndarray, update: bool = True) -> dict:
        """The named ledger of case k at consecutive samples, d[r] the diagnostics vector of sample r:
        a dict of arrays. The energy reference is the case's first sample; the error is scaled by the
        largest energy seen so far (a running maximum, carried between calls when update)."""
        st = self.states[k]
        e_kin_mod, stored, dissipated, ext, total = _energy_totals(d)
        e0 = st.e0 if st.e0 is not None else total[0]
        cand = np.maximum(abs(e0) + np.abs(ext), np.abs(e_kin_mod) + np.abs(stored) + np.abs(dissipated))
        scale = np.maximum(np.maximum(st.scale, st.floor), np.maximum.accumulate(cand))
        if update:
            st.e0, st.scale = e0, float(scale[-1])
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.where(scale > 0, (total - e0) / np.where(scale > 0, scale, 1.0), 0.0)
        out = {"kinetic_energy": d[:, L.KE] + d[:, L.BALL_KE], "elastic_energy": d[:, L.ELASTIC].copy(),
               "external_work": ext.copy(), "energy_error": err}
        case = st.case
        if case.plate.material.plastic:
            out["plastic_work"] = d[:, L.PLASTIC_WORK].copy()
            out["yielded_joints"] = d[:, L.YIELDED].copy()
        if case.plate.material.breakable:
            out["fracture_energy"] = d[:, L.FRACTURE].copy()
            out["broken_joints"] = d[:, L.BROKEN].copy()
        if case.ball is not None:
            out["plate_kinetic_energy"] = d[:, L.KE].copy()
            out["ball_kinetic_energy"] = d[:, L.BALL_KE].copy()
            out["contact_energy"] = d[:, L.CONTACT_E].copy()
            out["contact_force"] = d[:, L.CONTACT_FORCE].copy()
        if case.kinematics == "von_karman":
            out["membrane_energy"] = d[:, L.MEMBRANE].copy()
        return out

    def instability(self, k: int, step: int, what: str) -> InstabilityError:
        st = self.states[k]
        ratio = st.dt / st.critical_dt
        if ratio > 1.0:
            cause = (f"the time step dt = {st.dt:.6g} s is {ratio:.4g} x the critical step "
                     f"{st.critical_dt:.6g} s (allowed only with allow_unstable=True); use dt=None")
        else:
            cause = (f"dt = {st.dt:.6g} s is below the estimated critical step {st.critical_dt:.6g} s, so "
                     f"the likely cause is a stiffening not covered by the estimate (e.g. a contact much "
                     f"stiffer or deeper than the ball's energy allows) or a bad initial state")
        return InstabilityError(f"simulation unstable at step {step} (t = {step * st.dt:.6g} s): {what}. "
                                f"Likely cause: {cause}", step=step, time=step * st.dt)

    def _check_sample(self, k: int, step: int, vals: dict):
        """None, or the InstabilityError of a sample that is not finite or ran away."""
        st = self.states[k]
        if not all(math.isfinite(v) for v in vals.values()):
            return self.instability(k, step, "an energy became non-finite")
        if abs(vals["energy_error"]) > RUNAWAY_ERROR:
            return self.instability(k, step, f"the energy balance ran away (relative error "
                                             f"{vals['energy_error']:.3g})")
        held = vals.get("elastic_energy", 0.0) + vals.get("contact_energy", 0.0)
        # before the case's first sample has set its energy reference (a frame at the start of the
        # first run), the energy it starts with is what it holds now
        e0 = st.e0 if st.e0 is not None else abs(held) + abs(vals.get("kinetic_energy", 0.0))
        put_in = max(abs(e0) + abs(vals.get("external_work", 0.0)), st.floor)
        if held > RUNAWAY_FACTOR * put_in:
            return self.instability(k, step, f"the energy ran away (stored energy {held:.3g} J, more than "
                                             f"{RUNAWAY_FACTOR:.0e} x the initial energy + |external "
                                             f"work|, {put_in:.3g} J)")
        return None

    def _first_bad_sample(self, k: int, vals: dict):
        """Index of the first sample of the series vals that _check_sample rejects, or None."""
        st = self.states[k]
        bad = ~np.logical_and.reduce([np.isfinite(v) for v in vals.values()])
        bad |= np.abs(vals["energy_error"]) > RUNAWAY_ERROR
        zero = np.zeros_like(vals["energy_error"])
        held = vals.get("elastic_energy", zero) + vals.get("contact_energy", zero)
        put_in = np.maximum(abs(st.e0 or 0.0) + np.abs(vals.get("external_work", zero)), st.floor)
        bad |= held > RUNAWAY_FACTOR * put_in
        idx = np.flatnonzero(bad)
        return int(idx[0]) if idx.size else None

    # ------------------------------------------------------------------ the run
    def run(self, t_end, probe_nodes, samples, stop, frames, out_dirs, overwrite, snapshots_at, bar):
        """Advance every case to t_end; returns (results, errors) per case (one of the two None)."""
        from ..sim.program import REC_BALL, REC_PROBES, REC_WIDTH

        prog = self.prog
        n = len(self.cases)
        plans = []
        for k, st in enumerate(self.states):
            now = st.time
            n_total = int(math.ceil((t_end - now) / st.dt - 1e-9)) if t_end > now else 0
            m = samples if samples is not None else min(max(n_total, 1), DEFAULT_SAMPLES)
            rec = np.unique(np.rint(np.linspace(0, n_total, min(m, max(n_total, 1)) + 1)).astype(np.int64))
            frame_steps = set(np.rint(np.linspace(0, n_total, frames + 1)).astype(int)) \
                if frames > 0 and out_dirs[k] is not None else set()
            snap_steps = {}
            for ts in snapshots_at:
                if not now <= ts <= now + n_total * st.dt + 1e-12:
                    raise ValueError(f"snapshots_at: {ts!r} s is outside this run [{now!r}, {t_end!r}] s")
                snap_steps[int(round((ts - now) / st.dt))] = ts
            events = sorted(frame_steps | set(snap_steps))
            plans.append(dict(n0=st.step_count, n_total=n_total, rec=rec + st.step_count, next_rec=0,
                              frames=frame_steps, snaps=snap_steps, events=[e + st.step_count for e in events],
                              chunks=[], done=False, error=None, stopped=False, snapshots={}))
        self._start()
        wall0 = _time.perf_counter()
        writers = [self._writer(k, out_dirs[k], overwrite) if frames > 0 and out_dirs[k] is not None else None
                   for k in range(n)]
        p_nodes = np.zeros((n, MAX_PROBES, 2), dtype=np.int32)
        n_probes = np.zeros(n, dtype=np.int32)
        for k in range(n):
            for p, ij in enumerate(probe_nodes[k].values()):
                p_nodes[k, p] = ij
            n_probes[k] = len(probe_nodes[k])
        cap = prog.rec_len
        for k in range(n):
            self._events(k, plans[k], writers[k])   # frames and snapshots at the start of the run
        while True:
            active = [k for k in range(n) if not plans[k]["done"]]
            if not active:
                break
            # a launch is at most MAX_CHUNK steps (the length of a load table); with constant loads
            # a fused launch may run longer, up to about CHUNK_WORK node-updates (~0.1 s of work)
            long_chunk = MAX_CHUNK
            if self.structure.stepping == "fused":
                long_chunk = max(MAX_CHUNK, CHUNK_WORK // (self.structure.nodes * len(active)))
            targets = np.zeros(len(active), dtype=np.int32)
            rec_steps = np.zeros((len(active), cap), dtype=np.int32)
            rec_n = np.zeros(len(active), dtype=np.int32)
            for q, k in enumerate(active):
                pl, st = plans[k], self.states[k]
                cur, end = st.step_count, pl["n0"] + pl["n_total"]
                pending = pl["rec"][pl["next_rec"]:]
                tgt = min(end, cur + (long_chunk if st.loads_constant else MAX_CHUNK))
                ev = [e for e in pl["events"] if e > cur]
                if ev:
                    tgt = min(tgt, ev[0])
                if stop is not None:
                    # each launch ends at the next sample, where the stop is asked: a sample at
                    # the current step (a run's first) is a launch of its own, so a case its stop
                    # ends there (e.g. a continued run already decided) does not move on
                    later = pending[pending >= cur]
                    if later.size:
                        tgt = min(tgt, int(later[0]))
                within = pending[pending <= tgt]
                if within.size > cap:
                    tgt = int(within[cap - 1])
                    within = within[:cap]
                targets[q] = tgt
                rec_n[q] = within.size
                rec_steps[q, : within.size] = within
            self._upload_loads(active, targets)
            self._activate(active)
            prog.prepare(targets, rec_steps, rec_n, p_nodes[active], n_probes[active])
            if self.structure.stepping == "fused":
                prog.advance_fused(0)
                if prog.history and any(rec_n[q] and rec_steps[q, rec_n[q] - 1] == targets[q]
                                        for q in range(len(active))):
                    with self._state_kept(active):   # the sample at the target: a diagnostics-only pass
                        prog.advance_fused(1)
            else:
                self._advance_per_step(active, targets, rec_steps, rec_n)
            out = np.zeros((len(active), max(1, int(rec_n.max())), REC_WIDTH))   # only the samples asked
            info = np.zeros((len(active), 3), dtype=np.int32)
            prog.read_records(out, info)
            for q, k in enumerate(active):
                pl, st = plans[k], self.states[k]
                st.step_count = int(info[q, 0])
                n_rec = int(info[q, 2])
                bad = int(info[q, 1])
                if n_rec:
                    steps = rec_steps[q, :n_rec].astype(np.int64)
                    diag = out[q, :n_rec, :N_DIAG]
                    vals = self.ledger_series(k, diag, update=False)
                    if st.e0 is None:   # the energy reference: the case's first sample
                        st.e0 = float(_energy_totals(diag[:1])[4][0])
                    n_ok, err = n_rec, None
                    if bad != NO_BAD_STEP and steps[-1] > bad:   # samples after a non-finite step
                        n_ok = int(np.searchsorted(steps, bad, side="right"))
                        err = self.instability(k, bad + 1, "the deflection became non-finite")
                    r_bad = self._first_bad_sample(k, {n: v[:n_ok] for n, v in vals.items()})
                    if r_bad is not None:
                        n_ok = r_bad
                        err = self._check_sample(k, int(steps[r_bad]), {n: v[r_bad] for n, v in vals.items()})
                    chunk = dict(steps=steps, vals=vals, probes=out[q, :n_rec, REC_PROBES:REC_PROBES + n_probes[k]],
                                 ball_x=out[q, :n_rec, REC_BALL:REC_BALL + 3],
                                 ball_v=out[q, :n_rec, REC_BALL + 3:REC_BALL + 6])
                    if stop is not None:
                        ball = st.case.ball is not None
                        for r in range(n_ok):
                            state = {n: v[r] for n, v in vals.items()}
                            state.update(t=steps[r] * st.dt, step=int(steps[r]), case=st.case,
                                         ball_position=chunk["ball_x"][r].copy() if ball else None,
                                         ball_velocity=chunk["ball_v"][r].copy() if ball else None)
                            if stop(state):
                                n_ok, err = r + 1, None
                                pl["stopped"] = pl["done"] = True
                                break
                    if n_ok:
                        self.ledger_series(k, diag[:n_ok])   # carries the running energy scale on
                    pl["next_rec"] += n_ok
                    pl["chunks"].append({n: (v[:n_ok] if not isinstance(v, dict) else {m: a[:n_ok] for m, a in v.items()})
                                         for n, v in chunk.items()})
                    if err is not None:
                        pl["error"], pl["done"] = err, True
                if pl["done"]:
                    continue
                if bad != NO_BAD_STEP:
                    pl["error"], pl["done"] = self.instability(k, bad + 1, "the deflection became non-finite"), True
                    continue
                self._events(k, pl, writers[k])
                if not pl["done"] and st.step_count >= pl["n0"] + pl["n_total"]:
                    pl["done"] = True
            if bar is not None:
                bar(sum(self.states[k].step_count - plans[k]["n0"] for k in range(n)))
        wall = _time.perf_counter() - wall0
        results, errors = [], []
        for k, (pl, st) in enumerate(zip(plans, self.states)):
            if pl["error"] is not None:
                results.append(None)
                errors.append(pl["error"])
                continue
            chunks = pl["chunks"]
            names = _series_names(st.case)

            def cat(key, width):
                return np.concatenate([c[key] for c in chunks]) if chunks else np.zeros((0, width))

            series = {name: (np.concatenate([c["vals"][name] for c in chunks]) if chunks else np.zeros(0))
                      for name in names}
            probe_values = cat("probes", len(probe_nodes[k]))
            probes = {name: probe_values[:, p].copy() for p, name in enumerate(probe_nodes[k])}
            ball = st.case.ball is not None
            results.append(Result(
                t=cat("steps", 0).reshape(-1) * st.dt if chunks else np.zeros(0), probes=probes, series=series,
                ball_position=cat("ball_x", 3).copy() if ball else None,
                ball_velocity=cat("ball_v", 3).copy() if ball else None,
                snapshots=pl["snapshots"],
                info={"dt": st.dt, "critical_dt": st.critical_dt, "steps": st.step_count - pl["n0"],
                      "wall_time_s": wall, "stepping": self.structure.stepping, "arch": self.arch,
                      "stopped": pl["stopped"],
                      "out_dir": str(out_dirs[k]) if out_dirs[k] is not None else None}))
            errors.append(None)
        return results, errors

    def _events(self, k, pl, writer):
        """Frame and snapshot of case k at its current step, if the run asks for them there."""
        st = self.states[k]
        rel = st.step_count - pl["n0"]
        if rel not in pl["snaps"] and not (rel in pl["frames"] and writer is not None):
            return
        snap = self.snapshot(k)
        vals = self.ledger(k, self.diagnostics(k), update=False)
        err = self._check_sample(k, st.step_count, vals)
        if err is not None:
            pl["error"], pl["done"] = err, True
            return
        if rel in pl["snaps"]:
            pl["snapshots"][st.time] = snap
        if rel in pl["frames"] and writer is not None and (writer.n_frames == 0 or st.time > writer.plate.times[-1]):
            writer.write_frame(st.time, snap, ball_center=snap.get("ball_center"),
                               ball_radius=st.case.ball.radius if st.case.ball is not None else None)

    def _advance_per_step(self, active, targets, rec_steps, rec_n):
        """One launch per step; the cases due to record at a step record after it."""
        prog = self.prog
        cur = np.array([self.states[k].step_count for k in active])
        n_steps = int(np.max(targets - cur)) if len(active) else 0
        due = set()
        for q in range(len(active)):
            for r in range(rec_n[q]):
                due.add(int(rec_steps[q, r] - cur[q]))
        if 0 in due:
            with self._state_kept(active):
                prog.diagnose(1)
        for s in range(n_steps):
            prog.advance_one()
            if s + 1 in due:
                with self._state_kept(active):
                    prog.diagnose(1)

    # ------------------------------------------------------------------ state of one case
    def snapshot(self, k: int) -> dict:
        """Current state of case k as NumPy arrays (see Simulation.snapshot)."""
        with self._state_kept([k]):   # the state after the diagnostics pass, then as it was
            return self._snapshot(k)

    def _snapshot(self, k: int) -> dict:
        self.diagnostics(k)
        st, prog, c = self.states[k], self.prog, self.slots[k]
        p = st.case.plate
        nx, ny = p.shape
        w = prog.read("w", c, (nx, ny))
        f = prog.read("force", c, (nx, ny))
        v = prog.read("v", c, (nx, ny)) + 0.5 * st.dt * f / st.case.masses()
        tx = np.zeros((nx, ny))
        ty = np.zeros((nx, ny))
        tt = np.zeros((max(nx - 1, 1), max(ny - 1, 1)))
        prog.joint_angles(c, tx, ty, tt)
        snap = {"w": w, "v": v, "theta_x": tx}
        if st.case.kinematics == "von_karman":
            m = st.case.masses()
            snap["u"] = prog.read("ux", c, (nx, ny))
            snap["u_velocity"] = prog.read("vux", c, (nx, ny)) + 0.5 * st.dt * prog.read("fux", c, (nx, ny)) / m
            if p.is_beam:
                snap["v_inplane"] = np.zeros((nx, ny))
                snap["v_inplane_velocity"] = np.zeros((nx, ny))
            else:
                snap["v_inplane"] = prog.read("uy", c, (nx, ny))
                snap["v_inplane_velocity"] = prog.read("vuy", c, (nx, ny)) + 0.5 * st.dt * prog.read("fuy", c, (nx, ny)) / m
            # membrane force resultants per unit width [N/m] from the joint forces of the diagnostics pass
            snap.update(program_membrane_resultants(prog, c, p))
            for ax in ("x",) + (() if p.is_beam else ("y",)):
                if prog.axial_yield:   # section="resultant": the links' plastic strains and weights
                    snap[f"eps_p_{ax}"] = prog.read(f"ep{ax}", c, (nx, ny))
                if prog.axial_cuts:
                    cut = prog.read(f"cut_{ax}", c, (nx, ny)).astype(np.int64)
                    snap[f"link_weight_{ax}"] = 1.0 - 0.5 * ((cut & 1) + ((cut >> 1) & 1))
        if not p.is_beam:
            snap["theta_y"] = ty
            snap["theta_twist"] = tt
        mat = p.material
        par = prog.par.to_numpy()[c]
        if mat.plastic and prog.sections:
            # layered sections: theta_p = theta - M / k, the angle the joint's moment lags behind
            # the elastic line (small mode's M = k (theta - theta_p)); yielded: a fibre of one of
            # the joint's section points has yielded
            snap.update(_section_plastic_state(p, prog, c, tx, ty))
        elif mat.plastic:
            snap["theta_p_x"] = prog.read("thp_x", c, (nx, ny))
            yielded = prog.read("thb_x", c, (nx, ny)) > par[TH0X]
            if not p.is_beam:
                snap["theta_p_y"] = prog.read("thp_y", c, (nx, ny))
                yielded |= prog.read("thb_y", c, (nx, ny)) > par[TH0Y]
            snap["yielded"] = yielded
            if st.case.plastic_twisting:
                snap["theta_p_twist"] = prog.read("thp_t", c, (nx - 1, ny - 1)) / par[DY]   # c_p/dy, as theta_twist
                snap["yielded_twist"] = prog.read("thb_t", c, (nx - 1, ny - 1)) > par[TH0T]
        if mat.breakable:
            ix = prog.read("intact_x", c, (nx, ny)).astype(bool)
            snap["intact_x"] = ix
            if not p.is_beam:
                iy = prog.read("intact_y", c, (nx, ny)).astype(bool)
                it = prog.read("intact_t", c, (nx - 1, ny - 1)).astype(bool)
                snap["intact_y"] = iy
                snap["intact_twist"] = it
            else:
                iy = it = None
            snap["detached"] = _detached(p, st.case.fixed, ix, iy, it)
            snap["failed"] = prog.read("failed", c, (nx, ny)).astype(bool)   # element mode (all False in joint mode)
            if mat.fracture_length is not None:
                snap.update(_fracture_length_state(p, prog, c))
        if p.supports:   # the points held at w = 0 anywhere on the plate (Plate.supports; ParaView: threshold it)
            snap["supported"] = p.support_mask()
        if st.case.ball is not None:
            snap["ball_center"] = prog.ball_x.to_numpy()[c].copy()
            fc = np.zeros((nx, ny))
            prog.contact_forces(c, fc)
            snap["contact_force"] = fc
            snap["ball_velocity"] = prog.ball_v.to_numpy()[c] + 0.5 * st.dt * prog.ball_f.to_numpy()[c] / par[BALL_M]
        return snap

    def _writer(self, k, out_dir, overwrite):
        """The frame writer of case k for ``out_dir``: a later run into the same folder continues its series."""
        from ..io.export import SimulationWriter

        st = self.states[k]
        key = os.path.realpath(os.fspath(out_dir))
        if key not in st.writers:
            p = st.case.plate
            st.writers[key] = SimulationWriter(out_dir, p.x, p.y, with_ball=st.case.ball is not None,
                                               overwrite=overwrite)
        return st.writers[key]

    def restore(self, specs, states, case_states):
        """Continue from a checkpoint (taichi_dem.io.checkpoint): the cases' progress, their time
        steps, and the state of each case that had started."""
        for st, spec in zip(self.states, specs):
            st.dt, st.critical_dt = float(spec["run_dt"]), float(spec["critical_dt"])
            st.step_count = int(spec["step"])
            st.e0 = None if spec["energy_reference"] is None else float(spec["energy_reference"])
            st.scale = float(spec["energy_scale"])
            st.loads_t0 = None
        self._upload(np.array([parameters(case, st.dt) for case, st in zip(self.cases, self.states)]))
        self._provisional = False
        self.started = False
        started = [q for q, spec in enumerate(specs) if spec["started"]]
        if not started:
            return
        self._start()   # (a case that had not started starts as a fresh run would)
        nx, ny = self.structure.shape
        nodes = np.zeros((len(started), self.prog.state_width, nx, ny))
        case = np.zeros((len(started), self.prog.N_CASE_STATE))
        for r, q in enumerate(started):
            for name, ch, width in self.prog.state_channels():
                if name not in states[q]:
                    raise ValueError(f"the checkpoint lacks the field {name!r} of case {q}'s physics")
                a = np.asarray(states[q][name], dtype=float)
                if width > 1 and (a.ndim != 3 or a.shape[-1] != width):
                    raise ValueError(f"the checkpoint's field {name!r} of case {q} holds {a.shape[-1]} values per "
                                     f"node where this taichi_dem keeps {width} for its physics (written by a "
                                     f"version whose state layout for this physics differs, e.g. one whose "
                                     f"power-hardening fibres kept no yield stress); run the case again from "
                                     f"its start")
                nodes[r, ch:ch + width] = a[None] if width == 1 else np.moveaxis(a, -1, 0)
            case[r] = case_states[q]
        self.prog.load_state([self.slots[q] for q in started], nodes, case)

    def close(self):
        self.lease.release()


def _at_nodes(end0, end1, axis, combine):
    """Per node, ``combine`` of the value of its link's end-0 section point (the link stored at the
    node) and the end-1 point of the link before it along ``axis`` (0: x, 1: y); (nx, ny) arrays."""
    out = end0.copy()
    if axis == 0:
        out[1:, :] = combine(out[1:, :], end1[:-1, :])
    else:
        out[:, 1:] = combine(out[:, 1:], end1[:, :-1])
    return out


def _section_plastic_state(p, prog, c, tx, ty):
    """theta_p_x/y and yielded of the joints made by layered section points (Structure.sections)."""
    from ..sim.forces.membrane import PLASTIC_BIT

    nx, ny = p.shape
    D = p.rigidity
    out = {}
    yielded = np.zeros((nx, ny), dtype=bool)
    parts = [("x", tx, p.joint_weights_x()[:, None], np.asarray(p.tributary_y())[None, :], p.dx, 0)]
    if not p.is_beam:
        parts.append(("y", ty, p.joint_weights_y()[None, :], np.asarray(p.tributary_x())[:, None], p.dy, 1))
    for d, theta, cw, width, length, axis in parts:
        m = prog.read("mx" if d == "x" else "my", c, (nx, ny))
        k = D * width / length * np.ones((nx, ny))
        cw = np.broadcast_to(cw, (nx, ny))
        has = cw > 0
        out["theta_p_" + d] = np.where(has, theta - m / np.where(has, cw * k, 1.0), 0.0)
        flags = prog.read("hf", c, (nx, ny))[..., 2 * axis: 2 * axis + 2]
        plastic = (flags & PLASTIC_BIT) != 0
        yielded |= _at_nodes(plastic[..., 0], plastic[..., 1], axis, np.logical_or) & has
    out["yielded"] = yielded
    if prog.accum:
        # the fibres' accumulated plastic strains follow their plastic strains in ep (forces.section)
        from ..sim.forces.section import LAYERS

        ep = prog.read("ep", c, (nx, ny))
        n_pts = ep.shape[-1] // prog.fibre
        if prog.stress_resultant:   # a point's surface plastic strain (forces.stress_resultant)
            from ..sim.forces.stress_resultant import SURFACE

            pts = ep.reshape(nx, ny, n_pts, prog.fibre)[..., SURFACE]
        elif prog.von_mises:   # 4 values per fibre, a the last (forces.plane_section)
            pts = ep.reshape(nx, ny, n_pts, LAYERS, prog.fibre // LAYERS)[..., -1].max(axis=-1)
        else:
            pts = ep.reshape(nx, ny, n_pts, prog.fibre)[..., LAYERS:].max(axis=-1)   # per point q = 2 axis + end
        out["plastic_strain"] = np.max([_at_nodes(pts[..., 2 * axis], pts[..., 2 * axis + 1], axis, np.maximum)
                                        for axis in range(n_pts // 2)], axis=0)
    return out


def _fracture_length_state(p, prog, c) -> dict:
    """Material.fracture_length: the joints' surface strains over eps_d ("fracture_strain_x", a
    broken joint's as it broke) and their averages over l ("nonlocal_strain_x": a joint breaks at
    1), x and y joints, (nx, ny) arrays (0 where no joint is)."""
    nx, ny = p.shape
    ex, ey = joints_exist(p)
    out = {}
    for ax, e in (("x", ex),) + (() if p.is_beam else (("y", ey),)):
        s = prog.read(f"s{ax}", c, (nx, ny)) * e
        out[f"fracture_strain_{ax}"] = s
        out[f"nonlocal_strain_{ax}"] = nonlocal_average(s, e, p.x, p.y, p.material.fracture_length)
    return out


def _detached(p, fixed, ix, iy, it):
    """Free nodes with no intact joint that involves them (they move freely)."""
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
    return ~touch & ~fixed


def check_run_inputs(t_end, frames, out_dir, samples, stop, snapshots_at):
    t_end = require_real("t_end", t_end)
    frames = require_int("frames", frames, low=0)
    if frames > 0 and out_dir is None:
        raise ValueError(f"frames = {frames} needs out_dir (a folder for the VTU frames and the .pvd)")
    if samples is not None:
        samples = require_int("samples", samples, low=1)
    if stop is not None and not callable(stop):
        raise TypeError(f"stop must be a callable stop(state) -> bool or None, got {stop!r}")
    snaps = tuple(require_real(f"snapshots_at[{k}]", ts) for k, ts in enumerate(snapshots_at))
    return t_end, frames, samples, snaps


def probe_nodes_of(plate, probes) -> dict:
    if probes is None:
        probes = {}
    if not isinstance(probes, Mapping):
        raise TypeError(f"probes must be a dict {{name: (x, y)}}, got {probes!r}")
    if len(probes) > MAX_PROBES:
        raise ValueError(f"probes has {len(probes)} points; at most {MAX_PROBES} are recorded (use snapshots "
                         f"for whole fields)")
    return {str(name): plate.nearest_node(pt, what=f"probes[{name!r}]") for name, pt in probes.items()}


class Ensemble:
    """Many cases run together.

    cases:    a list of :class:`Case`. Cases that share a structure (grid, edge kinds, the physics
              they use, number of loads) are stepped together by one compiled program, with one
              parameter row per case; the others run in groups of their own.
    stepping: "auto", "fused" (CPU: each case runs many steps per launch, the cases spread over
              the threads) or "per_step" (one parallel launch per step over (case, row)).

    ``critical_dt`` and ``dt`` are arrays, one per case (each case keeps the step a Simulation
    would give it). ``run`` returns one :class:`Result` per case, in case order.
    """

    def __init__(self, cases: Sequence[Case], *, stepping: str = "auto"):
        if isinstance(cases, Case):
            cases = [cases]
        try:
            cases = list(cases)
        except TypeError:
            raise TypeError(f"cases must be a list of taichi_dem.Case, got {cases!r}") from None
        if not cases:
            raise ValueError("cases is empty: an Ensemble needs at least one taichi_dem.Case")
        for k, c in enumerate(cases):
            if not isinstance(c, Case):
                raise TypeError(f"cases[{k}] must be a taichi_dem.Case, got {c!r}")
        if stepping not in ("auto", "fused", "per_step"):
            raise ValueError(f"stepping = {stepping!r}; allowed: 'auto', 'fused', 'per_step'")
        self._build(cases, stepping)

    def _build(self, cases, stepping, kept=None):
        """Group the cases by structure and set up their programs. kept (a checkpoint's): the
        stepping each case ran with, used where stepping is None and this backend has it."""
        self.arch = ensure_initialized()
        self.cases = cases
        by_structure = {}
        for k, c in enumerate(cases):
            how = stepping
            if how is None:
                how = kept[k] if kept is not None and (kept[k] != "fused" or self.arch == "cpu") else "auto"
            s = structure_of(c, stepping_for(self.arch, c.plate, how))
            by_structure.setdefault(s, []).append(k)
        self._groups = []
        self._where = [None] * len(cases)     # case index -> (group, index in the group)
        try:
            for s, idx in by_structure.items():
                g = _Group([cases[k] for k in idx], s, self.arch)
                for q, k in enumerate(idx):
                    self._where[k] = (g, q)
                self._groups.append(g)
        except BaseException:
            self.close()
            raise
        self._closed = False

    def __len__(self):
        return len(self.cases)

    def _state(self, k):
        g, q = self._where[k]
        return g.states[q]

    @property
    def dt(self) -> np.ndarray:
        """Time step of each case [s]."""
        return np.array([self._state(k).dt for k in range(len(self.cases))])

    @property
    def critical_dt(self) -> np.ndarray:
        """Critical time step of each case [s]."""
        return np.array([self._state(k).critical_dt for k in range(len(self.cases))])

    @property
    def time(self) -> np.ndarray:
        """Current time of each case [s]."""
        return np.array([self._state(k).time for k in range(len(self.cases))])

    @property
    def structures(self) -> list:
        """The structures of the groups (one compiled program each)."""
        return [g.structure for g in self._groups]

    def run(self, t_end: float, probes: Optional[Mapping[str, Sequence[float]]] = None,
            samples: Optional[int] = None, stop: Optional[Callable] = None, *, frames: int = 0,
            out_dir=None, frame_cases: Optional[Sequence[int]] = None, overwrite: bool = False,
            snapshots_at: Sequence[float] = (), progress: Optional[bool] = None) -> list:
        """Advance every case from its current time to ``t_end`` [s]; one Result per case.

        probes:  {name: (x, y)}, the same points for every case (each on its own plate).
        samples: recorded intervals per case (default: every step, at most 1000 samples).
        stop:    callable stop(state) -> bool (see taichi_dem.run.stop), evaluated at every sample; a
                 case that stops is frozen there and costs nothing more.
        frames, out_dir: VTU frames of the cases ``frame_cases`` (default all), one plate.pvd /
                 ball.pvd set per case in ``out_dir/case_<k>/``.
        A case that goes unstable raises :class:`InstabilityError` naming it after the others
        finished; their Results are on the exception (``err.results``).
        """
        self._check_open()
        t_end = require_real("t_end", t_end)
        n = len(self.cases)
        for k in range(n):
            now = self._state(k).time
            if t_end < now - 1e-12 * max(1.0, abs(now)):
                raise ValueError(f"t_end = {t_end!r} s is before the current time {now!r} s of case {k}; "
                                 f"run() only moves forward (t_end >= current time)")
        t_end, frames, samples, snaps = check_run_inputs(t_end, frames, out_dir, samples, stop, snapshots_at)
        probe_nodes = [probe_nodes_of(c.plate, probes) for c in self.cases]
        if frame_cases is None:
            frame_cases = range(n)
        frame_cases = set(require_int(f"frame_cases[{q}]", k, low=0) for q, k in enumerate(frame_cases))
        if any(k >= n for k in frame_cases):
            raise ValueError(f"frame_cases {sorted(frame_cases)} must be case indices 0..{n - 1}")
        out_dirs = [os.path.join(os.fspath(out_dir), f"case_{k}") if (frames > 0 and k in frame_cases) else None
                    for k in range(n)]
        return self._run(t_end, probe_nodes, samples, stop, frames, out_dirs, overwrite, snaps, progress)

    def _run(self, t_end, probe_nodes, samples, stop, frames, out_dirs, overwrite, snaps, progress):
        n = len(self.cases)
        total = 0
        for k in range(n):
            st = self._state(k)
            total += int(math.ceil((t_end - st.time) / st.dt - 1e-9)) if t_end > st.time else 0
        t0 = min(self._state(k).time for k in range(n))
        bar = Progress(total_steps=total, t_start=t0, dt=self._state(0).dt, enabled=progress)
        results, errors = [None] * n, [None] * n
        offset = 0
        try:
            for g in self._groups:
                idx = [k for k in range(n) if self._where[k][0] is g]
                res, err = g.run(t_end, [probe_nodes[k] for k in idx], samples, stop, frames,
                                 [out_dirs[k] for k in idx], overwrite, snaps,
                                 lambda done, off=offset: bar.update(off + done))
                offset += sum(r.info["steps"] for r in res if r is not None)
                for q, k in enumerate(idx):
                    results[k], errors[k] = res[q], err[q]
        finally:
            bar.close()
        bad = [k for k in range(n) if errors[k] is not None]
        if bad:
            e = errors[bad[0]]
            more = f" ({len(bad)} unstable cases: {bad})" if len(bad) > 1 else ""
            prefix = f"case {bad[0]}: " if n > 1 else ""
            raise InstabilityError(f"{prefix}{e}{more}", step=e.step, time=e.time, case=bad[0], results=results,
                                   errors=errors)
        return results

    def snapshot(self, k: int) -> dict:
        """Current state of case k (see :meth:`Simulation.snapshot`)."""
        self._check_open()
        k = require_int("k", k, low=0)
        if k >= len(self.cases):
            raise ValueError(f"k = {k} is not a case index (0..{len(self.cases) - 1})")
        g, q = self._where[k]
        return g.snapshot(q)

    def energies(self, k: int) -> dict:
        """Energy ledger of case k at its current time."""
        self._check_open()
        g, q = self._where[k]
        return g.ledger(q, g.diagnostics(q))

    def save(self, path) -> str:
        """Write the state of every case to ``path`` (a NumPy .npz file, written whole or not at
        all), with the cases' definitions; :func:`taichi_dem.load` continues the run from it bit
        for bit (same backend and stepping). File format: :mod:`taichi_dem.io.checkpoint`. Returns
        the path."""
        return self._save(path, "Ensemble")

    def _save(self, path, kind: str, results=None, extra=None) -> str:
        """Write the checkpoint of every case to ``path``. kind: what :func:`taichi_dem.load`
        gives back ("Ensemble" or "Simulation"); results: the cases' :class:`Result` so far (kept
        with the state, without their snapshots; None: none); extra: JSON-able facts of the
        caller's (a sweep's). Returns the path."""
        path = checkpoint.checked_path(path)
        self._check_open()
        cases = []
        for k, case in enumerate(self.cases):   # everything refused before anything is written
            cases.append(checkpoint.CaseRecord(*checkpoint.case_spec(case, k)))
        for k, c in enumerate(cases):
            g, q = self._where[k]
            st = g.states[q]
            c.spec.update(step=st.step_count, run_dt=st.dt, critical_dt=st.critical_dt, started=g.started,
                          energy_reference=st.e0, energy_scale=st.scale)
            if g.started:
                nodes, cstate = g.prog.save_state([g.slots[q]], g.structure.shape)
                for name, ch, width in g.prog.state_channels():
                    a = nodes[0, ch:ch + width]
                    c.state[name] = a[0] if width == 1 else np.moveaxis(a, 0, -1)
                c.case_state = cstate[0]
            if results is not None:
                c.result = results[k]
        steppings = [self._where[k][0].structure.stepping for k in range(len(self.cases))]
        return checkpoint.write(path, checkpoint.Record(kind, steppings, precision(), current_arch(), cases, extra))

    def _check_open(self):
        if getattr(self, "_closed", False):
            raise RuntimeError("this Ensemble is closed")

    def close(self):
        """Give the cases' slots back (the compiled programs stay for later cases)."""
        for g in getattr(self, "_groups", []):
            g.close()
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def restored(record, stepping, cls=None):
    """The Ensemble (of class ``cls``, default :class:`Ensemble`) of a checkpoint's
    :class:`~taichi_dem.io.checkpoint.Record`, each case where it was saved. stepping: None keeps
    the one each case ran with where this backend has it (else "auto"), or "auto", "fused",
    "per_step"."""
    cases = [c.case() for c in record.cases]
    ens = Ensemble.__new__(cls or Ensemble)
    ens._build(cases, stepping, kept=record.stepping)
    try:
        for g in ens._groups:
            idx = [k for k in range(len(cases)) if ens._where[k][0] is g]
            g.restore([record.cases[k].spec for k in idx], [record.cases[k].state for k in idx],
                      [record.cases[k].case_state for k in idx])
    except BaseException:
        ens.close()
        raise
    return ens
