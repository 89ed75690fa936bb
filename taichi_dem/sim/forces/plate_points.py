"""Section points with von Mises fibres on a plate (Material.von_mises: plasticity with Poisson's
ratio), in both kinematics: von Karman (membrane strains and curvatures) and small mode (the
curvatures only: no in-plane displacements, so the membrane strains are 0 and the points make
only the bending joints' and twist cells' moments).

The points are where the uniaxial sections' are (sim.forces.membrane): two on each link, one at
each end, so every membrane strain is still measured by its own link and every curvature by its
own node (no hourglass). A point now sees the whole plane state s = (eps_x, eps_y, gamma, kappa_x,
kappa_y, 2 kappa_xy) (sim.forces.plane_section) at its node n:

- along its link: the link's own strain (eps_x of an x link) and the node's curvatures kappa_x =
  theta_x / dx, kappa_y = theta_y / dy (0 where the node has no joint);
- across: the mean strain of the links of the other direction at n (1 or 2 of them);
- gamma and 2 kappa_xy: the mean over the cells beside its link (1 or 2) of the cell's in-plane
  shear (as the shear cells of sim.forces.membrane) and of 2 c / (dx dy), c the cell's cross
  difference (sim.geometry._twist).

Each point weighs a quarter of its link's tributary area (dx b_j / 4 for an x link), so the x
points and the y points together cover the plate once and the stored energy is U = sum_p A_p
u(s_p). The forces are its exact gradient: a first pass updates every point (its resultants r_p,
per unit width, into hs), a second gathers, for each link, cell and joint, the A_p r_p of the
points that see it, times the derivative of their strain (1, 1/2 or 1/(number of cells)) and of
the generalised coordinate (1/dx for a link's strain and an x joint's angle, 2 / (dx dy) for a
twist cell). Elastic, uniform states give the plane-stress plate exactly (membrane E h / (1 -
nu^2), D, the twist (1 - nu) D).

Fracture (joint mode): a point breaks when the surface strain along its own link, |eps| + h/2
|kappa| (eps_x, kappa_x for an x link), reaches its link's eps_d: the uniaxial points' rule (eq.
14), or (Material.fracture_plastic_strain) when a fibre's accumulated plastic strain has reached
eps_f. (The largest principal surface strain, which also counts the cross strains, the shear and
the twist, was tried: it broke the Table 1 plate far sooner, v_bl 141 against 216 m/s on 21 x 21
with nu = 0, so it is not the default of a model that follows the paper.) It releases
A_p (u_n + r_n . (s - s_n) / 2) (what it held at its last update plus the last step's work) and
from then on carries nothing; a joint is intact while the points of its direction at its node are.
"""
import taichi as ti

from .membrane import BROKEN_BIT, DOOMED_BIT, JOINT_BIT, PLASTIC_BIT
from .plane_section import HS, RANGE as PLANE_RANGE, plane_section_update
from ...model.structure import DT, DX, DY, EH, EPS_D, EPS_DY, EPS_PF, HARD_K, HARD_N, INV_DX, INV_DY, NUEH, RATE_D, \
    RATE_Q, SIG0, THICK
from ..ledger import ELASTIC, FRACTURE, MEMBRANE, PLASTIC_WORK, YIELDED


