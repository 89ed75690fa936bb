"""Equivalent shear (eqs. 5-7): the nodal force from the joint moments, loads and contact, handed
to the leapfrog (taichi_dem.sim.integrate) of w and, in von Karman mode, of u and v."""
import taichi as ti

from ...model.structure import CLAMP, DT, DX, DY, INV_DX, INV_DY
from ..field import Field, I32
from ..integrate import leapfrog
from ..ledger import DIAGNOSE, EXT_WORK, KE, KE_MOD, OPERATOR, STEP


def node_fields(S) -> list:
    """The motion the node update advances and the forces it reads them from (term "equivalent
    shear")."""
    f = [Field("w", reset=None, meaning="deflection w_ij [m] at t_n (the initial state)"),
         Field("v", reset=None, meaning="velocity [m/s] at t_{n-1/2} (leapfrog; the initial state)"),
         Field("force", meaning="total nodal force [N], written by the diagnostics and operator passes")]
    if S.supports:
        f.append(Field("support", I32, reset=None, state=False, meaning="1 at a point held at w = 0 and in-plane (Plate.supports; set_supports)"))
    if S.von_karman:
        f += [Field("ux", reset=None, meaning="in-plane displacement u [m] at t_n (the initial state)"),
              Field("vux", meaning="its velocity [m/s] at t_{n-1/2}"),
              Field("fux", meaning="in-plane force [N] (diagnostics)")]
        if not S.beam:
            f += [Field("uy", reset=None, meaning="in-plane displacement v [m] at t_n"),
                  Field("vuy", meaning="its velocity [m/s]"),
                  Field("fuy", meaning="in-plane force [N] (diagnostics)")]
    return f


