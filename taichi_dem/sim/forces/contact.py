"""Contact of the rigid ball with the plate's element spheres (Hertz or linear), one case.

The sphere of element (i, j) sits at (x_i, y_j, w) in small mode and at (x_i + u, y_j + v, w) with
von Karman kinematics, where the force along the line of centres acts on all three displacements
(fc, fcu, fcv; where the membrane forces are gathered, Program.gathered, it is added to those of the
node, fmw, fmu, fmv, which the links' pass of the same step has just written) and on the ball.

With failed_elements="vanish" (parameter VANISH) a failed element (element mode) no longer meets
the ball: its sphere is skipped here and its mass point moves on freely. The contact energy it
held when it failed is released into the fracture energy (:meth:`BallContact._released_contact`).
"""
import taichi as ti

from ...model.structure import BALL_M, BALL_R, DT, DX, DY, HERTZ, K_C, LY, R_E, VANISH, WIN, WIN_Y
from ..field import Field
from ..ledger import BALL_KE, BALL_KE_MOD, CONTACT_E, CONTACT_FORCE


def contact_fields(S) -> list:
    """The contact forces on the nodes (term "ball contact"; where the links gather their forces
    on the nodes themselves, Physics.gathered, the contact adds its own to theirs). The ball's
    centre, velocity and force are per case (Program._allocate)."""
    if not S.ball or S.gathered:
        return []
    f = [Field("fc", meaning="contact force on the node [N] (z)")]
    if S.von_karman:
        f.append(Field("fcu", meaning="its x component [N]"))
        if not S.beam:
            f.append(Field("fcv", meaning="its y component [N]"))
    return f


