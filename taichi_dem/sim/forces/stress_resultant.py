"""Stress-resultant section (Case section="stress_resultant"): a link end's membrane force N and
moment M from its membrane strain eps and curvature kappa through one yield surface in (N, M), in
place of the layered section's fibres (taichi_dem.sim.forces.section), at a fraction of their cost.

A section of width b and thickness h, Young's modulus E, yield stress sigma_y: elastic
N = E b h (eps - eps_p), M = E b h^3/12 (kappa - kappa_p) with plastic strain eps_p and plastic
curvature kappa_p, inside

    Phi(N, M) = (N / N_p)^2 + |M| / (g M_p) - 1 <= 0,    N_p = sigma_y b h,  M_p = sigma_y b h^2 / 4.

With g = 1 this is the exact fully plastic interaction of a rectangular section of an
elastic-perfectly plastic material (Ilyushin's surface for a beam-plate strip: a section whose
stress is +-sigma_y above and below a shifted neutral axis carries n = N / N_p and m = M / M_p =
1 - n^2), which the layered section reaches too, to its layers' resolution. A section does not
reach it at once: in pure bending it first yields at M_0 = 2/3 M_p and follows

    M / M_0 = 3/2 - 1/2 (kappa_y / kappa)^2    (kappa_y = 2 sigma_y / (E h)),

the paper's backbone (eq. 12). The factor g (from 2/3 to 1) is that transition: a function of the
section's accumulated plastic curvature p = sum |d kappa_p| / kappa_y chosen so that monotonic pure
bending follows the backbone exactly (x = kappa / kappa_y on the backbone solves
x^3 - (3/2 + p) x^2 + 1/2 = 0, and g = 1 - 1 / (3 x^2)); pure tension yields at N_p exactly (g
does not act at M = 0). Under combined N and M the first yield lies outside the exact one
(|n| + 3/2 |m| = 1): that, and an isotropic transition (reversed bending re-yields at -g M_p,
not after a change of 2 M_0 as fibres do), are this section's approximations, bounded against the
layered section in tests/test_stress_resultant.py and on the model page.

Flow is associated (d eps_p, d kappa_p along the surface's normal, at its kink M = 0 the whole
curvature increment where the normal is not unique). Hardening and the rate law act on sigma_y
through the section's equivalent plastic strain, its plastic work per unit volume over sigma_y,
d abar = (N d eps_p + M d kappa_p) / (sigma_f b h), sigma_f the flow stress at the update's end
(pure tension: d eps_p; fully plastic bending:
h/4 d kappa_p, the mean plastic strain over the thickness), with the fibres' laws
(forces.section.static_yield; Cowper-Symonds in d abar / dt). Fracture on plastic strain reads the
surface fibre's accumulated plastic strain, bounded by sum (|d eps_p| + h/2 |d kappa_p|).

The return map is one scalar equation in the plastic multiplier, bracketed and solved by the
Illinois variant of regula falsi (the rate law's factor has an infinite slope at zero flow, which
it does not mind). Its plastic work is the trapezoid of the resultants before and after the update
over the plastic increments, so the ledger closes at second order in the step.

Values kept per section point (POINT_VALUES, at the offsets E_P ... S_F): eps_p, kappa_p, abar, p,
the backbone's x at p (so that an elastic update reads g without solving for it), the surface
plastic strain and the flow stress of its last flow. ``resultant_path`` drives one section through a strain history with these very functions
(tests, docs).
"""
import numpy as np
import taichi as ti

from ...backend import ensure_initialized
from .section import HARDENING, NEWTON_TOL, device_arrays, pow64, static_yield, uniaxial_path_inputs

# the values kept per section point, at these offsets: eps_p, kappa_p, abar (equivalent plastic
# strain), p (accumulated |d kappa_p| / kappa_y), x (the backbone's kappa / kappa_y at p, 0 before
# any flow), the surface plastic strain, the flow stress of the last flow
E_P, K_P, ABAR, P_ACC, X_BB, SURFACE, S_F = range(7)
POINT_VALUES = 7
MAX_ITERATIONS = 60


