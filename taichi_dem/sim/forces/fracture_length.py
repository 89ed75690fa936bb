"""Fracture with a length in metres (Material.fracture_length): the joints' surface strains averaged
over a fixed neighbourhood, in three passes ahead of the bending joints.

The paper's rule (eq. 14) breaks a joint of length d when its own surface strain h |theta| / (2 d)
reaches eps_d. Here each joint's strain, as a fraction of eps_d (``s = |theta| / theta_d``; with
section="resultant" the link's strain is added as in the local rule), is averaged over the joints of
its direction around it with the weight g(x) g(y), g(r) = exp(-2 r^2 / l^2) - exp(-2) for |r| <= l
and 0 beyond (a Gaussian of standard deviation l/2, lowered to fall continuously to 0 at l along
each axis), normalised by the weights of the joints that exist there (edges, supports). A joint breaks when that average reaches 1. A broken
joint keeps the strain it had when it broke in the average (a crack keeps loading the joints ahead
of it; its own free angle would not). With l below the spacing the average is the joint's own
strain and the rule is the paper's (at l = dx the neighbours' weight is 0 too).

The weight separates, so the average is two passes of 1D sums: along y within a row (pass
"strain smoothing", the partial averages into ``tsx``, ``tsy``), then along x across rows (pass
"nonlocal strain", the averages into ``fmx``, ``fmy``), after the pass that measures the joints'
strains ("joint strains", into ``sx``, ``sy``).
A weighted mean is at most the largest value it averages, so a block of BLOCK columns of a row
whose neighbourhood holds no joint at eps_d or beyond skips both sums (the first pass keeps each
block's largest strain, ``nl_bmax``, and the largest of the blocks within the reach along y,
``nl_dmax``): before the plate has strained that far, and away from the cracks after, the rule costs
the first pass only. The weights come from one ratio per axis (parameter NL_QX = exp(-2 dx^2 / l^2)) by a
recurrence for the Gaussian, G(k dx) = G((k - 1) dx) q^(2k - 1), g = G - exp(-2).
"""
import math

import taichi as ti

from ..field import Field
from ...model.structure import INV_DX, INV_DY, NL_QX, NL_QY, NL_RX, NL_RY, THDX, THDY

CUT = math.exp(-2.0)  # the Gaussian's value at l, taken off so that the weight falls to 0 there
GATE = 1.0 - 1e-12   # a neighbourhood whose largest strain is below this holds no average >= 1
BLOCK = 8            # columns of a block: the unit in which the averages are skipped


def fracture_length_fields(S) -> list:
    """The joints' strains (state: a broken joint keeps its last), their partial and full averages."""
    if not S.fracture_length:
        return []
    f = [Field("sx", meaning="x joint's surface strain over eps_d (frozen when it breaks)"),
         Field("tsx", meaning="x joints' strain averaged along y", state=False),
         Field("fmx", meaning="x joint's nonlocal strain over eps_d (breaks at 1)", state=False)]
    if not S.beam:
        f += [Field("sy", meaning="y joint's surface strain over eps_d (frozen when it breaks)"),
              Field("tsy", meaning="y joints' strain averaged along y", state=False),
              Field("fmy", meaning="y joint's nonlocal strain over eps_d (breaks at 1)", state=False)]
    return f


