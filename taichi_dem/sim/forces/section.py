"""Layered elastic-perfectly plastic section (kinematics="von_karman" with a yield stress).

A section of width b and thickness h is cut into LAYERS fibres of equal weight h / LAYERS through
the thickness. Fibre k sits at z_k = s h (-1/2 + (k + 1/2) / LAYERS), the midpoints of equal layers
scaled by s = 1 / sqrt(1 - 1/LAYERS^2) so that the fibres reproduce the exact elastic section:

    sum_k w_k = h,   sum_k w_k z_k = 0,   sum_k w_k z_k^2 = h^3 / 12   (w_k = h / LAYERS).

Its strain is eps(z) = eps_m + z kappa (eps_m the membrane strain, kappa = theta / d_e the
curvature); each fibre keeps a plastic strain eps_p,k, its stress is sigma_k = E (eps - eps_p,k)
returned to |sigma_k| <= sigma_y (elastic unloading), and the section carries

    N = b sum_k w_k sigma_k,   M = b sum_k w_k sigma_k z_k.

The yield stress sigma_y of a fibre is sigma_0 (perfect plasticity, the default), or it hardens
isotropically with the fibre's accumulated plastic strain a_k (kept beside eps_p,k, only when the
material hardens): sigma_0 + H a (linear) or sigma_0 + B a^n (power law); with a Cowper-Symonds
rate law it is multiplied by 1 + (r / D)^(1/q), r = Delta a / Delta t the fibre's plastic strain
rate over the step (backward Euler: the return mapping solves for the plastic increment Delta a
that puts the stress on the dynamic yield stress of its own rate; a scalar, monotone equation,
solved by Newton's method kept inside its bracket [0, f / E], f the trial overstress).

Limits (tests/test_section.py): pure bending follows the paper's eq. 12 (M0 = b sigma_0 h^2/6 at
first yield, 1.5 M0 fully plastic) to 0.6 % of M0 at LAYERS = 16 with the exact elastic slope (the
fully plastic moment comes out s = 1.002 times 1.5 M0); pure tension yields at N_p = sigma_0 b h
exactly; fully plastic combinations lie on M / M_p + (N / N_p)^2 = 1 to the layers' resolution.

Hysteresis: a fibre model has no single yield moment. Unloading from a plastic state is elastic
with the exact slope; reversed yield starts after the moment has changed by 2 M0 (each fibre
reverses on its own: the Bauschinger effect of a section, a kinematic-like reading), and the
reversed branch tends to -1.5 M0 again. The isotropic reading of "small" mode
(taichi_dem.sim.forces.plasticity) instead unloads elastically all the way to -M_bb(theta_B), the grown yield
moment, so its loops are wider; both meet eq. 12 on a monotonic path. docs/theory/large_deflections.md
charts both loops (scenarios/section_loops.py).

Cost: a point that has not yielded takes the closed form of the elastic section; one that has
yielded keeps, beside its fibres' plastic strains, its elastic range (the moments of the plastic
strains, the state of its last fibre-by-fibre update and the smallest margin of a fibre to yield;
a field of its own, read every step, apart from the fibres, read only when the range is left), and
inside it takes a closed form too. On the Table 1 impact at 81 x 81 most points that have yielded
are inside their range at any step (about 95 % of them at 30-150 us), and the step ran 1.8x faster
than with the fibres summed at every point that had yielded (measured side by side).

These are ``ti.func``s used by the solver (sim.forces.membrane) and by :func:`section_path`, which
the tests and the docs' chart use, so both exercise the very same code.
"""
import math

import numpy as np
import taichi as ti

from ..._checks import require_real
from ...backend import ensure_initialized
from ...model.material import Material

LAYERS = 16
_SCALE = 1.0 / math.sqrt(1.0 - 1.0 / LAYERS**2)
Z_MAX = _SCALE * (0.5 - 0.5 / LAYERS)   # outermost fibre / h
RANGE = 6                                 # values of the elastic range of a point (section_update)


def layer_heights(h: float) -> np.ndarray:
    """z of the LAYERS fibres [m] for thickness h (as :func:`layer_z`), for NumPy."""
    return _SCALE * h * (-0.5 + (np.arange(LAYERS) + 0.5) / LAYERS)


