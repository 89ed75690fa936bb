"""State in Taichi fields and one kernel stage per physical step.

A step reads like the algorithm (paper eqs. 1-7, 12, 14):

    bending_joint_moments   theta from w, M = k theta or the plastic return map, fracture
    twisting_joint_moments  twist of each cell, its moment (elastic), broken with a crack
    ball_contact            Hertz (or linear) contact of the rigid ball with element spheres
    equivalent_shear        Q from the joint moments, m dv/dt = sum Q + loads + contact, leapfrog

Physics a scene does not use is removed at compile time (``ti.static``) and its fields are
never allocated: a beam has no y joints and no twist cells, an elastic scene no plastic angles,
no intact flags and no ball.
"""

import math

import numpy as np
import taichi as ti

from .plasticity import return_map
from .plate import CLAMPED, FREE

# indices of the diagnostics vector
KE, KE_MOD, ELASTIC, PLASTIC_WORK, FRACTURE, CONTACT_E, EXT_WORK, BALL_KE, BALL_KE_MOD, \
    CONTACT_FORCE, YIELDED, BROKEN, N_DIAG = range(13)
_CUMULATIVE = (PLASTIC_WORK, FRACTURE, EXT_WORK)

START, STEP, DIAGNOSE, OPERATOR = range(4)
NO_BAD_STEP = 2**31 - 1


