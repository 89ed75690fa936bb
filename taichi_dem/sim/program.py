"""The compiled program of one :class:`~taichi_dem.model.structure.Physics`: state fields with a
leading case axis and a box of nodes, per-case parameters, and the kernels, compiled once per
process (and served from Taichi's kernel cache to the next).

The grid, its edges, the number of point loads and every parameter are run-time data of a case's
parameter row, so one Program runs every grid that fits its box (``box``: the node fields are
capacity x NXB x NYB, a grid of nx x ny uses the corner [0:nx, 0:ny]) with any edges, and any
number of cases up to its ``capacity``. Simulations and Ensembles of the same physics lease slots of
one Program (:func:`lease`) and upload their parameters and initial state into them; nothing is
compiled or reloaded for them once the physics has run in the process with a box that holds their
grid. Every kernel works on the *active* slots (``act[0:n_act]``), set with :meth:`Program.activate`.

Two ways of stepping, fixed by the physics (``stepping``):

- "fused" (CPU, small and medium grids): one launch runs each active case through all the steps
  of a chunk, serially, recording the samples inside the launch; the cases are spread over the
  CPU threads (one per 512-iteration block of the top-level loop).
- "per_step" (large grids, GPUs): one launch per step, parallel over (case, row of the box).

A step is the ordered list of force terms of ``sim.terms``: both drivers loop over the terms the
physics selects (``Program._passes``), and the fields are those the terms declare
(``sim.terms.fields_of``), allocated, reset and checkpointed from their declarations. State a scene
does not use is never allocated and its code is never compiled (``ti.static``).
"""
import math
import weakref

import numpy as np
import taichi as ti

from .forces.bending import BendingJoints
from .forces.contact import BallContact
from .forces.fracture_length import BLOCK as NL_BLOCK, FractureLength
from .geometry import Geometry
from .forces.membrane import MembraneJoints
from .forces.plane_section import RANGE as PLANE_RANGE, fibre_values as plane_fibre_values
from .forces.plate_points import HS as PLATE_HS, PlatePoints
from .ledger import (CUMULATIVE, DIAGNOSE, EXT_WORK, MOMENTS, N_DIAG, NO_BAD_STEP, OPERATOR, STEP)
from .field import I32
from .terms import CASE, fields_of, terms_of
from .forces.shear import EquivalentShear
from .forces.stress_resultant import POINT_VALUES
from .forces.twisting import TwistingJoints
from .forces.section import HARDENING, LAYERS, RANGE, fibre_values
from ..model.structure import BALL_M, COLUMN, DT, DY, MAX_CHUNK, MAX_PROBES, N_PARAMS, NX, NY

BLOCK = 512           # Taichi's CPU backend hands a top-level loop to threads in blocks of 512
# columns of a recorded sample: the diagnostics vector, the ball's centre and (synchronous)
# velocity, then the probes' deflections
REC_BALL = N_DIAG
REC_PROBES = N_DIAG + 6
REC_WIDTH = REC_PROBES + MAX_PROBES
REC_BUDGET = 4_000_000   # entries of the sample buffer (capacity x samples x REC_WIDTH)

# The state of a case (what a checkpoint holds and a run continues from) is the fields its terms
# declare as state (sim.field.Field.state), in their order (sim.terms.fields_of). Of those, what a
# diagnostics-only pass does not change: the motion and the nodal forces it outputs.
MOTION = ("w", "v", "ux", "vux", "uy", "vuy")
OUTPUTS = ("force", "fux", "fuy")


