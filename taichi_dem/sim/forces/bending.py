"""Bending joints: theta from w, M = k theta or the plastic return map, fracture (eqs. 1, 3, 8-14)."""
import taichi as ti

from .plasticity import return_map, return_map_softening
from ..field import Field, I32
from ...model.structure import (D_DX, D_DY, DSX, DSY, DX, DY, ELEMENT_MODE, INV_DX, INV_DY, M0W, NU_D_DXDY, TH0X,
                                TH0Y, THDX, THDY, THICK, THIX, THIY)
from ..ledger import BROKEN, DIAGNOSE, ELASTIC, FRACTURE, MOMENTS, OPERATOR, PLASTIC_WORK, STEP, YIELDED


def bending_fields(S) -> list:
    """The bending joints' moments last applied, plastic state and fracture state (term "bending
    joints")."""
    f = [Field("mx", meaning="x-bending joint moment last applied, weight included [N m]")]
    if not S.beam:
        f.append(Field("my", meaning="y-bending joint moment [N m]"))
    if S.plastic_joints:
        f += [Field("thp_x", meaning="plastic angle of the x joint [rad]"),
              Field("thb_x", reset="TH0X", meaning="furthest backbone angle reached, x joint [rad]")]
        if not S.beam:
            f += [Field("thp_y", meaning="plastic angle of the y joint [rad]"),
                  Field("thb_y", reset="TH0Y", meaning="furthest backbone angle reached, y joint [rad]")]
    if S.breakable:
        f.append(Field("intact_x", I32, reset=1, meaning="1 while the x joint carries moment"))
        if not S.beam:
            f.append(Field("intact_y", I32, reset=1, meaning="1 while the y joint carries moment"))
    return f


def failed_fields(S) -> list:
    """Term "failed elements": whether a node's element has failed (fracture_mode="element")."""
    return [Field("failed", I32, meaning="element mode: the node has failed, all its joints break")] if S.breakable else []