@ti.func
def backbone_abscissa(p, x0):
    """x = kappa / kappa_y of the pure-bending backbone at accumulated plastic curvature p (in units of
    the first-yield curvature): the root x >= 1 of F(x) = x^3 - (3/2 + p) x^2 + 1/2, by Newton's
    method from x0 (the root at a smaller p, or 0), raised to 1 + sqrt(2 p / 3) (the root's leading
    term for small p, below it); F is increasing and convex right of its minimum at 1 + 2p/3, so
    from a start there the iterates reach the root's right side in one step and fall to it; a
    start not right of the minimum is replaced by 3/2 + p, where F > 0."""
    x = 1.0
    if p > 0.0:
        x = ti.max(x0, 1.0 + ti.sqrt(2.0 * p / 3.0))
        if x <= 1.0 + 2.0 * p / 3.0:
            x = 1.5 + p
        for _ in range(40):
            f = x * x * (x - 1.5 - p) + 0.5
            dx = f / (x * (3.0 * x - 3.0 - 2.0 * p))
            x -= dx
            if ti.abs(dx) <= 1e-15 * x:
                break
    return x


@ti.func
def bending_transition(x):
    """g = 1 - 1 / (3 x^2): the moment capacity over M_p at the backbone's x (2/3 at first yield,
    x = 1, towards 1)."""
    return 1.0 - 1.0 / (3.0 * x * x)


@ti.func
def _flow(lam, nt, mt, ea, ei, np0, mg0):
    """(N, M, d eps_p, d kappa_p) after a plastic multiplier lam from the trial (nt, mt), the normal
    taken with the surface's sizes at the start of the update (np0 = N_p, mg0 = g M_p)."""
    n = nt / (1.0 + 2.0 * ea * lam / (np0 * np0))
    dk = ti.select(mt >= 0.0, 1.0, -1.0) * lam / mg0
    m = mt - ei * dk
    if (mt >= 0.0 and m < 0.0) or (mt < 0.0 and m > 0.0):   # past the kink at M = 0: all of it plastic
        m = 0.0
        dk = mt / ei
    de = (nt - n) / ea
    return n, m, de, dk


@ti.func
def _flow_stress(a, da, sigma0, law, dt, hard: ti.template(), rate: ti.template()):
    """The flow stress after an update of equivalent plastic strain da from a: the static yield
    stress at a + da, times the Cowper-Symonds factor of the rate da / dt under a rate law."""
    sy = static_yield(a + da, sigma0, law[0], law[1], hard)[0]
    if ti.static(rate == 1):
        if da > 0.0:
            sy *= 1.0 + pow64(da / (dt * law[2]), 1.0 / law[3])
    return sy


@ti.func
def _excess(lam, nt, mt, ea, ei, np0, mg0, a0, p0, x0, sf0, sigma0, h, b, ky, law, dt, hard: ti.template(),
            rate: ti.template()):
    """Phi at the end of an update of multiplier lam, with the flow stress and the transition of its
    own end state (implicit); also returns that state's d abar, d p, backbone x and flow stress sf.
    d abar is the update's plastic work per unit volume over the end's flow stress, d abar sf =
    (N d eps_p + M d kappa_p) / (b h): with hardening or a rate law a fixed point in d abar, iterated
    from the flow stress sf0 of the point's last flow (it contracts: by the rate factor's
    elasticity, at most 1/q, or by H d abar / sigma)."""
    n, m, de, dk = _flow(lam, nt, mt, ea, ei, np0, mg0)
    w = (n * de + m * dk) / (b * h)
    sf = sigma0
    da = w / sigma0
    if ti.static(hard != 0 or rate != 0):
        sf = sf0
        da = w / sf
        for _k in range(MAX_ITERATIONS):
            sf = _flow_stress(a0, da, sigma0, law, dt, hard, rate)
            da_new = w / sf
            done = ti.abs(da_new - da) <= 1e-14 * da_new
            da = da_new
            if done:
                break
        sf = _flow_stress(a0, da, sigma0, law, dt, hard, rate)
    dp = ti.abs(dk) / ky
    x = backbone_abscissa(p0 + dp, x0)
    npl = sf * b * h
    mpl = 0.25 * sf * b * h * h * bending_transition(x)
    return (n / npl) ** 2 + ti.abs(m) / mpl - 1.0, da, dp, x, sf