@ti.data_oriented
class Program(Geometry, BendingJoints, FractureLength, TwistingJoints, MembraneJoints, PlatePoints, BallContact,
              EquivalentShear):
    """Fields and kernels of one structure, for ``capacity`` cases."""

    def __init__(self, physics, box, capacity: int):
        S = self.physics = physics
        self.capacity = int(capacity)
        # the box of the node fields: every grid up to box[0] x box[1] nodes runs on this program
        self.box = (int(box[0]), 1 if physics.beam else int(box[1]))
        self.NXB, self.NYB = self.box
        self.beam = S.beam
        self.plastic, self.breakable = S.plastic, S.breakable
        self.sections = S.sections   # von Karman with plasticity or fracture: layered section points
        self.plastic_joints = S.plastic_joints   # small mode's moment-angle joints
        # von Karman, section="resultant": axial links that yield in N (their plastic strains) and
        # are cut an end at a time by the broken joints there (their cut ends)
        self.resultant = S.resultant
        self.axial_yield = S.axial_yield
        self.axial_cuts = S.axial_cuts
        self.plastic_twist = S.plastic_twist   # twist cells follow the moment law (twisting="plastic")
        self.softening = S.softening   # bending joints soften before they break (a softening hinge)
        self.fracture_length = S.fracture_length   # joints break on their strains averaged over l
        self.poisson = S.poisson
        # von Karman links and cells that sum their forces on the nodes in their own row's pass
        # (the elastic joints and the resultant links; not the section points, not Poisson's cells)
        self.gathered = S.gathered
        # the fibres' law (forces.section): hardening code 0 none, 1 linear, 2 power; a rate law;
        # values per fibre (its plastic strain, and its accumulated plastic strain if it hardens)
        self.hard = HARDENING[S.hardening]
        self.rate = int(S.rate)
        self.plastic_fracture = S.plastic_fracture   # section points break on a fibre's accumulated plastic strain
        self.von_mises = S.von_mises   # a plate's section points with von Mises fibres (forces.plate_points)
        self.stress_resultant = S.stress_resultant   # section points on one (N, M) surface (forces.stress_resultant)
        if self.stress_resultant:   # each point keeps its plastic strain, curvature and their measures
            self.accum, self.fibre = 1, POINT_VALUES
        elif self.von_mises:   # each fibre keeps its three plastic strains and its accumulated plastic strain
            self.accum, self.fibre = 1, LAYERS * plane_fibre_values(S.hardening)
        else:
            self.accum = int(fibre_values(S.hardening, S.plastic_fracture) >= 2)   # fibres keep it
            self.fibre = LAYERS * fibre_values(S.hardening, S.plastic_fracture)
        self.with_ball = S.ball
        self.masked = S.supports   # points held at w = 0 wherever they lie (Plate.supports): a per-point mask
        self.load_slots = S.load_slots   # point loads per case at most (their number is run-time data)
        self.von_karman = S.von_karman
        self.pressure = S.pressure
        self.n_cols = S.load_slots + int(S.pressure)   # columns of the load table: point loads, pressure
        self.fused = S.stepping == "fused"
        # the inner loops of the bending joints, twist cells and node update take the record flag
        # at run time (one compiled copy) instead of a copy per value: where the two copies, compiled
        # apart with fast math, were found to round differently (the elastic von Karman plate, von
        # Mises plates), so that a fused step's result depended on whether it recorded and a run
        # split by a checkpoint was not the run straight through (test_stepping_paths)
        self.record_at_run_time = S.von_karman and (S.poisson or not (S.plastic or S.breakable))
        self.rec_len = int(np.clip(REC_BUDGET // (self.capacity * REC_WIDTH), 16, 1024))
        self._free = list(range(self.capacity))
        self._active = None
        # a joint law with memory (plasticity, fracture): a pass that only computes the
        # diagnostics would commit a second return map at the same state (not idempotent to
        # round-off) and the moments it last applied; such passes run between hold and restore
        self.history = bool(S.plastic or S.breakable)
        # the passes of a step, the diagnostics, the linear operator and the start's elastic moments:
        # (term, its ti.func) in the order of a step (sim.terms), what both drivers loop over
        # (as what ti.static takes: its ti.func, over the case, recording only, the node update, rows left out)
        self._passes = {mode: [(getattr(self, t.func), t.over == CASE, t.recording, t.updates_nodes, t.less)
                               for t in terms_of(S, mode)] for mode in (STEP, DIAGNOSE, OPERATOR, MOMENTS)}
        self._allocate()
        self._state_channels()
        self._compile_options()

    # ------------------------------------------------------------------ compile options
    KERNELS = ("_set_active", "reset_slots", "set_supports", "set_loads", "prepare", "read_records", "read_diag", "_move_state", "hold",
               "_elastic_moments", "_kick", "advance_fused", "advance_one", "diagnose_per_step", "apply_stiffness",
               "contact_forces", "joint_angles")
    HOT = ("advance_fused", "advance_one", "diagnose_per_step", "apply_stiffness")

    def _compile_options(self):
        """Taichi's control-flow optimisation (cfg_optimization: store-to-load forwarding and
        dead-store elimination on the kernel's whole CFG) takes most of the compile time of the
        stepping kernels, superlinearly in the kernel's size, and LLVM does the same work
        afterwards: it is switched off for every kernel of the program (scenarios/compile_options.py
        measures the compile time and the step rate both ways). Switching off all of Taichi's own
        optimisations (advanced_optimization) compiles faster still but made LLVM take more than
        ten minutes on small grids, so it is not used. Switched per kernel launch, every backend."""
        self._options = {"cfg_optimization": False}
        for name in self.KERNELS:
            options = dict(self._options)
            if name not in self.HOT:
                options["opt_level"] = 0
            setattr(self, name, self._with_options(getattr(self, name), options))

    def _with_options(self, kernel, options):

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
        C, nx, ny = self.capacity, self.NXB, self.NYB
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

        def link_field(dtype, k):
            f = ti.field(dtype)
            case_block(dtype).dense(ti.jkl, (nx, ny, k)).place(f)
            return f

        # the per-node state of the terms (sim.terms; each declared in its force module): node
        # fields, and link fields of several values per node; a fresh case starts from their resets
        self._fields = fields_of(self.physics)
        for spec in self._fields:
            dtype = ti.i32 if spec.dtype == I32 else real
            setattr(self, spec.name, node_field(dtype) if spec.width == 1 else link_field(dtype, spec.width))
        # (field, parameter column or -1, value) of a fresh case, the fields set otherwise left out
        self._resets = [(getattr(self, f.name), COLUMN[f.reset] if isinstance(f.reset, str) else -1,
                         0 if isinstance(f.reset, str) else f.reset) for f in self._fields if f.reset is not None]
        if self.with_ball:
            self.ball_x = ti.Vector.field(3, real)       # ball centre [m]
            self.ball_v = ti.Vector.field(3, real)       # ball velocity [m/s] at t_{n-1/2}
            self.ball_f = ti.Vector.field(3, real)       # contact force on the ball [N]
            fb.dense(ti.i, C).place(self.ball_x, self.ball_v, self.ball_f)
        if self.axial_cuts:
            self.row_cut = case_field(ti.i32, nx)   # 1 where a bending joint of row i has broken
        if self.fracture_length:   # (forces.fracture_length) each block's largest strain, x and y joints,
            nb = -(-ny // NL_BLOCK)   # and of the blocks within the reach; the inverse sums of the weights along y
            self.nl_bmax = case_field(real, 2, nx, nb)
            self.nl_dmax = case_field(real, 2, nx, nb)
            self.nl_norm = case_field(real, ny, 2)
            self.nl_rowmax = case_field(real, nx, 2)   # each row's largest strain (the check before the blocks')
        if self.n_cols:
            self.load_values = case_field(real, MAX_CHUNK + 1, self.n_cols)   # F_l (and p) at steps t0 + k
            self.load_t0 = case_field(ti.i32)                                  # step of row 0; -1: constant
        if self.load_slots:
            self.load_i = case_field(ti.i32, self.load_slots)                  # node of each load
            self.load_j = case_field(ti.i32, self.load_slots)
        self.par = case_field(real, N_PARAMS)            # the parameter table (structure.parameters)
        self.diag = case_field(ti.f64, N_DIAG)           # energies and counters (sim.ledger)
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
        # a copy of what a diagnostics-only pass may change (hold / restore): the joint law's
        # memory, the moments last applied, the ledger's sums; not the motion, not the outputs
        self._shadows = []
        if self.history:
            for name, f in self._state_fields():
                if name in MOTION + OUTPUTS:
                    continue
                if len(f.shape) == 4:
                    g = ti.field(f.dtype)
                    case_block(f.dtype).dense(ti.jkl, (nx, ny, f.shape[3])).place(g)
                else:
                    g = node_field(f.dtype)
                self._shadows.append((f, g))
            self._diag_kept = case_field(ti.f64, N_DIAG)
        self._tree = fb.finalize()
        self._itree = fbi.finalize()
        # template arguments of the joint law; a scene without the physics passes w, never read
        for name in ("thp_x", "thb_x", "intact_x", "thp_y", "thb_y", "intact_y", "epx", "epy", "cut_x", "cut_y"):
            setattr(self, "_" + name, getattr(self, name, self.w))

    def destroy(self):
        for name in ("_tree", "_itree"):
            if getattr(self, name, None) is not None:
                getattr(self, name).destroy()
                setattr(self, name, None)

    def read(self, name: str, c: int, shape) -> np.ndarray:
        """Field ``name`` of the case in slot c, cut from the box to ``shape`` (the grid's (nx, ny)
        for node fields, (nx - 1, ny - 1) for cell fields; a link field keeps its last axis)."""
        f = getattr(self, name)
        if len(f.shape) == 4:
            # one case's values only: the whole field of a von Mises program (256 values per node
            # for every slot) is too large for one Vulkan dispatch of to_numpy
            out = np.zeros((int(shape[0]), int(shape[1]), f.shape[3]),
                           dtype=np.int32 if f.dtype == ti.i32 else np.float64)
            self._read_link(f, int(c), out)
            return out
        a = f.to_numpy()[c]
        return np.ascontiguousarray(a[tuple(slice(0, int(n)) for n in shape)])

    @ti.kernel
    def _read_link(self, f: ti.template(), c: ti.i32, out: ti.types.ndarray()):
        for i, j, k in ti.ndrange(out.shape[0], out.shape[1], out.shape[2]):
            out[i, j, k] = f[c, i, j, k]

    # ------------------------------------------------------------------ slots
    def take(self, n: int) -> list:
        slots, self._free = self._free[:n], self._free[n:]
        return slots

    def give_back(self, slots) -> None:
        self._free = sorted(set(self._free) | set(slots))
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
        and velocity (6,), load nodes (load_slots, 2), in-plane displacements uv0[q, 0 or 1] (von
        Karman; at rest). The whole box of each slot is reset; outside the grid it stays at rest."""
        resets = ti.static(self._resets)
        for q, i, j in ti.ndrange(slots.shape[0], self.NXB, self.NYB):
            c = slots[q]
            inside = i < w0.shape[1] and j < w0.shape[2]
            w_ = 0.0
            v_ = 0.0
            u_ = ti.Vector([0.0, 0.0])
            if inside:
                w_ = w0[q, i, j]
                v_ = v0[q, i, j]
                if ti.static(self.von_karman):
                    u_ = ti.Vector([uv0[q, 0, i, j], uv0[q, 1, i, j]])
            self.w[c, i, j] = w_
            self.v[c, i, j] = v_
            if ti.static(self.von_karman):
                self.ux[c, i, j] = u_[0]
                if ti.static(not self.beam):
                    self.uy[c, i, j] = u_[1]
            # every other field of the terms (sim.terms), in static loops of at most 32 (Taichi
            # warns of a longer unrolled loop's compile time: the same code either way)
            for part in ti.static(range(0, len(resets), 32)):
                for m in ti.static(range(part, min(part + 32, len(resets)))):
                    f = ti.static(resets[m][0])
                    column = ti.static(resets[m][1])
                    value = ti.static(resets[m][2])
                    if ti.static(column >= 0):   # a parameter column: the case's own value
                        f[c, i, j] = prm[q, column]
                    elif ti.static(len(f.shape) == 3):
                        f[c, i, j] = value
                    else:
                        for k in range(f.shape[3]):
                            f[c, i, j, k] = value
            if ti.static(self.axial_cuts):
                if j == 0:
                    self.row_cut[c, i] = 0   # no joint of the row broken yet
        for q in range(slots.shape[0]):
            c = slots[q]
            for k in range(N_PARAMS):
                self.par[c, k] = prm[q, k]
            for k in range(N_DIAG):
                self.diag[c, k] = 0.0
            if ti.static(self.with_ball):
                self.ball_x[c] = ti.Vector([ball[q, 0], ball[q, 1], ball[q, 2]])
                self.ball_v[c] = ti.Vector([ball[q, 3], ball[q, 4], ball[q, 5]])
                self.ball_f[c] = ti.Vector([0.0, 0.0, 0.0])
            for l in ti.static(range(self.load_slots)):
                self.load_i[c, l] = loads[q, l, 0]
                self.load_j[c, l] = loads[q, l, 1]
            self.bad_step[c] = NO_BAD_STEP
            self.step_n[c] = 0
            self.rec_n[c] = 0
            self.rec_i[c] = 0
            self.n_probes[c] = 0

    @ti.kernel
    def set_supports(self, slots: ti.types.ndarray(), mask: ti.types.ndarray()):
        """The supported points of the cases ``slots[q]``: mask[q] (nx, ny), 1 at a point held at
        w = 0 (Plate.supports); 0 in the box outside the grid."""
        for q, i, j in ti.ndrange(slots.shape[0], self.NXB, self.NYB):
            m = 0
            if i < mask.shape[1] and j < mask.shape[2]:
                m = mask[q, i, j]
            self.support[slots[q], i, j] = m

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

    # ------------------------------------------------------------------ the state of a case
    def _state_fields(self) -> list:
        """(name, field) of the state fields of this physics (its terms' fields declared as state)."""
        return [(f.name, getattr(self, f.name)) for f in self._fields if f.state]

    def _state_channels(self):
        """Channels of the packed state (a checkpoint): (field name, field, first channel, values
        per node); the case-level part follows N_CASE_STATE."""
        self._all_state, ch = [], 0
        for name, f in self._state_fields():
            width = f.shape[3] if len(f.shape) == 4 else 1
            self._all_state.append((name, f, ch, width))
            ch += width
        self.state_width = ch

    N_CASE_STATE = N_DIAG + 11   # diag, ball centre, velocity, force, the step count, the first bad step

    @ti.kernel
    def _move_state(self, slots: ti.types.ndarray(), nodes: ti.types.ndarray(), case: ti.types.ndarray(),
                    save: ti.i32):
        """save 1: the state of the cases slots[q] into nodes[q, channel, i, j] (f64; i32 flags
        exactly) and case[q, :]; save 0: back. Over the grid nodes.shape[2:] only."""
        chans = ti.static(self._all_state)
        for q, i, j in ti.ndrange(slots.shape[0], nodes.shape[2], nodes.shape[3]):
            c = slots[q]
            if ti.static(self.axial_cuts):
                if save == 0 and j == 0:
                    self.row_cut[c, i] = 1   # (not saved: every row's links test their ends again)
            for m in ti.static(range(len(chans))):
                f = ti.static(chans[m][1])
                o = ti.static(chans[m][2])
                width = ti.static(chans[m][3])
                if ti.static(len(f.shape) == 3):
                    if save == 1:
                        nodes[q, o, i, j] = ti.cast(f[c, i, j], ti.f64)
                    else:
                        f[c, i, j] = ti.cast(nodes[q, o, i, j], f.dtype)
                else:
                    for l in range(width):   # (a loop, not unrolled: a section field has up to 100 values)
                        if save == 1:
                            nodes[q, o + l, i, j] = ti.cast(f[c, i, j, l], ti.f64)
                        else:
                            f[c, i, j, l] = ti.cast(nodes[q, o + l, i, j], f.dtype)
        for q in range(slots.shape[0]):
            c = slots[q]
            for k in range(N_DIAG):
                if save == 1:
                    case[q, k] = self.diag[c, k]
                else:
                    self.diag[c, k] = case[q, k]
            if ti.static(self.with_ball):
                for k in ti.static(range(3)):
                    if save == 1:
                        case[q, N_DIAG + k] = ti.cast(self.ball_x[c][k], ti.f64)
                        case[q, N_DIAG + 3 + k] = ti.cast(self.ball_v[c][k], ti.f64)
                        case[q, N_DIAG + 6 + k] = ti.cast(self.ball_f[c][k], ti.f64)
                    else:
                        self.ball_x[c][k] = case[q, N_DIAG + k]
                        self.ball_v[c][k] = case[q, N_DIAG + 3 + k]
                        self.ball_f[c][k] = case[q, N_DIAG + 6 + k]
            if save == 1:
                case[q, N_DIAG + 9] = ti.cast(self.step_n[c], ti.f64)
                case[q, N_DIAG + 10] = ti.cast(self.bad_step[c], ti.f64)
            else:
                self.step_n[c] = ti.cast(case[q, N_DIAG + 9], ti.i32)
                self.bad_step[c] = ti.cast(case[q, N_DIAG + 10], ti.i32)

    def save_state(self, slots, shape):
        """The state of the cases in ``slots`` (one grid ``shape``): (nodes (n, channels, nx, ny),
        case (n, N_CASE_STATE)) as float64 arrays; channel names in ``state_channels()``."""
        nodes = np.zeros((len(slots), self.state_width, int(shape[0]), int(shape[1])))
        case = np.zeros((len(slots), self.N_CASE_STATE))
        self._move_state(np.asarray(slots, dtype=np.int32), nodes, case, 1)
        return nodes, case

    def load_state(self, slots, nodes, case):
        """Write states taken by :meth:`save_state` back into the cases in ``slots``."""
        self._move_state(np.asarray(slots, dtype=np.int32), np.ascontiguousarray(nodes, dtype=np.float64),
                         np.ascontiguousarray(case, dtype=np.float64), 0)

    def state_channels(self) -> list:
        """(field name, first channel, values per node) of the packed state."""
        return [(name, ch, width) for name, _, ch, width in self._all_state]

    @ti.kernel
    def hold(self, back: ti.i32):
        """back 0: keep a copy of what a diagnostics-only pass may change, for the active cases
        (the joint law's memory, the moments last applied, the ledger); back 1: put it back.
        Only with a joint law that has memory (Program.history)."""
        for q, i in ti.ndrange(self.capacity, self.NXB):   # the rows of each active case's grid
            c = self._row_case(q, i, 0, False)
            if c >= 0:
                for j in range(ti.cast(self.par[c, NY], ti.i32)):
                    for m in ti.static(range(len(self._shadows))):
                        f = ti.static(self._shadows[m][0])
                        g = ti.static(self._shadows[m][1])
                        if ti.static(len(f.shape) == 3):
                            if back == 0:
                                g[c, i, j] = f[c, i, j]
                            else:
                                f[c, i, j] = g[c, i, j]
                        else:
                            for l in range(f.shape[3]):
                                if back == 0:
                                    g[c, i, j, l] = f[c, i, j, l]
                                else:
                                    f[c, i, j, l] = g[c, i, j, l]
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                for k in range(N_DIAG):
                    if back == 0:
                        self._diag_kept[c, k] = self.diag[c, k]
                    else:
                        self.diag[c, k] = self._diag_kept[c, k]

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
    def _record_state(self, c):
        """Case c's next sample, first part, before the pass that records (and may advance): the
        probes' deflections, the ball's centre and leapfrog velocity, the external work, all at
        t_n."""
        r = self.rec_i[c]
        if ti.static(self.with_ball):
            for k in ti.static(range(3)):
                self.rec[c, r, REC_BALL + k] = self.ball_x[c][k]
                self.rec[c, r, REC_BALL + 3 + k] = self.ball_v[c][k]
        for p in range(self.n_probes[c]):
            self.rec[c, r, REC_PROBES + p] = self.w[c, self.probe_i[c, p], self.probe_j[c, p]]
        self.rec[c, r, EXT_WORK] = self.diag[c, EXT_WORK]   # the pass adds the work of the step after t_n

    @ti.func
    def _record_diag(self, c, prm: ti.template()):
        """The sample's second part, after the pass: the diagnostics of the state at t_n and the
        ball's synchronous velocity v_{n-1/2} + dt/2 F_n / m (the pass computed F_n)."""
        r = self.rec_i[c]
        for k in ti.static(range(N_DIAG)):
            if ti.static(k != EXT_WORK):
                self.rec[c, r, k] = self.diag[c, k]
        if ti.static(self.with_ball):
            for k in ti.static(range(3)):
                self.rec[c, r, REC_BALL + 3 + k] += 0.5 * prm[DT] * self.ball_f[c][k] / prm[BALL_M]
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
    def _case_stages(self, c, prm: ti.template(), mode: ti.template(), rec, adv):
        """The terms of a pass of ``mode`` (sim.terms: STEP, OPERATOR or MOMENTS, compile time) for
        case c, serially, each over its rows before the next; in STEP mode with the run-time flags
        rec (the diagnostics of the state at t_n into the ledger) and adv (the leapfrog update to
        t_n+1): the time step, the diagnostics and both at once are the same compiled code (the
        start too: Program.start). Returns 1 if a new deflection is not finite."""
        passes = ti.static(self._passes[mode])
        bad = 0
        for m in ti.static(range(len(passes))):
            run = ti.static(passes[m][0])
            if ti.static(passes[m][1]):   # over the case
                run(c, prm, 0, mode, rec, adv)
            elif ti.static(passes[m][3]):   # the node update
                for i in range(self._nx(prm)):
                    bad |= run(c, prm, i, mode, rec, adv)
            elif ti.static(passes[m][2]):   # only in a pass that records
                if rec:
                    for i in range(self._nx(prm) - passes[m][4]):
                        run(c, prm, i, mode, rec, adv)
            else:
                for i in range(self._nx(prm) - passes[m][4]):
                    run(c, prm, i, mode, rec, adv)
        return bad

    # ------------------------------------------------------------------ all active cases, in parallel
    @ti.func
    def _parallel_stages(self, mode: ti.template()):
        """The terms of a pass of ``mode`` (sim.terms) for the active cases with part[c] == 1, one
        parallel loop over (case, row) per term. The loops run over the box's rows; a row past a
        case's grid does nothing. ``mode``: STEP, DIAGNOSE (the STEP terms with rec and without
        adv), OPERATOR or MOMENTS."""
        rec = ti.static(int(mode == DIAGNOSE))
        adv = ti.static(int(mode == STEP))
        passes = ti.static(self._passes[mode])
        if ti.static(rec):
            for q in range(self.capacity):
                c = self._slot(q)
                if c >= 0 and self.part[c] == 1:
                    self._reset_diag(c)
        for m in ti.static(range(len(passes))):
            run = ti.static(passes[m][0])
            if ti.static(passes[m][1]):   # over the case
                for q in range(self.capacity):
                    c = self._slot(q)
                    if c >= 0 and self.part[c] == 1:
                        prm = self._params(c)
                        run(c, prm, 0, mode, rec, adv)
            elif ti.static(rec or not passes[m][2]):
                for q, i in ti.ndrange(self.capacity, self.NXB):
                    c = self._row_case(q, i, passes[m][4], True)
                    if c >= 0:
                        prm = self._params(c)
                        if ti.static(passes[m][3]):   # the node update
                            bad = run(c, prm, i, mode, rec, adv)
                            if bad != 0:
                                # a plain min-store, not ti.atomic_min: every writer of one launch
                                # stores the same value, and an i32 atomic next to the f64 atomic
                                # add above cuts this loop short on Vulkan (Taichi 1.7.4 + Mesa
                                # lavapipe; test_gpu_parity)
                                self.bad_step[c] = ti.min(self.bad_step[c], self.step_n[c])
                        else:
                            run(c, prm, i, mode, rec, adv)

    @ti.func
    def _row_case(self, q, i, less, parts: ti.template()):
        """The slot of the q-th active case if row i < nx - less of its grid exists (and, with
        parts, the case takes part in the pass), else -1."""
        c = self._slot(q)
        if c >= 0:
            if i >= ti.cast(self.par[c, NX], ti.i32) - less:
                c = -1
            elif ti.static(parts):
                if self.part[c] != 1:
                    c = -1
        return c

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
    def start(self) -> None:
        """Half kick v_{-1/2} = v_0 - dt/2 F_0 / m that starts the leapfrog, for the active cases:
        the diagnostics pass of the state at t_0 (the step's own compiled stages; it commits the
        joint law at t_0 as the first step's pass would) computes F_0 into the force fields, then
        a small kernel kicks. (A start kernel with its own copy of the stages cost 1.5-3.8 s of
        compile, 0.6-1.7 s of loading from the cache.)"""
        if self.breakable:
            self._elastic_moments()
        self.diagnose(0)
        self._kick()

    @ti.kernel
    def _elastic_moments(self):
        """The elastic moments of the initial state into mx, my, mt: a joint that breaks right
        away releases the energy it holds (_bending_joint reads the moment last applied)."""
        if ti.static(self.fused):
            for qq in range(self.n_act[None] * BLOCK):
                if qq % BLOCK == 0:
                    c = self.act[qq // BLOCK]
                    prm = self._params(c)
                    self._case_stages(c, prm, MOMENTS, 0, 0)
        else:
            self._all_take_part()
            self._parallel_stages(MOMENTS)

    @ti.kernel
    def _kick(self):
        """v -= dt/2 F / m for the nodes (w, and u, v in von Karman mode) and the ball of the active
        cases, F the forces of the last diagnostics pass (the same expression as the step's)."""
        for q, i in ti.ndrange(self.capacity, self.NXB):
            c = self._row_case(q, i, 0, False)
            if c >= 0:
                prm = self._params(c)
                dt = prm[DT]
                a = self._a(prm, i)
                for j in range(ti.cast(self.par[c, NY], ti.i32)):
                    m = self._node_mass(prm, a, self._b(prm, j))
                    self.v[c, i, j] -= 0.5 * (self.force[c, i, j] * (dt / m))
                    if ti.static(self.von_karman):
                        self.vux[c, i, j] -= 0.5 * (self.fux[c, i, j] * (dt / m))
                        if ti.static(not self.beam):
                            self.vuy[c, i, j] -= 0.5 * (self.fuy[c, i, j] * (dt / m))
        if ti.static(self.with_ball):
            for q in range(self.capacity):
                c = self._slot(q)
                if c >= 0:
                    self.ball_v[c] -= 0.5 * (self.par[c, DT] * self.ball_f[c] / self.par[c, BALL_M])

    @ti.kernel
    def advance_fused(self, task: ti.i32):
        """Each active case advances to its target step, recording on the way (fused stepping).
        task: 0 advance; 1 the diagnostics of the cases at a step they record, which record it;
        2 the diagnostics of every active case (recording where due). The state is not advanced
        with 1 or 2: the fused stepping's diagnostics are this kernel, one compiled copy of the
        stages (a second copy for the diagnostics made it compile 2x slower)."""
        for qq in range(self.n_act[None] * BLOCK):
            if qq % BLOCK == 0:
                self._advance_case(self.act[qq // BLOCK], task)

    @ti.func
    def _advance_case(self, c, task):
        """One pass of the stages per step: a step that records computes the diagnostics of its
        state at t_n in the pass that advances it (rec and adv); the target step, if it records,
        takes a pass without the update."""
        prm = self._params(c)
        while True:
            due = self._due(c)
            adv = int(task == 0 and self.step_n[c] < self.target[c] and self.bad_step[c] == NO_BAD_STEP)
            rec = int(due == 1 or task == 2)
            if ti.static(self.history):
                if adv == 0 and task == 0:
                    rec = 0   # the sample at the target: a diagnostics-only pass (task 1), held
            if rec == 1 or adv == 1:
                if rec == 1:
                    self._reset_diag(c)   # the entries the pass recomputes
                if due == 1:
                    self._record_state(c)
                bad = self._case_stages(c, prm, STEP, rec, adv)
                if due == 1:
                    self._record_diag(c, prm)
                if adv == 1:
                    if bad != 0:
                        self.bad_step[c] = self.step_n[c]
                    self.step_n[c] += 1
            if adv == 0:
                break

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

    def diagnose(self, due_only: int) -> None:
        """The diagnostics of the active cases at their current state (the state is not advanced);
        with due_only, only of the cases at a step they record, and those record it. Fused
        stepping runs them in its advance kernel (no kernel of their own to compile)."""
        if self.fused:
            self.advance_fused(1 if due_only else 2)
        else:
            self.diagnose_per_step(int(due_only))

    @ti.kernel
    def diagnose_per_step(self, due_only: ti.i32):
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0:
                self.part[c] = int(due_only == 0 or self._due(c) == 1)
                if self._due(c) == 1:
                    self._record_state(c)
        self._parallel_stages(DIAGNOSE)
        for q in range(self.capacity):
            c = self._slot(q)
            if c >= 0 and self._due(c) == 1:
                prm = self._params(c)
                self._record_diag(c, prm)

    @ti.kernel
    def apply_stiffness(self, u: ti.types.ndarray(), s: ti.types.ndarray(), out: ti.types.ndarray()):
        """out = s K (s u) (s a diagonal scaling, e.g. M^-1/2 masked to the free nodes) for the
        first active case; w is overwritten with s u; no loads. Copies run by rows."""
        c0 = self.act[0]
        for i in range(u.shape[0]):
            for j in range(u.shape[1]):
                self.w[c0, i, j] = s[i, j] * u[i, j]
        if ti.static(self.fused):
            for _ in range(1):
                c = self.act[0]
                prm = self._params(c)
                self._case_stages(c, prm, OPERATOR, 0, 0)
        else:
            self._all_take_part()
            self._parallel_stages(OPERATOR)
        for i in range(u.shape[0]):
            for j in range(u.shape[1]):
                out[i, j] = -s[i, j] * self.force[c0, i, j]

    @ti.kernel
    def contact_forces(self, c: ti.i32, out: ti.types.ndarray()):
        """Contact force [N] (z) of the ball on each node of case c at its current state, by the
        contact law of the step (a failed element with failed_elements="vanish" carries none)."""
        for i, j in ti.ndrange(out.shape[0], out.shape[1]):
            out[i, j] = 0.0
            if ti.static(self.with_ball):
                prm = self._params(c)
                hit, f, n, e = self._contact_at(c, prm, self.ball_x[c], i, j)
                if hit == 1:
                    out[i, j] = -f * n[2]

    @ti.kernel
    def joint_angles(self, c: ti.i32, tx: ti.types.ndarray(), ty: ti.types.ndarray(), tt: ti.types.ndarray()):
        """Bending angles per node and twist angle c/dy per cell of case c, for output."""
        for i, j in ti.ndrange(tx.shape[0], tx.shape[1]):
            prm = self._params(c)
            tx[i, j] = self._theta_x(c, prm, i, j)
            if ti.static(not self.beam):
                ty[i, j] = self._theta_y(c, prm, i, j)
        if ti.static(not self.beam):
            for i, j in ti.ndrange(tt.shape[0], tt.shape[1]):
                tt[i, j] = self._twist(c, i, j) / self.par[c, DY]


# ---------------------------------------------------------------------- the process-wide cache
_POOL: dict = {}
_RUNTIME = {"prog": None}
BUILT = {"programs": 0}      # how many Programs this process has built (each one a compile or reload)
BOX_NODES = 1 << 18          # a first program holds as many cases as fit this many nodes of its box
MAX_DEFAULT_CAPACITY = 256   # ... but at most this many
MIN_BOX = 32                 # the smallest box side of a plate (a beam's: MIN_BOX nodes by 1)


def box_side(n: int) -> int:
    """The box side that holds n nodes: MIN_BOX, then powers of two up to 256, then steps of 1.5
    and 4/3 (384, 512, 768, 1024, 1536, ...), so a box wastes at most 2.25x the nodes of a grid
    beyond 256 nodes a side."""
    side = MIN_BOX
    while side < n:
        if side < 256:
            side *= 2
        elif side & (side - 1):   # 384, 768, ...: up to the next power of two
            side = side * 4 // 3
        else:
            side = side * 3 // 2
    return side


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
        self.slots = slots
        self._finalizer = weakref.finalize(self, program.give_back, slots)

    def release(self):
        self._finalizer()


def lease(structure, n: int) -> Lease:
    """n slots of a Program of ``structure.physics`` whose box holds its grid; builds one (compile
    or cache reload) only when no Program of that physics has such a box with n free slots.

    A new Program's box is at least the largest box of the physics built so far (a later, smaller
    grid fits it) and its capacity as many cases as fit BOX_NODES nodes (at least n, at most
    MAX_DEFAULT_CAPACITY unless n is larger), so grid studies, edge changes and ensembles of
    another size reuse the program.
    """
    phys = structure.physics
    nx, ny = structure.shape
    pool = _pool().setdefault(phys, [])
    for prog in pool:
        if prog.NXB >= nx and prog.NYB >= ny and prog.free >= n:
            return Lease(prog, prog.take(n))
    # one more than the side: a power-of-two row stride and field size make the stencil's loads
    # and the joints' stores collide in the cache (4K aliasing; measured 1.2-1.6x slower steps)
    bx = max([box_side(nx) + 1] + [p.NXB for p in pool])
    by = 1 if phys.beam else max([box_side(ny) + 1] + [p.NYB for p in pool])
    default = max(1, min(MAX_DEFAULT_CAPACITY, 1 << max(0, (BOX_NODES // (bx * by)).bit_length() - 1)))
    largest = max((p.capacity for p in pool if p.NXB >= nx and p.NYB >= ny), default=0)
    capacity = max(1 << (max(1, n) - 1).bit_length(), default, 2 * largest if largest else 0)
    prog = Program(phys, (bx, by), capacity)
    BUILT["programs"] += 1
    pool.append(prog)
    return Lease(prog, prog.take(n))
