"""Layered plane-stress section with von Mises fibres (plates with Poisson's ratio, kinematics="von_karman").

A section point of a plate sees the generalised strains of both directions,

    s = (eps_x, eps_y, gamma_xy, kappa_x, kappa_y, 2 kappa_xy)

(membrane strains, curvatures, engineering twist 2 w_xy). Its LAYERS fibres sit where the uniaxial
section's do (taichi_dem.sim.forces.section.layer_z, the exact elastic section), fibre k at z_k
has the strain e_k = (eps_x + z_k kappa_x, eps_y + z_k kappa_y, gamma + z_k 2 kappa_xy) and keeps
its plastic strain (e_p,x, e_p,y, gamma_p) and its accumulated plastic strain a (4 values). Its
stress is plane stress, sigma = C (e - e_p), C = E / (1 - nu^2) [[1, nu, 0], [nu, 1, 0], [0, 0,
(1 - nu) / 2]], inside the von Mises surface

    sigma_vm = sqrt(sigma_x^2 - sigma_x sigma_y + sigma_y^2 + 3 tau^2) <= sigma_y(a, rate)

(sigma_y: sigma_0, hardened isotropically with a and raised by a Cowper-Symonds rate law as the
uniaxial fibres' (section.static_yield; the rate r = Delta a / Delta t)). Associated flow,
backward Euler: Delta e_p = Delta gamma P sigma_n+1, P = 1/3 [[2, -1, 0], [-1, 2, 0], [0, 0, 6]],
Delta a = 2/3 Delta gamma sigma_vm,n+1. In the eigenvectors of C and P the return is explicit
for a given Delta gamma (the plane-stress return mapping of Simo & Taylor),

    (sigma_x + sigma_y)_n+1 = (sigma_x + sigma_y)_trial / (1 + E Delta gamma / (3 (1 - nu))),
    (sigma_y - sigma_x, tau)_n+1 = (sigma_y - sigma_x, tau)_trial / (1 + 2 G Delta gamma),

and Delta gamma is the root of the scalar equation phi = sigma_vm(Delta gamma) - sigma_y(a +
Delta a, Delta a / Delta t) = 0 (phi decreases strictly), found by Newton's method kept in its
bracket. Unloading is elastic. With sigma_y = tau = 0 this is the uniaxial fibre (|sigma_x| <=
sigma_y), so under uniaxial stress the section follows the paper's eq. 12 like the uniaxial one.

Resultants per unit width: N = sum_k w_k sigma_k, M = sum_k w_k z_k sigma_k (N_x, N_y, N_xy, M_x,
M_y, M_xy: the work conjugates of s); stored energy per unit area u = sum_k w_k sigma_k . C^-1
sigma_k / 2; the plastic work of an update is, per fibre, Delta a times the mean of the stress at
which the fibre starts to flow in the step and the one it ends at (as the uniaxial fibres).

A point none of whose fibres has yielded and whose outer fibres (z = +-z_max, where the von Mises
stress of a state linear in z is largest) stay inside sigma_0 takes the closed form of the elastic
section. These are ``ti.func``s used by the solver (sim.forces.membrane) and by
:func:`plane_section_path`, which the tests use, so both run the very same code.
"""
import numpy as np
import taichi as ti

from ..._checks import require_real
from ...backend import ensure_initialized
from ...model.material import Material
from .section import (HARDENING, LAYERS, NEWTON_TOL, PATH_CHUNK, STEP_TOL, Z_MAX, device_arrays, layer_z, path_dt,
                      pow64, rate_threshold, static_yield)


def fibre_values(hardening: str) -> int:
    """Values stored per fibre: e_p,x, e_p,y, gamma_p, a, and under power hardening its hardening
    sigma_y(a) - sigma_0 (so a fibre that stays elastic reads its yield stress, no a^n)."""
    return 5 if hardening == "power" else 4


STRIDE = {code: fibre_values(kind) for kind, code in HARDENING.items()}   # hardening code -> values per fibre
OUT = 12     # plane_section_update's result: 6 resultants, plastic work, energy, yielded, largest a, way, iterations
RANGE = 14   # the elastic range of a point: P0 (3), P1 (3), Q, the state s_r (6), the margin
HS = 13      # values per point in the link field hs (plate_points): r (6, per unit width), s (6), stored energy per unit area