class FractureLength:
    # ------------------------------------------------------------------ terms (sim.terms)
    @ti.func
    def joint_strains(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "joint strains": s = |theta| / theta_d of the intact joints of row i (a broken one
        keeps its last); the largest of each block of BLOCK columns, then of the blocks within the
        reach along y (nl_bmax, nl_dmax); row 0 also sums the weights along y."""
        nx = self._nx(prm)
        ny = self._ny(prm)
        nb = (ny + BLOCK - 1) // BLOCK
        inv_x = 1.0 / prm[THDX]
        kx = prm[INV_DX] * inv_x   # |w_i+1 - 2 w_i + w_i-1| kx = |theta| / theta_d
        inner = 0 < i and i < nx - 1
        inv_y = 1.0
        ky = 1.0
        if ti.static(not self.beam):
            inv_y = 1.0 / prm[THDY]
            ky = prm[INV_DY] * inv_y
        row = ti.Vector([0.0, 0.0])
        for b in range(nb):
            j0 = b * BLOCK
            m = ti.Vector([0.0, 0.0])
            if ti.static(not self.beam):
                if inner and j0 >= 1 and j0 + BLOCK <= ny - 1:   # no edge in the block: straight-line code
                    for jj in ti.static(range(BLOCK)):
                        m = ti.max(m, self._joint_strains_at(c, prm, i, j0 + jj, kx, ky, inv_x, inv_y, True))
                else:
                    for j in range(j0, ti.min(j0 + BLOCK, ny)):
                        m = ti.max(m, self._joint_strains_at(c, prm, i, j, kx, ky, inv_x, inv_y, False))
            else:
                m = self._joint_strains_at(c, prm, i, 0, kx, ky, inv_x, inv_y, False)
            self.nl_bmax[c, 0, i, b] = m[0]
            self.nl_bmax[c, 1, i, b] = m[1]
            row = ti.max(row, m)
        self.nl_rowmax[c, i, 0] = row[0]
        self.nl_rowmax[c, i, 1] = row[1]
        reach = (ti.cast(prm[NL_RY], ti.i32) + BLOCK - 1) // BLOCK   # blocks within r points along y
        for b in range(nb):
            mx = 0.0
            my = 0.0
            for bb in range(ti.max(b - reach, 0), ti.min(b + reach, nb - 1) + 1):
                mx = ti.max(mx, self.nl_bmax[c, 0, i, bb])
                my = ti.max(my, self.nl_bmax[c, 1, i, bb])
            self.nl_dmax[c, 0, i, b] = mx
            self.nl_dmax[c, 1, i, b] = my
        if ti.static(not self.beam):
            if i == 0:   # the weights along y of the joints that exist, per column (the same every row)
                ry = ti.cast(prm[NL_RY], ti.i32)
                q = prm[NL_QY]
                for j in range(ny):
                    nrx = 1.0 - CUT
                    nry = 0.0
                    if self._cy(prm, j) > 0.0:
                        nry = 1.0 - CUT
                    g = 1.0
                    f = q
                    for k in range(1, ry + 1):
                        g *= f
                        f *= q * q
                        for side in ti.static((-1, 1)):
                            jj = j + side * k
                            if 0 <= jj and jj < ny:
                                nrx += g - CUT
                                if self._cy(prm, jj) > 0.0:
                                    nry += g - CUT
                    self.nl_norm[c, j, 0] = 1.0 / nrx
                    self.nl_norm[c, j, 1] = 0.0   # (no y joint at j: its partial average is 0)
                    if self._cy(prm, j) > 0.0:
                        self.nl_norm[c, j, 1] = 1.0 / nry
        else:
            self.nl_norm[c, 0, 0] = 1.0
            self.nl_norm[c, 0, 1] = 1.0

    @ti.func
    def strain_smoothing(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "strain smoothing": the strains of row i averaged along y (tsx, tsy), in the blocks
        of columns whose neighbourhood (twice the reach along x) holds a strain at eps_d or beyond."""
        rx = ti.cast(prm[NL_RX], ti.i32)
        ny = self._ny(prm)
        hx = self._rows_hot(c, prm, i, 2 * rx, 0)
        hy = 0
        if ti.static(not self.beam):
            hy = self._rows_hot(c, prm, i, 2 * rx, 1)
        if hx == 1 or hy == 1:
            for b in range((ny + BLOCK - 1) // BLOCK):
                if hx == 1:
                    if self._near_fracture(c, prm, i, 2 * rx, b, 0) == 1:
                        self._smooth_block(c, prm, i, b, self.sx, self.tsx, 0)
                if ti.static(not self.beam):
                    if hy == 1:
                        if self._near_fracture(c, prm, i, 2 * rx, b, 1) == 1:
                            self._smooth_block(c, prm, i, b, self.sy, self.tsy, 1)

    @ti.func
    def nonlocal_strain(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "nonlocal strain": the partial averages of the rows around row i averaged along x
        (fmx, fmy: a joint breaks where it reaches 1, BendingJoints._breaks_now), in the blocks of
        columns whose neighbourhood holds a strain at eps_d or beyond (elsewhere no average can
        reach 1, and fmx, fmy keep what they held: below 1, or the joint has broken)."""
        rx = ti.cast(prm[NL_RX], ti.i32)
        ny = self._ny(prm)
        hx = 0
        if self._cx(prm, i) > 0.0:
            hx = self._rows_hot(c, prm, i, rx, 0)
        hy = 0
        if ti.static(not self.beam):
            hy = self._rows_hot(c, prm, i, rx, 1)
        if hx == 1 or hy == 1:
            for b in range((ny + BLOCK - 1) // BLOCK):
                if hx == 1:
                    if self._near_fracture(c, prm, i, rx, b, 0) == 1:
                        self._average_across_rows(c, prm, i, rx, b, self.tsx, self.fmx, 0)
                if ti.static(not self.beam):
                    if hy == 1:
                        if self._near_fracture(c, prm, i, rx, b, 1) == 1:
                            self._average_across_rows(c, prm, i, rx, b, self.tsy, self.fmy, 1)

    # ------------------------------------------------------------------ helpers
    @ti.func
    def _joint_strains_at(self, c, prm: ti.template(), i, j, kx, ky, inv_x, inv_y, interior: ti.template()):
        """s of the x and y joints of node (i, j) (kept where broken, 0 where none); returned.
        interior (compile time): 0 < i < nx - 1, 0 < j < ny - 1, no branches."""
        sx = self.sx[c, i, j]
        sy = 0.0
        if ti.static(interior):
            w_c = self.w[c, i, j]
            tx = ti.abs(self.w[c, i + 1, j] - 2.0 * w_c + self.w[c, i - 1, j]) * kx
            ty = ti.abs(self.w[c, i, j + 1] - 2.0 * w_c + self.w[c, i, j - 1]) * ky
            if ti.static(self.resultant):
                tx += self._link_strain_at(c, prm, i, j, 0) * self._strain_angle(prm, 0) * inv_x
                ty += self._link_strain_at(c, prm, i, j, 1) * self._strain_angle(prm, 1) * inv_y
            sx = ti.select(self.intact_x[c, i, j] == 1, tx, sx)
            sy = ti.select(self.intact_y[c, i, j] == 1, ty, self.sy[c, i, j])
            self.sx[c, i, j] = sx
            self.sy[c, i, j] = sy
        else:
            if self._cx(prm, i) > 0.0:
                if self.intact_x[c, i, j] == 1:
                    sx = ti.abs(self._theta_x(c, prm, i, j)) * inv_x
                    if ti.static(self.resultant):
                        sx += self._link_strain_at(c, prm, i, j, 0) * self._strain_angle(prm, 0) * inv_x
                    self.sx[c, i, j] = sx
            if ti.static(not self.beam):
                if self._cy(prm, j) > 0.0:
                    sy = self.sy[c, i, j]
                    if self.intact_y[c, i, j] == 1:
                        sy = ti.abs(self._theta_y(c, prm, i, j)) * inv_y
                        if ti.static(self.resultant):
                            sy += self._link_strain_at(c, prm, i, j, 1) * self._strain_angle(prm, 1) * inv_y
                        self.sy[c, i, j] = sy
        return ti.Vector([sx, sy])

    @ti.func
    def _rows_hot(self, c, prm: ti.template(), i, reach, fam: ti.template()):
        """Whether a row within ``reach`` rows of row i holds a joint of family fam at eps_d or
        beyond (the check before the blocks')."""
        nx = self._nx(prm)
        m = 0.0
        for k in range(ti.max(i - reach, 0), ti.min(i + reach, nx - 1) + 1):
            m = ti.max(m, self.nl_rowmax[c, k, fam])
        return int(m >= GATE)

    @ti.func
    def _near_fracture(self, c, prm: ti.template(), i, reach, b, fam: ti.template()):
        """Whether rows i - reach .. i + reach, columns of block b and the blocks within the reach
        along y, hold a joint of family fam (0: x, 1: y) at eps_d or beyond (else no average of
        block b of those rows can reach it)."""
        nx = self._nx(prm)
        m = 0.0
        for k in range(ti.max(i - reach, 0), ti.min(i + reach, nx - 1) + 1):
            m = ti.max(m, self.nl_dmax[c, fam, k, b])
        return int(m >= GATE)

    @ti.func
    def _smooth_block(self, c, prm: ti.template(), i, b, s: ti.template(), t: ti.template(), fam: ti.template()):
        """t[i, j] = sum_k g(k dy) s[i, j + k] / sum_k g(k dy) over the joints that exist, for the
        columns j of block b (each sum in registers: 2 r + 1 loads and one store a joint)."""
        ny = self._ny(prm)
        if ti.static(self.beam):
            t[c, i, 0] = s[c, i, 0]
        else:
            ry = ti.cast(prm[NL_RY], ti.i32)
            q = prm[NL_QY]
            q2 = q * q
            for j in range(b * BLOCK, ti.min(b * BLOCK + BLOCK, ny)):
                acc = (1.0 - CUT) * s[c, i, j]
                g = 1.0
                f = q
                for k in range(1, ry + 1):
                    g *= f
                    f *= q2
                    if j >= k:
                        acc += (g - CUT) * s[c, i, j - k]
                    if j + k < ny:
                        acc += (g - CUT) * s[c, i, j + k]
                t[c, i, j] = acc * self.nl_norm[c, j, fam]

    @ti.func
    def _average_across_rows(self, c, prm: ti.template(), i, rx, b, t: ti.template(), out: ti.template(),
                             fam: ti.template()):
        """out[i, j] = sum_k g(k dx) t[i + k, j] / sum_k g(k dx) over the rows whose joints of
        family fam exist (x joints: cx > 0; y joints: every row), for the columns j of block b."""
        nx = self._nx(prm)
        ny = self._ny(prm)
        q = prm[NL_QX]
        q2 = q * q
        lo = 0   # the rows i - k, i + k that hold joints of the family: k <= lo, k <= hi
        hi = 0
        nrm = 1.0 - CUT
        g = 1.0
        f = q
        for k in range(1, rx + 1):
            g *= f
            f *= q2
            if i - k >= 0 and self._row_has(prm, i - k, fam) == 1:
                nrm += g - CUT
                lo = k
            if i + k < nx and self._row_has(prm, i + k, fam) == 1:
                nrm += g - CUT
                hi = k
        inv = 1.0 / nrm
        for j in range(b * BLOCK, ti.min(b * BLOCK + BLOCK, ny)):
            acc = (1.0 - CUT) * t[c, i, j]
            g = 1.0
            f = q
            for k in range(1, rx + 1):
                g *= f
                f *= q2
                if k <= lo:
                    acc += (g - CUT) * t[c, i - k, j]
                if k <= hi:
                    acc += (g - CUT) * t[c, i + k, j]
            out[c, i, j] = acc * inv

    @ti.func
    def _row_has(self, prm: ti.template(), i, fam: ti.template()):
        """1 if row i holds joints of family fam (y joints: every row; x joints: cx > 0)."""
        r = 1
        if ti.static(fam == 0):
            r = int(self._cx(prm, i) > 0.0)
        return r
