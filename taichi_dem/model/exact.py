"""Closed-form reference solutions used to verify the DEM kernels.

Pure NumPy (plus the standard library ``math``); importing this module has no side
effects and does not import Taichi.  Everything is SI and float64; time arguments
``t`` may be scalars or arrays of any shape (results have the shape of ``t``).

Contents
--------
Cantilever (clamped at x = 0, free at x = L), Euler-Bernoulli beam, tip step load
``P H(t)``:
    :func:`cantilever_roots`, :func:`cantilever_mode_shape`,
    :func:`cantilever_tip_step`, :func:`cantilever_deflection_step`,
    :func:`cantilever_tip_step_dimensionless`, :func:`cantilever_tip_static`,
    :func:`cantilever_first_period`.
Simply supported rectangular Kirchhoff plate, step point load ``P H(t)``:
    :func:`navier_plate_static` (fast single Levy series),
    :func:`navier_plate_step` (Navier double series for the dynamic part),
    :func:`navier_plate_frequency`, :func:`plate_centre_static_dimensionless`,
    :func:`plate_centre_step_dimensionless`.
Hertz impact of an elastic sphere on a flat:
    :func:`hertz_stiffness`, :func:`hertz_sphere_on_flat` (-> :class:`HertzImpact`).

References
----------
[Blevins]  R. D. Blevins, *Formulas for Natural Frequency and Mode Shape*, 1979, table 8-1
           (clamped-free beam: 1 + cos(bL) cosh(bL) = 0, mode shapes, sigma_n).
[Meirovitch] L. Meirovitch, *Fundamentals of Vibrations*, 2001, ch. 7/8 (modal
           superposition for a step load: q_n(t) = F_n/(M_n w_n^2) (1 - cos w_n t)).
[TWK]      S. Timoshenko, S. Woinowsky-Krieger, *Theory of Plates and Shells*, 2nd ed.,
           1959: ch. 5 sec. 28 (Navier double series, concentrated load) and ch. 6
           (Levy-type single series for a concentrated load; tabulated centre deflection of
           a square SS plate under a central load: w = 0.01160 P a^2 / D).
[Johnson]  K. L. Johnson, *Contact Mechanics*, 1985, ch. 11 (Hertz impact of spheres:
           delta_max = (15 m v^2 / (16 E* R*^{1/2}))^{2/5}, t_c = 2.94 delta_max / v).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "cantilever_roots",
    "cantilever_mode_shape",
    "cantilever_tip_static",
    "cantilever_first_period",
    "cantilever_tip_step",
    "cantilever_deflection_step",
    "cantilever_tip_step_dimensionless",
    "navier_plate_frequency",
    "navier_plate_static",
    "navier_plate_step",
    "plate_centre_static_dimensionless",
    "plate_centre_step_dimensionless",
    "HERTZ_HALF_TIME_INTEGRAL",
    "HertzImpact",
    "hertz_stiffness",
    "hertz_sphere_on_flat",
]

# Upper bound on the number of float64 entries of a (times x modes) work array.
_MAX_BLOCK = 2_000_000


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (value > 0.0 and math.isfinite(value)):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


def _mode_blocks(n_modes: int, n_times: int):
    """Yield slices over the mode axis so that a block uses <= _MAX_BLOCK floats."""
    step = max(1, _MAX_BLOCK // max(1, n_times))
    for start in range(0, n_modes, step):
        yield slice(start, min(n_modes, start + step))


# ---------------------------------------------------------------------------------------
# Cantilever beam
# ---------------------------------------------------------------------------------------


def _sech(x):
    """1/cosh(x) without overflow, x >= 0."""
    e = np.exp(-x)
    return 2.0 * e / (1.0 + e * e)


def cantilever_roots(n: int) -> np.ndarray:
    """First ``n`` roots ``lambda_k = beta_k L`` of the clamped-free frequency equation.

    Solves ``1 + cos(x) cosh(x) = 0`` [Blevins, table 8-1] in the overflow-free form
    ``g(x) = cos(x) + sech(x) = 0``.  Root k (k = 1..n) is the unique root in
    ``((k-1) pi, k pi)``; it is found by a bracketed (safeguarded) Newton iteration started
    at the asymptote ``(2k-1) pi / 2``, converged to about 1 ulp (absolute error < 1e-12
    for every k that fits in float64 comfortably, |x| < 1e3).

    Parameters
    ----------
    n : int, number of roots (>= 1).

    Returns
    -------
    lam : ndarray, shape (n,), dimensionless, increasing: 1.8751040687, 4.6940911330,
        7.8547574382, 10.9955407349, ...
    """
    n = int(n)
    if n < 1:
        raise ValueError("n must be >= 1")
    k = np.arange(1, n + 1, dtype=np.float64)
    lo = (k - 1.0) * np.pi
    hi = k * np.pi
    x = (2.0 * k - 1.0) * np.pi / 2.0
    g_lo = np.cos(lo) + _sech(lo)  # sign at the lower bracket end (nonzero: |cos| = 1)
    for _ in range(200):
        sech = _sech(x)
        g = np.cos(x) + sech
        dg = -np.sin(x) - sech * np.tanh(x)
        # shrink brackets
        same = np.sign(g) == np.sign(g_lo)
        lo = np.where(same, x, lo)
        hi = np.where(same, hi, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_new = x - g / dg
        bad = ~np.isfinite(x_new) | (x_new <= lo) | (x_new >= hi)
        x_new = np.where(bad, 0.5 * (lo + hi), x_new)
        done = np.abs(x_new - x) <= 4.0 * np.spacing(x)
        x = x_new
        if np.all(done):
            break
    return x


def _mode_parts(lam: np.ndarray):
    """Stable coefficients of the normalised clamped-free mode (see cantilever_mode_shape)."""
    e = np.exp(-lam)
    s, c = np.sin(lam), np.cos(lam)
    # (sinh lam + sin lam) * 2 e^{-lam}
    den = 1.0 - e * e + 2.0 * s * e
    sigma = (1.0 + e * e + 2.0 * c * e) / den  # (cosh + cos) / (sinh + sin)
    a_plus = (s - c - e) / den  # coefficient of exp(-lam (1 - xi))
    return sigma, a_plus


def cantilever_mode_shape(xi, lam) -> np.ndarray:
    """Normalised clamped-free mode shape ``phi(xi)`` at ``xi = x / L``.

    ``phi = cosh(lam xi) - cos(lam xi) - sigma (sinh(lam xi) - sin(lam xi))`` with
    ``sigma = (cosh lam + cos lam) / (sinh lam + sin lam)`` [Blevins, table 8-1].  This
    normalisation gives ``int_0^L phi^2 dx = L`` (modal mass ``M = rho A L``) and
    ``|phi(L)| = 2``.  Evaluated in the overflow-free form

        phi = a e^{-lam (1 - xi)} + (1 + sigma)/2 e^{-lam xi} - cos(lam xi) + sigma sin(lam xi),
        a = (sin lam - cos lam - e^{-lam}) / (1 - e^{-2 lam} + 2 sin(lam) e^{-lam}),

    obtained by writing cosh - sigma sinh = (1-sigma) e^{+}/2 + (1+sigma) e^{-}/2 and
    multiplying (1 - sigma) by e^{-lam} exactly; valid for any lam (no cosh/sinh of lam).

    Parameters
    ----------
    xi : array_like, dimensionless position x/L in [0, 1].
    lam : array_like, root(s) beta L from :func:`cantilever_roots`.

    Returns
    -------
    phi : ndarray, dimensionless, shape ``broadcast(xi, lam)``.
    """
    xi = np.asarray(xi) + 0.0  # float64 (complex allowed, e.g. for complex-step derivatives)
    lam = np.asarray(lam) + 0.0
    sigma, a_plus = _mode_parts(lam)
    z = lam * xi
    return (
        a_plus * np.exp(-(lam - z))
        + 0.5 * (1.0 + sigma) * np.exp(-z)
        - np.cos(z)
        + sigma * np.sin(z)
    )


def cantilever_tip_static(E: float, I: float, L: float, P: float) -> float:
    """Static tip deflection of a cantilever under a tip load, ``w = P L^3 / (3 E I)`` [m].

    E [Pa], I [m^4] second moment of area, L [m], P [N].
    """
    return P * L**3 / (3.0 * E * I)


def cantilever_first_period(E: float, I: float, rho: float, A: float, L: float) -> float:
    """Fundamental period ``T_1 = 2 pi / w_1`` [s] of a clamped-free beam.

    ``w_1 = lam_1^2 / L^2 sqrt(E I / (rho A))``, ``lam_1 = 1.87510406871196``.
    E [Pa], I [m^4], rho [kg/m^3], A [m^2] cross-section area, L [m].
    """
    lam1 = cantilever_roots(1)[0]
    w1 = lam1**2 / L**2 * math.sqrt(E * I / (rho * A))
    return 2.0 * math.pi / w1


def _modal_step(tstar: np.ndarray, amp: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """sum_n amp_n (1 - cos(lam_n^2 t*)) over modes, chunked; returns shape (tstar.size,)."""
    flat = tstar.reshape(-1)
    out = np.zeros(flat.shape, dtype=np.float64)
    om = lam**2
    for sl in _mode_blocks(lam.size, flat.size):
        out += (2.0 * np.sin(0.5 * np.multiply.outer(flat, om[sl])) ** 2) @ amp[sl]
    return out


def cantilever_tip_step_dimensionless(tstar, n_modes: int = 50) -> np.ndarray:
    """Dimensionless tip deflection of a cantilever under a tip step load.

    ``w* = w(L, t) E I / (P L^3)`` at ``t* = t sqrt(E I / (rho A L^4))``:

        w*(t*) = sum_{n=1}^{N} phi_n(L)^2 / lam_n^4 (1 - cos(lam_n^2 t*)),

    the modal superposition of :func:`cantilever_tip_step` [Meirovitch].  Its time average
    is ``sum phi_n(L)^2/lam_n^4 = 1/3`` (relative truncation error ~ 3e-7 for N = 50).

    Parameters
    ----------
    tstar : array_like, dimensionless time, any shape.
    n_modes : int, number of modes N.

    Returns
    -------
    wstar : ndarray, shape of ``tstar``.
    """
    tstar = np.asarray(tstar, dtype=np.float64)
    lam = cantilever_roots(n_modes)
    amp = cantilever_mode_shape(1.0, lam) ** 2 / lam**4
    return _modal_step(tstar, amp, lam).reshape(tstar.shape)


def cantilever_tip_step(t, *, E: float, I: float, rho: float, A: float, L: float, P: float,
                        n_modes: int = 50) -> np.ndarray:
    """Tip deflection ``w(L, t)`` [m] of a clamped-free Euler-Bernoulli beam, load ``P H(t)`` at the tip.

    Modal superposition [Meirovitch; FORMULATION.md sec. 5], beam initially at rest:

        w(L, t) = sum_{n=1}^{N} phi_n(L)^2 P / (M_n w_n^2) (1 - cos w_n t),
        M_n = rho A L,  w_n = lam_n^2 / L^2 sqrt(E I / (rho A)),

    with the normalised modes of :func:`cantilever_mode_shape` (``int phi_n^2 dx = L``).
    Equivalently ``w = P L^3/(E I) * cantilever_tip_step_dimensionless(t sqrt(EI/(rho A L^4)))``.

    Parameters
    ----------
    t : array_like [s], any shape (times >= 0; the formula is even in t).
    E [Pa], I [m^4] (for a rectangular b x h section I = b h^3 / 12), rho [kg/m^3],
    A [m^2], L [m], P [N] (positive in the direction of w).
    n_modes : int, number of modes (the static part is then exact to ~3e-7 relative).

    Returns
    -------
    w : ndarray [m], shape of ``t``.
    """
    t = np.asarray(t, dtype=np.float64)
    scale = math.sqrt(E * I / (rho * A * L**4))
    return P * L**3 / (E * I) * cantilever_tip_step_dimensionless(t * scale, n_modes)


def cantilever_deflection_step(t, x, *, E: float, I: float, rho: float, A: float, L: float,
                               P: float, n_modes: int = 50) -> np.ndarray:
    """Deflection ``w(x, t)`` [m] along a cantilever under a tip step load ``P H(t)``.

    ``w(x, t) = sum_n phi_n(L) phi_n(x) P / (M_n w_n^2) (1 - cos w_n t)`` (same symbols as
    :func:`cantilever_tip_step`); its time average is the static
    ``P x^2 (3 L - x) / (6 E I)``.

    Parameters
    ----------
    t : array_like [s], shape (nt,) or scalar.   x : array_like [m], shape (nx,) or scalar.

    Returns
    -------
    w : ndarray [m], shape ``np.shape(t) + np.shape(x)``.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    lam = cantilever_roots(n_modes)
    scale = math.sqrt(E * I / (rho * A * L**4))
    tstar = (t * scale).reshape(-1)
    phi_x = cantilever_mode_shape(x.reshape(-1)[:, None] / L, lam[None, :])  # (nx, N)
    amp = cantilever_mode_shape(1.0, lam) / lam**4  # (N,)
    out = np.zeros((tstar.size, x.size))
    for sl in _mode_blocks(lam.size, tstar.size + x.size):
        dyn = 2.0 * np.sin(0.5 * np.multiply.outer(tstar, lam[sl] ** 2)) ** 2  # 1 - cos, (nt, n)
        out += dyn @ (amp[sl, None] * phi_x[:, sl].T)
    return (P * L**3 / (E * I) * out).reshape(t.shape + x.shape)