@ti.func
def _vm(sx, sy, t):
    return ti.sqrt(ti.max(sx * sx - sx * sy + sy * sy + 3.0 * t * t, 0.0))


@ti.func
def _stress(ex, ey, g, young, nu):
    c = young / (1.0 - nu * nu)
    return c * (ex + nu * ey), c * (ey + nu * ex), 0.5 * young / (1.0 + nu) * g


@ti.func
def _c_times(a0, a1, a2, young, nu):
    """C a for a strain-like 3-vector (engineering shear)."""
    sx, sy, t = _stress(a0, a1, a2, young, nu)
    return ti.Vector([sx, sy, t])


@ti.func
def return_map(sx, sy, t, alpha, y0, ylim, young, nu, sigma0, law, dt, hard: ti.template(), rate: ti.template()):
    """Plane-stress von Mises return of the trial stress (sx, sy, t) [Pa] of a fibre with
    accumulated plastic strain alpha and static yield stress y0 = sigma_y(alpha); it flows where its
    von Mises stress exceeds ylim (y0, or y0 (1 + x_r) under a rate law: section.rate_threshold).
    Returns Vector([sx, sy, t of the end, Delta gamma [1/Pa], Delta a, static yield stress after,
    Newton iterations]); Delta gamma = 0 if the trial is inside. law = [kh, nh, D, q] as
    section.plastic_increment's. Newton's method on phi(Delta gamma) = sigma_vm - sigma_y (with a
    rate law on u = Delta gamma^(1/q), in which phi is smooth at the origin) stops once |phi| <=
    NEWTON_TOL sigma_y or after a Newton step smaller than STEP_TOL of its unknown."""
    st = _vm(sx, sy, t)
    dg = 0.0
    da = 0.0
    y1 = y0
    its = 0
    if st > ylim:
        c1 = young / (3.0 * (1.0 - nu))
        c2 = young / (1.0 + nu)              # 2 G
        a1 = (sx + sy) * (sx + sy) / 6.0
        a2 = 0.5 * (sy - sx) * (sy - sx) + 2.0 * t * t
        lo = 0.0
        hi = (st / y0 - 1.0) / ti.min(c1, c2)   # there sigma_vm <= y0 <= sigma_y: phi <= 0
        # start: the perfectly plastic root of phi linearised in d with the two stiffnesses
        # weighted by the trial's split between them (exact for c1 = c2; inside [lo, hi])
        d = (st / y0 - 1.0) * (a1 + a2) / (a1 * c1 + a2 * c2)
        if ti.static(rate == 0):
            for it in range(60):
                its += 1
                k1 = 1.0 + c1 * d
                k2 = 1.0 + c2 * d
                xi = a1 / (k1 * k1) + a2 / (k2 * k2)
                vm = ti.sqrt(1.5 * xi)
                dxi = -2.0 * a1 * c1 / (k1 * k1 * k1) - 2.0 * a2 * c2 / (k2 * k2 * k2)
                dvm = 0.75 * dxi / vm
                dal = 2.0 / 3.0 * d * vm
                ddal = 2.0 / 3.0 * (vm + d * dvm)
                yv = static_yield(alpha + dal, sigma0, law[0], law[1], hard)
                phi = vm - yv[0]
                if ti.abs(phi) <= ti.static(NEWTON_TOL) * yv[0]:
                    break           # the stress to NEWTON_TOL
                if phi > 0.0:
                    lo = d
                else:
                    hi = d
                dn = d - phi / (dvm - yv[1] * ddal)
                newton = 1
                if not (dn >= lo and dn <= hi):
                    dn = 0.5 * (lo + hi)
                    newton = 0
                step = ti.abs(dn - d)
                d = dn
                if (newton == 1 and step <= ti.static(STEP_TOL) * d) or hi - lo <= 1e-15 * hi:
                    break
        else:
            # with a rate law phi has an infinite slope at d = 0 (the factor (Delta a / (dt D))^(1/q)):
            # Newton runs on u = d^(1/q), in which phi is smooth (Delta a^(1/q) = u (2/3 sigma_vm)^(1/q))
            cd = dt * law[2]
            q = law[3]
            iq = 1.0 / q
            lo = 0.0
            hi = pow64(hi, iq)
            u = pow64(d, iq)
            for it in range(60):
                its += 1
                d = pow64(u, q)
                k1 = 1.0 + c1 * d
                k2 = 1.0 + c2 * d
                xi = a1 / (k1 * k1) + a2 / (k2 * k2)
                vm = ti.sqrt(1.5 * xi)
                dxi = -2.0 * a1 * c1 / (k1 * k1 * k1) - 2.0 * a2 * c2 / (k2 * k2 * k2)
                dd = q * d / u                        # d d / d u
                dvm = 0.75 * dxi / vm * dd
                dal = 2.0 / 3.0 * d * vm
                ddal = 2.0 / 3.0 * (vm * dd + d * dvm)
                yv = static_yield(alpha + dal, sigma0, law[0], law[1], hard)
                g = pow64(2.0 / 3.0 * vm / cd, iq)     # (Delta a / (dt D))^(1/q) = u g
                dg = g * iq * dvm / vm
                r = 1.0 + u * g
                phi = vm - yv[0] * r
                if ti.abs(phi) <= ti.static(NEWTON_TOL) * yv[0]:
                    break           # the stress to NEWTON_TOL
                if phi > 0.0:
                    lo = u
                else:
                    hi = u
                un = u - phi / (dvm - yv[1] * ddal * r - yv[0] * (g + u * dg))
                newton = 1
                if not (un >= lo and un <= hi):
                    un = 0.5 * (lo + hi)
                    newton = 0
                step = ti.abs(un - u)
                u = un
                if (newton == 1 and step <= ti.static(STEP_TOL) * u) or hi - lo <= 1e-15 * hi:
                    break
            d = pow64(u, q)
        dg = d
        k1 = 1.0 + c1 * dg
        k2 = 1.0 + c2 * dg
        p = (sx + sy) / k1
        m = (sy - sx) / k2
        sx = 0.5 * (p - m)
        sy = 0.5 * (p + m)
        t = t / k2
        da = 2.0 / 3.0 * dg * _vm(sx, sy, t)
        y1 = static_yield(alpha + da, sigma0, law[0], law[1], hard)[0]
    return ti.Vector([sx, sy, t, dg, da, y1, its])