class EquivalentShear:
    @ti.func
    def _y_bending_and_twist_sums(self, c, prm: ti.template(), i, j):
        """y-bending moment difference and twist-cell sum acting on node (i, j) (any node of a plate)."""
        nx = self._nx(prm)
        ny = self._ny(prm)
        # d(theta at a clamped edge joint)/dw = 2/dy next to a clamped edge
        dym = 1.0 + prm[CLAMP + 2] * float(j == 1)
        dyp = 1.0 + prm[CLAMP + 3] * float(j == ny - 2)
        s = -2.0 * self.my[c, i, j]
        if j > 0:
            s += dym * self.my[c, i, j - 1]
        if j < ny - 1:
            s += dyp * self.my[c, i, j + 1]
        t = 0.0
        if i > 0 and j > 0:
            t += self.mt[c, i - 1, j - 1]
        if i < nx - 1 and j < ny - 1:
            t += self.mt[c, i, j]
        if i > 0 and j < ny - 1:
            t -= self.mt[c, i - 1, j]
        if i < nx - 1 and j > 0:
            t -= self.mt[c, i, j - 1]
        return s, t

    @ti.func
    def _node_update(self, c, prm: ti.template(), i, j, s_y, t, interior: ti.template(), mode: ti.template(), k, rec, adv):
        """Force on node (i, j) from the joint moments (s_y, t: its y-bending and twist parts), loads
        and contact, then the leapfrog update. Returns (1 if the new deflection is not finite else
        0, kinetic energy, modified kinetic energy) (the energies when rec; the row adds them to
        the ledger once).

        mode (compile time): STEP, DIAGNOSE (STEP's code with rec 1, adv 0) or OPERATOR (force =
        -K w into force). In STEP mode two run-time flags: rec, the kinetic energy at t_n and the
        force into force (the diagnostics of the state); adv, the leapfrog update (without it the
        state stays).

        interior (compile time): 1 < i < nx-2, 1 < j < ny-2 (no edge and no clamped-edge factor
        of a neighbour) and no point load on row i.
        k: index of the current step in the case's load table.
        """
        fixed = 0
        a = prm[DX]
        b = prm[DY]
        if ti.static(not interior):
            fixed = self._fixed(prm, i, j)
            a = self._a(prm, i)
            b = self._b(prm, j)
        if ti.static(self.masked):   # a supported point anywhere on the plate (Plate.supports)
            fixed |= self.support[c, i, j]
        f = 0.0
        if fixed == 0:
            s = -2.0 * self.mx[c, i, j]
            if ti.static(interior):   # not next to an edge: no clamped-edge factor
                s += self.mx[c, i - 1, j]
                s += self.mx[c, i + 1, j]
            else:
                # d(theta at a clamped edge joint)/dw = 2/dx next to a clamped edge
                dxm = 1.0 + prm[CLAMP + 0] * float(i == 1)
                dxp = 1.0 + prm[CLAMP + 1] * float(i == self._nx(prm) - 2)
                if i > 0:
                    s += dxm * self.mx[c, i - 1, j]
                if i < self._nx(prm) - 1:
                    s += dxp * self.mx[c, i + 1, j]
            f = -s * prm[INV_DX]
            if ti.static(not self.beam):
                f -= s_y * prm[INV_DY]
                f -= t
        if ti.static(mode != OPERATOR):
            if ti.static(self.with_ball and not self.gathered):   # (gathered: in fmw, fmu, fmv)
                f += self.fc[c, i, j]
                self.fc[c, i, j] = 0.0
            if ti.static(not interior and self.load_slots > 0):
                for l in ti.static(range(self.load_slots)):   # an unused slot's node is (-1, -1)
                    if i == self.load_i[c, l] and j == self.load_j[c, l]:
                        f += self.load_values[c, k, l]
        fu = 0.0
        fv = 0.0
        if ti.static(self.von_karman and mode != OPERATOR):
            fw, fu, fv = self._membrane_forces(c, prm, i, j, interior)
            f += fw
            if ti.static(self.with_ball and not self.gathered):   # the contact force's in-plane components (3D contact)
                fu += self.fcu[c, i, j]
                self.fcu[c, i, j] = 0.0
                if ti.static(not self.beam):
                    fv += self.fcv[c, i, j]
                    self.fcv[c, i, j] = 0.0
            if ti.static(not interior):
                hu, hv = self._held(prm, i, j)
                if hu == 1:
                    fu = 0.0
                if hv == 1:
                    fv = 0.0
            if ti.static(self.masked):   # a supported point is held in-plane too
                if self.support[c, i, j] == 1:
                    fu = 0.0
                    fv = 0.0
        if ti.static(self.pressure and mode != OPERATOR):
            f += self.load_values[c, k, self.load_slots] * a * b    # p a_i b_j
        if fixed == 1:
            f = 0.0
        m = self._node_mass(prm, a, b)
        dt = prm[DT]
        bad = 0
        ke = 0.0
        ke_mod = 0.0
        if ti.static(self.von_karman and mode != OPERATOR):
            ke_m = self._inplane_update(c, i, j, fu, fv, m, dt, mode, rec, adv)
            ke += ke_m[0]
            ke_mod += ke_m[1]
        if ti.static(mode != OPERATOR):
            r = leapfrog(self.v, self.w, self.force, c, i, j, f, m, dt, rec, adv)
            ke += r[0]
            ke_mod += r[1]
            if adv:
                vn = r[2]
                if ti.static(not interior and self.load_slots > 0):
                    for l in ti.static(range(self.load_slots)):   # an unused slot's node is (-1, -1)
                        if i == self.load_i[c, l] and j == self.load_j[c, l]:
                            self.diag[c, EXT_WORK] += 0.5 * (self.load_values[c, k, l] + self.load_values[c, k + 1, l]) \
                                * dt * vn
                if ti.static(self.pressure):
                    if fixed == 0:
                        self.diag[c, EXT_WORK] += 0.5 * (self.load_values[c, k, self.load_slots]
                                                         + self.load_values[c, k + 1, self.load_slots]) * a * b * dt * vn
                bad = int(not (ti.abs(r[3]) <= 1e100))
        if ti.static(mode == OPERATOR):
            self.force[c, i, j] = f
        return ti.Vector([float(bad), ke, ke_mod])

    @ti.func
    def _inplane_update(self, c, i, j, fu, fv, m, dt, mode: ti.template(), rec, adv):
        """The leapfrog of the in-plane displacements u, v (von Karman; same lumped mass as w).
        Returns (kinetic energy, modified kinetic energy) of u, v when rec (STEP mode)."""
        e = ti.Vector([0.0, 0.0])
        if ti.static(mode != OPERATOR):
            r = leapfrog(self.vux, self.ux, self.fux, c, i, j, fu, m, dt, rec, adv)
            e += ti.Vector([r[0], r[1]])
            if ti.static(not self.beam):
                r = leapfrog(self.vuy, self.uy, self.fuy, c, i, j, fv, m, dt, rec, adv)
                e += ti.Vector([r[0], r[1]])
        return e

    @ti.func
    def _plain_row(self, c, prm: ti.template(), i):
        """1 for a row whose inner nodes take the edge-free path: neither an edge row nor next to
        one (a clamped edge's joint weighs its neighbours twice), at least 4 nodes, no point load."""
        plain = int(1 < i and i < self._nx(prm) - 2 and self._ny(prm) >= 4)
        if ti.static(self.load_slots > 0):
            for l in ti.static(range(self.load_slots)):   # an unused slot's node is (-1, -1)
                if i == self.load_i[c, l]:
                    plain = 0
        return plain

    @ti.func
    def _shear_inner(self, c, prm: ti.template(), i, last, mode: ti.template(), k, rec, adv):
        """Nodes 2 .. last - 2 of a plain row i (no edge tests); (non-finite count, energies)."""
        acc = ti.Vector([0.0, 0.0, 0.0])
        for j in range(2, last - 1):
            s_y = -2.0 * self.my[c, i, j] + self.my[c, i, j - 1] + self.my[c, i, j + 1]
            t = self.mt[c, i - 1, j - 1] + self.mt[c, i, j] - self.mt[c, i - 1, j] - self.mt[c, i, j - 1]
            acc += self._node_update(c, prm, i, j, s_y, t, True, mode, k, rec, adv)
        return acc

    @ti.func
    def equivalent_shear(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "equivalent shear": the nodes of row i updated (eqs. 5-7, the leapfrog step), their
        loads from the case's load table at its step. Returns 1 if a new deflection is not finite."""
        return self._shear_row(c, prm, i, mode, self._load_row(c), rec, adv)

    @ti.func
    def _shear_row(self, c, prm: ti.template(), i, mode: ti.template(), k, rec, adv):
        """Eqs. (5)-(7) for the nodes of row i. Returns 1 if a new deflection is not finite.

        In the time step and the diagnostics the inner nodes of a plain row run through a loop
        without edge tests, which LLVM vectorises, one copy per combination of the flags that is
        frequent, with the flags at compile time: the plain step (rec 0, adv 1) and the step that
        records (1, 1); in DIAGNOSE mode (the per-step diagnostics, flags constant 1, 0) that
        combination. Other passes (a diagnostics-only pass of the fused stepping at the end of a
        launch, the start) take the general loop. The other modes compile the general loop only.
        """
        acc = ti.Vector([0.0, 0.0, 0.0])   # non-finite deflections, kinetic energies of the row
        if ti.static(not self.beam and (mode == STEP or mode == DIAGNOSE)):
            fast = 0
            if self._plain_row(c, prm, i) == 1:
                if ti.static(mode == DIAGNOSE):
                    fast = 3
                elif adv == 1:
                    fast = 1 + rec
            if fast > 0:
                last = self._ny(prm) - 1
                for e in range(2):   # the edge node and its neighbour (a clamped edge's factor)
                    s_y, t = self._y_bending_and_twist_sums(c, prm, i, e)
                    acc += self._node_update(c, prm, i, e, s_y, t, False, mode, k, rec, adv)
                # inner nodes: no edge tests (LLVM vectorises this loop)
                if ti.static(mode == DIAGNOSE):
                    acc += self._shear_inner(c, prm, i, last, mode, k, 1, 0)
                elif ti.static(self.record_at_run_time):   # (see Program.record_at_run_time)
                    acc += self._shear_inner(c, prm, i, last, mode, k, rec, 1)
                else:
                    if fast == 1:
                        acc += self._shear_inner(c, prm, i, last, mode, k, 0, 1)
                    else:
                        acc += self._shear_inner(c, prm, i, last, mode, k, 1, 1)
                for e in range(2):
                    s_y, t = self._y_bending_and_twist_sums(c, prm, i, last - 1 + e)
                    acc += self._node_update(c, prm, i, last - 1 + e, s_y, t, False, mode, k, rec, adv)
            else:
                for j in range(self._ny(prm)):
                    s_y, t = self._y_bending_and_twist_sums(c, prm, i, j)
                    acc += self._node_update(c, prm, i, j, s_y, t, False, mode, k, rec, adv)
        elif ti.static(not self.beam):
            for j in range(self._ny(prm)):
                s_y, t = self._y_bending_and_twist_sums(c, prm, i, j)
                acc += self._node_update(c, prm, i, j, s_y, t, False, mode, k, rec, adv)
        else:
            acc += self._node_update(c, prm, i, 0, 0.0, 0.0, False, mode, k, rec, adv)
        if rec:
            self.diag[c, KE] += acc[1]
            self.diag[c, KE_MOD] += acc[2]
        return int(acc[0] > 0.0)