class PlatePoints:
    @ti.func
    def _cell_slopes(self, c, prm: ti.template(), ci, cj):
        """(w_x, w_y) of cell (ci..ci+1, cj..cj+1), each the mean of the cell's two edge differences."""
        w00 = self.w[c, ci, cj]
        w10 = self.w[c, ci + 1, cj]
        w01 = self.w[c, ci, cj + 1]
        w11 = self.w[c, ci + 1, cj + 1]
        return 0.5 * (w10 + w11 - w00 - w01) * prm[INV_DX], 0.5 * (w01 + w11 - w00 - w10) * prm[INV_DY]

    @ti.func
    def _cell_shear(self, c, prm: ti.template(), ci, cj):
        """(gamma, 2 kappa_xy) of cell (ci..ci+1, cj..cj+1)."""
        inv_dx = prm[INV_DX]
        inv_dy = prm[INV_DY]
        g = 0.0
        if ti.static(self.von_karman):
            wx, wy = self._cell_slopes(c, prm, ci, cj)
            uy_ = 0.5 * (self.ux[c, ci, cj + 1] + self.ux[c, ci + 1, cj + 1] - self.ux[c, ci, cj] - self.ux[c, ci + 1, cj]) * inv_dy
            vx_ = 0.5 * (self.uy[c, ci + 1, cj] + self.uy[c, ci + 1, cj + 1] - self.uy[c, ci, cj] - self.uy[c, ci, cj + 1]) * inv_dx
            g = uy_ + vx_ + wx * wy
        return g, 2.0 * self._twist(c, ci, cj) * inv_dx * inv_dy

    @ti.func
    def _cells_beside(self, c, prm: ti.template(), i, j, axis):
        """Mean (gamma, 2 kappa_xy) of the cells beside the link stored at (i, j) along axis (0: x,
        1: y): the cell before it across the link, (i, j - 1) or (i - 1, j), and the cell (i, j)."""
        g = 0.0
        t = 0.0
        n = 0
        if ti.select(axis == 0, j > 0, i > 0):
            a, b = self._cell_shear(c, prm, i - axis, j - (1 - axis))
            g += a
            t += b
            n += 1
        if ti.select(axis == 0, j < self._ny(prm) - 1, i < self._nx(prm) - 1):
            a, b = self._cell_shear(c, prm, i, j)
            g += a
            t += b
            n += 1
        return g / n, t / n

    @ti.func
    def _link_eps(self, c, prm: ti.template(), i, j, axis):
        """Strain of the link stored at (i, j) along axis (0: x, 1: y)."""
        e = 0.0
        if axis == 0:
            e, s = self._link_x(c, prm, i, j)
        else:
            e, s = self._link_y(c, prm, i, j)
        return e

    @ti.func
    def _mean_eps(self, c, prm: ti.template(), i, j, axis):
        """Mean strain of the links along axis at node (i, j): the link before the node, (i - 1, j)
        or (i, j - 1), and the one stored at it (0 in small mode)."""
        e = 0.0
        n = 0
        if ti.static(not self.von_karman):
            n = 1
        else:
            if ti.select(axis == 0, i > 0, j > 0):
                e += self._link_eps(c, prm, i - (1 - axis), j - axis, axis)
                n += 1
            if ti.select(axis == 0, i < self._nx(prm) - 1, j < self._ny(prm) - 1):
                e += self._link_eps(c, prm, i, j, axis)
                n += 1
        return e / n

    @ti.func
    def _point_membrane(self, c, prm: ti.template(), i, j, axis):
        """(strain of the link stored at (i, j) along axis, gamma and 2 kappa_xy beside it); small
        mode: (0, 0, twist) (no in-plane displacements)."""
        e = 0.0
        if ti.static(self.von_karman):
            e = self._link_eps(c, prm, i, j, axis)
        g, t = self._cells_beside(c, prm, i, j, axis)
        return e, g, t

    @ti.func
    def _plate_point(self, c, prm: ti.template(), i, j, q, s, area):
        """Point q (2 direction + end) of the link stored at (i, j) at plane strain s, weight area
        [m^2]: breaks or updates it, its r and s into hs. Returns Vector([plastic work, stored
        energy, membrane part]) [J]."""
        out = ti.Vector([0.0, 0.0, 0.0])
        f = self.hf[c, i, j, q]
        o = ti.static(HS) * q
        h = prm[THICK]
        nu = prm[NUEH] / prm[EH]
        young = prm[EH] * (1.0 - nu * nu) / h
        if ti.static(self.breakable):
            if (f & BROKEN_BIT) == 0:
                brk = 0
                if ti.static(self.plastic_fracture):
                    brk = int((f & DOOMED_BIT) != 0)
                else:
                    # the surface strain along the point's own link, as the uniaxial points' (eq. 14)
                    big = ti.select(q >= 2, ti.abs(s[1]) + 0.5 * h * ti.abs(s[4]), ti.abs(s[0]) + 0.5 * h * ti.abs(s[3]))
                    brk = int(big >= ti.select(q >= 2, prm[EPS_DY], prm[EPS_D]))
                if brk == 1 or (f & JOINT_BIT) != 0:   # or its joint broke (a joint breaks as a whole)
                    rel = self.hs[c, i, j, o + 12]
                    for k in ti.static(range(6)):
                        rel += 0.5 * self.hs[c, i, j, o + k] * (s[k] - self.hs[c, i, j, o + 6 + k])
                    if self.step_n[c] == 0:   # no update before: nothing held yet
                        rel = 0.0
                    self.diag[c, FRACTURE] += area * rel
                    f = f | BROKEN_BIT
                    self.hf[c, i, j, q] = f
                    for k in ti.static(range(HS)):
                        self.hs[c, i, j, o + k] = 0.0
        if (f & BROKEN_BIT) == 0:
            law = ti.Vector([prm[HARD_K], prm[HARD_N], prm[RATE_D], prm[RATE_Q]])
            s_o = ti.Vector([self.hs[c, i, j, o + 6 + k] for k in ti.static(range(6))])
            virgin = int((f & PLASTIC_BIT) == 0)
            r = plane_section_update(self.ep, self.er, c, i, j, ti.static(self.fibre) * q, ti.static(PLANE_RANGE) * q, s,
                                     young, nu, prm[SIG0], h, virgin, law, prm[DT], s_o, ti.static(self.hard),
                                     ti.static(self.rate), 1)
            if virgin == 1 and r[8] > 0.5:
                f = f | PLASTIC_BIT
                self.hf[c, i, j, q] = f
            if ti.static(self.plastic_fracture):
                if r[9] >= prm[EPS_PF]:
                    self.hf[c, i, j, q] = f | DOOMED_BIT
            for k in ti.static(range(6)):
                self.hs[c, i, j, o + k] = r[k]
                self.hs[c, i, j, o + 6 + k] = s[k]
            self.hs[c, i, j, o + 12] = r[7]
            g = 0.5 * young / (1.0 + nu)
            memb = ((r[0] * r[0] + r[1] * r[1] - 2.0 * nu * r[0] * r[1]) / young + r[2] * r[2] / g) / (2.0 * h)
            out = area * ti.Vector([r[6], r[7], memb])
        return out

    @ti.func
    def _plate_points_row(self, c, prm: ti.template(), i, record):
        """Pass 1: the points of the links stored in row i."""
        acc = ti.Vector([0.0, 0.0, 0.0])
        nx = self._nx(prm)
        ny = self._ny(prm)
        for j in range(ny):
            if i < nx - 1:
                ex, g, t = self._point_membrane(c, prm, i, j, 0)
                area = 0.25 * prm[DX] * self._b(prm, j)
                for e in ti.static(range(2)):
                    ii = i + e
                    s = ti.Vector([ex, self._mean_eps(c, prm, ii, j, 1), g, self._theta_x(c, prm, ii, j) * prm[INV_DX],
                                   self._theta_y(c, prm, ii, j) * prm[INV_DY], t])
                    acc += self._plate_point(c, prm, i, j, e, s, area)
            if j < ny - 1:
                ey, g, t = self._point_membrane(c, prm, i, j, 1)
                area = 0.25 * prm[DY] * self._a(prm, i)
                for e in ti.static(range(2)):
                    jj = j + e
                    s = ti.Vector([self._mean_eps(c, prm, i, jj, 0), ey, g, self._theta_x(c, prm, i, jj) * prm[INV_DX],
                                   self._theta_y(c, prm, i, jj) * prm[INV_DY], t])
                    acc += self._plate_point(c, prm, i, j, 2 + e, s, area)
        self.diag[c, PLASTIC_WORK] += acc[0]
        if record:
            self.diag[c, ELASTIC] += acc[1]
            self.diag[c, MEMBRANE] += acc[2]

    @ti.func
    def _point_r(self, c, prm: ti.template(), i, j, q, k):
        """A_p r_p[k] of point q of the link stored at (i, j) [N or N m] (0 when broken)."""
        a = 0.0
        if q < 2:
            a = 0.25 * prm[DX] * self._b(prm, j)
        else:
            a = 0.25 * prm[DY] * self._a(prm, i)
        return a * self.hs[c, i, j, ti.static(HS) * q + k]

    @ti.func
    def _node_sum(self, c, prm: ti.template(), i, j, k, axis):
        """Sum of A_p r_p[k] over the points of direction axis (0: x links, 1: y links) at node (i, j)."""
        m = 0.0
        if axis == 0:
            if i > 0:
                m += self._point_r(c, prm, i - 1, j, 1, k)
            if i < self._nx(prm) - 1:
                m += self._point_r(c, prm, i, j, 0, k)
        else:
            if j > 0:
                m += self._point_r(c, prm, i, j - 1, 3, k)
            if j < self._ny(prm) - 1:
                m += self._point_r(c, prm, i, j, 2, k)
        return m

    @ti.func
    def _link_sum(self, c, prm: ti.template(), i, j, q0, k):
        """A_p r_p[k] of both points (q0, q0 + 1) of the link stored at (i, j)."""
        return self._point_r(c, prm, i, j, q0, k) + self._point_r(c, prm, i, j, q0 + 1, k)

    @ti.func
    def _plate_gather_row(self, c, prm: ti.template(), i, record):
        """Pass 2: the links' axial forces, the cells' shear and twist forces and the joints'
        moments of row i from the points that see them (the gradient of U)."""
        nx = self._nx(prm)
        ny = self._ny(prm)
        inv_dx = prm[INV_DX]
        inv_dy = prm[INV_DY]
        n_y = 0.0
        for j in range(ny):
            # bending joints at node (i, j): every point there sees its curvatures
            mxs = self._node_sum(c, prm, i, j, 3, 0) + self._node_sum(c, prm, i, j, 3, 1)
            mys = self._node_sum(c, prm, i, j, 4, 0) + self._node_sum(c, prm, i, j, 4, 1)
            has_x = self._cx(prm, i) > 0.0
            has_y = self._cy(prm, j) > 0.0
            self.mx[c, i, j] = ti.select(has_x, mxs * inv_dx, 0.0)
            self.my[c, i, j] = ti.select(has_y, mys * inv_dy, 0.0)
            fx = 0
            if i > 0:
                fx |= self.hf[c, i - 1, j, 1]
            if i < nx - 1:
                fx |= self.hf[c, i, j, 0]
            fy = 0
            if j > 0:
                fy |= self.hf[c, i, j - 1, 3]
            if j < ny - 1:
                fy |= self.hf[c, i, j, 2]
            if ti.static(self.breakable):
                if (fx & BROKEN_BIT) != 0:
                    self.intact_x[c, i, j] = 0
                    self._joint_broke(c, prm, i, j, 0)
                if (fy & BROKEN_BIT) != 0:
                    self.intact_y[c, i, j] = 0
                    self._joint_broke(c, prm, i, j, 1)
            if record:
                if has_x and (fx & PLASTIC_BIT) != 0:
                    n_y += 1.0
                if has_y and (fy & PLASTIC_BIT) != 0:
                    n_y += 1.0
            if ti.static(self.von_karman):
                self._plate_gather_links(c, prm, i, j)
            if j < ny - 1 and i < nx - 1:
                # twist cell (i, j): the points of its bottom and top x links and left and right y links
                tw = 0.0
                for e in ti.static(range(2)):
                    jj = j + e
                    tw += self._link_sum(c, prm, i, jj, 0, 5) / (int(jj > 0) + int(jj < ny - 1))
                    ii = i + e
                    tw += self._link_sum(c, prm, ii, j, 2, 5) / (int(ii > 0) + int(ii < nx - 1))
                self.mt[c, i, j] = 2.0 * tw * inv_dx * inv_dy
        if record:
            self.diag[c, YIELDED] += n_y

    @ti.func
    def _plate_gather_links(self, c, prm: ti.template(), i, j):
        """Von Karman: the axial forces of the links stored at (i, j) and the shear of cell (i, j)."""
        nx = self._nx(prm)
        ny = self._ny(prm)
        inv_dx = prm[INV_DX]
        inv_dy = prm[INV_DY]
        # x link (i, j): its own points' N_x, and the y points at its two nodes (their eps_x is the
        # mean of the x links there); the y link likewise
        if i < nx - 1:
            n = self._link_sum(c, prm, i, j, 0, 0)
            for e in ti.static(range(2)):
                ii = i + e
                cnt = int(ii > 0) + int(ii < nx - 1)
                n += self._node_sum(c, prm, ii, j, 0, 1) / cnt
            n *= inv_dx
            s = (self.w[c, i + 1, j] - self.w[c, i, j]) * inv_dx
            self.nax[c, i, j] = n
            self.qax[c, i, j] = n * s
        if j < ny - 1:
            n = self._link_sum(c, prm, i, j, 2, 1)
            for e in ti.static(range(2)):
                jj = j + e
                cnt = int(jj > 0) + int(jj < ny - 1)
                n += self._node_sum(c, prm, i, jj, 1, 0) / cnt
            n *= inv_dy
            s = (self.w[c, i, j + 1] - self.w[c, i, j]) * inv_dy
            self.nay[c, i, j] = n
            self.qay[c, i, j] = n * s
            # in-plane shear cell (i, j): the points of its four links
            if i < nx - 1:
                t = 0.0
                for e in ti.static(range(2)):
                    jj = j + e
                    t += self._link_sum(c, prm, i, jj, 0, 2) / (int(jj > 0) + int(jj < ny - 1))
                    ii = i + e
                    t += self._link_sum(c, prm, ii, j, 2, 2) / (int(ii > 0) + int(ii < nx - 1))
                wx, wy = self._cell_slopes(c, prm, i, j)
                self.tsh[c, i, j] = t
                self.pwx[c, i, j] = t * wx
                self.pwy[c, i, j] = t * wy