@ti.func
def plane_section_update(ep: ti.template(), er: ti.template(), c, i, j, off, ro, s, young, nu, sigma0, h, virgin,
                         law, dt, s_o, hard: ti.template(), rate: ti.template(), use_range):
    """Fibres of a plane-stress section point, their state at ep[c, i, j, off + STRIDE[hard] k + 0..3]
    (updated; under power hardening also the fibre's hardening sigma_y - sigma_0 at + 4, so a fibre
    that stays elastic reads its yield stress), its elastic range at er[c, i, j, ro:ro + RANGE], at
    the generalised strain s (a 6-vector, see the module) with s_o the point's previous one (the rate law's start of flow).
    Three ways to the same numbers (to round-off), the cheapest that applies:

    - virgin = 1 and the outer fibres stay inside sigma_0: the closed form of the elastic section;
    - a point that has yielded, inside its elastic range (use_range = 1): every fibre stays
      elastic, so the resultants are linear in s with the moments of the plastic strains, P0 =
      sum w_k e_p,k, P1 = sum w_k z_k e_p,k (3-vectors) and Q = sum w_k e_p,k . C e_p,k:
      N = C (h e - P0), M = C (h^3/12 k - P1), u = (h e.Ce + h^3/12 k.Ck - 2 e.C P0 - 2 k.C P1 + Q) / 2
      (e, k the membrane and curvature parts of s). The range: the state s_r of the last
      fibre-by-fibre update and the margin m_r = min_k (sigma_y,k (1 + x_r) - sigma_vm,k) (the
      static yield stress; x_r = 0, or under a rate law the overstress below which a fibre does
      not flow, section.rate_threshold: a point regains its range once its fibres' overstress
      has relaxed below it). A later state
      is inside when vm(C (e - e_r)) + z_max vm(C (k - k_r)) < m_r: the von Mises norm is a
      seminorm, so no fibre's von Mises stress can then have grown by its margin;
    - else the fibres one by one (the return map), which also stores the range.

    Returns Vector([N_x, N_y, N_xy [N/m], M_x, M_y, M_xy [N m/m], plastic work of the update
    [J/m^2], stored energy [J/m^2], 1 if a fibre has yielded at some time, the largest accumulated
    plastic strain of its fibres (the fibres' way, else 0), the way taken: 0 closed form, 1 range,
    2 fibres, the Newton iterations of the fibres' returns]) per unit area."""
    out = ti.Vector([0.0] * OUT)
    zm = ti.static(Z_MAX) * h
    elastic = 0
    inside = 0
    if virgin == 1:
        ax, ay, at = _stress(s[0] + zm * s[3], s[1] + zm * s[4], s[2] + zm * s[5], young, nu)
        bx, by, bt = _stress(s[0] - zm * s[3], s[1] - zm * s[4], s[2] - zm * s[5], young, nu)
        elastic = int(ti.max(_vm(ax, ay, at), _vm(bx, by, bt)) <= sigma0)
    elif use_range == 1:
        dm = _c_times(s[0] - er[c, i, j, ro + 7], s[1] - er[c, i, j, ro + 8], s[2] - er[c, i, j, ro + 9], young, nu)
        dk = _c_times(s[3] - er[c, i, j, ro + 10], s[4] - er[c, i, j, ro + 11], s[5] - er[c, i, j, ro + 12], young, nu)
        inside = int(_vm(dm[0], dm[1], dm[2]) + zm * _vm(dk[0], dk[1], dk[2]) < er[c, i, j, ro + 13])
    if inside == 1:
        i3 = h * h * h / 12.0
        p0 = ti.Vector([er[c, i, j, ro], er[c, i, j, ro + 1], er[c, i, j, ro + 2]])
        p1 = ti.Vector([er[c, i, j, ro + 3], er[c, i, j, ro + 4], er[c, i, j, ro + 5]])
        e = ti.Vector([s[0], s[1], s[2]])
        k = ti.Vector([s[3], s[4], s[5]])
        ce = _c_times(e[0], e[1], e[2], young, nu)
        ck = _c_times(k[0], k[1], k[2], young, nu)
        n = h * ce - _c_times(p0[0], p0[1], p0[2], young, nu)
        m = i3 * ck - _c_times(p1[0], p1[1], p1[2], young, nu)
        u = 0.5 * (h * e.dot(ce) + i3 * k.dot(ck) - 2.0 * p0.dot(ce) - 2.0 * p1.dot(ck) + er[c, i, j, ro + 6])
        out = ti.Vector([n[0], n[1], n[2], m[0], m[1], m[2], 0.0, u, 1.0, 0.0, 1.0, 0.0])
    elif elastic == 1:
        cm = young / (1.0 - nu * nu)
        g = 0.5 * young / (1.0 + nu)
        i3 = h * h * h / 12.0
        nx, ny, nt = h * cm * (s[0] + nu * s[1]), h * cm * (s[1] + nu * s[0]), h * g * s[2]
        mx, my, mt = i3 * cm * (s[3] + nu * s[4]), i3 * cm * (s[4] + nu * s[3]), i3 * g * s[5]
        out = ti.Vector([nx, ny, nt, mx, my, mt, 0.0,
                         0.5 * (nx * s[0] + ny * s[1] + nt * s[2] + mx * s[3] + my * s[4] + mt * s[5]), 0.0, 0.0, 0.0, 0.0])
    else:
        wk = h * ti.static(1.0 / LAYERS)
        g2 = young / (1.0 + nu)
        res = ti.Vector([0.0] * 6)
        dwp = 0.0
        u = 0.0
        yielded = 1.0 - virgin
        amax = 0.0
        p0 = ti.Vector([0.0, 0.0, 0.0])
        p1 = ti.Vector([0.0, 0.0, 0.0])
        qq = 0.0
        margin = sigma0
        its = 0
        xr = 0.0   # the overstress below which a fibre does not flow (a rate law's, section.rate_threshold)
        if ti.static(rate == 1):
            xr = rate_threshold(young, sigma0, law, dt)
        for k in range(LAYERS):
            z = layer_z(k, h)
            o = off + ti.static(STRIDE[hard]) * k
            px = ep[c, i, j, o]
            py = ep[c, i, j, o + 1]
            pg = ep[c, i, j, o + 2]
            alpha = ep[c, i, j, o + 3]
            y = sigma0
            if ti.static(hard == 2):   # the fibre's hardening, stored when it last flowed
                y = sigma0 + ep[c, i, j, o + 4]
            else:
                y = static_yield(alpha, sigma0, law[0], law[1], hard)[0]
            ylim = y
            if ti.static(rate == 1):
                ylim = y * (1.0 + xr)
            sx, sy, t = _stress(s[0] + z * s[3] - px, s[1] + z * s[4] - py, s[2] + z * s[5] - pg, young, nu)
            r = return_map(sx, sy, t, alpha, y, ylim, young, nu, sigma0, law, dt, hard, rate)
            its += int(r[6])
            if r[3] > 0.0:
                if ti.static(rate == 1):     # the previous stress, along the flow
                    ox, oy, ot = _stress(s_o[0] + z * s_o[3] - px, s_o[1] + z * s_o[4] - py, s_o[2] + z * s_o[5] - pg,
                                         young, nu)
                    start = ti.max(y, _vm(ox, oy, ot))
                    dwp += 0.5 * (start + _vm(r[0], r[1], r[2])) * r[4] * wk
                else:
                    dwp += 0.5 * (y + r[5]) * r[4] * wk
                sx, sy, t = r[0], r[1], r[2]
                dg = r[3]
                ep[c, i, j, o] = px + dg * (2.0 * sx - sy) / 3.0
                ep[c, i, j, o + 1] = py + dg * (2.0 * sy - sx) / 3.0
                ep[c, i, j, o + 2] = pg + 2.0 * dg * t
                alpha += r[4]
                ep[c, i, j, o + 3] = alpha
                y = r[5]
                ylim = y
                if ti.static(rate == 1):
                    ylim = y * (1.0 + xr)
                if ti.static(hard == 2):
                    ep[c, i, j, o + 4] = y - sigma0
                yielded = 1.0
            res += wk * ti.Vector([sx, sy, t, z * sx, z * sy, z * t])
            u += wk * ((sx * sx + sy * sy - 2.0 * nu * sx * sy) / young + 2.0 * t * t / g2)
            amax = ti.max(amax, alpha)
            if use_range == 1:
                pv = ti.Vector([ep[c, i, j, o], ep[c, i, j, o + 1], ep[c, i, j, o + 2]])
                p0 += wk * pv
                p1 += wk * z * pv
                qq += wk * pv.dot(_c_times(pv[0], pv[1], pv[2], young, nu))
                margin = ti.min(margin, ylim - _vm(sx, sy, t))
        if use_range == 1:
            for q in ti.static(range(3)):
                er[c, i, j, ro + q] = p0[q]
                er[c, i, j, ro + 3 + q] = p1[q]
            er[c, i, j, ro + 6] = qq
            for q in ti.static(range(6)):
                er[c, i, j, ro + 7 + q] = s[q]
            er[c, i, j, ro + 13] = margin
        out = ti.Vector([res[0], res[1], res[2], res[3], res[4], res[5], dwp, 0.5 * u, yielded, amax, 2.0, its])
    return out


