"""The compiled program of one :class:`~taichi_dem.structure.Structure`: state fields with a
leading case axis, per-case parameters, and the kernels, compiled once per process.

A Program holds ``capacity`` case slots. Simulations and Ensembles of the same structure lease
slots of one Program (:func:`lease`) and upload their parameters and initial state into them;
nothing is compiled or reloaded for them once the structure has run in the process. Every kernel
works on the *active* slots (``act[0:n_act]``), set with :meth:`Program.prepare`.

Two ways of stepping, fixed by the structure (``stepping``):

- "fused" (CPU, small and medium grids): one launch runs each active case through all the steps
  of a chunk, serially, recording the samples inside the launch; the cases are spread over the
  CPU threads (one per 512-iteration block of the top-level loop).
- "per_step" (large grids, GPUs): one launch per step, parallel over (case, row).

State a scene does not use is never allocated and its code is never compiled (``ti.static``).
"""
import math
import weakref

import numpy as np
import taichi as ti

from .stages.bending import BendingJoints
from .stages.contact import BallContact
from .stages.geometry import Geometry
from .stages.membrane import MembraneJoints
from .stages.ledger import (CUMULATIVE, DIAGNOSE, N_DIAG, NO_BAD_STEP, OPERATOR, START, STEP)
from .stages.shear import EquivalentShear
from .stages.twisting import TwistingJoints
from .section import LAYERS
from .structure import BALL_M, DT, DY, MAX_CHUNK, MAX_PROBES, N_PARAMS, TH0T, TH0X, TH0Y

BLOCK = 512           # Taichi's CPU backend hands a top-level loop to threads in blocks of 512
# columns of a recorded sample: the diagnostics vector, the ball's centre and (synchronous)
# velocity, then the probes' deflections
REC_BALL = N_DIAG
REC_PROBES = N_DIAG + 6
REC_WIDTH = REC_PROBES + MAX_PROBES
REC_BUDGET = 4_000_000   # entries of the sample buffer (capacity x samples x REC_WIDTH)