@ti.func
def layer_z(k, h):
    """z of fibre k [m] for thickness h."""
    return ti.static(_SCALE) * h * (-0.5 + (k + 0.5) * ti.static(1.0 / LAYERS))


HARDENING = {"none": 0, "linear": 1, "power": 2}   # Physics.hardening -> the code compiled
PATH_CHUNK = 32                                    # entries of a section_path per launch (see section_path)
_LN2 = math.log(2.0)


def native_math() -> bool:
    """Whether the backend being compiled for has float64 log, exp and pow of its own (the LLVM
    backends: CPUs, CUDA, AMD GPUs). Read while a kernel compiles (``ti.static``), so each program
    takes the functions of its own backend; Vulkan's SPIR-V, which has none, takes the series."""
    native = [getattr(ti, name) for name in ("x64", "arm64", "cuda", "amdgpu") if hasattr(ti, name)]
    return ti.lang.impl.current_cfg().arch in native


@ti.func
def series_log64(x):
    """Natural logarithm of a normal float64 x > 0 from its bits and a series, for backends with
    no 64-bit log (Vulkan's SPIR-V): x = m 2^e, m in [1/sqrt 2, sqrt 2), log m = 2 atanh((m - 1)/(m + 1))
    by its series (12 terms: |z| < 0.172), to a few ulps."""
    bits = ti.bit_cast(ti.cast(x, ti.f64), ti.i64)
    e = ti.cast((bits >> ti.i64(52)) & ti.i64(2047), ti.i32) - 1023
    m = ti.bit_cast((bits & ti.i64(4503599627370495)) | ti.i64(4607182418800017408), ti.f64)   # mantissa, exponent 0: [1, 2)
    if m >= 1.4142135623730951:
        m *= 0.5
        e += 1
    z = (m - 1.0) / (m + 1.0)
    z2 = z * z
    s = 1.0 / 23.0
    for k in ti.static(range(10, -1, -1)):
        s = s * z2 + 1.0 / (2 * k + 1)
    return 2.0 * z * s + e * ti.static(_LN2)


@ti.func
def series_exp64(t):
    """e^t in float64 from a series, for backends with no 64-bit exp: t = k ln 2 + r, |r| < ln 2,
    e^r by its Taylor series (20 terms), times 2^k built from its bits; 0 below -708 (no subnormals)."""
    out = 0.0
    if t > -708.0:
        k = int(t / ti.static(_LN2))
        r = t - k * ti.static(_LN2)
        s = 1.0
        for n in ti.static(range(20, 0, -1)):
            s = 1.0 + s * r / n
        out = s * ti.bit_cast(ti.cast(k + 1023, ti.i64) << ti.i64(52), ti.f64)
    return out


@ti.func
def series_pow64(x, y):
    """x^y for x >= 0 (0 at x = 0, y > 0) from the series above, on every backend."""
    out = 0.0
    if x > 0.0:
        out = series_exp64(y * series_log64(x))
    return out


@ti.func
def log64(x):
    """Natural logarithm of a float64 x > 0: the backend's own where it has one (:func:`native_math`),
    else :func:`series_log64`."""
    out = 0.0
    if ti.static(native_math()):
        out = ti.log(ti.cast(x, ti.f64))
    else:
        out = series_log64(x)
    return out


@ti.func
def exp64(t):
    """e^t in float64: the backend's own where it has one, else :func:`series_exp64`."""
    out = 0.0
    if ti.static(native_math()):
        out = ti.exp(ti.cast(t, ti.f64))
    else:
        out = series_exp64(t)
    return out


@ti.func
def pow64(x, y):
    """x^y for x >= 0 (0 at x = 0, y > 0) in float64: the backend's own pow where it has one, else
    :func:`series_pow64`."""
    out = 0.0
    if x > 0.0:
        if ti.static(native_math()):
            out = ti.pow(ti.cast(x, ti.f64), ti.cast(y, ti.f64))
        else:
            out = series_pow64(x, y)
    return out


def fibre_values(hardening: str, plastic_fracture: bool = False) -> int:
    """Values stored per fibre: its plastic strain; its accumulated plastic strain a if it hardens
    or breaks on it; and, under power hardening, its hardening sigma_y(a) - sigma_0, so that the
    elastic check of a fibre reads its yield stress instead of computing a^n."""
    if hardening == "power":
        return 3
    return 1 if hardening == "none" and not plastic_fracture else 2


