"""Grid geometry of one case: tributary lengths, joint weights, supported nodes, joint angles."""
import taichi as ti

from ..plate import CLAMPED, FREE
from ..structure import DX, DY


class Geometry:
    @ti.func
    def _a(self, prm, i):  # tributary length along x [m]
        a = prm[DX]
        if i == 0 or i == self.nx - 1:
            a = 0.5 * prm[DX]
        return a

    @ti.func
    def _b(self, prm, j):  # tributary width along y [m] (a beam's width ly = dy)
        b = prm[DY]
        if ti.static(not self.beam):
            if j == 0 or j == self.ny - 1:
                b = 0.5 * prm[DY]
        return b

    @ti.func
    def _cx(self, i):  # weight of the x joint at column i: 1 inside, 1/2 clamped end, 0 none
        c = 1.0
        if i == 0:
            c = self.cx0
        elif i == self.nx - 1:
            c = self.cx1
        return c

    @ti.func
    def _cy(self, j):
        c = 1.0
        if j == 0:
            c = self.cy0
        elif j == self.ny - 1:
            c = self.cy1
        return c

    @ti.func
    def _fixed(self, i, j):
        """1 where the node lies on a clamped or simply supported edge (w = 0), else 0."""
        f = 0
        if ti.static(self.e_x0 != FREE):
            f |= int(i == 0)
        if ti.static(self.e_x1 != FREE):
            f |= int(i == self.nx - 1)
        if ti.static(self.e_y0 != FREE):
            f |= int(j == 0)
        if ti.static(self.e_y1 != FREE):
            f |= int(j == self.ny - 1)
        return f

    @ti.func
    def _theta_x(self, c, prm, i, j):
        """Bending angle of the x joint at node (i, j) [rad] (0 where there is none)."""
        t = 0.0
        if 0 < i and i < self.nx - 1:
            t = (self.w[c, i + 1, j] - 2.0 * self.w[c, i, j] + self.w[c, i - 1, j]) / prm[DX]
        elif i == 0:
            if ti.static(self.e_x0 == CLAMPED):  # mirror ghost w[-1] = w[1]
                t = 2.0 * self.w[c, 1, j] / prm[DX]
        else:
            if ti.static(self.e_x1 == CLAMPED):
                t = 2.0 * self.w[c, self.nx - 2, j] / prm[DX]
        return t

    @ti.func
    def _theta_y(self, c, prm, i, j):
        t = 0.0
        if 0 < j and j < self.ny - 1:
            t = (self.w[c, i, j + 1] - 2.0 * self.w[c, i, j] + self.w[c, i, j - 1]) / prm[DY]
        elif j == 0:
            if ti.static(self.e_y0 == CLAMPED):
                t = 2.0 * self.w[c, i, 1] / prm[DY]
        else:
            if ti.static(self.e_y1 == CLAMPED):
                t = 2.0 * self.w[c, i, self.ny - 2] / prm[DY]
        return t

    @ti.func
    def _twist(self, c, i, j):
        """Cross difference of cell (i..i+1, j..j+1) [m]; twist angles are c/dy and c/dx."""
        return self.w[c, i + 1, j + 1] - self.w[c, i + 1, j] - self.w[c, i, j + 1] + self.w[c, i, j]
