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
are the exact gradient of this energy: each joint has its axial force N = E h b eps and N times
its slope, each cell T = G h dx dy gamma and T w_x, T w_y. Where the links are these joints (the
elastic plate, and the resultant links below: Program.gathered) the pass of row i sums, node by
node, what its links and cells do to node (i, j) and to node (i + 1, j) (fields fm*, fd*), so the
node update reads two values per displacement; otherwise (section points, Poisson's cells) each
joint stores its forces and the node update gathers them from the joints around it. Both in
:meth:`_membrane_forces` (called from the node update, after all joints of its rows are known).

With plasticity or fracture (Structure.sections) the links carry layered sections instead of the
elastic axial joints and the bending joints of small mode. Each link (i, j)-(i+1, j) is a
segment with one strain eps and two section points, one at each end: the end at node n has
(eps, kappa_n), kappa_n = theta_n / dx the curvature of the bending joint at n (0 where there is
none: a simply supported or free edge). Each section point is a layered elastic-plastic section
(taichi_dem.sim.forces.section) of weight dx / 2, so the stored energy is
U = sum over links and ends of dx / 2 u(eps, kappa_n), and its exact gradient gives

    link axial force  N = (N_end0 + N_end1) / 2,
    bending moment    M_n = (M of the section points at n) / 2   (one point on a clamped edge: the
                      edge joint counts half, as in small mode).

Elastic, this is exactly the axial + bending joints of the elastic mode (no hourglass: eps is the
link's own, kappa the node's own). Fracture (eq. 14 on the surface strain): a section point breaks
when |eps| + h/2 |kappa| reaches eps_d (with eps = 0, |theta| = 2 eps_d dx / h: eq. 14); from then
on it carries neither moment nor axial force. It releases what it held plus the leapfrog's last-step
work, u_n dx/2 + dx/4 (N_n (eps - eps_n) + M_n (kappa - kappa_n)) (as a bending joint does in small
mode). A bending joint is intact while both its section points are; a twist cell (and its in-plane
shear cell) breaks when a crack reaches one of its corners. Element mode: an element fails when one
of its section points reaches eps_d, and every section point of the bending joints that involve it
breaks (so the links next to it carry nothing).
"""
import taichi as ti

from .plane_section import HS as PLATE_HS, RANGE as PLANE_RANGE, fibre_values as plane_fibre_values
from .section import LAYERS, RANGE, fibre_values, section_energy, section_update
from .stress_resultant import POINT_VALUES, resultant_energy, resultant_update
from ..field import Field, I32
from ...model.structure import (DT, DX, DY, EH, ELEMENT_MODE, EPS_D, EPS_DY, GH, HARD_K, HARD_N, HELD, INV_DX, INV_DY,
                                EPS_PF, NUEH, RATE_D, RATE_Q, SIG0, THDX, THDY, THICK)
from ..ledger import BROKEN, ELASTIC, FRACTURE, MEMBRANE, PLASTIC_WORK, YIELDED

# flags of a section point (hf_x, hf_y): broken; a fibre has yielded; a fibre's accumulated plastic
# strain has reached the fracture plastic strain (Material.fracture_plastic_strain): it breaks at its
# next update; its bending joint has broken (another point of the joint broke): it breaks at its next
# update too (a joint breaks as a whole, so no point goes on carrying axial force across a cracked joint)
BROKEN_BIT, PLASTIC_BIT, DOOMED_BIT, JOINT_BIT = 1, 2, 4, 8



def membrane_fields(S) -> list:
    """The links' axial forces, the shear cells and what the links and cells add to the nodes
    (term "membrane links"; von Karman kinematics, also read by the section points)."""
    if not S.von_karman:
        return []
    f = [Field("nax", meaning="axial force of the x link (i, j)-(i+1, j) [N]")]
    if not S.gathered:
        f.append(Field("qax", meaning="... times its slope (w[i+1,j] - w[i,j]) / dx [N]"))
    else:
        # the membrane forces on node (i, j) from the links and cells of row i (fm*) and on node
        # (i + 1, j) (fd*), [N] (_membrane_joints_at)
        f += [Field(n, meaning="membrane force gathered on the node [N]", state=False) for n in ("fmu", "fmw", "fdu", "fdw")]
        if not S.beam:
            f += [Field(n, meaning="membrane force gathered on the node [N]", state=False) for n in ("fmv", "fdv")]
    if S.axial_yield:
        f.append(Field("epx", meaning="plastic strain of the x link (section=\"resultant\")"))
    if S.axial_cuts:
        f.append(Field("cut_x", I32, meaning="its ends cut by broken joints (bit 0: at i, bit 1: at i+1)"))
    if not S.beam:
        f += [Field("nay", meaning="axial force of the y joint (i, j)-(i, j+1) [N]"),
              Field("tsh", meaning="shear cell: T = G h dx dy gamma [N m]")]
        if not S.gathered:
            f += [Field("qay", meaning="... times its slope [N]"),
                  Field("pwx", meaning="the shear cell's T w_x"), Field("pwy", meaning="the shear cell's T w_y")]
        if S.axial_yield:
            f.append(Field("epy", meaning="plastic strain of the y link"))
        if S.axial_cuts:
            f.append(Field("cut_y", I32, meaning="its ends cut by broken joints (bit 0: at j, bit 1: at j+1)"))
        if S.poisson:
            # the cell's Poisson coupling: the axial force it adds to each of its x links
            # (1/2 nu E h dy eps_y,cell / (1 - nu^2)) and y links, and those times the slopes of its
            # bottom, top x links and left, right y links [N]
            f += [Field(n, meaning="a cell's Poisson coupling [N]") for n in ("ncx", "ncy", "qcb", "qct", "qcl", "qcr")]
    return f


def link_strain_fields(S) -> list:
    """Term "link strains" (section="resultant"): the links' strains at t_n."""
    if not S.resultant:
        return []
    f = [Field("lex", meaning="strain of the x link (i, j)-(i+1, j) at t_n", state=False)]
    if not S.beam:
        f.append(Field("ley", meaning="strain of the y link (i, j)-(i, j+1) at t_n", state=False))
    return f


def section_fields(S) -> list:
    """Term "section points": per link (stored at its first node) and end, point q = 2 direction +
    end: [N, M, eps, kappa] of its last update at 4 q (von Mises points: r, s, u at PLATE_HS q), its
    flags (BROKEN_BIT, PLASTIC_BIT, ...), the fibres' plastic strains (then accumulated plastic
    strains and hardening where kept), the elastic range."""
    if not S.sections:
        return []
    nd = 1 if S.beam else 2
    f = [Field("hs", width=PLATE_HS * 4 if S.von_mises else 8 * nd, meaning="section point values"),
         Field("hf", I32, width=2 * nd, meaning="section point flags")]
    if S.plastic and S.stress_resultant:   # a point's plastic state, no fibres (forces.stress_resultant)
        f.append(Field("ep", width=2 * nd * POINT_VALUES, meaning="the points' plastic state"))
    elif S.plastic:
        per_fibre = plane_fibre_values(S.hardening) if S.von_mises else fibre_values(S.hardening, S.plastic_fracture)
        f += [Field("ep", width=2 * nd * LAYERS * per_fibre, meaning="the fibres' plastic state"),
              Field("er", width=2 * nd * (PLANE_RANGE if S.von_mises else RANGE), meaning="the points' elastic range")]
    return f


class MembraneJoints:
    # ------------------------------------------------------------------ terms (sim.terms)
    @ti.func
    def membrane_links(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "membrane links": the elastic or resultant links and shear cells of row i."""
        self._membrane_row(c, prm, i, rec)

    @ti.func
    def link_strains(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "link strains" (section="resultant"): the strains of the links of row i at t_n."""
        self._link_strains_row(c, prm, i)

    @ti.func
    def section_points(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "section points": the links of row i through their layered sections (or von Mises
        points)."""
        self._section_row(c, prm, i, rec)

    @ti.func
    def section_joints(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "section joints": the bending joints of row i from their section points."""
        self._section_joints_row(c, prm, i, rec)

    @ti.func
    def failed_section_elements(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "failed elements of the sections" (fracture_mode="element", layered sections)."""
        self._mark_failed_sections_row(c, prm, i)

    @ti.func
    def _membrane_row(self, c, prm: ti.template(), i, record):
        """The membrane joints of row i: axial x joints (i, j)-(i+1, j), axial y joints
        (i, j)-(i, j+1), shear cells (i..i+1, j..j+1). Energy into the ledger when record.
        The inner nodes of an inner row (every link's ends have joints, every joint has both
        links) take a loop without edge tests; a step that records takes a copy with the flag
        at run time, the others one without it."""
        acc = ti.Vector([0.0, 0.0, 0.0])   # stored energy, plastic work, released energy of the row
        ny = self._ny(prm)
        later = ti.select(self.step_n[c] > 0, 1.0, 0.0)
        # the links of the row have an end at a broken joint only where a joint of row i or i + 1
        # has broken (section="resultant"; set by BendingJoints._bending_joint), and so have the
        # twist cells
        cut = 1
        if ti.static(self.axial_cuts):
            cut = self.row_cut[c, i]
            if i < self._nx(prm) - 1:
                cut |= self.row_cut[c, i + 1]
        carry = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0])   # the y link and cell at j - 1 (_membrane_joints_at)
        if ti.static(not self.beam):
            if 1 <= i and i <= self._nx(prm) - 3 and ny >= 4:
                r, carry = self._membrane_joints_at(c, prm, i, 0, record, later, cut, carry, False)
                acc += r
                if record == 0:
                    r, carry = self._membrane_inner(c, prm, i, ny, 0, later, cut, carry)
                    acc += r
                else:
                    r, carry = self._membrane_inner(c, prm, i, ny, 1, later, cut, carry)
                    acc += r
                for j in range(ny - 2, ny):
                    r, carry = self._membrane_joints_at(c, prm, i, j, record, later, cut, carry, False)
                    acc += r
            else:
                for j in range(ny):
                    r, carry = self._membrane_joints_at(c, prm, i, j, record, later, cut, carry, False)
                    acc += r
        else:
            r, carry = self._membrane_joints_at(c, prm, i, 0, record, later, cut, carry, False)
            acc += r
        if record:
            self.diag[c, ELASTIC] += acc[0]
            self.diag[c, MEMBRANE] += acc[0]
        if ti.static(self.axial_yield):
            self.diag[c, PLASTIC_WORK] += acc[1]
        if ti.static(self.breakable):
            self.diag[c, FRACTURE] += acc[2]

    @ti.func
    def _membrane_inner(self, c, prm: ti.template(), i, ny, record, later, cut, carry):
        """Nodes 1 .. ny - 3 of an inner row i (no edge tests); their energies and the carry."""
        acc = ti.Vector([0.0, 0.0, 0.0])
        for j in range(1, ny - 2):
            r, carry_j = self._membrane_joints_at(c, prm, i, j, record, later, cut, carry, True)
            acc += r
            carry = carry_j
        return acc, carry

    @ti.func
    def _membrane_joints_at(self, c, prm: ti.template(), i, j, record, later, cut, carry, interior: ti.template()):
        """The x link, y link and shear cell stored at node (i, j) (those that exist). interior
        (compile time): 1 <= i <= nx - 3 and 1 <= j <= ny - 3, all three exist and every end of
        the links has a joint. later: 1.0 after the first step, cut: 0 where no joint of rows i,
        i + 1 has broken (_axial_link). Returns
        (Vector([stored energy if record, plastic work, released energy]) [J], carry).

        Program.gathered (the links and cells of the elastic plate and the resultant links): the
        forces on the nodes are summed here, node (i, j)'s share into fmu, fmv, fmw and node
        (i + 1, j)'s into fdu, fdv, fdw, so that the node update reads two values per
        displacement instead of the links' and four cells' forces. carry: Vector([T, T w_x, T w_y]
        of the cell (i, j - 1), [N, N s] of the y link (i, j - 1)]) in, the same at j out
        (zeros at j = 0). Otherwise the links' and cells' forces are stored (nax, qax, nay, qay,
        tsh, pwx, pwy) and the node update gathers them (_membrane_forces)."""
        e = 0.0
        wp = 0.0   # plastic work of the resultant links (section="resultant")
        rel = 0.0  # energy released by links cut and shear cells broken at this step
        inv_dx = prm[INV_DX]
        inv_dy = prm[INV_DY]
        nx_, qx_, ny_, qy_, tc, pxc, pyc = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0   # (Program.gathered)
        if ti.static(not self.sections):   # (sections: the links are in _section_row)
            if ti.static(interior) or i < self._nx(prm) - 1:
                s = (self.w[c, i + 1, j] - self.w[c, i, j]) * inv_dx
                n = 0.0
                if ti.static(self.resultant):
                    b = prm[DY]
                    if ti.static(not interior):
                        b = self._b(prm, j)
                    r = self._axial_link(c, prm, i, j, 0, self.lex[c, i, j], b, self._epx, self._cut_x,
                                         self._intact_x, self.nax, record, later, cut, interior)
                    n = r[0]
                    e += r[1]
                    wp += r[2]
                    rel += r[3]
                else:
                    eps = (self.ux[c, i + 1, j] - self.ux[c, i, j]) * inv_dx + 0.5 * s * s
                    n = prm[EH] * self._b(prm, j) * eps          # N = E h b_j eps [N]
                    if record:
                        e += 0.5 * n * eps * prm[DX]
                self.nax[c, i, j] = n
                if ti.static(self.gathered):
                    nx_ = n
                    qx_ = n * s
                else:
                    self.qax[c, i, j] = n * s
        if ti.static(not self.beam):
            if ti.static(not self.sections):
                if ti.static(interior) or j < self._ny(prm) - 1:
                    s = (self.w[c, i, j + 1] - self.w[c, i, j]) * inv_dy
                    n = 0.0
                    if ti.static(self.resultant):
                        a = prm[DX]
                        if ti.static(not interior):
                            a = self._a(prm, i)
                        r = self._axial_link(c, prm, i, j, 1, self.ley[c, i, j], a, self._epy, self._cut_y,
                                             self._intact_y, self.nay, record, later, cut, interior)
                        n = r[0]
                        e += r[1]
                        wp += r[2]
                        rel += r[3]
                    else:
                        eps = (self.uy[c, i, j + 1] - self.uy[c, i, j]) * inv_dy + 0.5 * s * s
                        n = prm[EH] * self._a(prm, i) * eps
                        if record:
                            e += 0.5 * n * eps * prm[DY]
                    self.nay[c, i, j] = n
                    if ti.static(self.gathered):
                        ny_ = n
                        qy_ = n * s
                    else:
                        self.qay[c, i, j] = n * s
            if ti.static(interior) or (j < self._ny(prm) - 1 and i < self._nx(prm) - 1):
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
                if ti.static(self.breakable):
                    # the shear cell breaks with its twist cell (_cell_cracked), releasing
                    # what it held plus the last step's work, 1/2 T_n gamma (as a twist cell;
                    # T_n = 0 once broken; none broken where no joint of rows i, i + 1 has)
                    if cut == 1:
                        if self.intact_t[c, i, j] == 0:
                            rel += 0.5 * self.tsh[c, i, j] * g
                            t = 0.0
                            g = 0.0
                self.tsh[c, i, j] = t
                if ti.static(self.gathered):
                    tc = t
                    pxc = t * wx
                    pyc = t * wy
                else:
                    self.pwx[c, i, j] = t * wx
                    self.pwy[c, i, j] = t * wy
                if record:
                    e += 0.5 * t * g
                if ti.static(self.poisson):
                    # plane stress with nu: the cell couples the means of its two x links'
                    # and two y links' strains, U_c = nu E h / (1 - nu^2) dx dy eps_x eps_y
                    sb = (w10 - w00) * inv_dx
                    st = (w11 - w01) * inv_dx
                    sl = (w01 - w00) * inv_dy
                    sr = (w11 - w10) * inv_dy
                    exc = 0.5 * ((self.ux[c, i + 1, j] - self.ux[c, i, j] + self.ux[c, i + 1, j + 1]
                                  - self.ux[c, i, j + 1]) * inv_dx + 0.5 * (sb * sb + st * st))
                    eyc = 0.5 * ((self.uy[c, i, j + 1] - self.uy[c, i, j] + self.uy[c, i + 1, j + 1]
                                  - self.uy[c, i + 1, j]) * inv_dy + 0.5 * (sl * sl + sr * sr))
                    nxc = 0.5 * prm[NUEH] * prm[DY] * eyc
                    nyc = 0.5 * prm[NUEH] * prm[DX] * exc
                    self.ncx[c, i, j] = nxc
                    self.ncy[c, i, j] = nyc
                    # times the slopes of the bottom and top x links, left and right y links
                    # (stored: the node update must not read w, which it is updating)
                    self.qcb[c, i, j] = nxc * sb
                    self.qct[c, i, j] = nxc * st
                    self.qcl[c, i, j] = nyc * sl
                    self.qcr[c, i, j] = nyc * sr
                    if record:
                        e += prm[NUEH] * prm[DX] * prm[DY] * exc * eyc
        out = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0])
        if ti.static(self.gathered):
            # -dU/d(u, v, w) of node (i, j) and of node (i + 1, j) from the x link (i, j), the y
            # links (i, j - 1), (i, j) and the cells (i, j - 1), (i, j) (the cell (ci, cj) pulls its
            # corner (sx, sy) = +-1 with -(sy T / 2dy, sx T / 2dx, sx T w_y / 2dx + sy T w_x / 2dy))
            hx = 0.5 * inv_dx
            hy = 0.5 * inv_dy
            if ti.static(self.beam):
                self.fmu[c, i, j] = nx_
                self.fmw[c, i, j] = qx_
                self.fdu[c, i, j] = -nx_
                self.fdw[c, i, j] = -qx_
            else:
                t_p, px_p, py_p, ny_p, qy_p = carry[0], carry[1], carry[2], carry[3], carry[4]
                self.fmu[c, i, j] = nx_ + hy * (tc - t_p)
                self.fmv[c, i, j] = ny_ - ny_p + hx * (tc + t_p)
                self.fmw[c, i, j] = qx_ + qy_ - qy_p + hx * (pyc + py_p) + hy * (pxc - px_p)
                self.fdu[c, i, j] = -nx_ + hy * (tc - t_p)
                self.fdv[c, i, j] = -hx * (tc + t_p)
                self.fdw[c, i, j] = -qx_ - hx * (pyc + py_p) + hy * (pxc - px_p)
                out = ti.Vector([tc, pxc, pyc, ny_, qy_])
        return ti.Vector([e, wp, rel]), out

    @ti.func
    def _link_strains_row(self, c, prm: ti.template(), i):
        """The strains at t_n of the links of row i, x (i, j)-(i+1, j) into lex and y (i, j)-(i, j+1)
        into ley (section="resultant": the joints' fracture rule and the links' own law read them;
        computed once per step). Needs w, u, v of rows i and i+1 only."""
        for j in range(self._ny(prm)):
            if i < self._nx(prm) - 1:
                e, s = self._link_x(c, prm, i, j)
                self.lex[c, i, j] = e
            if ti.static(not self.beam):
                if j < self._ny(prm) - 1:
                    e, s = self._link_y(c, prm, i, j)
                    self.ley[c, i, j] = e

    @ti.func
    def _axial_link(self, c, prm: ti.template(), i, j, axis: ti.template(), eps, b, ep_f: ti.template(),
                    cut_f: ti.template(), intact_f: ti.template(), n_f: ti.template(), record, later, cut,
                    interior: ti.template()):
        """The resultant axial link (section="resultant") stored at (i, j) along axis (0: x, 1: y),
        at strain eps, tributary width b [m], with its direction's fields: plastic strains ep_f,
        cut ends cut_f, the bending joints' intact flags intact_f and the axial forces n_f (the
        last step's, read for the release). later: 1.0 after the first step (0: there is no last
        step, nothing to release). cut: 0 where no joint of the link's rows has broken (an inner
        link then has no end cut and its fields are not read). interior (compile time): both ends
        have a joint.
        Returns Vector([N [N], stored energy [J] (when record), plastic work of this step [J],
        energy released by an end cut now [J]]).

        Elastic-perfectly plastic in N: N = E h b (eps - eps_p), |N| <= N_p = sigma_0 h b (the
        return mapping puts the excess into eps_p; its work N_p |d eps_p| d). Fracture: an end of
        the link is cut once the bending joint at that node has broken (the joint's rule counts
        this link's surface strain, BendingJoints._breaks_now), or, at a node without a joint, once
        |eps| reaches eps_d (theta_d h / 2d, the strain of the joint's rule); the link keeps a
        weight of 1 - (cut ends) / 2 (as a layered link keeps the point at its intact end), and
        an end cut now releases its share of what the link held plus the last step's work,
        (dw / w) d N_n (eps - eps_p) / 2 (N_n the force it last applied, weight included)."""
        d = prm[DX]
        theta_d = prm[THDX]
        if ti.static(axis == 1):
            d = prm[DY]
            theta_d = prm[THDY]
        ehb = prm[EH] * b
        ep = 0.0
        if ti.static(self.axial_yield):
            ep = ep_f[c, i, j]
        weight = 1.0
        out = ti.Vector([0.0, 0.0, 0.0, 0.0])
        # (branches, not selects: a cut or a link that yields is rare, and a loop without branches
        # did more work than the branches cost, with no vectorising for it)
        if ti.static(self.axial_cuts):
            if ti.static(not interior) or cut == 1:
                old = cut_f[c, i, j]
                # an end is cut where its joint has broken (a node without a joint keeps intact = 1)
                new = old | (1 - intact_f[c, i, j]) | ((1 - intact_f[c, i + 1 - axis, j + axis]) << 1)
                if ti.static(not interior):
                    for e in ti.static(range(2)):
                        joint = 0.0
                        if ti.static(axis == 0):
                            joint = self._cx(prm, i + e)
                        else:
                            joint = self._cy(prm, j + e)
                        if joint <= 0.0 and ti.abs(eps) * self._strain_angle(prm, axis) >= theta_d:
                            new |= 1 << e
                cuts = (new & 1) + (new >> 1)
                weight = 1.0 - 0.5 * cuts
                if new != old:
                    cut_f[c, i, j] = new
                    was = (old & 1) + (old >> 1)
                    if was < 2:
                        # (w_old - w) / w_old of what it held: (cuts - was) / (2 - was)
                        out[3] = later * (cuts - was) / (2.0 - was) * 0.5 * d * n_f[c, i, j] * (eps - ep)
        if weight > 0.0:
            n = ehb * (eps - ep)
            if ti.static(self.axial_yield):
                # the return map in strain: |eps - eps_p| <= sigma_0 h / (E h)
                over = ti.abs(eps - ep) - prm[SIG0] * prm[THICK] / prm[EH]
                if over > 0.0:
                    n_p = prm[SIG0] * prm[THICK] * b
                    sg = ti.select(eps - ep > 0.0, 1.0, -1.0)
                    ep += sg * over
                    ep_f[c, i, j] = ep
                    n = sg * n_p
                    out[2] = weight * n_p * over * d
            out[0] = weight * n
            if record:
                out[1] = weight * 0.5 * n * (eps - ep) * d   # N^2 / (2 E h b) d, N = E h b (eps - eps_p)
        return out

    @ti.func
    def _membrane_forces(self, c, prm: ti.template(), i, j, interior: ti.template()):
        """-dU_membrane/d(w, u, v) at node (i, j) from the joint forces of this step [N].
        interior (compile time): every neighbour exists (no bounds tests: the node update's
        inner loop stays free of branches)."""
        fw = 0.0
        fu = 0.0
        fv = 0.0
        if ti.static(self.gathered):   # summed by the links' rows (_membrane_joints_at)
            fu = self.fmu[c, i, j]
            fw = self.fmw[c, i, j]
            if ti.static(not self.beam):
                fv = self.fmv[c, i, j]
            if ti.static(interior) or i > 0:
                fu += self.fdu[c, i - 1, j]
                fw += self.fdw[c, i - 1, j]
                if ti.static(not self.beam):
                    fv += self.fdv[c, i - 1, j]
        else:   # each joint's stored forces, from the joints around the node
            if ti.static(interior) or i > 0:
                fu -= self.nax[c, i - 1, j]
                fw -= self.qax[c, i - 1, j]
            if ti.static(interior) or i < self._nx(prm) - 1:
                fu += self.nax[c, i, j]
                fw += self.qax[c, i, j]
            if ti.static(not self.beam):
                if ti.static(interior) or j > 0:
                    fv -= self.nay[c, i, j - 1]
                    fw -= self.qay[c, i, j - 1]
                if ti.static(interior) or j < self._ny(prm) - 1:
                    fv += self.nay[c, i, j]
                    fw += self.qay[c, i, j]
                hx = 0.5 * prm[INV_DX]
                hy = 0.5 * prm[INV_DY]
                # the node is a corner of up to four cells
                for di, dj in ti.static(ti.ndrange(2, 2)):
                    ci = i - 1 + di
                    cj = j - 1 + dj
                    if ti.static(interior) or (0 <= ci and ci < self._nx(prm) - 1 and 0 <= cj
                                               and cj < self._ny(prm) - 1):
                        fu, fv, fw = self._cell_on_node(c, prm, ci, cj, di, dj, hx, hy, fu, fv, fw)
        return fw, fu, fv

    @ti.func
    def _cell_on_node(self, c, prm: ti.template(), ci, cj, di: ti.template(), dj: ti.template(), hx, hy, fu, fv, fw):
        """The forces of shear cell (ci, cj) on its corner node (ci + 1 - di, cj + 1 - dj), added to
        (fu, fv, fw); (sx, sy) = +-1: which corner the node is (+1: the cell's i+1, j+1 corner)."""
        sx = ti.static(1.0 - 2.0 * di)
        sy = ti.static(1.0 - 2.0 * dj)
        t = self.tsh[c, ci, cj]
        fu -= sy * hy * t
        fv -= sx * hx * t
        fw -= sx * hx * self.pwy[c, ci, cj] + sy * hy * self.pwx[c, ci, cj]
        if ti.static(self.poisson):
            # the cell's coupling forces on its x link and y link through this node (the node is
            # their second node where sx, sy = +1; its x link in the cell is the top one where
            # dj = 0, its y link the right one where di = 0)
            qx = self.qct[c, ci, cj] if ti.static(dj == 0) else self.qcb[c, ci, cj]
            qy = self.qcr[c, ci, cj] if ti.static(di == 0) else self.qcl[c, ci, cj]
            fu -= sx * self.ncx[c, ci, cj]
            fv -= sy * self.ncy[c, ci, cj]
            fw -= sx * qx + sy * qy
        return fu, fv, fw

    @ti.func
    def _held(self, prm: ti.template(), i, j):
        """(hu, hv): 1 where the node's u, v is held at zero by an in-plane edge condition (column
        HELD + edge: 1 held, both; 2 sliding, the component normal to the edge)."""
        hu = 0
        hv = 0
        cx = 0.0
        if i == 0:
            cx = prm[HELD + 0]
        elif i == self._nx(prm) - 1:
            cx = prm[HELD + 1]
        hu |= int(cx > 0.5)
        hv |= int(cx > 0.5 and cx < 1.5)
        if ti.static(not self.beam):
            cy = 0.0
            if j == 0:
                cy = prm[HELD + 2]
            elif j == self._ny(prm) - 1:
                cy = prm[HELD + 3]
            hv |= int(cy > 0.5)
            hu |= int(cy > 0.5 and cy < 1.5)
        return hu, hv

    # ------------------------------------------------------------------ layered sections (Structure.sections)
    @ti.func
    def _link_x(self, c, prm: ti.template(), i, j):
        """(eps, slope) of the x link (i, j)-(i+1, j)."""
        s = (self.w[c, i + 1, j] - self.w[c, i, j]) * prm[INV_DX]
        return (self.ux[c, i + 1, j] - self.ux[c, i, j]) * prm[INV_DX] + 0.5 * s * s, s

    @ti.func
    def _link_y(self, c, prm: ti.template(), i, j):
        """(eps, slope) of the y link (i, j)-(i, j+1)."""
        s = (self.w[c, i, j + 1] - self.w[c, i, j]) * prm[INV_DY]
        return (self.uy[c, i, j + 1] - self.uy[c, i, j]) * prm[INV_DY] + 0.5 * s * s, s

    @ti.func
    def _reaches_eps_d(self, prm: ti.template(), eps, kappa, axis, f):
        """1 if a section point of a link along axis (0: x, 1: y; run-time) with flags f meets its
        fracture rule: its surface strain |eps| + h/2 |kappa| has reached that link's eps_d, or
        (Material.fracture_plastic_strain) its last update took a fibre's accumulated plastic strain
        to the fracture plastic strain."""
        b = 0
        if ti.static(self.breakable):
            if ti.static(self.plastic_fracture):
                b = int((f & DOOMED_BIT) != 0)
            else:
                b = int(ti.abs(eps) + 0.5 * prm[THICK] * ti.abs(kappa) >= ti.select(axis == 0, prm[EPS_D], prm[EPS_DY]))
        return b

    @ti.func
    def _section_point(self, c, prm: ti.template(), i, j, q, eps, kappa, b, d, brk):
        """Section point q = 2 * direction + end (direction 0: x link, 1: y link; end 0 at the
        link's first node, 1 at its second) of the link stored at (i, j), at strain eps and
        curvature kappa, width b, link length d [m]. brk = 1: it breaks now whatever its strain
        (element mode). Returns Vector([N [N], M [N m], plastic work [J], stored energy [J],
        membrane part N^2 / (2 E h b) of it [J]]), the energies the point's, weight d/2 included.
        A point that breaks adds its release to FRACTURE. (One call site for the four points of a
        node: the layered law is compiled once, not four times.)"""
        out = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0])
        f = self.hf[c, i, j, q]
        if (f & BROKEN_BIT) == 0:
            young = prm[EH] / prm[THICK]
            h = prm[THICK]
            virgin = int((f & PLASTIC_BIT) == 0)
            if ti.static(self.breakable):
                if brk == 1 or (f & JOINT_BIT) != 0 or self._reaches_eps_d(prm, eps, kappa, q // 2, f) == 1:
                    e_n = self.hs[c, i, j, 4 * q + 2]
                    k_n = self.hs[c, i, j, 4 * q + 3]
                    work = 0.25 * d * (self.hs[c, i, j, 4 * q] * (eps - e_n) + self.hs[c, i, j, 4 * q + 1] * (kappa - k_n))
                    if self.step_n[c] == 0:   # no step before: it holds its energy at this state
                        e_n = eps
                        k_n = kappa
                        work = 0.0
                    u_n = 0.0
                    if ti.static(self.plastic and self.stress_resultant):
                        u_n = resultant_energy(self.ep, c, i, j, ti.static(self.fibre) * q, e_n, k_n, young, h, b, virgin)
                    elif ti.static(self.plastic):
                        u_n = section_energy(self.ep, c, i, j, ti.static(self.fibre) * q, e_n, k_n, young, h, b, virgin)
                    else:
                        u_n = 0.5 * b * young * h * (e_n * e_n + h * h / 12.0 * k_n * k_n)
                    self.diag[c, FRACTURE] += 0.5 * d * u_n + work
                    f = f | BROKEN_BIT
                    self.hf[c, i, j, q] = f
                    for k in ti.static(range(4)):
                        self.hs[c, i, j, 4 * q + k] = 0.0
            if (f & BROKEN_BIT) == 0:
                r = ti.Vector([0.0] * 8)   # section_update's result
                if ti.static(self.plastic):
                    law = ti.Vector([prm[HARD_K], prm[HARD_N], prm[RATE_D], prm[RATE_Q]])
                    e_o = 0.0
                    k_o = 0.0
                    if ti.static(self.rate):      # the previous state: where a fibre's flow in this step starts
                        e_o = self.hs[c, i, j, 4 * q + 2]
                        k_o = self.hs[c, i, j, 4 * q + 3]
                    if ti.static(self.stress_resultant):   # one surface in (N, M): no fibres
                        r = resultant_update(self.ep, c, i, j, ti.static(self.fibre) * q, eps, kappa, young, prm[SIG0],
                                             h, b, virgin, law, prm[DT], self.hs[c, i, j, 4 * q],
                                             self.hs[c, i, j, 4 * q + 1], ti.static(self.hard), ti.static(self.rate))
                    else:
                        r = section_update(self.ep, self.er, c, i, j, ti.static(self.fibre) * q, RANGE * q, eps, kappa,
                                           young, prm[SIG0], h, b, virgin, law, prm[DT], e_o, k_o, ti.static(self.hard),
                                           ti.static(self.rate), ti.static(self.accum))
                    if virgin == 1 and r[4] > 0.5:
                        f = f | PLASTIC_BIT
                        self.hf[c, i, j, q] = f
                    if ti.static(self.plastic_fracture):
                        if r[6] >= prm[EPS_PF]:
                            self.hf[c, i, j, q] = f | DOOMED_BIT
                else:
                    ei = young * h * h * h / 12.0
                    r = ti.Vector([b * young * h * eps, b * ei * kappa, 0.0,
                                   0.5 * b * (young * h * eps * eps + ei * kappa * kappa), 0.0, 0.0, 0.0, 0.0])
                self.hs[c, i, j, 4 * q] = r[0]
                self.hs[c, i, j, 4 * q + 1] = r[1]
                self.hs[c, i, j, 4 * q + 2] = eps
                self.hs[c, i, j, 4 * q + 3] = kappa
                half = 0.5 * d
                out = ti.Vector([r[0], r[1], half * r[2], half * r[3], half * r[0] * r[0] / (2.0 * young * h * b)])
        return out

    @ti.func
    def _hinge_failed_x(self, c, prm: ti.template(), i, j):
        """Element mode: 1 if the x bending joint at (i, j) involves a failed element."""
        b = 0
        if ti.static(self.breakable):
            if prm[ELEMENT_MODE] > 0.5:
                b = self.failed[c, i, j]
                if i > 0:
                    b |= self.failed[c, i - 1, j]
                if i < self._nx(prm) - 1:
                    b |= self.failed[c, i + 1, j]
        return b

    @ti.func
    def _hinge_failed_y(self, c, prm: ti.template(), i, j):
        b = 0
        if ti.static(self.breakable):
            if prm[ELEMENT_MODE] > 0.5:
                b = self.failed[c, i, j]
                if j > 0:
                    b |= self.failed[c, i, j - 1]
                if j < self._ny(prm) - 1:
                    b |= self.failed[c, i, j + 1]
        return b

    @ti.func
    def _section_row(self, c, prm: ti.template(), i, record):
        """The links of row i with their section points: x links (i, j)-(i+1, j), y links
        (i, j)-(i, j+1). Their axial forces into nax/qax, nay/qay; the section points' moments stay
        in hs for _section_joints_row. Plastic work into the ledger, energies when record.
        (Von Mises points on a plate: forces.plate_points.)"""
        if ti.static(self.von_mises):
            self._plate_points_row(c, prm, i, record)
        else:
            self._uniaxial_section_row(c, prm, i, record)

    @ti.func
    def _uniaxial_section_row(self, c, prm: ti.template(), i, record):
        acc = ti.Vector([0.0, 0.0, 0.0])   # plastic work, stored energy, membrane part
        nd = ti.static(1 if self.beam else 2)
        for j in range(self._ny(prm)):
            ex, sx = 0.0, 0.0
            ey, sy = 0.0, 0.0
            kx0, kx1, ky0, ky1 = 0.0, 0.0, 0.0, 0.0
            bx0, bx1, by0, by1 = 0, 0, 0, 0
            has_x = i < self._nx(prm) - 1
            has_y = False
            if has_x:
                ex, sx = self._link_x(c, prm, i, j)
                kx0 = self._theta_x(c, prm, i, j) * prm[INV_DX]
                kx1 = self._theta_x(c, prm, i + 1, j) * prm[INV_DX]
                bx0 = self._hinge_failed_x(c, prm, i, j)
                bx1 = self._hinge_failed_x(c, prm, i + 1, j)
            if ti.static(not self.beam):
                has_y = j < self._ny(prm) - 1
                if has_y:
                    ey, sy = self._link_y(c, prm, i, j)
                    ky0 = self._theta_y(c, prm, i, j) * prm[INV_DY]
                    ky1 = self._theta_y(c, prm, i, j + 1) * prm[INV_DY]
                    by0 = self._hinge_failed_y(c, prm, i, j)
                    by1 = self._hinge_failed_y(c, prm, i, j + 1)
            nx_ = 0.0
            ny_ = 0.0
            for q in range(2 * nd):
                y = q >= 2
                end = q % 2
                if ti.select(y, has_y, has_x):
                    eps = ti.select(y, ey, ex)
                    kappa = ti.select(y, ti.select(end == 1, ky1, ky0), ti.select(end == 1, kx1, kx0))
                    brk = ti.select(y, ti.select(end == 1, by1, by0), ti.select(end == 1, bx1, bx0))
                    b = ti.select(y, self._a(prm, i), self._b(prm, j))
                    d = ti.select(y, prm[DY], prm[DX])
                    r = self._section_point(c, prm, i, j, q, eps, kappa, b, d, brk)
                    if y:
                        ny_ += 0.5 * r[0]
                    else:
                        nx_ += 0.5 * r[0]
                    acc += ti.Vector([r[2], r[3], r[4]])
            if has_x:
                self.nax[c, i, j] = nx_
                self.qax[c, i, j] = nx_ * sx
            if ti.static(not self.beam):
                if has_y:
                    self.nay[c, i, j] = ny_
                    self.qay[c, i, j] = ny_ * sy
        if ti.static(self.plastic):
            self.diag[c, PLASTIC_WORK] += acc[0]
        if record:
            self.diag[c, ELASTIC] += acc[1]
            self.diag[c, MEMBRANE] += acc[2]

    @ti.func
    def _section_joints_row(self, c, prm: ti.template(), i, record):
        """The bending joints of row i from the section points at their node: M = half the sum of
        their moments (mx, my; none where the node has no joint), intact while all its points are;
        yielded joints counted when record. (Von Mises points on a plate: forces.plate_points, the
        links' and cells' forces too.)"""
        if ti.static(self.von_mises):
            self._plate_gather_row(c, prm, i, record)
        else:
            self._uniaxial_joints_row(c, prm, i, record)

    @ti.func
    def _uniaxial_joints_row(self, c, prm: ti.template(), i, record):
        n_y = 0.0
        for j in range(self._ny(prm)):
            m = 0.0
            f = 0
            if i > 0:
                m += self.hs[c, i - 1, j, 5]
                f |= self.hf[c, i - 1, j, 1]
            if i < self._nx(prm) - 1:
                m += self.hs[c, i, j, 1]
                f |= self.hf[c, i, j, 0]
            has = self._cx(prm, i) > 0.0
            self.mx[c, i, j] = ti.select(has, 0.5 * m, 0.0)
            if ti.static(self.breakable):
                if (f & BROKEN_BIT) != 0:
                    self.intact_x[c, i, j] = 0
                    self._joint_broke(c, prm, i, j, 0)
            if ti.static(self.plastic):
                if record and has and (f & PLASTIC_BIT) != 0:
                    n_y += 1.0
            if ti.static(not self.beam):
                m = 0.0
                f = 0
                if j > 0:
                    m += self.hs[c, i, j - 1, 13]
                    f |= self.hf[c, i, j - 1, 3]
                if j < self._ny(prm) - 1:
                    m += self.hs[c, i, j, 9]
                    f |= self.hf[c, i, j, 2]
                has = self._cy(prm, j) > 0.0
                self.my[c, i, j] = ti.select(has, 0.5 * m, 0.0)
                if ti.static(self.breakable):
                    if (f & BROKEN_BIT) != 0:
                        self.intact_y[c, i, j] = 0
                        self._joint_broke(c, prm, i, j, 1)
                if ti.static(self.plastic):
                    if record and has and (f & PLASTIC_BIT) != 0:
                        n_y += 1.0
        if ti.static(self.plastic):
            if record:
                self.diag[c, YIELDED] += n_y

    @ti.func
    def _joint_broke(self, c, prm: ti.template(), i, j, axis: ti.template()):
        """The bending joint along axis (0: x, 1: y) at node (i, j) has broken: every point of it
        that is still intact breaks at its next update (JOINT_BIT), releasing what it holds then.
        A joint is one section cut through the node: once cracked it carries neither moment nor,
        through its points, axial force, so a link whose joints at both ends have broken is cut
        off (its nodes then move as run.ensemble's "detached" says)."""
        if ti.static(axis == 0):
            if i > 0:
                self._joint_point_breaks(c, i - 1, j, 1)
            if i < self._nx(prm) - 1:
                self._joint_point_breaks(c, i, j, 0)
        else:
            if j > 0:
                self._joint_point_breaks(c, i, j - 1, 3)
            if j < self._ny(prm) - 1:
                self._joint_point_breaks(c, i, j, 2)

    @ti.func
    def _joint_point_breaks(self, c, i, j, q):
        f = self.hf[c, i, j, q]
        if (f & BROKEN_BIT) == 0:
            self.hf[c, i, j, q] = f | JOINT_BIT

    @ti.func
    def _mark_failed_sections_row(self, c, prm: ti.template(), i):
        """Element mode: an element fails when one of the intact section points at its node
        reaches eps_d (then every point of the joints that involve it breaks, _hinge_failed_x/y)."""
        if prm[ELEMENT_MODE] > 0.5:
            for j in range(self._ny(prm)):
                was = self.failed[c, i, j]
                f = was
                kx = self._theta_x(c, prm, i, j) * prm[INV_DX]
                if i > 0:
                    if (self.hf[c, i - 1, j, 1] & BROKEN_BIT) == 0:
                        eps, s = self._link_x(c, prm, i - 1, j)
                        f |= self._reaches_eps_d(prm, eps, kx, 0, self.hf[c, i - 1, j, 1])
                if i < self._nx(prm) - 1:
                    if (self.hf[c, i, j, 0] & BROKEN_BIT) == 0:
                        eps, s = self._link_x(c, prm, i, j)
                        f |= self._reaches_eps_d(prm, eps, kx, 0, self.hf[c, i, j, 0])
                if ti.static(not self.beam):
                    ky = self._theta_y(c, prm, i, j) * prm[INV_DY]
                    if j > 0:
                        if (self.hf[c, i, j - 1, 3] & BROKEN_BIT) == 0:
                            eps, s = self._link_y(c, prm, i, j - 1)
                            f |= self._reaches_eps_d(prm, eps, ky, 1, self.hf[c, i, j - 1, 3])
                    if j < self._ny(prm) - 1:
                        if (self.hf[c, i, j, 2] & BROKEN_BIT) == 0:
                            eps, s = self._link_y(c, prm, i, j)
                            f |= self._reaches_eps_d(prm, eps, ky, 1, self.hf[c, i, j, 2])
                if ti.static(self.with_ball):
                    if f == 1 and was == 0:
                        self.diag[c, FRACTURE] += self._released_contact(c, prm, i, j)
                self.failed[c, i, j] = f