# ---------------------------------------------------------------------------------------
# Simply supported rectangular plate
# ---------------------------------------------------------------------------------------


def navier_plate_frequency(m, n, *, a: float, b: float, D: float, rho_h: float):
    """Natural circular frequency [rad/s] of mode (m, n) of an SS a x b plate.

    ``w_mn = pi^2 ((m/a)^2 + (n/b)^2) sqrt(D / rho_h)`` [TWK]; D [N m] flexural rigidity,
    rho_h [kg/m^2] mass per unit area, a, b [m].  m, n broadcast.
    """
    m = np.asarray(m, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    return np.pi**2 * ((m / a) ** 2 + (n / b) ** 2) * math.sqrt(D / rho_h)


def _s2_reduced(theta, c):
    """sum_{k>=1} cos(k theta)/(k^2+c^2)^2 minus its theta-independent part 1/(4 c^4).

    From sum cos(k theta)/(k^2+c^2) = pi cosh(c(pi-theta))/(2c sinh(c pi)) - 1/(2c^2),
    0 <= theta <= 2 pi, differentiated in c (S2 = -(1/(2c)) dS1/dc).  Overflow-free.
    """
    e1 = np.exp(-c * theta)
    e2 = np.exp(-c * (2.0 * np.pi - theta))
    e3 = np.exp(-2.0 * np.pi * c)
    q = 1.0 - e3
    ch = (e1 + e2) / q  # cosh(c(pi-theta)) / sinh(c pi)
    sh = (e1 - e2) / q  # sinh(c(pi-theta)) / sinh(c pi)
    coth = (1.0 + e3) / q
    dfdc = 0.5 * np.pi * ((np.pi - theta) * sh / c - ch / c**2 - np.pi * ch * coth / c)
    return -dfdc / (2.0 * c)


def navier_plate_static(x, y, *, a: float, b: float, D: float, P: float, x0: float, y0: float,
                        n_terms: int = 4000) -> np.ndarray:
    """Static deflection [m] of a simply supported a x b plate under a point load P at (x0, y0).

    Single (Levy-type) series [TWK ch. 6]: the Navier double series
    ``w = 4P/(a b D) sum_{m,n} sin(m pi x0/a) sin(n pi y0/b) sin(m pi x/a) sin(n pi y/b)
    / (pi^4 ((m/a)^2 + (n/b)^2)^2)`` [TWK sec. 28] is summed over n in closed form with

        sum_n sin(n u) sin(n v)/(n^2 + c^2)^2 = [S2(|u - v|, c) - S2(u + v, c)] / 2,

    ``S2(theta, c) = sum_k cos(k theta)/(k^2+c^2)^2`` (closed form, see ``_s2_reduced``),
    ``u = pi y0/b``, ``v = pi y/b``, ``c = m b/a``.  The series over m is summed along
    the shorter side (axes swapped internally so that c >= m).  Away from the load line
    it converges exponentially; at the load point the terms decay like m^-3, so the
    relative truncation error is ~0.35/N^2 (~1e-8 for the default N = 4000).

    Parameters
    ----------
    x, y : array_like [m], evaluation points (broadcast together), 0 <= x <= a, 0 <= y <= b.
    a, b [m] plate sides along x and y; D [N m] = E h^3/(12 (1 - nu^2)); P [N];
    x0, y0 [m] load position.
    n_terms : int, number of terms N of the single series.

    Returns
    -------
    w : ndarray [m], shape ``broadcast(x, y)``.  For the centre of a square plate loaded at
    its centre: w = 0.0116008 P a^2 / D [TWK tabulates 0.01160].
    """
    a = _positive("a", a)
    b = _positive("b", b)
    D = _positive("D", D)
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    shape = x.shape
    x = x.reshape(-1)
    y = y.reshape(-1)
    if b < a:  # expand along the shorter side so c = m b/a >= m
        a, b, x, y, x0, y0 = b, a, y, x, y0, x0
    m = np.arange(1, int(n_terms) + 1, dtype=np.float64)
    out = np.zeros(x.size)
    u = np.pi * y0 / b
    v = np.pi * y  # (npts,)
    v = v / b
    th1 = np.abs(u - v)
    th2 = u + v
    for sl in _mode_blocks(m.size, x.size):
        mm = m[sl]
        c = mm * b / a  # (k,)
        alpha = mm * np.pi / a
        inner = 0.5 * (_s2_reduced(th1[:, None], c[None, :]) - _s2_reduced(th2[:, None], c[None, :]))
        coef = np.sin(alpha * x0)  # (k,)
        out += (np.sin(np.outer(x, alpha)) * inner) @ coef
    # w = sum_m (2P/(a D)) sin(al x0) sin(al x) * (2/b) * (b/pi)^4 * inner
    out *= (2.0 * P / (a * D)) * (2.0 / b) * (b / np.pi) ** 4
    return out.reshape(shape)


def navier_plate_step(t, x: float, y: float, *, a: float, b: float, D: float, rho_h: float,
                      P: float, x0: float, y0: float, n_terms=100,
                      split_static: bool = True) -> np.ndarray:
    """Deflection w(x, y, t) [m] of an SS a x b plate under a step point load ``P H(t)`` at (x0, y0).

    Navier modal solution, plate initially at rest [TWK sec. 28; FORMULATION.md sec. 5]:

        w = sum_{m,n>=1} 4P/(rho_h a b) sin(m pi x0/a) sin(n pi y0/b) sin(m pi x/a) sin(n pi y/b)
            (1 - cos w_mn t) / w_mn^2,
        w_mn = pi^2 ((m/a)^2 + (n/b)^2) sqrt(D / rho_h).

    Since ``sum c_mn = w_static`` with ``c_mn`` the coefficient of ``(1 - cos w_mn t)``,

    * ``split_static=True`` (default): ``w = w_static - sum_{m,n<=N} c_mn cos(w_mn t)``, with
      ``w_static`` from the fast single series :func:`navier_plate_static`.  The time
      average is then exact; the truncation error is bounded at every t by the tail
      ``sum_{m or n > N} |c_mn|``, which is largest at the load point: ~0.57/N^2 relative
      to w_static for a centre load on a square plate (5.7e-5 for N = 100; other aspect
      ratios / positions are of the same order), and it shows mainly as ``w(0) != 0``.
    * ``split_static=False``: plain truncated double series, ``w(0) = 0`` exactly but the
      static (time-average) part carries the ~0.6/N^2 truncation error at the load point.

    Terms whose coefficient is below 1e-13 of the largest (e.g. even m, n for a centre
    load at the centre) are skipped; modes are summed in chunks so that memory stays
    below ~16 MB whatever the number of times.  Cost: t.size x (number of kept modes)
    cosines, e.g. ~1e8 (a few seconds) for 1e4 times and N = 100 off-centre.

    Parameters
    ----------
    t : array_like [s], any shape.
    x, y : float [m], observation point.
    a, b [m]; D [N m]; rho_h [kg/m^2] = rho h; P [N]; x0, y0 [m] load position.
    n_terms : int or (int, int), number of terms N in m and in n.
    split_static : bool, see above.

    Returns
    -------
    w : ndarray [m], shape of ``t``.
    """
    a = _positive("a", a)
    b = _positive("b", b)
    D = _positive("D", D)
    rho_h = _positive("rho_h", rho_h)
    t = np.asarray(t, dtype=np.float64)
    nm, nn = (int(n_terms), int(n_terms)) if np.ndim(n_terms) == 0 else map(int, n_terms)
    m = np.arange(1, nm + 1, dtype=np.float64)
    n = np.arange(1, nn + 1, dtype=np.float64)
    sx = np.sin(m * np.pi * x0 / a) * np.sin(m * np.pi * float(x) / a)
    sy = np.sin(n * np.pi * y0 / b) * np.sin(n * np.pi * float(y) / b)
    M, N = np.meshgrid(m, n, indexing="ij")
    omega = navier_plate_frequency(M, N, a=a, b=b, D=D, rho_h=rho_h).reshape(-1)
    coef = (4.0 * P / (rho_h * a * b)) * np.outer(sx, sy).reshape(-1) / omega**2
    keep = np.abs(coef) > 1e-13 * np.max(np.abs(coef)) if np.any(coef) else np.zeros(coef.shape, bool)
    coef, omega = coef[keep], omega[keep]
    flat = t.reshape(-1)
    out = np.zeros(flat.size)
    if split_static:
        for sl in _mode_blocks(coef.size, flat.size):
            out -= np.cos(np.multiply.outer(flat, omega[sl])) @ coef[sl]
        out += float(navier_plate_static(x, y, a=a, b=b, D=D, P=P, x0=x0, y0=y0))
    else:  # sum c (1 - cos w t), written 2 sin^2(w t / 2) so that w(0) = 0 exactly
        for sl in _mode_blocks(coef.size, flat.size):
            out += (2.0 * np.sin(0.5 * np.multiply.outer(flat, omega[sl])) ** 2) @ coef[sl]
    return out.reshape(t.shape)


def plate_centre_static_dimensionless(n_terms: int = 4000) -> float:
    """``w D / (P a^2)`` at the centre of a square SS plate loaded at its centre (= 0.0116008...)."""
    return float(navier_plate_static(0.5, 0.5, a=1.0, b=1.0, D=1.0, P=1.0, x0=0.5, y0=0.5,
                                     n_terms=n_terms))


def plate_centre_step_dimensionless(tstar, n_terms=100, split_static: bool = True) -> np.ndarray:
    """Dimensionless centre deflection of a square SS plate, step point load at the centre.

    ``w* = w D / (P a^2)`` at ``t* = t sqrt(D / (rho h a^4))`` (:func:`navier_plate_step`
    with a = b = D = rho_h = P = 1, x = y = x0 = y0 = 1/2).  Fundamental mode:
    ``w*_11 t* = 2 pi^2 t*``, period ``t* = 1/pi``; time average 0.0116008.

    Parameters
    ----------
    tstar : array_like, any shape.  n_terms, split_static : see :func:`navier_plate_step`.

    Returns
    -------
    wstar : ndarray, shape of ``tstar``.
    """
    return navier_plate_step(tstar, 0.5, 0.5, a=1.0, b=1.0, D=1.0, rho_h=1.0, P=1.0,
                             x0=0.5, y0=0.5, n_terms=n_terms, split_static=split_static)


# ---------------------------------------------------------------------------------------
# Hertz impact
# ---------------------------------------------------------------------------------------

#: ``int_0^1 du / sqrt(1 - u^{5/2}) = (2/5) B(2/5, 1/2) = 1.4716...`` (substitution
#: s = u^{5/2} turns the integral into a Beta function, evaluated with math.gamma).
HERTZ_HALF_TIME_INTEGRAL: float = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)