@ti.func
def static_yield(a, sigma0, kh, nh, hard: ti.template()):
    """Vector([sigma_y, d sigma_y / d a]) after accumulated plastic strain a (hard: 0 none, 1 linear
    sigma_0 + kh a, 2 power law sigma_0 + kh a^nh; the slope of the power law at a = 0 is not used)."""
    y = sigma0
    dy = 0.0
    if ti.static(hard == 1):
        y = sigma0 + kh * a
        dy = kh
    elif ti.static(hard == 2):
        if a > 0.0:
            p = pow64(a, nh)
            y = sigma0 + kh * p
            dy = kh * nh * p / a
    return ti.Vector([y, dy])


#: Newton's method for a fibre's plastic increment (and the von Mises return) stops once the yield
#: condition holds to NEWTON_TOL of the trial stress: the stress, the plastic strain and the work of
#: the update are then known to about that fraction, far below what the energy ledger resolves (a
#: sound run closes it to 1e-4 .. 1e-3 of the largest energy held)
NEWTON_TOL = 1e-12
#: ... or once a Newton step (not a bisection) changes its unknown by less than STEP_TOL of it: the
#: error after such a step is of the order of its square (quadratic convergence; for the power law
#: at most (1 - n) / 2 STEP_TOL^2 relative), which saves the evaluation that would only confirm it
STEP_TOL = 1e-8
#: under a rate law, a fibre whose flow in a step would be below FLOW_TOL sigma_0 / E is taken as
#: elastic (see :func:`rate_threshold`): over N steps at most N FLOW_TOL sigma_0 / E of plastic
#: strain is left out (1e-5 of the yield strain in 1e5 steps)
FLOW_TOL = 1e-10


@ti.func
def rate_threshold(young, sigma0, law, dt):
    """Under a Cowper-Symonds law, the overstress x_r = (|sigma| - sigma_y) / sigma_y below which a
    fibre is taken as elastic: its backward-Euler flow d solves |sigma| - E d = sigma_y (1 + (d /
    (dt D))^(1/q)) with sigma_y >= the static yield stress before the step, so
    (d / (dt D))^(1/q) <= x and d <= dt D x^q; below x_r = (FLOW_TOL sigma_0 / (E dt D))^(1/q) the
    flow is under FLOW_TOL sigma_0 / E. A fibre whose overstress has relaxed below x_r is elastic
    again, and so a point whose fibres all are regains its elastic range. law = [kh, nh, D, q]."""
    return pow64(ti.static(FLOW_TOL) * sigma0 / (young * dt * law[2]), 1.0 / law[3])