@ti.data_oriented
class Program(Geometry, BendingJoints, TwistingJoints, MembraneJoints, BallContact, EquivalentShear):
    """Fields and kernels of one structure, for ``capacity`` cases."""

    def __init__(self, structure, capacity: int):
        S = self.structure = structure
        self.capacity = int(capacity)
        self.nx, self.ny = S.shape
        self.beam = S.beam
        self.e_x0, self.e_x1, self.e_y0, self.e_y1 = S.edges
        self.cx0, self.cx1, self.cy0, self.cy1 = (S.edge_weight(k) for k in range(4))
        self.plastic, self.breakable = S.plastic, S.breakable
        self.sections = S.sections   # von Karman with plasticity or fracture: layered section points
        self.plastic_joints = S.plastic and not S.sections   # small mode's moment-angle joints
        self.plastic_twist = S.plastic_twist   # twist cells follow the moment law (twisting="plastic")
        self.poisson = S.poisson
        self.with_ball = S.ball
        self.n_loads = S.n_loads
        self.von_karman = S.von_karman
        self.held = tuple(bool(h) for h in S.held)
        self.pressure = S.pressure
        self.n_cols = S.n_loads + int(S.pressure)   # columns of the load table: point loads, pressure
        self.fused = S.stepping == "fused"
        self.rec_len = int(np.clip(REC_BUDGET // (self.capacity * REC_WIDTH), 16, 1024))
        self._free = list(range(self.capacity))
        self._holder = {}     # slot -> the (live) slot list of the Lease that holds it
        self._active = None
        self._allocate()
        self._compile_options()

    # ------------------------------------------------------------------ compile options
    KERNELS = ("_swap_slots", "_set_active", "reset_slots", "set_loads", "prepare", "read_records", "read_diag",
               "start", "advance_fused", "advance_fused_slot0", "advance_one", "diagnose", "apply_stiffness",
               "contact_forces", "joint_angles")

    def _compile_options(self):
        """Taichi's control-flow optimisation (cfg_optimization: store-to-load forwarding and
        dead-store elimination on the kernel's whole CFG) takes most of the compile time of the
        large kernels of plasticity, fracture, the ball and von Karman mode, superlinearly in the
        kernel's size; LLVM does the same work afterwards. Without it the Table 1 impact compiles
        cold in 19 s instead of 59 s, a 7 x 7 impact ensemble in 21 s instead of 64 s, the von
        Karman impact in 86 s instead of 207 s, and the steps run as fast (scenarios/
        compile_options.py measures it). Switching off all of Taichi's own optimisations
        (advanced_optimization) compiles the 21 x 21 impact faster still but makes LLVM take
        more than ten minutes on small grids (loops it then unrolls), so it is not used. The
        elastic plates keep Taichi's defaults. Switched per kernel launch, every backend."""
        S = self.structure
        heavy = S.plastic or S.breakable or S.ball or S.von_karman
        self._options = {"cfg_optimization": False} if heavy else {}
        if not self._options:
            return
        for name in self.KERNELS:
            setattr(self, name, self._with_options(getattr(self, name)))

    def _with_options(self, kernel):
        options = self._options

        def launch(*args):
            cfg = ti.lang.impl.current_cfg()
            saved = [(k, getattr(cfg, k)) for k in options]
            for k, v in options.items():
                setattr(cfg, k, v)
            try:
                return kernel(*args)
            finally:
                for k, v in saved:
                    setattr(cfg, k, v)

        launch.__name__ = getattr(kernel, "__name__", "kernel")
        launch.__doc__ = getattr(kernel, "__doc__", None)
        return launch

    # ------------------------------------------------------------------ fields
    def _allocate(self):
        C, nx, ny = self.capacity, self.nx, self.ny
        fb = ti.FieldsBuilder()
        # the i32 fields live in a tree of their own: on Taichi's SPIR-V backends (Vulkan, Metal,
        # OpenGL) fields of mixed i32/f64 trees can alias each other (taichi#8803)
        fbi = ti.FieldsBuilder()
        real = ti.lang.impl.get_runtime().default_fp  # f64 (td.init default) or f32 if asked

        blocks = {}

        def case_block(dtype):
            key = dtype == ti.i32
            if key not in blocks:
                blocks[key] = (fbi if key else fb).dense(ti.i, C)
            return blocks[key]

        def node_field(dtype=real):
            f = ti.field(dtype)
            case_block(dtype).dense(ti.jk, (nx, ny)).place(f)
            return f

        def case_field(dtype, *shape):
            f = ti.field(dtype)
            (fbi if dtype == ti.i32 else fb).dense(ti.axes(*range(1 + len(shape))), (C,) + shape).place(f)
            return f

        self.w = node_field()        # deflection w_ij [m] at t_n
        self.v = node_field()        # velocity [m/s] at t_{n-1/2} (leapfrog)
        self.force = node_field()    # total nodal force [N] written by the diagnostics/operator passes
        self.mx = node_field()       # x-bending joint moment, weight included [N m]
        if not self.beam:
            self.my = node_field()   # y-bending joint moment [N m]
            self.mt = ti.field(real)  # twist cell generalised force T = dU/dc [N]
            case_block(real).dense(ti.jk, (nx - 1, ny - 1)).place(self.mt)
        if self.plastic_joints:
            self.thp_x = node_field()  # plastic angle of the x joint [rad]
            self.thb_x = node_field()  # furthest backbone angle reached, x joint [rad]
            if not self.beam:
                self.thp_y = node_field()
                self.thb_y = node_field()
        if self.plastic_twist:
            self.thp_t = ti.field(real)   # plastic cross difference c_p of the twist cell [m]
            self.thb_t = ti.field(real)   # furthest backbone cross difference reached [m]
            for f in (self.thp_t, self.thb_t):
                case_block(real).dense(ti.jk, (nx - 1, ny - 1)).place(f)
        if self.breakable:
            self.intact_x = node_field(ti.i32)  # 1 while the x joint carries moment
            if not self.beam:
                self.intact_y = node_field(ti.i32)
                self.intact_t = ti.field(ti.i32)
                case_block(ti.i32).dense(ti.jk, (nx - 1, ny - 1)).place(self.intact_t)
            self.failed = node_field(ti.i32)  # element mode: the node has failed, all its joints break
        if self.with_ball:
            self.fc = node_field()                       # contact force on the node [N] (z)
            self.ball_x = ti.Vector.field(3, real)       # ball centre [m]
            self.ball_v = ti.Vector.field(3, real)       # ball velocity [m/s] at t_{n-1/2}
            self.ball_f = ti.Vector.field(3, real)       # contact force on the ball [N]
            fb.dense(ti.i, C).place(self.ball_x, self.ball_v, self.ball_f)
        if self.von_karman:
            self.ux = node_field()    # in-plane displacement u [m] at t_n
            self.vux = node_field()   # its velocity [m/s] at t_{n-1/2}
            self.fux = node_field()   # in-plane force [N] (diagnostics)
            self.nax = node_field()   # axial force of the x joint (i, j)-(i+1, j) [N]
            self.qax = node_field()   # ... times its slope (w[i+1,j] - w[i,j]) / dx [N]
            if not self.beam:
                self.uy = node_field()    # in-plane displacement v [m]
                self.vuy = node_field()
                self.fuy = node_field()
                self.nay = node_field()   # axial force of the y joint (i, j)-(i, j+1) [N]
                self.qay = node_field()
                self.tsh, self.pwx, self.pwy = ti.field(real), ti.field(real), ti.field(real)
                # shear cell: T = G h dx dy gamma [N m], T w_x, T w_y
                case_block(real).dense(ti.jk, (nx - 1, ny - 1)).place(self.tsh, self.pwx, self.pwy)
        if self.sections:
            # per link (stored at its first node) and end: [N, M, eps, kappa] of the last update,
            # flags (stages.membrane BROKEN_BIT, PLASTIC_BIT), the fibres' plastic strains
            def link_field(dtype, k):
                f = ti.field(dtype)
                case_block(dtype).dense(ti.jkl, (nx, ny, k)).place(f)
                return f

            nd = 1 if self.beam else 2
            self.hs = link_field(real, 8 * nd)      # point q = 2 direction + end: [N, M, eps, kappa] at 4 q
            self.hf = link_field(ti.i32, 2 * nd)    # flags of point q
            self._section_fields = [self.hs, self.hf]
            if self.plastic:
                self.ep = link_field(real, 2 * nd * LAYERS)   # plastic strains of point q's fibres at LAYERS q
                self._section_fields.append(self.ep)
            if self.with_ball:
                self.fcu = node_field()   # in-plane contact force components on the node [N]
                if not self.beam:
                    self.fcv = node_field()
        elif self.von_karman and self.with_ball:
            self.fcu = node_field()
            if not self.beam:
                self.fcv = node_field()
        if self.n_cols:
            self.load_values = case_field(real, MAX_CHUNK + 1, self.n_cols)   # F_l (and p) at steps t0 + k
            self.load_t0 = case_field(ti.i32)                                  # step of row 0; -1: constant
        if self.n_loads:
            self.load_i = case_field(ti.i32, self.n_loads)                     # node of each load
            self.load_j = case_field(ti.i32, self.n_loads)
        self.par = case_field(real, N_PARAMS)            # the parameter table (structure.parameters)
        self.diag = case_field(ti.f64, N_DIAG)           # energies and counters (stages.ledger)
        self.rec = case_field(ti.f64, self.rec_len, REC_WIDTH)   # samples recorded in a launch
        self.rec_step = case_field(ti.i32, self.rec_len)  # the steps to record at, ascending
        self.rec_n = case_field(ti.i32)                   # how many of them
        self.rec_i = case_field(ti.i32)                   # how many recorded so far in this launch
        self.probe_i = case_field(ti.i32, MAX_PROBES)
        self.probe_j = case_field(ti.i32, MAX_PROBES)
        self.n_probes = case_field(ti.i32)
        self.step_n = case_field(ti.i32)                  # steps done by the case
        self.target = case_field(ti.i32)                  # step the case advances to in this launch
        self.part = case_field(ti.i32)                    # 1: takes part in the current pass
        self.bad_step = case_field(ti.i32)                # first step with a non-finite deflection
        self.act = ti.field(ti.i32)                       # the active slots
        fbi.dense(ti.i, C).place(self.act)
        self.n_act = ti.field(ti.i32)
        fbi.place(self.n_act)
        self._tree = fb.finalize()
        self._itree = fbi.finalize()
        # the state of a case: what moves with it when it changes slot (not the per-launch scratch)
        names = ("w", "v", "force", "mx", "my", "mt", "thp_x", "thb_x", "thp_y", "thb_y", "thp_t", "thb_t",
                 "intact_x", "intact_y", "intact_t", "failed", "fc", "ball_x", "ball_v", "ball_f", "load_values",
                 "load_i", "load_j", "load_t0", "par", "diag", "step_n", "bad_step", "ux", "vux", "uy", "vuy",
                 "hs", "hf", "ep", "fcu", "fcv", "tsh")
        self._case_state = [getattr(self, n) for n in names if hasattr(self, n)]
        # template arguments of the joint law; a scene without the physics passes w, never read
        for name in ("thp_x", "thb_x", "intact_x", "thp_y", "thb_y", "intact_y"):
            setattr(self, "_" + name, getattr(self, name, self.w))

    def destroy(self):
        for name in ("_tree", "_itree"):
            if getattr(self, name, None) is not None:
                getattr(self, name).destroy()
                setattr(self, name, None)

    # ------------------------------------------------------------------ slots
    def take(self, n: int) -> list:
        slots, self._free = self._free[:n], self._free[n:]
        for s in slots:
            self._holder[s] = slots
        return slots

    def give_back(self, slots) -> None:
        for s in slots:
            self._holder.pop(s, None)
        self._free = sorted(set(self._free) | set(slots))
        self._active = None

    def move_to_slot0(self, slot: int) -> None:
        """Move the case in ``slot`` to slot 0, whose case (if any) takes ``slot``: the state is
        swapped on the device and both holders' slot lists are updated in place. advance_fused_slot0
        then runs it, 1.5x faster at 21 x 21 than the kernel with a runtime slot."""
        if slot == 0:
            return
        mine = self._holder[slot]
        other = self._holder.get(0)
        self._swap_slots(0, slot)
        i_mine = mine.index(slot)
        i_other = other.index(0) if other is not None else None   # (other may be mine)
        mine[i_mine] = 0
        self._holder[0] = mine
        if other is not None:
            other[i_other] = slot
            self._holder[slot] = other
        else:
            self._holder.pop(slot)
            self._free = sorted((set(self._free) - {0}) | {slot})
        self._active = None

    @property
    def free(self) -> int:
        return len(self._free)

    def activate(self, slots) -> None:
        """Make ``slots`` the active cases of the following launches (uploaded only on a change)."""
        key = tuple(int(s) for s in slots)
        if key != self._active:
            arr = np.zeros(self.capacity, dtype=np.int32)
            arr[: len(key)] = key
            self._set_active(arr, len(key))
            self._active = key

    # ------------------------------------------------------------------ set-up kernels
    @ti.func
    def _swap(self, f: ti.template(), a, b, I):
        x = f[a, I]
        f[a, I] = f[b, I]
        f[b, I] = x

    @ti.kernel
    def _swap_slots(self, a: ti.i32, b: ti.i32):
        """Exchange the state of the cases in slots a and b (two loops: the node and cell fields by
        rows, the rest serially)."""
        for i in range(self.nx):
            for f in ti.static(self._case_state):
                if ti.static(f.shape[1:] == (self.nx, self.ny)):
                    for j in range(self.ny):
                        self._swap(f, a, b, ti.Vector([i, j]))
                elif ti.static(f.shape[1:] == (self.nx - 1, self.ny - 1)):
                    if i < self.nx - 1:
                        for j in range(self.ny - 1):
                            self._swap(f, a, b, ti.Vector([i, j]))
        for _ in range(1):
            for f in ti.static(self._case_state):
                if ti.static(len(f.shape) == 1):
                    x = f[a]
                    f[a] = f[b]
                    f[b] = x
                elif ti.static(f.shape[1:] != (self.nx, self.ny) and f.shape[1:] != (self.nx - 1, self.ny - 1)):
                    for I in ti.grouped(ti.ndrange(*f.shape[1:])):
                        self._swap(f, a, b, I)

    @ti.kernel
    def _set_active(self, slots: ti.types.ndarray(), n: ti.i32):
        for q in range(self.capacity):
            self.act[q] = slots[q]
        self.n_act[None] = n

    @ti.kernel
    def reset_slots(self, slots: ti.types.ndarray(), w0: ti.types.ndarray(), v0: ti.types.ndarray(),
                    prm: ti.types.ndarray(), ball: ti.types.ndarray(), loads: ti.types.ndarray(),
                    uv0: ti.types.ndarray()):
        """Fresh state of the cases ``slots[q]``: w0, v0 [m, m/s] (nx, ny), parameters, ball centre
        and velocity (6,), load nodes (n_loads, 2), in-plane displacements uv0[q, 0 or 1] (von Karman;
        at rest)."""
        for q, i, j in ti.ndrange(slots.shape[0], self.nx, self.ny):
            c = slots[q]
            self.w[c, i, j] = w0[q, i, j]
            self.v[c, i, j] = v0[q, i, j]
            if ti.static(self.von_karman):
                self.ux[c, i, j] = uv0[q, 0, i, j]
                self.vux[c, i, j] = 0.0
                self.fux[c, i, j] = 0.0
                if ti.static(not self.beam):
                    self.uy[c, i, j] = uv0[q, 1, i, j]
                    self.vuy[c, i, j] = 0.0
                    self.fuy[c, i, j] = 0.0
            self.force[c, i, j] = 0.0
            self.mx[c, i, j] = 0.0
            if ti.static(not self.beam):
                self.my[c, i, j] = 0.0
                if i < self.nx - 1 and j < self.ny - 1:
                    self.mt[c, i, j] = 0.0
                    if ti.static(self.breakable):
                        self.intact_t[c, i, j] = 1
                    if ti.static(self.plastic_twist):
                        self.thp_t[c, i, j] = 0.0
                        self.thb_t[c, i, j] = prm[q, TH0T]
            if ti.static(self.plastic_joints):
                self.thp_x[c, i, j] = 0.0
                self.thb_x[c, i, j] = prm[q, TH0X]
                if ti.static(not self.beam):
                    self.thp_y[c, i, j] = 0.0
                    self.thb_y[c, i, j] = prm[q, TH0Y]
            if ti.static(self.breakable):
                self.intact_x[c, i, j] = 1
                if ti.static(not self.beam):
                    self.intact_y[c, i, j] = 1
                self.failed[c, i, j] = 0
            if ti.static(self.with_ball):
                self.fc[c, i, j] = 0.0
                if ti.static(self.von_karman):
                    self.fcu[c, i, j] = 0.0
                    if ti.static(not self.beam):
                        self.fcv[c, i, j] = 0.0
            if ti.static(self.von_karman and not self.beam):
                if i < self.nx - 1 and j < self.ny - 1:
                    self.tsh[c, i, j] = 0.0
            if ti.static(self.sections):
                for f in ti.static(self._section_fields):
                    for k in range(f.shape[3]):
                        f[c, i, j, k] = 0
        for q in range(slots.shape[0]):
            c = slots[q]
            for k in ti.static(range(N_PARAMS)):
                self.par[c, k] = prm[q, k]
            for k in ti.static(range(N_DIAG)):
                self.diag[c, k] = 0.0
            if ti.static(self.with_ball):
                self.ball_x[c] = ti.Vector([ball[q, 0], ball[q, 1], ball[q, 2]])
                self.ball_v[c] = ti.Vector([ball[q, 3], ball[q, 4], ball[q, 5]])
                self.ball_f[c] = ti.Vector([0.0, 0.0, 0.0])
            for l in ti.static(range(self.n_loads)):
                self.load_i[c, l] = loads[q, l, 0]
                self.load_j[c, l] = loads[q, l, 1]
            self.bad_step[c] = NO_BAD_STEP
            self.step_n[c] = 0
            self.rec_n[c] = 0
            self.rec_i[c] = 0
            self.n_probes[c] = 0

    @ti.kernel
    def set_loads(self, slots: ti.types.ndarray(), table: ti.types.ndarray(), t0: ti.types.ndarray()):
        """Load table of the cases slots[q]: table[q, k, l] = F_l at step t0[q] + k [N] (the last
        column the pressure [Pa] when the structure has one)."""
        for q, k in ti.ndrange(slots.shape[0], MAX_CHUNK + 1):
            c = slots[q]
            for l in ti.static(range(self.n_cols)):
                self.load_values[c, k, l] = table[q, k, l]
            if k == 0:
                self.load_t0[c] = t0[q]

    @ti.kernel
    def prepare(self, target: ti.types.ndarray(), rec_steps: ti.types.ndarray(), rec_n: ti.types.ndarray(),
                probes: ti.types.ndarray(), n_probes: ti.types.ndarray()):
        """For the active case q: advance to step target[q], record at rec_steps[q, :rec_n[q]] and
        the deflections at the nodes probes[q, :n_probes[q]]."""
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                self.target[c] = target[q]
                self.rec_n[c] = rec_n[q]
                self.rec_i[c] = 0
                for r in range(rec_n[q]):
                    self.rec_step[c, r] = rec_steps[q, r]
                self.n_probes[c] = n_probes[q]
                for p in range(n_probes[q]):
                    self.probe_i[c, p] = probes[q, p, 0]
                    self.probe_j[c, p] = probes[q, p, 1]

    @ti.kernel
    def read_records(self, out: ti.types.ndarray(), info: ti.types.ndarray()):
        """Samples of the last launch of the active case q into out[q, :rec_i]; info[q] =
        (steps done, first non-finite step, samples recorded)."""
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                for r in range(self.rec_i[c]):
                    for k in range(REC_WIDTH):
                        out[q, r, k] = self.rec[c, r, k]
                info[q, 0] = self.step_n[c]
                info[q, 1] = self.bad_step[c]
                info[q, 2] = self.rec_i[c]

    @ti.kernel
    def read_diag(self, out: ti.types.ndarray()):
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                for k in range(N_DIAG):
                    out[q, k] = self.diag[c, k]

    # ------------------------------------------------------------------ helpers of the drivers
    @ti.func
    def _params(self, c):
        return ti.Vector([self.par[c, k] for k in ti.static(range(N_PARAMS))])

    @ti.func
    def _due(self, c):
        """1 when the case is at a step it must record."""
        d = 0
        r = self.rec_i[c]
        if r < self.rec_n[c]:
            if self.rec_step[c, r] == self.step_n[c]:
                d = 1
        return d

    @ti.func
    def _record(self, c, prm):
        """The diagnostics, ball state and probes of case c into its next sample."""
        r = self.rec_i[c]
        for k in ti.static(range(N_DIAG)):
            self.rec[c, r, k] = self.diag[c, k]
        if ti.static(self.with_ball):
            xb = self.ball_x[c]
            vb = self.ball_v[c] + 0.5 * prm[DT] * self.ball_f[c] / prm[BALL_M]
            for k in ti.static(range(3)):
                self.rec[c, r, REC_BALL + k] = xb[k]
                self.rec[c, r, REC_BALL + 3 + k] = vb[k]
        for p in range(self.n_probes[c]):
            self.rec[c, r, REC_PROBES + p] = self.w[c, self.probe_i[c, p], self.probe_j[c, p]]
        self.rec_i[c] = r + 1

    @ti.func
    def _load_row(self, c):
        """Row of case c's load table at its current step (a constant table, t0 < 0: row 0)."""
        k = 0
        if ti.static(self.n_cols > 0):
            if self.load_t0[c] >= 0:
                k = self.step_n[c] - self.load_t0[c]
        return k

    @ti.func
    def _reset_diag(self, c):
        for k in ti.static(range(N_DIAG)):
            if ti.static(k not in CUMULATIVE):
                self.diag[c, k] = 0.0

    # ------------------------------------------------------------------ one case, serially (fused)
    @ti.func
    def _case_moments(self, c, prm, record: ti.template(), linear: ti.template(), inner: ti.template()):
        if ti.static(self.breakable and not linear):
            for i in range(self.nx):
                self._mark_failed_row(c, prm, i)
        for i in range(self.nx):
            self._bending_row(c, prm, i, record, linear, inner)
        if ti.static(record and self.breakable):
            for i in range(self.nx):
                self._count_broken_row(c, i)
        if ti.static(not self.beam):
            for i in range(self.nx - 1):
                self._twisting_row(c, prm, i, record, linear)

    @ti.func
    def _case_sections(self, c, prm, record: ti.template(), mode: ti.template()):
        """The links' section points and the bending joints they make (Structure.sections)."""
        if ti.static(self.breakable):
            for i in range(self.nx):
                self._mark_failed_sections_row(c, prm, i)
        for i in range(self.nx):
            self._section_row(c, prm, i, record, mode)
        for i in range(self.nx):
            self._section_joints_row(c, prm, i, record)
        if ti.static(record and self.breakable):
            for i in range(self.nx):
                self._count_broken_row(c, i)
        if ti.static(not self.beam):
            for i in range(self.nx - 1):
                self._twisting_row(c, prm, i, record, False)

    @ti.func
    def _case_stages(self, c, prm, mode: ti.template()):
        """All stages of case c in ``mode``; returns 1 if a new deflection is not finite."""
        rec = ti.static(mode == DIAGNOSE)
        lin = ti.static(mode == OPERATOR)
        # the time step and the diagnostics of an elastic plate take the edge-free inner loops
        inner = ti.static((mode == STEP or mode == DIAGNOSE) and not (self.plastic or self.breakable))
        if ti.static(rec):
            self._reset_diag(c)
        if ti.static(self.sections and not lin):
            self._case_sections(c, prm, rec, mode)
        else:
            self._case_moments(c, prm, rec, lin, inner)
        if ti.static(self.von_karman and not lin):
            for i in range(self.nx):
                self._membrane_row(c, prm, i, rec)
        if ti.static(self.with_ball and not lin):
            self._ball_contact(c, prm, mode)
        k = self._load_row(c)
        bad = 0
        for i in range(self.nx):
            bad |= self._shear_row(c, prm, i, mode, k)
        return bad

    # ------------------------------------------------------------------ all active cases, in parallel
    @ti.func
    def _parallel_stages(self, mode: ti.template()):
        """All stages of the active cases with part[c] == 1, parallel over (case, row)."""
        rec = ti.static(mode == DIAGNOSE)
        lin = ti.static(mode == OPERATOR)
        # the time step and the diagnostics of an elastic plate take the edge-free inner loops
        inner = ti.static((mode == STEP or mode == DIAGNOSE) and not (self.plastic or self.breakable))
        if ti.static(rec):
            for q in range(self.capacity):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._reset_diag(c)
        if ti.static(self.breakable and not lin):
            for q, i in ti.ndrange(self.capacity, self.nx):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    if ti.static(self.sections):
                        self._mark_failed_sections_row(c, self._params(c), i)
                    else:
                        self._mark_failed_row(c, self._params(c), i)
        if ti.static(self.sections and not lin):
            for q, i in ti.ndrange(self.capacity, self.nx):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._section_row(c, self._params(c), i, rec, mode)
            for q, i in ti.ndrange(self.capacity, self.nx):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._section_joints_row(c, self._params(c), i, rec)
        else:
            for q, i in ti.ndrange(self.capacity, self.nx):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._bending_row(c, self._params(c), i, rec, lin, inner)
        if ti.static(rec and self.breakable):
            for q, i in ti.ndrange(self.capacity, self.nx):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._count_broken_row(c, i)
        if ti.static(not self.beam):
            for q, i in ti.ndrange(self.capacity, self.nx - 1):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._twisting_row(c, self._params(c), i, rec, lin)
        if ti.static(self.von_karman and not lin):
            for q, i in ti.ndrange(self.capacity, self.nx):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._membrane_row(c, self._params(c), i, rec)
        if ti.static(self.with_ball and not lin):
            for q in range(self.capacity):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._ball_contact(c, self._params(c), mode)
        for q, i in ti.ndrange(self.capacity, self.nx):
            c = self._slot(q)
            if c >= 0 and self.part[c] == 1:
                k = self._load_row(c)
                bad = self._shear_row(c, self._params(c), i, mode, k)
                if bad != 0:
                    # a plain min-store, not ti.atomic_min: every writer of one launch stores the
                    # same value, and an i32 atomic next to the f64 atomic add above cuts this
                    # loop short on Vulkan (Taichi 1.7.4 + Mesa lavapipe; test_gpu_parity)
                    self.bad_step[c] = ti.min(self.bad_step[c], self.step_n[c])

    @ti.func
    def _parallel_moments(self, linear: ti.template()):
        for q, i in ti.ndrange(self.capacity, self.nx):
            c = self._slot(q)
            if c >= 0:
                self._bending_row(c, self._params(c), i, False, linear, False)
        if ti.static(not self.beam):
            for q, i in ti.ndrange(self.capacity, self.nx - 1):
                c = self._slot(q)
                if c >= 0:
                    self._twisting_row(c, self._params(c), i, False, linear)

    @ti.func
    def _slot(self, q):
        """The slot of the q-th active case, -1 past the last one. (Parallel loops run over the
        capacity, a compile-time bound: a runtime bound makes the SPIR-V backends launch a large
        default grid, 50 ms a loop on Mesa's lavapipe.)"""
        c = -1
        if q < self.n_act[None]:
            c = self.act[q]
        return c

    @ti.func
    def _all_take_part(self):
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                self.part[c] = 1

    # ------------------------------------------------------------------ kernels
    @ti.kernel
    def start(self):
        """Half kick v_{-1/2} = v_0 - dt/2 a_0 that starts the leapfrog, for the active cases."""
        if ti.static(self.fused):
            for qq in range(self.n_act[None] * BLOCK):
                if qq % BLOCK == 0:
                    c = self.act[qq // BLOCK]
                    prm = self._params(c)
                    if ti.static(self.breakable):
                        # the elastic moments of the initial state first: a joint that breaks right
                        # away releases the energy it holds (_bending_joint reads the moment last applied)
                        self._case_moments(c, prm, False, True, False)
                    self._case_stages(c, prm, START)
        else:
            self._all_take_part()
            if ti.static(self.breakable):
                self._parallel_moments(True)
            self._parallel_stages(START)

    @ti.kernel
    def advance_fused(self):
        """Each active case advances to its target step, recording on the way (fused stepping)."""
        for qq in range(self.n_act[None] * BLOCK):
            if qq % BLOCK == 0:
                self._advance_case(self.act[qq // BLOCK])

    @ti.kernel
    def advance_fused_slot0(self):
        """advance_fused for the case in slot 0 alone (a Simulation on its own). With the slot a
        compile-time constant every field address is known up to (i, j), so LLVM can tell the
        fields apart and vectorises the row loops: 1.6x the step rate of advance_fused at 21 x 21
        (370 against 230 M node-updates/s on the 2-core VM)."""
        for _ in range(1):
            self._advance_case(0)

    @ti.func
    def _advance_case(self, c):
        prm = self._params(c)
        while True:
            if self._due(c) == 1:
                self._case_stages(c, prm, DIAGNOSE)
                self._record(c, prm)
            if self.step_n[c] >= self.target[c] or self.bad_step[c] != NO_BAD_STEP:
                break
            if self._case_stages(c, prm, STEP) != 0:
                self.bad_step[c] = self.step_n[c]
            self.step_n[c] += 1

    @ti.kernel
    def advance_one(self):
        """One step of every active case that has not reached its target (per-step stepping)."""
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                self.part[c] = int(self.step_n[c] < self.target[c])
        self._parallel_stages(STEP)
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0 and self.part[c] == 1:
                self.step_n[c] += 1

    @ti.kernel
    def diagnose(self, due_only: ti.i32):
        """The diagnostics of the active cases at their current state (the state is not advanced);
        with due_only, only of the cases at a step they record, and those record it."""
        if ti.static(self.fused):
            for qq in range(self.n_act[None] * BLOCK):
                if qq % BLOCK == 0:
                    c = self.act[qq // BLOCK]
                    due = self._due(c)
                    if due_only == 0 or due == 1:
                        prm = self._params(c)
                        self._case_stages(c, prm, DIAGNOSE)
                        if due == 1:
                            self._record(c, prm)
        else:
            for q in range(self.capacity):
                c = self._slot(q)
                if c >= 0:
                    self.part[c] = int(due_only == 0 or self._due(c) == 1)
            self._parallel_stages(DIAGNOSE)
            for q in range(self.capacity):
                c = self._slot(q)
                if c >= 0 and self._due(c) == 1:
                    self._record(c, self._params(c))

    @ti.kernel
    def apply_stiffness(self, u: ti.types.ndarray(), s: ti.types.ndarray(), out: ti.types.ndarray()):
        """out = s K (s u) (s a diagonal scaling, e.g. M^-1/2 masked to the free nodes) for the
        first active case; w is overwritten with s u; no loads. Copies run by rows."""
        c0 = self.act[0]
        for i in range(self.nx):
            for j in range(self.ny):
                self.w[c0, i, j] = s[i, j] * u[i, j]
        if ti.static(self.fused):
            for _ in range(1):
                c = self.act[0]
                self._case_stages(c, self._params(c), OPERATOR)
        else:
            self._all_take_part()
            self._parallel_stages(OPERATOR)
        for i in range(self.nx):
            for j in range(self.ny):
                out[i, j] = -s[i, j] * self.force[c0, i, j]

    @ti.kernel
    def contact_forces(self, c: ti.i32, out: ti.types.ndarray()):
        """Contact force [N] (z) of the ball on each node of case c at its current state, by the
        contact law of the step (a failed element with failed_elements="vanish" carries none)."""
        for i, j in ti.ndrange(self.nx, self.ny):
            out[i, j] = 0.0
            if ti.static(self.with_ball):
                hit, f, n, e = self._contact_at(c, self._params(c), self.ball_x[c], i, j)
                if hit == 1:
                    out[i, j] = -f * n[2]

    @ti.kernel
    def joint_angles(self, c: ti.i32, tx: ti.types.ndarray(), ty: ti.types.ndarray(), tt: ti.types.ndarray()):
        """Bending angles per node and twist angle c/dy per cell of case c, for output."""
        for i, j in ti.ndrange(self.nx, self.ny):
            prm = self._params(c)
            tx[i, j] = self._theta_x(c, prm, i, j)
            if ti.static(not self.beam):
                ty[i, j] = self._theta_y(c, prm, i, j)
        if ti.static(not self.beam):
            for i, j in ti.ndrange(self.nx - 1, self.ny - 1):
                tt[i, j] = self._twist(c, i, j) / self.par[c, DY]


# ---------------------------------------------------------------------- the process-wide cache
_POOL: dict = {}
_RUNTIME = {"prog": None}
BUILT = {"programs": 0}      # how many Programs this process has built (each one a compile or reload)
SMALL_GRID_NODES = 200_000   # capacity of a first Program: up to 8 cases, within this many nodes


def _pool():
    prog = ti.lang.impl.get_runtime().prog
    if _RUNTIME["prog"] is not prog:   # Taichi was (re-)initialised: earlier programs are gone
        _POOL.clear()
        _RUNTIME["prog"] = prog
    return _POOL


class Lease:
    """Slots of one Program held by a Simulation or Ensemble; released on close or collection."""

    def __init__(self, program: Program, slots: list):
        self.program = program
        self.slots = slots      # live: Program.move_to_slot0 updates it in place
        self._finalizer = weakref.finalize(self, program.give_back, slots)

    def release(self):
        self._finalizer()


def lease(structure, n: int) -> Lease:
    """n slots of a Program of ``structure``; builds one (compile or cache reload) only when no
    Program of the structure has n free slots."""
    pool = _pool().setdefault(structure, [])
    for prog in pool:
        if prog.free >= n:
            return Lease(prog, prog.take(n))
    default = max(1, min(8, 2 ** int(math.log2(max(1, SMALL_GRID_NODES // structure.nodes)))))
    largest = max((p.capacity for p in pool), default=0)
    capacity = max(2 ** math.ceil(math.log2(n)), default, min(2 * largest, default))
    prog = Program(structure, capacity)
    BUILT["programs"] += 1
    pool.append(prog)
    return Lease(prog, prog.take(n))