@ti.func
def _newton_return(hi, f0, nt, mt, ea, ei, np0, mg0, p0, x0, sigma0, h, b, ky):
    """The multiplier of a perfectly plastic return (the flow stress sigma_0): Newton's method on
    Phi(lam) with its exact slope (the transition's through dx/dp = x / (3x - 3 - 2p)), from lam = 0
    inside the bracket [0, hi], a bisection where a step leaves it; it stops once |Phi| <=
    NEWTON_TOL or after a step below 1e-12 of lam. Returns (lam, iterations) and, of the last
    evaluation (at lam), d abar, d p, x and the flow stress (see :func:`_excess`)."""
    lo = 0.0
    top = hi
    lam = 0.0
    f = f0
    x = x0
    da = 0.0
    dp = 0.0
    sf = sigma0
    c = 2.0 * ea / (np0 * np0)
    mpl = 0.25 * sigma0 * b * h * h
    its = 0
    for _it in range(MAX_ITERATIONS):
        its += 1
        # the slope at lam (the state of lam: f, x as computed below or at the start)
        n = nt / (np0 * (1.0 + c * lam))
        dn = -c * n / (1.0 + c * lam)
        am = ti.abs(mt) - ei * lam / mg0
        df = 2.0 * n * dn
        steep = 0   # the transition's slope is infinite at first yield (x = 1, p = 0): bisect there
        if am > 0.0:
            p = p0 + lam / (mg0 * ky)
            g = bending_transition(x)
            den = 3.0 * x - 3.0 - 2.0 * p
            if den > 1e-9 * x:
                dg = 2.0 / (3.0 * x * x * den) / (mg0 * ky)
                df += (-ei / mg0) / (mpl * g) - am * dg / (mpl * g * g)
            else:
                steep = 1
        step = 0.0
        lam_new = 0.5 * (lo + top)
        if steep == 0 and df < 0.0:
            step = -f / df
            if lam + step > lo and lam + step < top:
                lam_new = lam + step
        lam = lam_new
        f, da, dp, x, sf = _excess(lam, nt, mt, ea, ei, np0, mg0, 0.0, p0, x, sigma0, sigma0, h, b, ky,
                                      ti.Vector([0.0, 0.0, 0.0, 0.0]), 0.0, 0, 0)
        if ti.abs(f) <= ti.static(NEWTON_TOL) or (step != 0.0 and ti.abs(step) <= 1e-12 * lam) \
                or top - lo <= 1e-15 * hi:
            break
        if f > 0.0:
            lo = lam
        else:
            top = lam
    return lam, its, da, dp, x, sf