@dataclass(frozen=True)
class HertzImpact:
    """Result of :func:`hertz_sphere_on_flat` (SI units).

    stiffness K [N/m^1.5]; delta_max [m] maximum indentation; contact_time t_c [s];
    time_to_max = t_c / 2 [s]; force_max = K delta_max^{3/2} [N].
    """

    stiffness: float
    delta_max: float
    contact_time: float
    time_to_max: float
    force_max: float


def hertz_stiffness(modulus_eff: float, radius_eff: float) -> float:
    """Hertz constant ``K = (4/3) E* sqrt(R*)`` [N/m^1.5] of ``F = K delta^{3/2}`` [Johnson].

    modulus_eff E* [Pa]: 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2.
    radius_eff R* [m]: 1/R* = 1/R1 + 1/R2 (R* = R for a sphere on a flat).
    """
    return 4.0 / 3.0 * _positive("modulus_eff", modulus_eff) * math.sqrt(_positive("radius_eff", radius_eff))


def hertz_sphere_on_flat(*, mass: float, radius_eff: float, modulus_eff: float,
                         v0: float) -> HertzImpact:
    """Elastic Hertz impact of a body of mass m at normal speed v0 on a rigid/elastic flat.

    Equation of motion ``m delta'' = -K delta^{3/2}``, delta(0) = 0, delta'(0) = v0.
    Energy: ``m v0^2 / 2 = (2/5) K delta_max^{5/2}``, hence [Johnson ch. 11]

        delta_max = (5 m v0^2 / (4 K))^{2/5},
        t_c = 2 (delta_max / v0) int_0^1 du / sqrt(1 - u^{5/2}) = 2.9432 delta_max / v0,
        F_max = K delta_max^{3/2}.

    Parameters (keyword only)
    -------------------------
    mass m [kg] (effective mass m1 m2/(m1+m2) for two free bodies), radius_eff R* [m],
    modulus_eff E* [Pa], v0 [m/s] approach speed (> 0).

    Returns
    -------
    HertzImpact (frozen dataclass of floats).
    """
    m = _positive("mass", mass)
    v0 = _positive("v0", v0)
    K = hertz_stiffness(modulus_eff, radius_eff)
    delta_max = (5.0 * m * v0**2 / (4.0 * K)) ** 0.4
    t_half = delta_max / v0 * HERTZ_HALF_TIME_INTEGRAL
    return HertzImpact(
        stiffness=K,
        delta_max=delta_max,
        contact_time=2.0 * t_half,
        time_to_max=t_half,
        force_max=K * delta_max**1.5,
    )