class BendingJoints:
    @ti.func
    def _bending_joint(self, c, theta, cw, k, i, j, tp: ti.template(), tb: ti.template(),
                       intact: ti.template(), mom: ti.template(), breaks, theta0, m0, linear: ti.template(),
                       theta_i, ds):
        """Moment of one bending joint (weight excluded) and its energy bookkeeping.

        breaks: 1 when the joint breaks now (eq. 14: its angle reached theta_d, or in element mode
        a neighbouring element failed). A broken joint carries no moment and its plastic state is
        frozen. The energy it releases is what it held at the previous step plus the work done on
        it since, by the leapfrog's own (trapezoidal) rule: 1/2 M_n (theta_{n+1} - theta_p), with
        M_n the moment it last applied (still in mom). This closes the energy ledger of the
        discrete scheme; 1/2 M_{n+1}^2 / k would count energy that was never put into the joint.
        A softening hinge (Physics.softening; theta_i, ds: its initiation angle and span) follows
        return_map_softening: the work of its softening branch goes to FRACTURE as it is done (the
        crack opening), the hardening part to the plastic work.
        Returns (M, plastic work of this update, weight included) [N m, J].
        """
        m = k * theta
        dwp = 0.0
        live = 1
        if ti.static(self.breakable and not linear):
            live = intact[c, i, j]
        if live == 1:
            if ti.static(self.breakable and not linear):
                if breaks == 1:
                    intact[c, i, j] = 0
                    if ti.static(self.axial_cuts):
                        # a joint of row i has broken: the links of rows i - 1, i test their ends'
                        # joints from now on (_axial_link; set again by a restored state, never cleared)
                        self.row_cut[c, i] = 1
                    if ti.static(not self.poisson):
                        tpv = 0.0
                        if ti.static(self.plastic):
                            tpv = tp[c, i, j]
                        self.diag[c, FRACTURE] += 0.5 * mom[c, i, j] * (theta - tpv)   # mom holds c M_n
                    else:   # Poisson coupling: the joint's energy is not separable; its elastic part
                        self.diag[c, FRACTURE] += cw * 0.5 * m * theta
                    m = 0.0
            if ti.static(self.plastic and not linear and self.softening):
                if breaks == 0:
                    r = return_map_softening(theta, tp[c, i, j], tb[c, i, j], k, theta0, m0, theta_i, ds)
                    m = r[0]
                    tp[c, i, j] = r[1]
                    tb[c, i, j] = r[2]
                    dwp = cw * r[3]
                    if r[4] != 0.0:
                        self.diag[c, FRACTURE] += cw * r[4]
            elif ti.static(self.plastic and not linear):
                if breaks == 0:
                    r = return_map(theta, tp[c, i, j], tb[c, i, j], k, theta0, m0)
                    m = r[0]
                    tp[c, i, j] = r[1]
                    tb[c, i, j] = r[2]
                    dwp = cw * r[3]
        else:
            m = 0.0
        return m, dwp

    @ti.func
    def _breaks_now(self, c, prm: ti.template(), theta, theta_d, i, j, axis: ti.template(), linear: ti.template()):
        """1 if the joint (axis 0: x, 1: y) at node (i, j) breaks at this step (see _bending_joint)."""
        b = 0
        if ti.static(self.breakable and not linear):
            if prm[ELEMENT_MODE] > 0.5:
                b = self.failed[c, i, j]
                if ti.static(axis == 0):
                    if i > 0:
                        b |= self.failed[c, i - 1, j]
                    if i < self._nx(prm) - 1:
                        b |= self.failed[c, i + 1, j]
                else:
                    if j > 0:
                        b |= self.failed[c, i, j - 1]
                    if j < self._ny(prm) - 1:
                        b |= self.failed[c, i, j + 1]
            elif ti.static(self.fracture_length):   # the strain averaged over l (forces.fracture_length)
                fm = 0.0
                if ti.static(axis == 0):
                    fm = self.fmx[c, i, j]
                else:
                    fm = self.fmy[c, i, j]
                if fm >= 1.0:
                    b = 1
            else:
                t = ti.abs(theta)
                if ti.static(self.resultant):
                    # von Karman, section="resultant": the surface strain |eps| + h/2 |kappa| of
                    # the links at the node (eps_d = theta_d h / 2d), as a layered point's rule
                    t += self._link_strain_at(c, prm, i, j, axis) * self._strain_angle(prm, axis)
                if t >= theta_d:
                    b = 1
        return b

    @ti.func
    def _strain_angle(self, prm: ti.template(), axis: ti.template()):
        """2 d / h: the joint angle [rad] per unit surface strain of a link of length d along axis
        (eq. 14, theta_d = 2 eps_d d / h). (Its division does not depend on the node: the compiler
        takes it out of the loops, a division per joint would cost as much as the joint's test.)"""
        d = prm[DX]
        if ti.static(axis == 1):
            d = prm[DY]
        return 2.0 * d / prm[THICK]

    @ti.func
    def _link_strain_at(self, c, prm: ti.template(), i, j, axis: ti.template()):
        """The larger |eps| of the links along axis (0: x, 1: y) that meet at node (i, j) (their
        strains at t_n, MembraneJoints._link_strains_row)."""
        e = 0.0
        if ti.static(axis == 0):
            if i > 0:
                e = ti.abs(self.lex[c, i - 1, j])
            if i < self._nx(prm) - 1:
                e = ti.max(e, ti.abs(self.lex[c, i, j]))
        else:
            if j > 0:
                e = ti.abs(self.ley[c, i, j - 1])
            if j < self._ny(prm) - 1:
                e = ti.max(e, ti.abs(self.ley[c, i, j]))
        return e

    @ti.func
    def _bending_joints_at(self, c, prm: ti.template(), i, j, tx, ty, interior: ti.template(), record,
                           linear: ti.template()):
        """The x and y bending joints of node (i, j) from their angles [rad]: moments into mx, my.

        interior (compile time): 0 < i < nx-1 and 0 < j < ny-1, full joints and tributary lengths.
        Returns (elastic energy [J] if record, plastic work [J], yielded joints if record), which
        the row sums and adds to the ledger once (a global add per joint would cost more than
        the joint).
        """
        e_el = 0.0
        w_p = 0.0
        n_y = 0.0
        cx = 1.0
        a = prm[DX]
        b = prm[DY]
        if ti.static(not interior):
            cx = self._cx(prm, i)
            a = self._a(prm, i)
            b = self._b(prm, j)
        kx = prm[D_DX] * b   # D b_j / dx
        mx = 0.0
        thi_x, ds_x, thi_y, ds_y = 0.0, 0.0, 0.0, 0.0   # a softening hinge's theta_i and Delta
        if ti.static(self.softening):
            thi_x, ds_x = prm[THIX], prm[DSX]
            if ti.static(not self.beam):
                thi_y, ds_y = prm[THIY], prm[DSY]
        if cx > 0.0:
            if ti.static(self.plastic or self.breakable):
                bx = self._breaks_now(c, prm, tx, prm[THDX], i, j, 0, linear)
                mx, dw = self._bending_joint(c, tx, cx, kx, i, j, self._thp_x, self._thb_x, self._intact_x,
                                             self.mx, bx, prm[TH0X], prm[M0W] * b, linear, thi_x, ds_x)
                w_p += dw
            else:
                mx = kx * tx
        if ti.static(not self.beam):
            cy = 1.0
            if ti.static(not interior):
                cy = self._cy(prm, j)
            ky = prm[D_DY] * a   # D a_i / dy
            my = 0.0
            if cy > 0.0:
                if ti.static(self.plastic or self.breakable):
                    by = self._breaks_now(c, prm, ty, prm[THDY], i, j, 1, linear)
                    my, dw = self._bending_joint(c, ty, cy, ky, i, j, self._thp_y, self._thb_y, self._intact_y,
                                                 self.my, by, prm[TH0Y], prm[M0W] * a, linear, thi_y, ds_y)
                    w_p += dw
                else:
                    my = ky * ty
            if ti.static(self.poisson):  # Poisson coupling (elastic plates only)
                if cx > 0.0 and cy > 0.0:
                    cpl = prm[NU_D_DXDY] * a * b   # nu D a_i b_j / (dx dy)
                    mx += cpl * ty * (1.0 / cx)
                    my += cpl * tx * (1.0 / cy)
            self.my[c, i, j] = cy * my
            if record:
                if cy > 0.0:
                    if ti.static(self.plastic or self.breakable):
                        e_el += 0.5 * cy * my * my / ky   # M = k (theta - theta_p), or 0 when broken
                    else:
                        e_el += 0.5 * cy * my * ty        # M = k theta (+ the Poisson coupling)
        self.mx[c, i, j] = cx * mx
        if record:
            if cx > 0.0:
                if ti.static(self.plastic or self.breakable):
                    e_el += 0.5 * cx * mx * mx / kx
                else:
                    e_el += 0.5 * cx * mx * tx
            if ti.static(self.plastic_joints):   # (layered sections count theirs in _section_joints_row)
                if self.thb_x[c, i, j] > prm[TH0X]:
                    n_y += 1.0
                if ti.static(not self.beam):
                    if self.thb_y[c, i, j] > prm[TH0Y]:
                        n_y += 1.0
        return ti.Vector([e_el, w_p, n_y])

    # ------------------------------------------------------------------ terms (sim.terms)
    @ti.func
    def bending_joints(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "bending joints": the x and y joints of row i; linear (their elastic moments,
        whatever the joint law) in the passes OPERATOR and MOMENTS."""
        linear = ti.static(mode == OPERATOR or mode == MOMENTS)
        inner = ti.static((mode == STEP or mode == DIAGNOSE) and not (self.plastic or self.breakable))
        self._bending_row(c, prm, i, rec, linear, inner)

    @ti.func
    def broken_joints(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "broken joints": the broken bending joints of row i counted (passes that record)."""
        self._count_broken_row(c, prm, i)

    @ti.func
    def failed_elements(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "failed elements" (fracture_mode="element", small mode's joints)."""
        self._mark_failed_row(c, prm, i)

    @ti.func
    def _bending_row(self, c, prm: ti.template(), i, record, linear: ti.template(), inner: ti.template()):
        """The bending joints of row i (eqs. 1, 3, 8-14).

        inner (compile time; the time step of an elastic plate): the inner nodes of a row run
        through a loop without edge tests, which LLVM vectorises; the other modes, and the joint
        law with plasticity or fracture, compile the general loop only (less to compile).
        """
        acc = ti.Vector([0.0, 0.0, 0.0])   # elastic energy, plastic work, yielded joints of the row
        if ti.static(not self.beam and inner):
            if 0 < i and i < self._nx(prm) - 1:
                last = self._ny(prm) - 1
                inv_dx = prm[INV_DX]
                inv_dy = prm[INV_DY]
                acc += self._bending_joints_at(c, prm, i, 0, self._theta_x(c, prm, i, 0), self._theta_y(c, prm, i, 0),
                                        False, record, linear)
                # inner nodes: no edge tests (LLVM vectorises this loop); a step that records
                # takes a copy with the flag at run time, the others one without it
                if ti.static(self.record_at_run_time):
                    acc += self._bending_inner(c, prm, i, last, inv_dx, inv_dy, record, linear)
                elif record == 0:
                    acc += self._bending_inner(c, prm, i, last, inv_dx, inv_dy, 0, linear)
                else:
                    acc += self._bending_inner(c, prm, i, last, inv_dx, inv_dy, 1, linear)
                acc += self._bending_joints_at(c, prm, i, last, self._theta_x(c, prm, i, last),
                                        self._theta_y(c, prm, i, last), False, record, linear)
            else:
                for j in range(self._ny(prm)):
                    acc += self._bending_joints_at(c, prm, i, j, self._theta_x(c, prm, i, j), self._theta_y(c, prm, i, j),
                                            False, record, linear)
        elif ti.static(not self.beam):
            for j in range(self._ny(prm)):
                acc += self._bending_joints_at(c, prm, i, j, self._theta_x(c, prm, i, j), self._theta_y(c, prm, i, j),
                                        False, record, linear)
        else:
            acc += self._bending_joints_at(c, prm, i, 0, self._theta_x(c, prm, i, 0), 0.0, False, record, linear)
        self._add_to_ledger(c, acc, record)

    @ti.func
    def _bending_inner(self, c, prm: ti.template(), i, last, inv_dx, inv_dy, record, linear: ti.template()):
        """The joints of nodes 1 .. last - 1 of an inner row i (no edge tests); their energies."""
        acc = ti.Vector([0.0, 0.0, 0.0])
        for j in range(1, last):
            w_c = self.w[c, i, j]
            tx = (self.w[c, i + 1, j] - 2.0 * w_c + self.w[c, i - 1, j]) * inv_dx
            ty = (self.w[c, i, j + 1] - 2.0 * w_c + self.w[c, i, j - 1]) * inv_dy
            acc += self._bending_joints_at(c, prm, i, j, tx, ty, True, record, linear)
        return acc

    @ti.func
    def _add_to_ledger(self, c, acc, record):
        if record:
            self.diag[c, ELASTIC] += acc[0]
            if ti.static(self.plastic):
                self.diag[c, YIELDED] += acc[2]
        if ti.static(self.plastic):
            self.diag[c, PLASTIC_WORK] += acc[1]

    @ti.func
    def _count_broken_row(self, c, prm: ti.template(), i):
        """Broken bending joints of row i into the BROKEN counter."""
        n = 0.0
        for j in range(self._ny(prm)):
            if self._cx(prm, i) > 0.0 and self.intact_x[c, i, j] == 0:
                n += 1.0
            if ti.static(not self.beam):
                if self._cy(prm, j) > 0.0 and self.intact_y[c, i, j] == 0:
                    n += 1.0
        self.diag[c, BROKEN] += n

    @ti.func
    def _mark_failed_row(self, c, prm: ti.template(), i):
        """Element mode: an element (node) fails when one of its intact joints reaches theta_d;
        every joint that involves a failed element then breaks (_breaks_now). Nothing in joint mode.
        With failed_elements="vanish" the element also stops meeting the ball, and the energy its
        contact held is released into FRACTURE (sim.forces.contact._released_contact)."""
        if prm[ELEMENT_MODE] > 0.5:
            self._mark_failed_elements_of_row(c, prm, i)

    @ti.func
    def _mark_failed_elements_of_row(self, c, prm: ti.template(), i):
        for j in range(self._ny(prm)):
            was = self.failed[c, i, j]
            f = was
            if self._cx(prm, i) > 0.0 and self.intact_x[c, i, j] == 1:
                if ti.abs(self._theta_x(c, prm, i, j)) >= prm[THDX]:
                    f = 1
            if ti.static(not self.beam):
                if self._cy(prm, j) > 0.0 and self.intact_y[c, i, j] == 1:
                    if ti.abs(self._theta_y(c, prm, i, j)) >= prm[THDY]:
                        f = 1
            if ti.static(self.with_ball):
                if f == 1 and was == 0:
                    # failed_elements="vanish": the contact it held goes with it (0 otherwise)
                    self.diag[c, FRACTURE] += self._released_contact(c, prm, i, j)
            self.failed[c, i, j] = f