@ti.func
def resultant_update(ep: ti.template(), c, i, j, off, eps, kappa, young, sigma0, h, b, virgin, law, dt, n_o, m_o,
                     hard: ti.template(), rate: ti.template()):
    """N and M of a stress-resultant section point at (eps, kappa), its state ep[c, i, j, off:off +
    POINT_VALUES] updated; law = [kh, nh, D, q] (forces.section), dt the step [s], (n_o, m_o) the
    point's resultants of its last update (the plastic work's trapezoid). Returns the layered
    section's vector (forces.section.section_update): [N [N], M [N m], plastic work of the update
    [J/m], stored energy [J/m], 1 if it has yielded at some time, the way (0 elastic, 2 a return),
    the surface plastic strain, the iterations of the return]."""
    ea = young * b * h
    ei = young * b * h * h * h / 12.0
    e_p = 0.0
    k_p = 0.0
    a0 = 0.0
    p0 = 0.0
    a_s = 0.0
    sf0 = 0.0
    x0 = 1.0
    if virgin == 0:
        e_p = ep[c, i, j, off + E_P]
        k_p = ep[c, i, j, off + K_P]
        a0 = ep[c, i, j, off + ABAR]
        p0 = ep[c, i, j, off + P_ACC]
        x0 = ti.max(ep[c, i, j, off + X_BB], 1.0)
        a_s = ep[c, i, j, off + SURFACE]
        sf0 = ep[c, i, j, off + S_F]
    nt = ea * (eps - e_p)
    mt = ei * (kappa - k_p)
    ky = 2.0 * sigma0 / (young * h)
    yielded = 1.0 - virgin
    way = 0.0
    its = 0
    dwp = 0.0
    n = nt
    m = mt
    sy0 = static_yield(a0, sigma0, law[0], law[1], hard)[0]
    if sf0 <= 0.0:   # not flowed yet: the static yield stress
        sf0 = sy0
    np0 = sy0 * b * h
    mg0 = 0.25 * sy0 * b * h * h * bending_transition(x0)
    f0 = (nt / np0) ** 2 + ti.abs(mt) / mg0 - 1.0
    if f0 > 0.0:
        way = 2.0
        yielded = 1.0
        # a bracket [0, hi] of the multiplier: at hi the moment is gone and |N| <= N_p of the start.
        # The unknown is s in [0, 1], lam = hi s^q under a rate law (q its exponent: the rate
        # factor, ~ lam^(1/q), is then smooth in s at 0), lam = hi s otherwise
        hi = ti.abs(mt) * mg0 / ei + ti.max(ti.abs(nt) / np0 - 1.0, 0.0) * np0 * np0 / (2.0 * ea)
        lam = hi
        da, dp, x, sf = 0.0, 0.0, x0, sf0
        if ti.static(hard == 0 and rate == 0):   # (its last evaluation is the end state's)
            lam, its, da, dp, x, sf = _newton_return(hi, f0, nt, mt, ea, ei, np0, mg0, p0, x0, sigma0, h, b, ky)
        else:
            lo_s = 0.0
            hi_s = 1.0
            flo = f0
            fhi, _da, _dp, _x, _sf = _excess(hi, nt, mt, ea, ei, np0, mg0, a0, p0, x0, sf0, sigma0, h, b, ky, law, dt, hard, rate)
            s = 1.0
            lam = hi
            side = 0
            for _it in range(MAX_ITERATIONS):
                if fhi >= 0.0:   # (at hi the surface holds the state only to round-off)
                    s = hi_s
                    break
                its += 1
                s = hi_s - fhi * (hi_s - lo_s) / (fhi - flo)
                lam = hi * s
                if ti.static(rate == 1):
                    lam = hi * pow64(s, law[3])
                fl, _da, _dp, _x, _sf = _excess(lam, nt, mt, ea, ei, np0, mg0, a0, p0, x0, sf0, sigma0, h, b, ky, law, dt, hard, rate)
                if ti.abs(fl) <= ti.static(NEWTON_TOL) or hi_s - lo_s <= 1e-15:
                    break
                if fl > 0.0:
                    lo_s = s
                    flo = fl
                    if side == 1:
                        fhi *= 0.5   # Illinois: the end that stayed is halved
                    side = 1
                else:
                    hi_s = s
                    fhi = fl
                    if side == -1:
                        flo *= 0.5
                    side = -1
            lam = hi * s
            if ti.static(rate == 1):
                lam = hi * pow64(s, law[3])
            _fl, da, dp, x, sf = _excess(lam, nt, mt, ea, ei, np0, mg0, a0, p0, x0, sf0, sigma0, h, b, ky, law, dt,
                                         hard, rate)
        n, m, de, dk = _flow(lam, nt, mt, ea, ei, np0, mg0)
        dwp = 0.5 * ((n_o + n) * de + (m_o + m) * dk)
        e_p += de
        k_p += dk
        ep[c, i, j, off + E_P] = e_p
        ep[c, i, j, off + K_P] = k_p
        ep[c, i, j, off + ABAR] = a0 + da
        ep[c, i, j, off + P_ACC] = p0 + dp
        ep[c, i, j, off + X_BB] = x
        a_s += ti.abs(de) + 0.5 * h * ti.abs(dk)
        ep[c, i, j, off + SURFACE] = a_s
        ep[c, i, j, off + S_F] = sf
    u = 0.5 * (n * n / ea + m * m / ei)
    return ti.Vector([n, m, dwp, u, yielded, way, a_s, its])