@ti.data_oriented
class PlateSolver:
    """Fields and kernels of one simulation. Built by :class:`taichi_dem.Simulation`."""

    def __init__(self, plate, *, load_nodes, ball, fracture_mode, chunk, dt):
        mat = plate.material
        self.nx, self.ny = plate.shape
        self.beam = plate.is_beam
        self.dx = float(plate.dx)
        self.dy = float(plate.dy)
        self.h = float(plate.thickness)
        self.D = float(plate.rigidity)
        self.nu = 0.0 if self.beam else float(mat.poisson)
        self.rho_h = float(mat.density * plate.thickness)
        self.ly = float(plate.size[1])
        self.e_x0, self.e_x1 = plate.edge_code("x0"), plate.edge_code("x1")
        self.e_y0, self.e_y1 = (FREE, FREE) if self.beam else (plate.edge_code("y0"), plate.edge_code("y1"))
        self.kt = 2.0 * (1.0 - self.nu) * self.D / (self.dx * self.dy)  # twist: T = kt * c [N]
        # compile-time constants that keep divisions out of the inner loops
        self.inv_dx, self.inv_dy = 1.0 / self.dx, 1.0 / self.dy
        self.D_dx, self.D_dy = self.D / self.dx, self.D / self.dy
        self.nu_D_dxdy = self.nu * self.D / (self.dx * self.dy)
        self.plastic = mat.plastic
        self.breakable = mat.breakable
        # joint weights at the ends (1/2 for a clamped edge, 0: no joint), compile-time constants
        self.cx0 = 0.5 if self.e_x0 == CLAMPED else 0.0
        self.cx1 = 0.5 if self.e_x1 == CLAMPED else 0.0
        self.cy0 = 0.5 if self.e_y0 == CLAMPED else 0.0
        self.cy1 = 0.5 if self.e_y1 == CLAMPED else 0.0
        self.m0_per_width = self.theta0_x = self.theta0_y = 0.0
        self.theta_d_x = self.theta_d_y = 0.0
        self.element_mode = self.breakable and fracture_mode == "element"
        if self.plastic:
            # M0 per unit joint width, theta_0 = M0/k = 2 sigma_0 d / (E h)   (eq. 11)
            self.m0_per_width = float(mat.yield_stress * self.h**2 / 6.0)
            self.theta0_x = self.m0_per_width * self.dx / self.D
            self.theta0_y = self.m0_per_width * self.dy / self.D
        if self.breakable:
            # theta_d = 2 eps_d d_e / h   (eq. 14)
            self.theta_d_x = 2.0 * mat.fracture_strain * self.dx / self.h
            self.theta_d_y = 2.0 * mat.fracture_strain * self.dy / self.h
        self.load_nodes = tuple(load_nodes)
        self.n_loads = len(self.load_nodes)
        self.chunk = int(chunk)
        self.dt = float(dt)
        self.with_ball = ball is not None
        if self.with_ball:
            self.ball_radius = float(ball.radius)
            self.ball_mass = float(ball.mass)
            self.r_e = float(ball.element_radius if ball.element_radius is not None
                             else 0.5 * min(self.dx, self.dy if not self.beam else self.dx))
            self.hertz = ball.contact_law == "hertz"
            if self.hertz:
                e_star = ball.contact_modulus if ball.contact_modulus is not None else \
                    mat.young / (1.0 - self.nu**2)
                r_star = self.ball_radius * self.r_e / (self.ball_radius + self.r_e)
                self.k_contact = float(4.0 / 3.0 * e_star * math.sqrt(r_star))
            else:
                self.k_contact = float(ball.contact_stiffness)
            reach = self.ball_radius + self.r_e
            self.win = int(math.ceil(reach / self.dx)) + 1
            self.win_y = 0 if self.beam else int(math.ceil(reach / self.dy)) + 1
        self._allocate()

    # ------------------------------------------------------------------ fields
    def _allocate(self):
        nx, ny = self.nx, self.ny
        fb = ti.FieldsBuilder()
        # the i32 fields live in a tree of their own: on Taichi's SPIR-V backends (Vulkan, Metal,
        # OpenGL) fields of mixed i32/f64 trees can alias each other (taichi#8803)
        fbi = ti.FieldsBuilder()

        real = ti.lang.impl.get_runtime().default_fp  # f64 (td.init default) or f32 if asked

        def node_field(dtype=real):
            f = ti.field(dtype)
            (fbi if dtype == ti.i32 else fb).dense(ti.ij, (nx, ny)).place(f)
            return f

        self.w = node_field()        # deflection w_ij [m] at t_n
        self.v = node_field()        # velocity [m/s] at t_{n-1/2} (leapfrog)
        self.force = node_field()    # total nodal force [N] written by diagnose/operator passes
        self.mx = node_field()       # x-bending joint moment, weight included [N m]
        if not self.beam:
            self.my = node_field()   # y-bending joint moment [N m]
            self.mt = ti.field(real)  # twist cell generalised force T = dU/dc [N]
            fb.dense(ti.ij, (nx - 1, ny - 1)).place(self.mt)
        if self.plastic:
            self.thp_x = node_field()  # plastic angle of the x joint [rad]
            self.thb_x = node_field()  # furthest backbone angle reached, x joint [rad]
            if not self.beam:
                self.thp_y = node_field()
                self.thb_y = node_field()
        if self.breakable:
            self.intact_x = node_field(ti.i32)  # 1 while the x joint carries moment
            if not self.beam:
                self.intact_y = node_field(ti.i32)
                self.intact_t = ti.field(ti.i32)
                fbi.dense(ti.ij, (nx - 1, ny - 1)).place(self.intact_t)
            if self.element_mode:
                self.failed = node_field(ti.i32)  # element (node) has failed: all its joints break
        if self.with_ball:
            self.fc = node_field()                    # contact force on the node [N] (z)
            self.ball_x = ti.Vector.field(3, real)  # ball centre [m]
            self.ball_v = ti.Vector.field(3, real)  # ball velocity [m/s] at t_{n-1/2}
            self.ball_f = ti.Vector.field(3, real)  # contact force on the ball [N]
            fb.place(self.ball_x, self.ball_v, self.ball_f)
        if self.n_loads:
            self.load_values = ti.field(real)       # F_l at the steps of the current chunk [N]
            fb.dense(ti.ij, (self.chunk + 1, self.n_loads)).place(self.load_values)
        self.diag = ti.field(ti.f64)                  # energies and counters, see N_DIAG
        fb.dense(ti.i, N_DIAG).place(self.diag)
        self.bad_step = ti.field(ti.i32)              # first step with a non-finite deflection
        fbi.place(self.bad_step)
        self._tree = fb.finalize()
        self._itree = fbi.finalize()
        # template arguments of the joint law; a scene without the physics passes w, never read
        for name in ("thp_x", "thb_x", "intact_x", "thp_y", "thb_y", "intact_y"):
            setattr(self, "_" + name, getattr(self, name, self.w))
        self.bad_step[None] = NO_BAD_STEP
        if self.plastic:
            self.thb_x.fill(self.theta0_x)
            if not self.beam:
                self.thb_y.fill(self.theta0_y)
        if self.breakable:
            self.intact_x.fill(1)
            if not self.beam:
                self.intact_y.fill(1)
                self.intact_t.fill(1)

    def destroy(self):
        for name in ("_tree", "_itree"):
            if getattr(self, name, None) is not None:
                getattr(self, name).destroy()
                setattr(self, name, None)

    # ------------------------------------------------------------------ geometry helpers
    @ti.func
    def _a(self, i):  # tributary length along x [m]
        a = self.dx
        if i == 0 or i == self.nx - 1:
            a = 0.5 * self.dx
        return a

    @ti.func
    def _b(self, j):  # tributary width along y [m]
        b = self.dy
        if ti.static(not self.beam):
            if j == 0 or j == self.ny - 1:
                b = 0.5 * self.dy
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
    def _theta_x(self, i, j):
        """Bending angle of the x joint at node (i, j) [rad] (0 where there is none)."""
        t = 0.0
        if 0 < i and i < self.nx - 1:
            t = (self.w[i + 1, j] - 2.0 * self.w[i, j] + self.w[i - 1, j]) / self.dx
        elif i == 0:
            if ti.static(self.e_x0 == CLAMPED):  # mirror ghost w[-1] = w[1]
                t = 2.0 * self.w[1, j] / self.dx
        else:
            if ti.static(self.e_x1 == CLAMPED):
                t = 2.0 * self.w[self.nx - 2, j] / self.dx
        return t

    @ti.func
    def _theta_y(self, i, j):
        t = 0.0
        if 0 < j and j < self.ny - 1:
            t = (self.w[i, j + 1] - 2.0 * self.w[i, j] + self.w[i, j - 1]) / self.dy
        elif j == 0:
            if ti.static(self.e_y0 == CLAMPED):
                t = 2.0 * self.w[i, 1] / self.dy
        else:
            if ti.static(self.e_y1 == CLAMPED):
                t = 2.0 * self.w[i, self.ny - 2] / self.dy
        return t

    @ti.func
    def _twist(self, i, j):
        """Cross difference c of cell (i..i+1, j..j+1) [m]; twist angles are c/dy and c/dx."""
        return self.w[i + 1, j + 1] - self.w[i + 1, j] - self.w[i, j + 1] + self.w[i, j]

    # ------------------------------------------------------------------ physics stages
    @ti.func
    def _bending_joint(self, theta, c, k, i, j, tp: ti.template(), tb: ti.template(),
                       intact: ti.template(), mom: ti.template(), breaks, theta0, m0, linear: ti.template()):
        """Moment of one bending joint (weight excluded) and its energy bookkeeping.

        breaks: 1 when the joint breaks now (eq. 14: its angle reached theta_d, or in element mode
        a neighbouring element failed). A broken joint carries no moment and its plastic state is
        frozen. The energy it releases is what it held at the previous step plus the work done on
        it since, by the leapfrog's own (trapezoidal) rule: 1/2 M_n (theta_{n+1} - theta_p), with
        M_n the moment it last applied (still in mom). This closes the energy ledger of the
        discrete scheme; 1/2 M_{n+1}^2 / k would count energy that was never put into the joint.
        """
        m = k * theta
        live = 1
        if ti.static(self.breakable and not linear):
            live = intact[i, j]
        if live == 1:
            if ti.static(self.breakable and not linear):
                if breaks == 1:
                    intact[i, j] = 0
                    if ti.static(self.nu == 0.0):
                        tpv = 0.0
                        if ti.static(self.plastic):
                            tpv = tp[i, j]
                        self.diag[FRACTURE] += 0.5 * mom[i, j] * (theta - tpv)   # mom holds c M_n
                    else:   # Poisson coupling: the joint's energy is not separable; its elastic part
                        self.diag[FRACTURE] += c * 0.5 * m * theta
                    m = 0.0
            if ti.static(self.plastic and not linear):
                if breaks == 0:
                    r = return_map(theta, tp[i, j], tb[i, j], k, theta0, m0)
                    m = r[0]
                    tp[i, j] = r[1]
                    tb[i, j] = r[2]
                    self.diag[PLASTIC_WORK] += c * r[3]
        else:
            m = 0.0
        return m

    @ti.func
    def _breaks_now(self, theta, theta_d, i, j, axis: ti.template(), linear: ti.template()):
        """1 if the joint (axis 0: x, 1: y) at node (i, j) breaks at this step (see _bending_joint)."""
        b = 0
        if ti.static(self.breakable and not linear):
            if ti.static(self.element_mode):
                b = self.failed[i, j]
                if ti.static(axis == 0):
                    if i > 0:
                        b |= self.failed[i - 1, j]
                    if i < self.nx - 1:
                        b |= self.failed[i + 1, j]
                else:
                    if j > 0:
                        b |= self.failed[i, j - 1]
                    if j < self.ny - 1:
                        b |= self.failed[i, j + 1]
            elif ti.abs(theta) >= theta_d:
                b = 1
        return b

    @ti.func
    def _bending_joints_at(self, i, j, tx, ty, interior: ti.template(), record: ti.template(),
                           linear: ti.template()):
        """The x and y bending joints of node (i, j) from their angles [rad]: moments into mx, my.

        interior (compile time): 0 < i < nx-1 and 0 < j < ny-1, full joints and tributary lengths.
        """
        cx = 1.0
        a = self.dx
        b = self.dy
        if ti.static(not interior):
            cx = self._cx(i)
            a = self._a(i)
            b = self._b(j)
        kx = self.D_dx * b   # D b_j / dx
        mx = 0.0
        if cx > 0.0:
            if ti.static(self.plastic or self.breakable):
                bx = self._breaks_now(tx, self.theta_d_x, i, j, 0, linear)
                mx = self._bending_joint(tx, cx, kx, i, j, self._thp_x, self._thb_x, self._intact_x,
                                         self.mx, bx, self.theta0_x, self.m0_per_width * b, linear)
            else:
                mx = kx * tx
        if ti.static(not self.beam):
            cy = 1.0
            if ti.static(not interior):
                cy = self._cy(j)
            ky = self.D_dy * a   # D a_i / dy
            my = 0.0
            if cy > 0.0:
                if ti.static(self.plastic or self.breakable):
                    by = self._breaks_now(ty, self.theta_d_y, i, j, 1, linear)
                    my = self._bending_joint(ty, cy, ky, i, j, self._thp_y, self._thb_y, self._intact_y,
                                             self.my, by, self.theta0_y, self.m0_per_width * a, linear)
                else:
                    my = ky * ty
            if ti.static(self.nu != 0.0):  # Poisson coupling (elastic plates only)
                if cx > 0.0 and cy > 0.0:
                    cpl = self.nu_D_dxdy * a * b   # nu D a_i b_j / (dx dy)
                    mx += cpl * ty * (1.0 / cx)
                    my += cpl * tx * (1.0 / cy)
            self.my[i, j] = cy * my
            if ti.static(record):
                if cy > 0.0:
                    if ti.static(self.nu == 0.0):
                        self.diag[ELASTIC] += 0.5 * cy * my * my / ky
                    else:
                        self.diag[ELASTIC] += 0.5 * cy * my * ty
        self.mx[i, j] = cx * mx
        if ti.static(record):
            if cx > 0.0:
                if ti.static(self.nu == 0.0):
                    self.diag[ELASTIC] += 0.5 * cx * mx * mx / kx
                else:
                    self.diag[ELASTIC] += 0.5 * cx * mx * tx
            if ti.static(self.plastic):
                if self.thb_x[i, j] > self.theta0_x:
                    self.diag[YIELDED] += 1.0
                if ti.static(not self.beam):
                    if self.thb_y[i, j] > self.theta0_y:
                        self.diag[YIELDED] += 1.0

    @ti.func
    def _bending_joint_moments(self, record: ti.template(), linear: ti.template(), inner: ti.template()):
        """theta from w, M = k theta or the plastic return map, fracture (eqs. 1, 3, 8-14).

        inner (compile time; the time step of an elastic plate): the inner nodes of a row run
        through a loop without edge tests, which LLVM vectorises; the other modes, and the joint
        law with plasticity or fracture, compile the general loop only (less to compile).
        """
        if ti.static(self.element_mode and not linear):
            self._mark_failed_elements()
        for i in range(self.nx):
            if ti.static(not self.beam and inner):
                if 0 < i and i < self.nx - 1:
                    last = self.ny - 1
                    self._bending_joints_at(i, 0, self._theta_x(i, 0), self._theta_y(i, 0), False,
                                            record, linear)
                    for j in range(1, last):   # inner nodes: no edge tests (LLVM vectorises this loop)
                        w_c = self.w[i, j]
                        tx = (self.w[i + 1, j] - 2.0 * w_c + self.w[i - 1, j]) * self.inv_dx
                        ty = (self.w[i, j + 1] - 2.0 * w_c + self.w[i, j - 1]) * self.inv_dy
                        self._bending_joints_at(i, j, tx, ty, True, record, linear)
                    self._bending_joints_at(i, last, self._theta_x(i, last), self._theta_y(i, last), False,
                                            record, linear)
                else:
                    for j in range(self.ny):
                        self._bending_joints_at(i, j, self._theta_x(i, j), self._theta_y(i, j), False,
                                                record, linear)
            elif ti.static(not self.beam):
                for j in range(self.ny):
                    self._bending_joints_at(i, j, self._theta_x(i, j), self._theta_y(i, j), False, record, linear)
            else:
                self._bending_joints_at(i, 0, self._theta_x(i, 0), 0.0, False, record, linear)
        if ti.static(record and self.breakable):
            for i in range(self.nx):
                for j in range(self.ny):
                    if self._cx(i) > 0.0 and self.intact_x[i, j] == 0:
                        self.diag[BROKEN] += 1.0
                    if ti.static(not self.beam):
                        if self._cy(j) > 0.0 and self.intact_y[i, j] == 0:
                            self.diag[BROKEN] += 1.0

    @ti.func
    def _mark_failed_elements(self):
        """Element mode: an element (node) fails when one of its intact joints reaches theta_d;
        every joint that involves a failed element then breaks (_breaks_now)."""
        for i in range(self.nx):
            for j in range(self.ny):
                f = self.failed[i, j]
                if self._cx(i) > 0.0 and self.intact_x[i, j] == 1:
                    if ti.abs(self._theta_x(i, j)) >= self.theta_d_x:
                        f = 1
                if ti.static(not self.beam):
                    if self._cy(j) > 0.0 and self.intact_y[i, j] == 1:
                        if ti.abs(self._theta_y(i, j)) >= self.theta_d_y:
                            f = 1
                self.failed[i, j] = f

    @ti.func
    def _cell_cracked(self, i, j):
        """A twist cell breaks when a crack reaches one of its corners (see README)."""
        cracked = 0
        for di, dj in ti.static(ti.ndrange(2, 2)):
            if ti.static(self.element_mode):
                cracked |= self.failed[i + di, j + dj]
            else:
                cracked |= (1 - self.intact_x[i + di, j + dj]) | (1 - self.intact_y[i + di, j + dj])
        return cracked

    @ti.func
    def _twisting_joint_at(self, i, j, c, record: ti.template(), linear: ti.template()):
        """Twist cell (i..i+1, j..j+1) with cross difference c [m]: its generalised force into mt."""
        t = self.kt * c   # T = 2 M_xy / dy with M_xy = (1 - nu) D c / dx   (eq. 2, 4)
        if ti.static(self.breakable and not linear):
            if self.intact_t[i, j] == 1:
                if self._cell_cracked(i, j) == 1:
                    self.intact_t[i, j] = 0
                    # what it held at the last step plus the work done on it since (see _bending_joint)
                    self.diag[FRACTURE] += 0.5 * self.mt[i, j] * c
            if self.intact_t[i, j] == 0:
                t = 0.0
        self.mt[i, j] = t
        if ti.static(record):
            self.diag[ELASTIC] += 0.5 * t * c

    @ti.func
    def _twisting_joint_moments(self, record: ti.template(), linear: ti.template()):
        for i in range(self.nx - 1):
            # the row's first cell outside the loop over the others lets LLVM vectorise that loop
            self._twisting_joint_at(i, 0, self._twist(i, 0), record, linear)
            for j in range(1, self.ny - 1):
                self._twisting_joint_at(i, j, self._twist(i, j), record, linear)

    @ti.func
    def _ball_contact(self, mode: ti.template()):
        self.ball_f[None] = ti.Vector([0.0, 0.0, 0.0])
        xb = self.ball_x[None]
        ic = int(ti.round(xb[0] / self.dx))
        jc = 0
        if ti.static(not self.beam):
            jc = int(ti.round(xb[1] / self.dy))
        nwj = ti.static(self.win_y)
        for a, b in ti.ndrange(2 * self.win + 1, 2 * nwj + 1):
            i = ic - self.win + a
            j = jc - nwj + b
            if 0 <= i and i < self.nx and 0 <= j and j < self.ny:
                yj = 0.5 * self.ly
                if ti.static(not self.beam):
                    yj = j * self.dy
                d = xb - ti.Vector([i * self.dx, yj, self.w[i, j]])
                dist = d.norm()
                delta = self.ball_radius + self.r_e - dist
                if delta > 0.0 and dist > 0.0:
                    f = 0.0
                    e = 0.0
                    if ti.static(self.hertz):
                        f = self.k_contact * delta * ti.sqrt(delta)
                        e = 0.4 * f * delta
                    else:
                        f = self.k_contact * delta
                        e = 0.5 * f * delta
                    n = d / dist
                    self.fc[i, j] = -f * n[2]
                    self.ball_f[None] += f * n
                    if ti.static(mode == DIAGNOSE):
                        self.diag[CONTACT_E] += e
        fb = self.ball_f[None]
        if ti.static(mode == DIAGNOSE):
            self.diag[CONTACT_FORCE] = fb[2]
            vb = self.ball_v[None]
            vn = vb + 0.5 * self.dt * fb / self.ball_mass
            self.diag[BALL_KE] = 0.5 * self.ball_mass * vn.dot(vn)
            self.diag[BALL_KE_MOD] = 0.5 * self.ball_mass * vb.dot(vb + self.dt * fb / self.ball_mass)
        if ti.static(mode == START):
            self.ball_v[None] -= 0.5 * self.dt * fb / self.ball_mass
        if ti.static(mode == STEP):
            self.ball_v[None] += self.dt * fb / self.ball_mass
            self.ball_x[None] += self.dt * self.ball_v[None]

    @ti.func
    def _y_bending_and_twist_sums(self, i, j):
        """y-bending moment difference and twist-cell sum acting on node (i, j) (any node of a plate)."""
        dym = 1.0
        dyp = 1.0
        if ti.static(self.e_y0 == CLAMPED):
            if j == 1:
                dym = 2.0   # d(theta at the clamped edge joint)/dw = 2/dy
        if ti.static(self.e_y1 == CLAMPED):
            if j == self.ny - 2:
                dyp = 2.0
        s = -2.0 * self.my[i, j]
        if j > 0:
            s += dym * self.my[i, j - 1]
        if j < self.ny - 1:
            s += dyp * self.my[i, j + 1]
        t = 0.0
        if i > 0 and j > 0:
            t += self.mt[i - 1, j - 1]
        if i < self.nx - 1 and j < self.ny - 1:
            t += self.mt[i, j]
        if i > 0 and j < self.ny - 1:
            t -= self.mt[i - 1, j]
        if i < self.nx - 1 and j > 0:
            t -= self.mt[i, j - 1]
        return s, t

    @ti.func
    def _node_update(self, i, j, s_y, t, interior: ti.template(), mode: ti.template(), k):
        """Force on node (i, j) from the joint moments (s_y, t: its y-bending and twist parts), loads
        and contact, then the leapfrog update. Returns 1 if the new deflection is not finite.

        interior (compile time): 0 < i < nx-1, 0 < j < ny-1 and no point load on row i.
        """
        fixed = 0
        a = self.dx
        b = self.dy
        if ti.static(not interior):
            fixed = self._fixed(i, j)
            a = self._a(i)
            b = self._b(j)
        f = 0.0
        if fixed == 0:
            dxm = 1.0
            dxp = 1.0
            if ti.static(self.e_x0 == CLAMPED):
                if i == 1:
                    dxm = 2.0   # d(theta at the clamped edge joint)/dw = 2/dx
            if ti.static(self.e_x1 == CLAMPED):
                if i == self.nx - 2:
                    dxp = 2.0
            s = -2.0 * self.mx[i, j]
            if ti.static(interior):
                s += dxm * self.mx[i - 1, j]
                s += dxp * self.mx[i + 1, j]
            else:
                if i > 0:
                    s += dxm * self.mx[i - 1, j]
                if i < self.nx - 1:
                    s += dxp * self.mx[i + 1, j]
            f = -s * self.inv_dx
            if ti.static(not self.beam):
                f -= s_y * self.inv_dy
                f -= t
        if ti.static(mode != OPERATOR):
            if ti.static(self.with_ball):
                f += self.fc[i, j]
                self.fc[i, j] = 0.0
            if ti.static(not interior):
                for l in ti.static(range(self.n_loads)):
                    if i == self.load_nodes[l][0] and j == self.load_nodes[l][1]:
                        f += self.load_values[k, l]
        if fixed == 1:
            f = 0.0
        m = self.rho_h * a * b
        bad = 0
        if ti.static(mode == START):
            self.v[i, j] -= 0.5 * self.dt * f / m
        if ti.static(mode == STEP):
            vn = self.v[i, j] + f * (self.dt / m)
            wn = self.w[i, j] + self.dt * vn
            self.v[i, j] = vn
            self.w[i, j] = wn
            if ti.static(not interior):
                for l in ti.static(range(self.n_loads)):
                    if i == self.load_nodes[l][0] and j == self.load_nodes[l][1]:
                        self.diag[EXT_WORK] += 0.5 * (self.load_values[k, l] + self.load_values[k + 1, l]) \
                            * self.dt * vn
            bad = int(not (ti.abs(wn) <= 1e100))
        if ti.static(mode == DIAGNOSE):
            vh = self.v[i, j]
            vs = vh + 0.5 * self.dt * f / m
            self.diag[KE] += 0.5 * m * vs * vs
            self.diag[KE_MOD] += 0.5 * m * vh * (vh + self.dt * f / m)
            self.force[i, j] = f
        if ti.static(mode == OPERATOR):
            self.force[i, j] = f
        return bad

    @ti.func
    def _plain_row(self, i):
        """1 for a row whose inner nodes take the edge-free path: not an edge row, no point load."""
        plain = int(0 < i and i < self.nx - 1)
        for l in ti.static(range(self.n_loads)):
            if i == self.load_nodes[l][0]:
                plain = 0
        return plain

    @ti.func
    def _equivalent_shear(self, mode: ti.template(), k, n_global):
        """Eqs. (5)-(7): nodal force from the joint moments, then the leapfrog update.

        In the time step the inner nodes of a plain row run through a loop without edge tests,
        which LLVM vectorises; the other modes compile the general loop only.
        """
        for i in range(self.nx):
            bad = 0
            if ti.static(not self.beam and mode == STEP):
                if self._plain_row(i) == 1:
                    last = self.ny - 1
                    s_y, t = self._y_bending_and_twist_sums(i, 0)
                    bad |= self._node_update(i, 0, s_y, t, False, mode, k)
                    dym = 1.0
                    dyp = 1.0
                    for j in range(1, last):   # inner nodes: no edge tests (LLVM vectorises this loop)
                        if ti.static(self.e_y0 == CLAMPED):
                            dym = 1.0 + float(j == 1)   # 2 next to a clamped edge, as above
                        if ti.static(self.e_y1 == CLAMPED):
                            dyp = 1.0 + float(j == last - 1)
                        s_y = -2.0 * self.my[i, j] + dym * self.my[i, j - 1] + dyp * self.my[i, j + 1]
                        t = self.mt[i - 1, j - 1] + self.mt[i, j] - self.mt[i - 1, j] - self.mt[i, j - 1]
                        bad |= self._node_update(i, j, s_y, t, True, mode, k)
                    s_y, t = self._y_bending_and_twist_sums(i, last)
                    bad |= self._node_update(i, last, s_y, t, False, mode, k)
                else:
                    for j in range(self.ny):
                        s_y, t = self._y_bending_and_twist_sums(i, j)
                        bad |= self._node_update(i, j, s_y, t, False, mode, k)
            elif ti.static(not self.beam):
                for j in range(self.ny):
                    s_y, t = self._y_bending_and_twist_sums(i, j)
                    bad |= self._node_update(i, j, s_y, t, False, mode, k)
            else:
                bad |= self._node_update(i, 0, 0.0, 0.0, False, mode, k)
            if bad != 0:
                # a plain min-store, not ti.atomic_min: every writer of one launch stores
                # the same value, and an i32 atomic next to the f64 atomic add above cuts
                # this j loop short on Vulkan (Taichi 1.7.4 + Mesa lavapipe; test_gpu_parity)
                self.bad_step[None] = ti.min(self.bad_step[None], n_global)

    @ti.func
    def _all_stages(self, mode: ti.template(), k, n_global):
        rec = ti.static(mode == DIAGNOSE)
        lin = ti.static(mode == OPERATOR)
        # the time step of an elastic plate takes the edge-free inner loops (_bending_joint_moments)
        inner = ti.static(mode == STEP and not (self.plastic or self.breakable))
        self._bending_joint_moments(rec, lin, inner)
        if ti.static(not self.beam):
            self._twisting_joint_moments(rec, lin)
        if ti.static(self.with_ball and mode != OPERATOR):
            self._ball_contact(mode)
        self._equivalent_shear(mode, k, n_global)

    # ------------------------------------------------------------------ kernels
    @ti.kernel
    def start(self):
        """Half kick v_{-1/2} = v_0 - dt/2 a_0 that starts the leapfrog."""
        if ti.static(self.breakable):
            # the elastic moments of the initial state first: a joint that breaks right away
            # releases the energy it holds (_bending_joint reads the moment last applied)
            self._bending_joint_moments(False, True, False)
            if ti.static(not self.beam):
                self._twisting_joint_moments(False, True)
        self._all_stages(START, 0, 0)

    @ti.kernel
    def advance_one(self, k: ti.i32, n_global: ti.i32):
        """One explicit step: one launch, each stage a parallel loop (large grids, GPUs)."""
        self._all_stages(STEP, k, n_global)

    @ti.kernel
    def advance_fused(self, k0: ti.i32, n: ti.i32, n_global: ti.i32):
        """n steps in one launch with a serial step loop (small grids: launch cost dominates)."""
        ti.loop_config(serialize=True)
        for s in range(n):
            self._all_stages(STEP, k0 + s, n_global + s)

    @ti.func
    def _diagnostics(self):
        for q in ti.static(range(N_DIAG)):
            if ti.static(q not in _CUMULATIVE):
                self.diag[q] = 0.0
        self._all_stages(DIAGNOSE, 0, 0)

    @ti.kernel
    def diagnose(self):
        """Energies, counters and total nodal force at the current time (state unchanged)."""
        self._diagnostics()

    @ti.kernel
    def diagnose_serial(self):
        """diagnose() as one serial task: on small grids its many short parallel loops would each
        cost a thread-pool dispatch (~0.2 ms per sample in all); used with stepping="fused"."""
        ti.loop_config(serialize=True)
        for _ in range(1):
            self._diagnostics()

    @ti.kernel
    def elastic_force(self):
        """force = -K w with the linear elastic joints and no loads (for the eigenvalue estimate)."""
        self._all_stages(OPERATOR, 0, 0)

    @ti.kernel
    def joint_angles(self, tx: ti.types.ndarray(), ty: ti.types.ndarray(), tt: ti.types.ndarray()):
        """Bending angles per node and twist angle c/dy per cell, for output."""
        for i, j in ti.ndrange(self.nx, self.ny):
            tx[i, j] = self._theta_x(i, j)
            if ti.static(not self.beam):
                ty[i, j] = self._theta_y(i, j)
        if ti.static(not self.beam):
            for i, j in ti.ndrange(self.nx - 1, self.ny - 1):
                tt[i, j] = self._twist(i, j) / self.dy