@ti.kernel
def _plane_path_kernel(s: ti.types.ndarray(), ep: ti.types.ndarray(), er: ti.types.ndarray(), out: ti.types.ndarray(),
                       par: ti.types.ndarray(), state: ti.types.ndarray(), q0: ti.i32, q1: ti.i32, hard: ti.template(),
                       rate: ti.template(), use_range: ti.i32):
    # entries q0 <= q < q1 in one thread; par = [E, nu, sigma_0, h, kh, nh, D, q, dt]; state =
    # [virgin, plastic work, the entry before's 6 strains] carried between launches
    ti.loop_config(serialize=True)
    for _ in range(1):
        virgin = int(state[0])
        wp = state[1]
        s_o = ti.Vector([state[2], state[3], state[4], state[5], state[6], state[7]])
        young, nu, sigma0, h, dt = par[0], par[1], par[2], par[3], par[8]
        law = ti.Vector([par[4], par[5], par[6], par[7]])
        for q in range(q0, q1):
            sq = ti.Vector([s[q, 0], s[q, 1], s[q, 2], s[q, 3], s[q, 4], s[q, 5]])
            r = plane_section_update(ep, er, 0, 0, 0, 0, 0, sq, young, nu, sigma0, h, virgin, law, dt, s_o, hard, rate,
                                     use_range)
            s_o = sq
            if r[8] > 0.5:
                virgin = 0
            wp += r[6]
            for k in ti.static(range(6)):
                out[q, k] = r[k]
            out[q, 6] = wp
            out[q, 7] = r[7]
            out[q, 8] = r[9]
            out[q, 9] = r[10]
            out[q, 10] = r[11]
        state[0] = virgin
        state[1] = wp
        for k in ti.static(range(6)):
            state[2 + k] = s_o[k]


