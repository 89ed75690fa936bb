"""Twisting joints: the twist of each cell and its moment (eqs. 2, 4), broken with a crack.

A twist cell (i..i+1, j..j+1) has the cross difference c = w[i+1,j+1] - w[i+1,j] - w[i,j+1] + w[i,j]
and the generalised force T = dU/dc = kt c, kt = 2 (1 - nu) D / (dx dy): T = 2 m_xy with the
twisting moment per unit width m_xy = (1 - nu) D c / (dx dy). Elastic by default; with
twisting="plastic" (a compile-time flag, Structure.plastic_twist) the cell follows the bending
joints' moment law (taichi_dem.sim.forces.plasticity.return_map) in (c, T): k = kt, first-yield force
2 M0W (m_xy = M0W = sigma_0 h^2/6, as a bending joint per unit width), c_0 = 2 M0W / kt, backbone
to the fully plastic 3 M0W (m_xy -> 1.5 M0W), elastic unloading, isotropic hardening, exact
plastic work. Its elastic energy is then 1/2 T^2 / kt.
"""
import taichi as ti

from .plasticity import return_map
from ..field import Field, I32
from ...model.structure import ELEMENT_MODE, KT, M0W, TH0T
from ..ledger import ELASTIC, FRACTURE, MOMENTS, OPERATOR, PLASTIC_WORK, YIELDED


def twisting_fields(S) -> list:
    """The twist cells' generalised forces, plastic and fracture state (term "twisting joints")."""
    if S.beam:
        return []
    f = [Field("mt", meaning="twist cell (i..i+1, j..j+1) generalised force T = dU/dc [N]")]
    if S.plastic_twist:
        f += [Field("thp_t", meaning="plastic cross difference c_p of the twist cell [m]"),
              Field("thb_t", reset="TH0T", meaning="furthest backbone cross difference reached [m]")]
    if S.breakable:
        f.append(Field("intact_t", I32, reset=1, meaning="1 while the twist cell carries its moment"))
    return f


class TwistingJoints:
    @ti.func
    def _cell_cracked(self, c, prm: ti.template(), i, j):
        """A twist cell breaks when a crack reaches one of its corners (docs/model.md): a broken
        joint there (joint mode) or a failed element (element mode)."""
        cracked = 0
        if prm[ELEMENT_MODE] > 0.5:
            for di, dj in ti.static(ti.ndrange(2, 2)):
                cracked |= self.failed[c, i + di, j + dj]
        else:
            for di, dj in ti.static(ti.ndrange(2, 2)):
                cracked |= (1 - self.intact_x[c, i + di, j + dj]) | (1 - self.intact_y[c, i + di, j + dj])
        return cracked

    @ti.func
    def _twisting_joint_at(self, c, prm: ti.template(), i, j, cr, record, linear: ti.template()):
        """Twist cell (i..i+1, j..j+1) with cross difference cr [m]: its generalised force into mt.
        Returns its elastic energy [J] when record (the row adds it to the ledger once)."""
        t = prm[KT] * cr   # T = 2 M_xy / dy with M_xy = (1 - nu) D c / dx   (eq. 2, 4)
        if ti.static(self.breakable and not linear):
            if self.intact_t[c, i, j] == 1:
                if self._cell_cracked(c, prm, i, j) == 1:
                    self.intact_t[c, i, j] = 0
                    # what it held at the last step plus the work done on it since (see _bending_joint)
                    self.diag[c, FRACTURE] += 0.5 * self.mt[c, i, j] * cr
            if self.intact_t[c, i, j] == 0:
                t = 0.0
        self.mt[c, i, j] = t
        e = 0.0
        if record:
            e = 0.5 * t * cr
        return e

    @ti.func
    def _plastic_twisting_joint_at(self, c, prm: ti.template(), i, j, cr, record, linear: ti.template()):
        """The same cell with the moment law (twisting="plastic"): T = kt (c - c_p), or the return
        map; a cracked cell releases 1/2 T_n (c - c_p) (what it held plus the work done since, as
        a bending joint). Returns (elastic energy 1/2 T^2/kt if record, plastic work, 1 if the cell
        has yielded and record) [J, J, -]."""
        kt = prm[KT]
        t = kt * cr
        dwp = 0.0
        n_y = 0.0
        if ti.static(linear):
            self.mt[c, i, j] = t
        else:
            live = 1
            if ti.static(self.breakable):
                if self.intact_t[c, i, j] == 1:
                    if self._cell_cracked(c, prm, i, j) == 1:
                        self.intact_t[c, i, j] = 0
                        self.diag[c, FRACTURE] += 0.5 * self.mt[c, i, j] * (cr - self.thp_t[c, i, j])
                live = self.intact_t[c, i, j]
            if live == 1:
                r = return_map(cr, self.thp_t[c, i, j], self.thb_t[c, i, j], kt, prm[TH0T], 2.0 * prm[M0W])
                t = r[0]
                self.thp_t[c, i, j] = r[1]
                self.thb_t[c, i, j] = r[2]
                dwp = r[3]
            else:
                t = 0.0
            self.mt[c, i, j] = t
            if record:
                if self.thb_t[c, i, j] > prm[TH0T]:
                    n_y = 1.0
        e = 0.0
        if record:
            e = 0.5 * t * t / kt
        return ti.Vector([e, dwp, n_y])

    @ti.func
    def _twisting_cells(self, c, prm: ti.template(), i, record, linear: ti.template()):
        """Elastic cells 1 .. ny - 2 of row i; their elastic energy when record."""
        e = 0.0
        for j in range(1, self._ny(prm) - 1):
            e += self._twisting_joint_at(c, prm, i, j, self._twist(c, i, j), record, linear)
        return e

    @ti.func
    def twisting_joints(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "twisting joints": the twist cells of row i (i < nx - 1); linear in the passes
        OPERATOR and MOMENTS."""
        self._twisting_row(c, prm, i, rec, ti.static(mode == OPERATOR or mode == MOMENTS))

    @ti.func
    def _twisting_row(self, c, prm: ti.template(), i, record, linear: ti.template()):
        """The twist cells of row i (i < nx - 1)."""
        if ti.static(self.plastic_twist):
            acc = self._plastic_twisting_joint_at(c, prm, i, 0, self._twist(c, i, 0), record, linear)
            for j in range(1, self._ny(prm) - 1):
                acc += self._plastic_twisting_joint_at(c, prm, i, j, self._twist(c, i, j), record, linear)
            if record:
                self.diag[c, ELASTIC] += acc[0]
                self.diag[c, YIELDED] += acc[2]
            if ti.static(not linear):
                self.diag[c, PLASTIC_WORK] += acc[1]
        else:
            # the row's first cell outside the loop over the others lets LLVM vectorise that loop
            e = self._twisting_joint_at(c, prm, i, 0, self._twist(c, i, 0), record, linear)
            if ti.static(self.record_at_run_time):
                e += self._twisting_cells(c, prm, i, record, linear)
            elif record == 0:   # the step that does not record: the flag at compile time
                e += self._twisting_cells(c, prm, i, 0, linear)
            else:
                e += self._twisting_cells(c, prm, i, 1, linear)
            if record:
                self.diag[c, ELASTIC] += e