@ti.func
def resultant_energy(ep: ti.template(), c, i, j, off, eps, kappa, young, h, b, virgin):
    """Stored elastic energy per unit length [J/m] at (eps, kappa) with the point's plastic state as
    it is (no update)."""
    e = eps
    k = kappa
    if virgin == 0:
        e -= ep[c, i, j, off + E_P]
        k -= ep[c, i, j, off + K_P]
    return 0.5 * young * b * h * (e * e + h * h / 12.0 * k * k)


@ti.kernel
def _path_kernel(eps: ti.types.ndarray(), kappa: ti.types.ndarray(), ep: ti.types.ndarray(),
                 out: ti.types.ndarray(), par: ti.types.ndarray(), hard: ti.template(), rate: ti.template()):
    # par = [E, sigma_0, h, b, kh, nh, D, q, dt]; one thread, the entries in order
    ti.loop_config(serialize=True)
    for _ in range(1):
        virgin = 1
        wp = 0.0
        n_o = 0.0
        m_o = 0.0
        young, sigma0, h, b, dt = par[0], par[1], par[2], par[3], par[8]
        law = ti.Vector([par[4], par[5], par[6], par[7]])
        for q in range(eps.shape[0]):
            r = resultant_update(ep, 0, 0, 0, 0, eps[q], kappa[q], young, sigma0, h, b, virgin, law, dt, n_o, m_o,
                                 hard, rate)
            if r[4] > 0.5:
                virgin = 0
            n_o = r[0]
            m_o = r[1]
            wp += r[2]
            out[q, 0] = r[0]
            out[q, 1] = r[1]
            out[q, 2] = wp
            out[q, 3] = r[3]
            out[q, 4] = r[6]
            out[q, 5] = r[7]


def resultant_path(eps, kappa, *, young: float, yield_stress: float, thickness: float, width: float = 1.0,
                   hardening=None, rate=None, dt: float = None) -> dict:
    """Drive one stress-resultant section through the strain history (eps[q], kappa[q]) (arrays
    [-, 1/m]) with the solver's own law (the counterpart of forces.section.section_path, with the
    same arguments). Returns NumPy arrays "N" [N], "M" [N m], "plastic_work" [J/m] (cumulative),
    "energy" [J/m], "surface_plastic_strain" and "iterations" (of the return) per entry. Needs
    Taichi initialised (see :func:`taichi_dem.init`)."""
    young, yield_stress, thickness, width, mat, dt, e, k = uniaxial_path_inputs(
        "resultant_path", eps, kappa, young, yield_stress, thickness, width, hardening, rate, dt)
    kh, nh, rd, rq = mat.fibre_law()
    ensure_initialized()
    ep = ti.ndarray(ti.f64, (1, 1, 1, POINT_VALUES))
    ep.fill(0.0)
    out = ti.ndarray(ti.f64, (e.size, 6))
    arrays = device_arrays(eps=e, kappa=k, par=[young, yield_stress, thickness, width, kh, nh, rd, rq, dt])
    _path_kernel(arrays["eps"], arrays["kappa"], ep, out, arrays["par"], HARDENING[mat.hardening_kind],
                 int(rate is not None))
    out = out.to_numpy()
    return {"N": out[:, 0], "M": out[:, 1], "plastic_work": out[:, 2], "energy": out[:, 3],
            "surface_plastic_strain": out[:, 4], "iterations": out[:, 5].astype(int)}