def plane_section_path(strains, *, young: float, poisson: float, yield_stress: float, thickness: float,
                       hardening=None, rate=None, dt: float = None, elastic_range: bool = True) -> dict:
    """Drive one plane-stress section point through the history of generalised strains
    ``strains`` (an array (n, 6): eps_x, eps_y, gamma_xy [-], kappa_x, kappa_y [1/m], 2 kappa_xy
    [1/m]) with the solver's own von Mises fibres; hardening and rate (dt [s] between entries) as
    in :class:`~taichi_dem.Material`.

    Returns NumPy arrays per entry: "N" (n, 3) [N/m] (N_x, N_y, N_xy per unit width), "M" (n, 3)
    [N m/m] (M_x, M_y, M_xy), "plastic_work" [J/m^2] (cumulative, per unit area), "energy" [J/m^2]
    (stored elastic energy), "plastic_strain" (the fibres' largest accumulated plastic strain, where
    the update took the fibres' way) and "way" (0 closed form, 1 elastic range, 2 fibres; see
    :func:`plane_section_update`; elastic_range=False: never 1, the fibres' way throughout) and
    "newton_iterations" (those of the fibres' returns in the update).
    Needs Taichi initialised (see :func:`taichi_dem.init`).
    """
    young = require_real("young", young, positive=True)
    poisson = require_real("poisson (allowed -1 < nu < 0.5)", poisson, low=-1.0, high=0.5, low_open=True, high_open=True)
    yield_stress = require_real("yield_stress", yield_stress, positive=True)
    thickness = require_real("thickness", thickness, positive=True)
    mat = Material(young=young, density=1.0, poisson=poisson, yield_stress=yield_stress, hardening=hardening,
                   rate=rate)
    kh, nh, rd, rq = mat.fibre_law()
    dt = path_dt("plane_section_path", rate, dt)
    s = np.ascontiguousarray(strains, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 6:
        raise ValueError(f"strains must be an array of shape (n, 6) (eps_x, eps_y, gamma, kappa_x, kappa_y, "
                         f"2 kappa_xy), got shape {s.shape}")
    if not np.all(np.isfinite(s)):
        i, j = (int(n) for n in np.argwhere(~np.isfinite(s))[0])
        raise ValueError(f"strains must be finite, got strains[{i}, {j}] = {float(s[i, j])!r}")
    ensure_initialized()
    ep = ti.ndarray(ti.f64, (1, 1, 1, LAYERS * fibre_values(mat.hardening_kind)))
    out = ti.ndarray(ti.f64, (s.shape[0], 11))
    er = ti.ndarray(ti.f64, (1, 1, 1, RANGE))
    er.fill(0.0)
    ep.fill(0.0)
    out.fill(0.0)
    arrays = device_arrays(s=s, par=[young, poisson, yield_stress, thickness, kh, nh, rd, rq, dt],
                           state=[1.0] + [0.0] * 7)
    # launches of PATH_CHUNK entries (Mesa's software Vulkan driver ends a loop after 65 535
    # iterations in one invocation; see section.section_path)
    for q0 in range(0, s.shape[0], PATH_CHUNK):
        _plane_path_kernel(arrays["s"], ep, er, out, arrays["par"], arrays["state"], q0, min(q0 + PATH_CHUNK, s.shape[0]),
                           HARDENING[mat.hardening_kind], int(rate is not None), int(bool(elastic_range)))
    o = out.to_numpy()
    return {"N": o[:, 0:3], "M": o[:, 3:6], "plastic_work": o[:, 6], "energy": o[:, 7], "plastic_strain": o[:, 8],
            "way": o[:, 9].astype(int), "newton_iterations": o[:, 10].astype(int)}