@ti.func
def plastic_increment(st, alpha, y0, young, sigma0, law, dt, hard: ti.template(), rate: ti.template()):
    """The plastic strain increment d >= 0 of a fibre at trial stress magnitude st > y0 = sigma_y(alpha):
    the root of phi(d) = st - E d - sigma_y(alpha + d) R(d), R = 1 + (d / (dt D))^(1/q) with a rate
    law, else 1. law = [kh, nh, D, q]. Returns Vector([d, Newton iterations]).

    Closed form without rate for perfect plasticity and linear hardening. Power hardening: Newton's
    method kept inside the bracket [0, (st - y0) / E] (phi decreases strictly in d), started from
    the tangent at alpha, d = (st - y0) / (E + n (y0 - sigma_0) / alpha) (for n <= 1 phi is convex,
    so this start lies left of the root and the iterates rise to it; a fibre's first flow, at
    alpha = 0, starts at the bracket's right end). With a rate law Newton runs on y = (d / (dt
    D))^(1/q) (d = dt D y^q), in which phi is smooth at the origin (in d its slope is infinite
    there), from the smaller of two upper bounds of the root, y = ((st - y0) / (E dt D))^(1/q)
    (the rate-independent increment) and y = st / y0 - 1 (no increment). Each stops once |phi| <=
    NEWTON_TOL st or after a Newton step smaller than STEP_TOL of its unknown."""
    d = 0.0
    its = 0
    if ti.static(rate == 0 and hard != 2):
        hmod = 0.0
        if ti.static(hard == 1):
            hmod = law[0]
        d = (st - y0) / (young + hmod)
    elif ti.static(rate == 0):
        lo = 0.0
        hi = (st - y0) / young
        d = hi
        if alpha > 0.0:
            d = (st - y0) / (young + law[1] * (y0 - sigma0) / alpha)
        for it in range(60):
            its += 1
            yv = static_yield(alpha + d, sigma0, law[0], law[1], hard)
            phi = st - young * d - yv[0]
            if ti.abs(phi) <= ti.static(NEWTON_TOL) * st:
                break
            if phi > 0.0:
                lo = d
            else:
                hi = d
            dn = d + phi / (young + yv[1])
            newton = 1
            if not (dn > lo and dn < hi):
                dn = 0.5 * (lo + hi)
                newton = 0
            step = ti.abs(dn - d)
            d = dn
            if (newton == 1 and step <= ti.static(STEP_TOL) * d) or hi - lo <= 1e-15 * hi:
                break
    else:
        cd = dt * law[2]
        q = law[3]
        lo = 0.0
        hi = ti.min(pow64((st - y0) / (young * cd), 1.0 / q), st / y0 - 1.0)   # phi <= 0 at both
        y = hi
        for it in range(60):
            its += 1
            d = cd * pow64(y, q)
            yv = static_yield(alpha + d, sigma0, law[0], law[1], hard)
            phi = st - young * d - yv[0] * (1.0 + y)
            if ti.abs(phi) <= ti.static(NEWTON_TOL) * st:
                break
            if phi > 0.0:
                lo = y
            else:
                hi = y
            yn = y - phi / (-(young + yv[1] * (1.0 + y)) * q * d / y - yv[0])
            newton = 1
            if not (yn > lo and yn < hi):
                yn = 0.5 * (lo + hi)
                newton = 0
            step = ti.abs(yn - y)
            y = yn
            if (newton == 1 and step <= ti.static(STEP_TOL) * y) or hi - lo <= 1e-15 * hi:
                break
        d = cd * pow64(y, q)
    return ti.Vector([d, its])


