"""Membrane joints of von Karman kinematics (kinematics="von_karman"): axial joints between x
neighbours (and y neighbours of a plate) and one in-plane shear joint per cell.

Strains (u, v the in-plane displacements, w the deflection):

    x joint (i, j)-(i+1, j):  eps_x = (u[i+1,j] - u[i,j]) / dx + ((w[i+1,j] - w[i,j]) / dx)^2 / 2
    y joint (i, j)-(i, j+1):  eps_y = (v[i,j+1] - v[i,j]) / dy + ((w[i,j+1] - w[i,j]) / dy)^2 / 2
    cell (i..i+1, j..j+1):    gamma = u_y + v_x + w_x w_y, each a cell-centred difference
                              (the mean of the cell's two edge differences)

Stored energy: 1/2 E h b_j dx eps_x^2 per x joint (b_j the tributary width of row j, a beam's
ly), 1/2 E h a_i dy eps_y^2 per y joint, 1/2 G h dx dy gamma^2 per cell; with nu = 0 (the only
case allowed on a plate) this is the plane-stress membrane energy, G = E/2. The forces on w, u, v
are the exact gradient of this energy: each joint stores its axial force N = E h b eps and N times
its slope, each cell T = G h dx dy gamma and T w_x, T w_y; the node gathers them in
:meth:`_membrane_forces` (called from the node update, after all joints of the step are known).
"""
import taichi as ti

from ..structure import DX, DY, EH, GH, INV_DX, INV_DY
from .ledger import ELASTIC, MEMBRANE


class MembraneJoints:
    @ti.func
    def _membrane_row(self, c, prm, i, record: ti.template()):
        """The membrane joints of row i: axial x joints (i, j)-(i+1, j), axial y joints
        (i, j)-(i, j+1), shear cells (i..i+1, j..j+1). Energy into the ledger when record."""
        e = 0.0
        inv_dx = prm[INV_DX]
        inv_dy = prm[INV_DY]
        for j in range(self.ny):
            if i < self.nx - 1:
                s = (self.w[c, i + 1, j] - self.w[c, i, j]) * inv_dx
                eps = (self.ux[c, i + 1, j] - self.ux[c, i, j]) * inv_dx + 0.5 * s * s
                n = prm[EH] * self._b(prm, j) * eps          # N = E h b_j eps [N]
                self.nax[c, i, j] = n
                self.qax[c, i, j] = n * s
                if ti.static(record):
                    e += 0.5 * n * eps * prm[DX]
            if ti.static(not self.beam):
                if j < self.ny - 1:
                    s = (self.w[c, i, j + 1] - self.w[c, i, j]) * inv_dy
                    eps = (self.uy[c, i, j + 1] - self.uy[c, i, j]) * inv_dy + 0.5 * s * s
                    n = prm[EH] * self._a(prm, i) * eps
                    self.nay[c, i, j] = n
                    self.qay[c, i, j] = n * s
                    if ti.static(record):
                        e += 0.5 * n * eps * prm[DY]
                    if i < self.nx - 1:
                        w00 = self.w[c, i, j]
                        w10 = self.w[c, i + 1, j]
                        w01 = self.w[c, i, j + 1]
                        w11 = self.w[c, i + 1, j + 1]
                        wx = 0.5 * (w10 + w11 - w00 - w01) * inv_dx
                        wy = 0.5 * (w01 + w11 - w00 - w10) * inv_dy
                        uy_ = 0.5 * (self.ux[c, i, j + 1] + self.ux[c, i + 1, j + 1]
                                     - self.ux[c, i, j] - self.ux[c, i + 1, j]) * inv_dy
                        vx_ = 0.5 * (self.uy[c, i + 1, j] + self.uy[c, i + 1, j + 1]
                                     - self.uy[c, i, j] - self.uy[c, i, j + 1]) * inv_dx
                        g = uy_ + vx_ + wx * wy
                        t = prm[GH] * prm[DX] * prm[DY] * g       # T = dU/dgamma [N m]
                        self.tsh[c, i, j] = t
                        self.pwx[c, i, j] = t * wx
                        self.pwy[c, i, j] = t * wy
                        if ti.static(record):
                            e += 0.5 * t * g
        if ti.static(record):
            self.diag[c, ELASTIC] += e
            self.diag[c, MEMBRANE] += e

    @ti.func
    def _membrane_forces(self, c, prm, i, j):
        """-dU_membrane/d(w, u, v) at node (i, j) from the joint forces of this step [N]."""
        fw = 0.0
        fu = 0.0
        fv = 0.0
        if i > 0:
            fu -= self.nax[c, i - 1, j]
            fw -= self.qax[c, i - 1, j]
        if i < self.nx - 1:
            fu += self.nax[c, i, j]
            fw += self.qax[c, i, j]
        if ti.static(not self.beam):
            if j > 0:
                fv -= self.nay[c, i, j - 1]
                fw -= self.qay[c, i, j - 1]
            if j < self.ny - 1:
                fv += self.nay[c, i, j]
                fw += self.qay[c, i, j]
            hx = 0.5 * prm[INV_DX]
            hy = 0.5 * prm[INV_DY]
            # the node is a corner of up to four cells; (sx, sy) = +-1: which corner it is
            for di, dj in ti.static(ti.ndrange(2, 2)):
                ci = i - 1 + di
                cj = j - 1 + dj
                if 0 <= ci and ci < self.nx - 1 and 0 <= cj and cj < self.ny - 1:
                    sx = 1.0 - 2.0 * di     # +1: the node is the cell's i+1 corner
                    sy = 1.0 - 2.0 * dj
                    t = self.tsh[c, ci, cj]
                    fu -= sy * hy * t
                    fv -= sx * hx * t
                    fw -= sx * hx * self.pwy[c, ci, cj] + sy * hy * self.pwx[c, ci, cj]
        return fw, fu, fv

    @ti.func
    def _held(self, i, j):
        """1 where the node lies on an edge held in-plane (u = v = 0)."""
        f = 0
        if ti.static(self.held[0]):
            f |= int(i == 0)
        if ti.static(self.held[1]):
            f |= int(i == self.nx - 1)
        if ti.static(self.held[2]):
            f |= int(j == 0)
        if ti.static(self.held[3]):
            f |= int(j == self.ny - 1)
        return f
