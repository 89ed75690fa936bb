"""Grid geometry of one case: grid size, tributary lengths, joint weights, supported nodes, joint
angles. The grid and its edges are run-time data of the case's parameter row (structure.NX, NY,
CLAMP, FIXED, HELD), so one compiled program serves every grid and every set of edges."""
import taichi as ti

from ..model.structure import CLAMP, DX, DY, FIXED, NODE_MASS, NX, NY, RHO_H


class Geometry:
    @ti.func
    def _nx(self, prm: ti.template()):  # nodes along x
        return ti.cast(prm[NX], ti.i32)

    @ti.func
    def _ny(self, prm: ti.template()):  # nodes along y (1: a beam)
        n = 1
        if ti.static(not self.beam):
            n = ti.cast(prm[NY], ti.i32)
        return n

    @ti.func
    def _a(self, prm: ti.template(), i):  # tributary length along x [m]
        a = prm[DX]
        if i == 0 or i == self._nx(prm) - 1:
            a = 0.5 * prm[DX]
        return a

    @ti.func
    def _node_mass(self, prm: ti.template(), a, b):
        """Mass of a node with tributary lengths a, b [kg]: rho h a b, or (element_mass="sphere")
        the element sphere's, the same at every node (NODE_MASS > 0)."""
        return ti.select(prm[NODE_MASS] > 0.0, prm[NODE_MASS], prm[RHO_H] * a * b)

    @ti.func
    def _b(self, prm: ti.template(), j):  # tributary width along y [m] (a beam's width ly = dy)
        b = prm[DY]
        if ti.static(not self.beam):
            if j == 0 or j == self._ny(prm) - 1:
                b = 0.5 * prm[DY]
        return b

    @ti.func
    def _cx(self, prm: ti.template(), i):  # weight of the x joint at column i: 1 inside, 1/2 clamped end, 0 none
        c = 1.0
        if i == 0:
            c = 0.5 * prm[CLAMP + 0]
        elif i == self._nx(prm) - 1:
            c = 0.5 * prm[CLAMP + 1]
        return c

    @ti.func
    def _cy(self, prm: ti.template(), j):
        c = 1.0
        if j == 0:
            c = 0.5 * prm[CLAMP + 2]
        elif j == self._ny(prm) - 1:
            c = 0.5 * prm[CLAMP + 3]
        return c

    @ti.func
    def _fixed(self, prm: ti.template(), i, j):
        """1 where the node lies on a clamped or simply supported edge (w = 0), else 0."""
        f = int(i == 0 and prm[FIXED + 0] > 0.5) | int(i == self._nx(prm) - 1 and prm[FIXED + 1] > 0.5)
        if ti.static(not self.beam):
            f |= int(j == 0 and prm[FIXED + 2] > 0.5) | int(j == self._ny(prm) - 1 and prm[FIXED + 3] > 0.5)
        return f

    @ti.func
    def _theta_x(self, c, prm: ti.template(), i, j):
        """Bending angle of the x joint at node (i, j) [rad] (0 where there is none)."""
        t = 0.0
        nx = self._nx(prm)
        if 0 < i and i < nx - 1:
            t = (self.w[c, i + 1, j] - 2.0 * self.w[c, i, j] + self.w[c, i - 1, j]) / prm[DX]
        elif i == 0:
            if prm[CLAMP + 0] > 0.5:  # mirror ghost w[-1] = w[1]
                t = 2.0 * self.w[c, 1, j] / prm[DX]
        else:
            if prm[CLAMP + 1] > 0.5:
                t = 2.0 * self.w[c, nx - 2, j] / prm[DX]
        return t

    @ti.func
    def _theta_y(self, c, prm: ti.template(), i, j):
        t = 0.0
        ny = self._ny(prm)
        if 0 < j and j < ny - 1:
            t = (self.w[c, i, j + 1] - 2.0 * self.w[c, i, j] + self.w[c, i, j - 1]) / prm[DY]
        elif j == 0:
            if prm[CLAMP + 2] > 0.5:
                t = 2.0 * self.w[c, i, 1] / prm[DY]
        else:
            if prm[CLAMP + 3] > 0.5:
                t = 2.0 * self.w[c, i, ny - 2] / prm[DY]
        return t

    @ti.func
    def _twist(self, c, i, j):
        """Cross difference of cell (i..i+1, j..j+1) [m]; twist angles are c/dy and c/dx."""
        return self.w[c, i + 1, j + 1] - self.w[c, i + 1, j] - self.w[c, i, j + 1] + self.w[c, i, j]