@ti.func
def section_update(ep: ti.template(), er: ti.template(), c, i, j, off, ro, eps, kappa, young, sigma0, h, b, virgin,
                   law, dt, eps_o, kappa_o, hard: ti.template(), rate: ti.template(), accum: ti.template()):
    """Stresses of the fibres of a section point: their plastic strains ep[c, i, j, off + k]
    (k < LAYERS, updated; with accum = 1, which hardening needs, their accumulated plastic strains
    at off + LAYERS + k), its elastic range er[c, i, j, ro:ro + RANGE], at membrane strain eps
    and curvature kappa [1/m]; law = [kh, nh, D, q] of the hardening and rate law (see
    :func:`plastic_increment`), dt the step [s] and (eps_o, kappa_o) the point's previous state
    (rate law only). Three ways to the same numbers
    (to round-off), the cheapest that applies:

    - virgin = 1 (no fibre has yielded yet) and the outermost fibre stays elastic: the closed form
      of the elastic section (the fibres reproduce it exactly);
    - a point that has yielded, inside its elastic range: every fibre stays elastic, so the
      resultants are linear in (eps, kappa) with the plastic strains' moments P0 = sum w_k eps_p,k,
      P1 = sum w_k z_k eps_p,k, Q = sum w_k eps_p,k^2 (N = b E (h eps - P0), M = b E (h^3/12 kappa -
      P1), u = b E / 2 (h eps^2 + h^3/12 kappa^2 - 2 eps P0 - 2 kappa P1 + Q));
    - else the fibres one by one (return mapping), which also stores the elastic range: the
      moments above, the state (eps_r, kappa_r) and the margin m_r = min_k (sigma_y,k (1 + x_r) -
      |sigma_k|) / E (sigma_y,k the fibre's static yield stress; x_r = 0, or under a rate law the
      overstress below which a fibre does not flow, :func:`rate_threshold`: a fibre still flowing
      above it makes the margin negative, and the point regains a range once the overstress of
      its fibres has relaxed below it). A later state is inside the range when |eps - eps_r| +
      z_max |kappa - kappa_r| < m_r: no fibre stress can then have changed by as much as its margin
      to yield.

    The plastic work of a fibre's update is the mean of the stress at which it starts to flow in the
    step and its stress at the end, times d: without a rate law the static yield stress before and
    after (exact for linear hardening); with one, flow starts at the larger of the static yield
    stress and the fibre's previous stress (it may have been flowing above it), so the work of
    the overstress is counted, and the ledger closes at second order in the step.

    Returns Vector([N [N], M [N m], plastic work of the update [J/m], stored energy [J/m],
    1 if a fibre has yielded at some time, the way taken: 0 closed form, 1 elastic range, 2 fibres,
    the largest accumulated plastic strain of the fibres (accum = 1 and the fibres' way, else 0),
    the Newton iterations of the fibres' plastic increments]) per unit length of section.

    Under power hardening (hard = 2) each fibre also keeps its hardening sigma_y - sigma_0 at
    off + 2 LAYERS + k, written when it flows, so a fibre that stays elastic reads its yield stress
    (no a^n). Under a rate law a fibre below sigma_y (1 + x_r) (:func:`rate_threshold`) is elastic.
    """
    eh = young * h
    n = 0.0
    m = 0.0
    dwp = 0.0
    u = 0.0
    yielded = 1.0 - virgin
    amax = 0.0
    r0 = ro
    way = 2.0
    its = 0
    inside = 0
    if virgin == 0:
        inside = int(ti.abs(eps - er[c, i, j, r0 + 3]) + ti.static(Z_MAX) * h * ti.abs(kappa - er[c, i, j, r0 + 4])
                     < er[c, i, j, r0 + 5])
    if virgin == 1 and young * (ti.abs(eps) + ti.static(Z_MAX) * h * ti.abs(kappa)) <= sigma0:
        ei = eh * h * h / 12.0
        n = b * eh * eps
        m = b * ei * kappa
        u = 0.5 * b * (eh * eps * eps + ei * kappa * kappa)
        way = 0.0
    elif inside == 1:
        way = 1.0
        i3 = h * h * h / 12.0
        p0 = er[c, i, j, r0]
        p1 = er[c, i, j, r0 + 1]
        n = b * young * (h * eps - p0)
        m = b * young * (i3 * kappa - p1)
        u = 0.5 * b * young * (h * eps * eps + i3 * kappa * kappa - 2.0 * (eps * p0 + kappa * p1) + er[c, i, j, r0 + 2])
    else:
        wk = h * ti.static(1.0 / LAYERS)
        p0 = 0.0
        p1 = 0.0
        qq = 0.0
        margin = sigma0
        xr = 0.0   # the overstress below which a fibre does not flow (a rate law's, rate_threshold)
        if ti.static(rate == 1):
            xr = rate_threshold(young, sigma0, law, dt)
        for k in range(LAYERS):
            z = layer_z(k, h)
            epk = ep[c, i, j, off + k]
            s = young * (eps + z * kappa - epk)
            alpha = 0.0
            if ti.static(accum == 1):
                alpha = ep[c, i, j, off + ti.static(LAYERS) + k]
            y = sigma0
            if ti.static(hard == 2):   # the fibre's hardening, stored when it last flowed
                y = sigma0 + ep[c, i, j, off + ti.static(2 * LAYERS) + k]
            else:
                y = static_yield(alpha, sigma0, law[0], law[1], hard)[0]
            ylim = y
            if ti.static(rate == 1):
                ylim = y * (1.0 + xr)
            if ti.abs(s) > ylim:
                sg = ti.select(s > 0.0, 1.0, -1.0)
                inc = plastic_increment(ti.abs(s), alpha, y, young, sigma0, law, dt, hard, rate)
                d = inc[0]
                its += int(inc[1])
                s_o = 0.0
                if ti.static(rate == 1):   # the previous stress, along the flow
                    s_o = sg * young * (eps_o + z * kappa_o - epk)
                epk += sg * d
                ep[c, i, j, off + k] = epk
                s = sg * (ti.abs(s) - young * d)
                y0 = y
                if ti.static(accum == 1):
                    alpha += d
                    ep[c, i, j, off + ti.static(LAYERS) + k] = alpha
                if ti.static(hard != 0):
                    y = static_yield(alpha, sigma0, law[0], law[1], hard)[0]
                    ylim = y
                    if ti.static(rate == 1):
                        ylim = y * (1.0 + xr)
                if ti.static(hard == 2):
                    ep[c, i, j, off + ti.static(2 * LAYERS) + k] = y - sigma0
                # the stress at which the fibre starts to flow in the step and the one it ends at
                if ti.static(rate == 1):
                    dwp += 0.5 * (ti.max(y0, s_o) + ti.abs(s)) * d * wk
                else:
                    dwp += 0.5 * (y0 + y) * d * wk
                yielded = 1.0
            n += wk * s
            m += wk * s * z
            u += wk * s * s
            p0 += wk * epk
            p1 += wk * z * epk
            qq += wk * epk * epk
            margin = ti.min(margin, ylim - ti.abs(s))
            amax = ti.max(amax, alpha)
        n *= b
        m *= b
        dwp *= b
        u *= 0.5 * b / young
        er[c, i, j, r0] = p0
        er[c, i, j, r0 + 1] = p1
        er[c, i, j, r0 + 2] = qq
        er[c, i, j, r0 + 3] = eps
        er[c, i, j, r0 + 4] = kappa
        er[c, i, j, r0 + 5] = margin / young
    return ti.Vector([n, m, dwp, u, yielded, way, amax, its])


