"""Contact of the rigid ball with the plate's element spheres (Hertz or linear), one case."""
import taichi as ti

from ..structure import BALL_M, BALL_R, DT, DX, DY, HERTZ, K_C, LY, R_E, WIN, WIN_Y
from .ledger import BALL_KE, BALL_KE_MOD, CONTACT_E, CONTACT_FORCE, DIAGNOSE, START, STEP


class BallContact:
    @ti.func
    def _ball_contact(self, c, prm, mode: ti.template()):
        """Contact forces of case c: fc on the nodes, ball_f on the ball; then the ball's leapfrog."""
        fb = ti.Vector([0.0, 0.0, 0.0])
        xb = self.ball_x[c]
        win = int(prm[WIN])
        ic = int(ti.round(xb[0] / prm[DX]))
        jc = 0
        nwj = 0
        if ti.static(not self.beam):
            jc = int(ti.round(xb[1] / prm[DY]))
            nwj = int(prm[WIN_Y])
        reach = prm[BALL_R] + prm[R_E]
        for a in range(2 * win + 1):
            for b in range(2 * nwj + 1):
                i = ic - win + a
                j = jc - nwj + b
                if 0 <= i and i < self.nx and 0 <= j and j < self.ny:
                    yj = 0.5 * prm[LY]
                    if ti.static(not self.beam):
                        yj = j * prm[DY]
                    d = xb - ti.Vector([i * prm[DX], yj, self.w[c, i, j]])
                    dist = d.norm()
                    delta = reach - dist
                    if delta > 0.0 and dist > 0.0:
                        f = 0.0
                        e = 0.0
                        if prm[HERTZ] > 0.5:
                            f = prm[K_C] * delta * ti.sqrt(delta)
                            e = 0.4 * f * delta
                        else:
                            f = prm[K_C] * delta
                            e = 0.5 * f * delta
                        n = d / dist
                        self.fc[c, i, j] = -f * n[2]
                        fb += f * n
                        if ti.static(mode == DIAGNOSE):
                            self.diag[c, CONTACT_E] += e
        self.ball_f[c] = fb
        dt = prm[DT]
        mb = prm[BALL_M]
        if ti.static(mode == DIAGNOSE):
            self.diag[c, CONTACT_FORCE] = fb[2]
            vb = self.ball_v[c]
            vn = vb + 0.5 * dt * fb / mb
            self.diag[c, BALL_KE] = 0.5 * mb * vn.dot(vn)
            self.diag[c, BALL_KE_MOD] = 0.5 * mb * vb.dot(vb + dt * fb / mb)
        if ti.static(mode == START):
            self.ball_v[c] -= 0.5 * dt * fb / mb
        if ti.static(mode == STEP):
            self.ball_v[c] += dt * fb / mb
            self.ball_x[c] += dt * self.ball_v[c]
