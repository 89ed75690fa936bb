"""Twisting joints: the twist of each cell and its moment (eqs. 2, 4), broken with a crack."""
import taichi as ti

from ..structure import ELEMENT_MODE, KT
from .ledger import ELASTIC, FRACTURE


class TwistingJoints:
    @ti.func
    def _cell_cracked(self, c, prm, i, j):
        """A twist cell breaks when a crack reaches one of its corners (see README): a broken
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
    def _twisting_joint_at(self, c, prm, i, j, cr, record: ti.template(), linear: ti.template()):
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
        if ti.static(record):
            e = 0.5 * t * cr
        return e

    @ti.func
    def _twisting_row(self, c, prm, i, record: ti.template(), linear: ti.template()):
        """The twist cells of row i (i < nx - 1)."""
        # the row's first cell outside the loop over the others lets LLVM vectorise that loop
        e = self._twisting_joint_at(c, prm, i, 0, self._twist(c, i, 0), record, linear)
        for j in range(1, self.ny - 1):
            e += self._twisting_joint_at(c, prm, i, j, self._twist(c, i, j), record, linear)
        if ti.static(record):
            self.diag[c, ELASTIC] += e