@ti.func
def section_energy(ep: ti.template(), c, i, j, off, eps, kappa, young, h, b, virgin):
    """Stored elastic energy per unit length [J/m] at (eps, kappa) with the fibres' plastic
    strains as they are (no update)."""
    u = 0.0
    if virgin == 1:
        u = 0.5 * b * young * h * (eps * eps + h * h / 12.0 * kappa * kappa)
    else:
        wk = h * ti.static(1.0 / LAYERS)
        for k in range(LAYERS):
            e = eps + layer_z(k, h) * kappa - ep[c, i, j, off + k]
            u += wk * e * e
        u *= 0.5 * b * young
    return u


@ti.kernel
def _path_kernel(eps: ti.types.ndarray(), kappa: ti.types.ndarray(), ep: ti.types.ndarray(), er: ti.types.ndarray(),
                 out: ti.types.ndarray(), par: ti.types.ndarray(), state: ti.types.ndarray(), q0: ti.i32, q1: ti.i32,
                 hard: ti.template(), rate: ti.template()):
    # entries q0 <= q < q1 in one thread; par = [E, sigma_0, h, b, kh, nh, D, q, dt]; state = [virgin,
    # plastic work, eps and kappa of the entry before] carried between launches
    ti.loop_config(serialize=True)
    for _ in range(1):
        virgin = int(state[0])
        wp = state[1]
        e_o = state[2]
        k_o = state[3]
        young, sigma0, h, b, dt = par[0], par[1], par[2], par[3], par[8]
        law = ti.Vector([par[4], par[5], par[6], par[7]])
        for q in range(q0, q1):
            r = section_update(ep, er, 0, 0, 0, 0, 0, eps[q], kappa[q], young, sigma0, h, b, virgin, law, dt,
                               e_o, k_o, hard, rate, ti.static(int(hard != 0)))
            e_o = eps[q]
            k_o = kappa[q]
            if r[4] > 0.5:
                virgin = 0
            wp += r[2]
            out[q, 0] = r[0]
            out[q, 1] = r[1]
            out[q, 2] = wp
            out[q, 3] = r[3]
            out[q, 4] = r[5]
            out[q, 5] = r[7]
        state[0] = virgin
        state[1] = wp
        state[2] = e_o
        state[3] = k_o


def device_arrays(**values) -> dict:
    """Float64 Taichi ndarrays holding ``values`` (name -> array-like), for the path helpers'
    kernels: resident where the kernel runs, across its launches."""
    out = {}
    for name, a in values.items():
        a = np.ascontiguousarray(a, dtype=np.float64)
        out[name] = ti.ndarray(ti.f64, a.shape)
        out[name].from_numpy(a)
    return out