class BallContact:
    @ti.func
    def _contact_law(self, prm: ti.template(), delta):
        """(F [N], stored energy [J]) of an overlap delta > 0 [m]: Hertz K delta^1.5 or linear k delta."""
        f = 0.0
        e = 0.0
        if prm[HERTZ] > 0.5:
            f = prm[K_C] * delta * ti.sqrt(delta)
            e = 0.4 * f * delta
        else:
            f = prm[K_C] * delta
            e = 0.5 * f * delta
        return f, e

    @ti.func
    def _element_displacement(self, c, i, j):
        """(u, v, w) of element (i, j) [m]: w alone in small mode, the sphere moves with the
        in-plane displacements too with von Karman kinematics (3D contact)."""
        d = ti.Vector([0.0, 0.0, self.w[c, i, j]])
        if ti.static(self.von_karman):
            d[0] = self.ux[c, i, j]
            if ti.static(not self.beam):
                d[1] = self.uy[c, i, j]
        return d

    @ti.func
    def _element_velocity(self, c, i, j):
        """Leapfrog velocity (u, v, w) of element (i, j) at t_{n-1/2} [m/s]."""
        d = ti.Vector([0.0, 0.0, self.v[c, i, j]])
        if ti.static(self.von_karman):
            d[0] = self.vux[c, i, j]
            if ti.static(not self.beam):
                d[1] = self.vuy[c, i, j]
        return d

    @ti.func
    def _ball_offset(self, prm: ti.template(), xb, i, j, disp):
        """Ball centre minus the centre of element (i, j) displaced by disp = (u, v, w) [m]."""
        yj = 0.5 * prm[LY]
        if ti.static(not self.beam):
            yj = j * prm[DY]
        return xb - ti.Vector([i * prm[DX], yj, 0.0]) - disp

    @ti.func
    def _meets_ball(self, c, prm: ti.template(), i, j):
        """1 if the sphere of element (i, j) takes part in the contact: always, except a failed
        element with failed_elements="vanish"."""
        m = 1
        if ti.static(self.breakable):
            if prm[VANISH] > 0.5:
                if self.failed[c, i, j] == 1:
                    m = 0
        return m

    @ti.func
    def _contact_at(self, c, prm: ti.template(), xb, i, j):
        """Contact of the ball (centre xb) with element (i, j): (1 if touching else 0, F [N],
        unit normal from the element to the ball, stored energy [J])."""
        hit = 0
        f = 0.0
        e = 0.0
        n = ti.Vector([0.0, 0.0, 0.0])
        if self._meets_ball(c, prm, i, j) == 1:
            d = self._ball_offset(prm, xb, i, j, self._element_displacement(c, i, j))
            dist = d.norm()
            delta = prm[BALL_R] + prm[R_E] - dist
            if delta > 0.0 and dist > 0.0:
                hit = 1
                f, e = self._contact_law(prm, delta)
                n = d / dist
        return hit, f, n, e

    @ti.func
    def ball_contact(self, c, prm: ti.template(), i, mode: ti.template(), rec, adv):
        """Term "ball contact" (over the case: i is not read)."""
        self._ball_contact(c, prm, rec, adv)

    @ti.func
    def _ball_contact(self, c, prm: ti.template(), rec, adv):
        """Contact forces of case c: fc on the nodes, ball_f on the ball; the energies when rec (run
        time); then the ball's leapfrog when adv (run time)."""
        fb = ti.Vector([0.0, 0.0, 0.0])
        xb = self.ball_x[c]
        win = int(prm[WIN])
        ic = int(ti.round(xb[0] / prm[DX]))
        jc = 0
        nwj = 0
        if ti.static(not self.beam):
            jc = int(ti.round(xb[1] / prm[DY]))
            nwj = int(prm[WIN_Y])
        for a in range(2 * win + 1):
            for b in range(2 * nwj + 1):
                i = ic - win + a
                j = jc - nwj + b
                if 0 <= i and i < self._nx(prm) and 0 <= j and j < self._ny(prm):
                    hit, f, n, e = self._contact_at(c, prm, xb, i, j)
                    if hit == 1:
                        if ti.static(self.gathered):
                            # onto the membrane forces this step's links have just summed on the
                            # node (the node update then reads no contact fields)
                            self.fmw[c, i, j] += -f * n[2]
                            self.fmu[c, i, j] += -f * n[0]
                            if ti.static(not self.beam):
                                self.fmv[c, i, j] += -f * n[1]
                        else:
                            self.fc[c, i, j] = -f * n[2]
                            if ti.static(self.von_karman):   # along the line of centres, on u and v too
                                self.fcu[c, i, j] = -f * n[0]
                                if ti.static(not self.beam):
                                    self.fcv[c, i, j] = -f * n[1]
                        fb += f * n
                        if rec:
                            self.diag[c, CONTACT_E] += e
        self.ball_f[c] = fb
        dt = prm[DT]
        mb = prm[BALL_M]
        dvb = dt * fb / mb   # one kick for the diagnostics and the update (see _node_update)
        if rec:
            self.diag[c, CONTACT_FORCE] = fb[2]
            vb = self.ball_v[c]
            vn = vb + 0.5 * dvb
            self.diag[c, BALL_KE] = 0.5 * mb * vn.dot(vn)
            self.diag[c, BALL_KE_MOD] = 0.5 * mb * vb.dot(vb + dvb)
        if adv:
            self.ball_v[c] += dvb
            self.ball_x[c] += dt * self.ball_v[c]

    @ti.func
    def _released_contact(self, c, prm: ti.template(), i, j):
        """Energy [J] released when element (i, j) fails at this pass and (VANISH) stops meeting the
        ball: what its contact held at the previous step plus the work the leapfrog did on it
        since, by its own trapezoidal rule with the force gone now (as a breaking joint's, see
        _bending_joint): E_{n-1} - 1/2 F_{n-1} n_{n-1} . (dx_ball - dx_element). The previous state
        is the current one less dt times the half-step velocities (w_n = w_{n-1} + dt v_{n-1/2}).
        Called before the contact of the pass (the ball's velocity is still v_{n-1/2}); nothing
        at the first step, which has no previous contact."""
        r = 0.0
        if ti.static(self.with_ball):
            if prm[VANISH] > 0.5 and self.step_n[c] > 0:
                dt = prm[DT]
                vb = self.ball_v[c]
                ve = self._element_velocity(c, i, j)
                d = self._ball_offset(prm, self.ball_x[c] - dt * vb, i, j, self._element_displacement(c, i, j) - dt * ve)
                dist = d.norm()
                delta = prm[BALL_R] + prm[R_E] - dist
                if delta > 0.0 and dist > 0.0:
                    f, e = self._contact_law(prm, delta)
                    n = d / dist
                    r = e - 0.5 * f * n.dot(dt * vb - dt * ve)
        return r