def path_dt(who: str, rate, dt) -> float:
    """The time between a path's entries [s]: needed (> 0) with a rate law, else 0."""
    if rate is None:
        return 0.0
    if dt is None:
        raise ValueError(f"{who}: a rate law (rate={rate!r}) needs dt, the time between the path's entries "
                         f"[s] > 0; got dt=None")
    return require_real("dt (the time between the path's entries, needed with a rate law)", dt, positive=True)


def uniaxial_path_inputs(who: str, eps, kappa, young, yield_stress, thickness, width, hardening, rate, dt):
    """The checked inputs of a one-section path driver (section_path, stress_resultant's
    resultant_path): (young, yield_stress, thickness, width, the Material, dt, eps, kappa as flat
    float64 arrays); a bad one refused with its name, value and what is allowed."""
    young = require_real("young", young, positive=True)
    yield_stress = require_real("yield_stress", yield_stress, positive=True)
    thickness = require_real("thickness", thickness, positive=True)
    width = require_real("width", width, positive=True)
    mat = Material(young=young, density=1.0, yield_stress=yield_stress, hardening=hardening, rate=rate)
    dt = path_dt(who, rate, dt)
    e = np.ascontiguousarray(eps, dtype=np.float64).ravel()
    k = np.ascontiguousarray(kappa, dtype=np.float64).ravel()
    if e.shape != k.shape:
        raise ValueError(f"eps and kappa must have the same length (got {e.size} and {k.size})")
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(k))):
        name, a = ("eps", e) if not np.all(np.isfinite(e)) else ("kappa", k)
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ValueError(f"eps and kappa must be finite, got {name}[{i}] = {float(a[i])!r}")
    return young, yield_stress, thickness, width, mat, dt, e, k


def section_path(eps, kappa, *, young: float, yield_stress: float, thickness: float, width: float = 1.0,
                 hardening=None, rate=None, dt: float = None) -> dict:
    """Drive one layered section through the strain history (eps[q], kappa[q]) (arrays [-, 1/m])
    with the solver's own fibre law; hardening (a LinearHardening or PowerHardening) and rate (a
    CowperSymonds, with dt [s] the time between entries) as in :class:`~taichi_dem.Material`.

    Returns NumPy arrays "N" [N], "M" [N m] (resultants of a section of the given width),
    "plastic_work" [J/m] (cumulative, per unit length of section), "energy" [J/m] (stored
    elastic energy) and "inside_range" (True where the update took the elastic-range shortcut of
    a point that has yielded, see :func:`section_update`) and "newton_iterations" (those of the
    fibres' plastic increments in the update) per entry. Needs Taichi initialised (see
    :func:`taichi_dem.init`).
    """
    young, yield_stress, thickness, width, mat, dt, e, k = uniaxial_path_inputs(
        "section_path", eps, kappa, young, yield_stress, thickness, width, hardening, rate, dt)
    kh, nh, rd, rq = mat.fibre_law()
    ensure_initialized()
    # Taichi ndarrays, resident where the kernel runs across the launches (zero-filled)
    ep = ti.ndarray(ti.f64, (1, 1, 1, LAYERS * fibre_values(mat.hardening_kind)))
    er = ti.ndarray(ti.f64, (1, 1, 1, RANGE))
    out = ti.ndarray(ti.f64, (e.size, 6))
    arrays = device_arrays(eps=e, kappa=k, par=[young, yield_stress, thickness, width, kh, nh, rd, rq, dt],
                           state=[1.0, 0.0, 0.0, 0.0])
    for f in (ep, er, out):
        f.fill(0.0)
    # in launches of PATH_CHUNK entries: Mesa's software Vulkan driver (lavapipe) ends a loop after
    # 65 535 iterations in one invocation (counted over all entries of the serial loop), so one long
    # launch left the later entries wrong there; 32 entries stay below it (16 fibres, <= 60 Newton steps)
    for q0 in range(0, e.size, PATH_CHUNK):
        _path_kernel(arrays["eps"], arrays["kappa"], ep, er, out, arrays["par"], arrays["state"], q0,
                     min(q0 + PATH_CHUNK, e.size), HARDENING[mat.hardening_kind], int(rate is not None))
    out = out.to_numpy()
    return {"N": out[:, 0], "M": out[:, 1], "plastic_work": out[:, 2], "energy": out[:, 3],
            "inside_range": out[:, 4] == 1.0, "newton_iterations": out[:, 5].astype(int)}
