"""Nonlinear statics of kinematics="von_karman" (Simulation.static_state / static_deflection) against
independent SciPy solutions, and the membrane outputs (snapshot, VTU, CSV).

References (written here, sharing nothing with the package):
- Clamped-clamped beam, both ends held, central point load P: EI w'''' - N w'' = P delta(x - L/2) with
  the uniform axial force of held ends N = EA/(2L) int_0^L w'^2 dx. For a given N the half beam is
  w = A + B x + C cosh kx + D sinh kx (k^2 = N/EI; w(0) = w'(0) = w'(L/2) = 0,
  EI w'''(L/2-) = -P/2), and N solves that compatibility condition (scipy.optimize.brentq).
- Simply supported square plate, edges held in-plane (u = v = 0), nu = 0, uniform pressure p: the von
  Karman energy (bending D/2 (w_xx^2 + w_yy^2 + 2 w_xy^2), membrane E h/2 (eps_x^2 + eps_y^2) +
  G h/2 gamma^2 with eps_x = u_x + w_x^2/2, gamma = u_y + v_x + w_x w_y, G = E/2) minimised by
  Rayleigh-Ritz over double sine series w = sum W_mn sin sin (m, n odd), u = sum U_pq sin sin (p even,
  q odd), v its mirror image (the square's x <-> y symmetry), Gauss-Legendre quadrature, SciPy's
  trust-exact minimiser then MINPACK's hybrj on the gradient. Measured truncation error of the centre
  deflection with terms up to 13 (w_c/h = 1.94): 2e-5 (against terms up to 21), 1/30 of the DEM's
  error on the 21 x 21 grid. (Levy's tables, NACA TN 846 (1942), are for nu = 0.316, which the DEM
  plate's membrane, nu = 0 only, cannot take.)
The DEM is a second-order finite-difference model, so its errors must fall by 4 when dx halves.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize, root

import taichi_dem as td
from conftest import raises_clearly

E, RHO = 70e9, 2700.0
SS = "simply_supported"
MAT = td.Material(young=E, density=RHO, poisson=0.0)
# the beam: L = 1 m, b = 0.05 m, h = 0.02 m
L, B, H = 1.0, 0.05, 0.02
# the plate: a = 1 m, h = 0.01 m
A, HP = 1.0, 0.01
D_PLATE = E * HP**3 / 12.0


# ---------------------------------------------------------------------------- references
def beam_reference(P):
    """(w(L/2), N) of the clamped-clamped, held beam under a central point load P [N]."""
    EI, EA = E * B * H**3 / 12.0, E * B * H
    xg, wg = np.polynomial.legendre.leggauss(64)
    xg, wg = 0.25 * L * (xg + 1.0), 0.25 * L * wg          # Gauss points on [0, L/2]

    def coefficients(N):
        k, c = math.sqrt(N / EI), L / 2
        M = np.array([[1, 0, 1, 0], [0, 1, 0, k], [0, 1, k * math.sinh(k * c), k * math.cosh(k * c)],
                      [0, 0, k**3 * math.sinh(k * c), k**3 * math.cosh(k * c)]])
        return k, np.linalg.solve(M, [0.0, 0.0, 0.0, -P / (2 * EI)])

    def mismatch(N):
        k, (_, b, c, d) = coefficients(N)
        slope = b + k * (c * np.sinh(k * xg) + d * np.cosh(k * xg))
        return N - EA / (2 * L) * 2 * (wg @ slope**2)

    N = brentq(mismatch, EI / L**2, 0.1 * EA, xtol=1e-14 * EA, rtol=1e-15)
    k, (a_, b, c, d) = coefficients(N)
    return a_ + b * L / 2 + c * math.cosh(k * L / 2) + d * math.sinh(k * L / 2), N


def ritz_plate(Q, terms=13, nq=30, inplane="held", nu=0.0):
    """w(a/2, a/2)/h of the simply supported square plate under Q = p a^4/(D h) (nu = 0), and
    a^2/h^2 eps_x at the centre (N_x = E h eps_x there), by Rayleigh-Ritz (module docstring).
    inplane "held": u = sum U_pq sin(p pi x) sin(q pi y) (p even, q odd: u = v = 0 on every edge);
    "sliding": u = sum U_pq sin(p pi x) cos(q pi y) (p even, q = 0, 2, ...: u = 0 on the x edges, free
    along the y edges, where the natural condition is no shear traction), v its mirror image.
    nu: plane stress, E h / (2 (1 - nu^2)) (eps_x^2 + eps_y^2 + 2 nu eps_x eps_y) + G h / 2 gamma^2,
    D = E h^3 / (12 (1 - nu^2)) (the twisting term of the bending energy integrates to zero on
    the sine series of a simply supported plate)."""
    odd, even = np.arange(1, terms + 1, 2), np.arange(2, terms + 2, 2)
    pw = [(m, n) for m in odd for n in odd if m <= n]      # W_mn = W_nm
    tangential = odd if inplane == "held" else np.arange(0, terms + 1, 2)
    pu = [(p, q) for p in even for q in tangential]        # u_pq and v_qp = u_pq
    x, wt = np.polynomial.legendre.leggauss(nq)
    x, wt = 0.25 * (x + 1.0), 0.25 * wt                    # on [0, 1/2]: the energy density is symmetric
    qw = 4.0 * np.outer(wt, wt).ravel()

    def S(k):
        return np.sin(np.pi * k * x)

    def C(k):
        return np.pi * k * np.cos(np.pi * k * x)

    def T(k):      # u's factor along the edge it may slide on, and its derivative
        return S(k) if inplane == "held" else np.cos(np.pi * k * x)

    def dT(k):
        return C(k) if inplane == "held" else -np.pi * k * np.sin(np.pi * k * x)

    def tp(f, g):
        return np.outer(f, g).ravel()

    def wcol(m, n):
        cx, cy = tp(C(m), S(n)), tp(S(m), C(n))
        if m != n:
            cx, cy = cx + tp(C(n), S(m)), cy + tp(S(n), C(m))
        return cx, cy

    Wx, Wy = (np.column_stack(c) for c in zip(*[wcol(m, n) for m, n in pw]))
    Ux = np.column_stack([tp(C(p), T(q)) for p, q in pu])
    Uy = np.column_stack([tp(S(p), dT(q)) for p, q in pu])
    Vx = np.column_stack([tp(dT(q), S(p)) for p, q in pu])
    Vy = np.column_stack([tp(T(q), C(p)) for p, q in pu])
    mult = np.array([1.0 if m == n else 2.0 for m, n in pw])
    M, N = np.array(pw).T
    bend = mult * np.pi**4 * (M**2 + N**2) ** 2 / 4        # (in units D h^2 / a^2)
    load = mult * Q * 4 / (M * N * np.pi**2)
    nw = len(pw)

    def strains(z):
        W, U = z[:nw], z[nw:]
        sx, sy = Wx @ W, Wy @ W
        return W, sx, sy, Ux @ U + 0.5 * sx**2, Vy @ U + 0.5 * sy**2, (Uy + Vx) @ U + sx * sy

    cg = 0.5 * (1.0 - nu)   # G / E' (E' = E / (1 - nu^2))

    def fun(z):      # energy / (D h^2 / a^2): E' h^3 / D = 12
        W, sx, sy, ex, ey, g = strains(z)
        e = 0.5 * W @ (bend * W) + 12 * qw @ (0.5 * ex**2 + 0.5 * ey**2 + nu * ex * ey + 0.5 * cg * g**2) - load @ W
        px, py, t = ex + nu * ey, ey + nu * ex, cg * g
        gw = bend * W - load + 12 * (Wx.T @ (qw * (px * sx + t * sy)) + Wy.T @ (qw * (py * sy + t * sx)))
        gu = 12 * (Ux.T @ (qw * px) + Vy.T @ (qw * py) + (Uy + Vx).T @ (qw * t))
        return e, np.concatenate([gw, gu])

    def hess(z):
        W, sx, sy, ex, ey, g = strains(z)
        Jx = np.hstack([sx[:, None] * Wx, Ux])
        Jy = np.hstack([sy[:, None] * Wy, Vy])
        Jg = np.hstack([sy[:, None] * Wx + sx[:, None] * Wy, Uy + Vx])
        Hm = 12 * (Jx.T @ (qw[:, None] * Jx) + Jy.T @ (qw[:, None] * Jy) + cg * Jg.T @ (qw[:, None] * Jg)
                   + nu * (Jx.T @ (qw[:, None] * Jy) + Jy.T @ (qw[:, None] * Jx)))
        px, py, t = ex + nu * ey, ey + nu * ex, cg * g
        cross = Wx.T @ ((qw * t)[:, None] * Wy)
        Hm[:nw, :nw] += np.diag(bend) + 12 * (Wx.T @ ((qw * px)[:, None] * Wx) + Wy.T @ ((qw * py)[:, None] * Wy)
                                             + (cross + cross.T))
        return Hm

    z0 = np.zeros(nw + len(pu))
    z0[:nw] = load / bend                                  # the linear (Navier) solution
    res = minimize(fun, z0, jac=True, hess=hess, method="trust-exact", options={"gtol": 1e-7 * np.linalg.norm(load)})
    assert res.success, res.message
    res = root(lambda z: fun(z)[1], res.x, jac=hess, method="hybr", options={"xtol": 1e-14})
    assert np.linalg.norm(res.fun) < 1e-11 * np.linalg.norm(load), res.message
    P_, Q_ = np.array(pu).T
    eps_c = res.x[nw:] @ (np.pi * P_ * np.cos(P_ * np.pi / 2)
                          * (np.sin(Q_ * np.pi / 2) if inplane == "held" else np.cos(Q_ * np.pi / 2)))
    return float((mult * np.sin(M * np.pi / 2) * np.sin(N * np.pi / 2)) @ res.x[:nw]), float(eps_c)


def membrane_resultants_numpy(plate, w, u, v):
    """N_x, N_y, N_xy [N/m] at the nodes from w, u, v (nu = 0: N_x = E h (u_x + w_x^2/2), N_y alike,
    N_xy = G h (u_y + v_x + w_x w_y), G = E/2): joints between neighbours, cells cell-centred, each node
    the mean of the joints (cells) that touch it."""
    Eh, dx = E * plate.thickness, plate.dx
    nx, ny = plate.shape
    ex = Eh * (np.diff(u, axis=0) / dx + 0.5 * (np.diff(w, axis=0) / dx) ** 2)
    Nx = np.zeros((nx, ny))
    Nx[:-1] += ex
    Nx[1:] += ex
    Nx[1:-1] /= 2
    if ny == 1:
        return Nx, np.zeros_like(Nx), np.zeros_like(Nx)
    dy = plate.dy
    ey = Eh * (np.diff(v, axis=1) / dy + 0.5 * (np.diff(w, axis=1) / dy) ** 2)
    Ny = np.zeros((nx, ny))
    Ny[:, :-1] += ey
    Ny[:, 1:] += ey
    Ny[:, 1:-1] /= 2

    def cx(f):
        return 0.5 * (f[1:, 1:] + f[1:, :-1] - f[:-1, 1:] - f[:-1, :-1]) / dx

    def cy(f):
        return 0.5 * (f[1:, 1:] + f[:-1, 1:] - f[1:, :-1] - f[:-1, :-1]) / dy

    t = 0.5 * Eh * (cy(u) + cx(v) + cx(w) * cy(w))
    Nxy = np.zeros((nx, ny))
    cnt = np.zeros((nx, ny))
    for di in (0, 1):
        for dj in (0, 1):
            Nxy[di:nx - 1 + di, dj:ny - 1 + dj] += t
            cnt[di:nx - 1 + di, dj:ny - 1 + dj] += 1
    return Nx, Ny, Nxy / cnt


# ---------------------------------------------------------------------------- scenes
def clamped_beam(n, **inplane):
    return td.Plate(size=(L, B), shape=(n, 1), thickness=H, material=MAT, edges={"x0": "clamped", "x1": "clamped"},
                    **inplane)


def ss_plate(n, inplane=None, material=MAT):
    return td.Plate(size=(A, A), shape=(n, n), thickness=HP, material=material,
                    edges={e: SS for e in ("x0", "x1", "y0", "y1")},
                    inplane=None if inplane is None else {e: inplane for e in ("x0", "x1", "y0", "y1")})


def pressure_of(Q):
    return Q * D_PLATE * HP / A**4


# ---------------------------------------------------------------------------- 1. the beam
def test_clamped_held_beam_under_a_point_load_converges_to_the_continuum(sim_factory):
    """w_max/h = 1.5: the centre deflection and the axial force against the continuum, on 21 and 41
    points. Measured: w errors +1.45e-2, +3.75e-3 (ratio 3.9); N errors +7.4e-3, +1.8e-3 (4.1)."""
    P = 3.5e4
    w_ref, n_ref = beam_reference(P)
    assert 1.3 < w_ref / H < 1.8
    err_w, err_n = {}, {}
    for n in (21, 41):
        sim = sim_factory(clamped_beam(n), loads=[td.PointLoad(at=(L / 2, B / 2), force=P)], kinematics="von_karman")
        st = sim.static_state()
        assert st["relative_residual"] <= 1e-10 and st["newton_iterations"] <= 10   # 8-9 measured
        assert np.array_equal(sim.static_deflection(), st["w"])
        nx_ = st["N_x"][:, 0]
        # in-plane equilibrium with held ends: one axial force all along the beam
        assert np.ptp(nx_) <= 1e-8 * abs(nx_.mean())
        err_w[n] = st["w"][n // 2, 0] / w_ref - 1
        err_n[n] = nx_.mean() * B / n_ref - 1
        assert np.all(st["u"][[0, -1], 0] == 0) and np.allclose(st["u"][:, 0], -st["u"][::-1, 0], atol=1e-12 * H)
        if n == 21:
            # it is the time stepping's own equilibrium: started there at rest, the beam stays put
            rest = sim_factory(clamped_beam(n), loads=[td.PointLoad(at=(L / 2, B / 2), force=P)],
                               kinematics="von_karman", initial_deflection=st["w"], initial_u=st["u"])
            r = rest.run(500 * rest.dt, probes={"mid": (L / 2, B / 2)}, samples=10)
            assert np.max(np.abs(r.probes["mid"] - st["w"][n // 2, 0])) <= 1e-13 * st["w"][n // 2, 0]
    print(f"beam: w errors {err_w[21]:+.2e}, {err_w[41]:+.2e}; N errors {err_n[21]:+.2e}, {err_n[41]:+.2e}")
    assert abs(err_w[41]) < 4.5e-3 and abs(err_n[41]) < 2.5e-3
    for err in (err_w, err_n):
        assert 3.6 < err[21] / err[41] < 4.4          # second order in dx


# ---------------------------------------------------------------------------- 2. the plate
@pytest.mark.parametrize("Q", [500.0, 3000.0])
def test_simply_supported_held_plate_under_pressure_converges_to_ritz(sim_factory, Q):
    """Q = p a^4/(D h) = 500 (w_c/h = 0.95) and 3000 (1.94), 11 x 11 and 21 x 21 against Rayleigh-Ritz.
    Measured at Q = 3000: errors -2.60e-3, -6.65e-4 (ratio 3.9); Richardson's (4 w_21 - w_11)/3 is
    within 2e-5 of Ritz; the centre N_x: errors +6.8e-4, +5.0e-4. At Q = 500: -2.20e-3, -5.46e-4,
    Richardson 7e-6 (the figures of docs/theory/large_deflections.md)."""
    wc_ref, eps_ref = ritz_plate(Q)
    assert wc_ref == pytest.approx({500.0: 0.946, 3000.0: 1.937}[Q], abs=1e-3)
    err, err_n, wc = {}, {}, {}
    for n in (11, 21):
        sim = sim_factory(ss_plate(n), loads=[td.PressureLoad(pressure_of(Q))], kinematics="von_karman")
        st = sim.static_state()
        assert st["relative_residual"] <= 1e-10 and st["newton_iterations"] <= 6     # 5 measured
        c = n // 2
        wc[n] = st["w"][c, c] / HP
        err[n] = wc[n] / wc_ref - 1
        err_n[n] = st["N_x"][c, c] / (E * HP * (HP / A) ** 2 * eps_ref) - 1
        # the square's symmetry: w(x, y) = w(y, x), v(x, y) = u(y, x)
        assert np.allclose(st["w"], st["w"].T, rtol=0, atol=1e-9 * HP)
        assert np.allclose(st["v_inplane"], st["u"].T, rtol=0, atol=1e-9 * np.max(np.abs(st["u"])))
    extrapolated = (4 * wc[21] - wc[11]) / 3
    print(f"plate Q = {Q}: w_c/h = {wc_ref:.5f}; errors {err[11]:+.2e}, {err[21]:+.2e}; Richardson "
          f"{extrapolated / wc_ref - 1:+.1e}; N_x centre errors {err_n[11]:+.2e}, {err_n[21]:+.2e}")
    assert abs(err[21]) < 8e-4
    assert 3.5 < err[11] / err[21] < 4.5
    # the theory page's "within 2e-5" (Q = 3000) and 7e-6 (Q = 500), held to about 3x
    assert abs(extrapolated / wc_ref - 1) < {500.0: 2e-5, 3000.0: 5e-5}[Q]
    assert abs(ritz_plate(Q, terms=21)[0] / wc_ref - 1) < 5e-5    # Ritz's own truncation: the page's 2e-5
    assert abs(err_n[11]) < 2e-3 and abs(err_n[21]) < 2e-3


def test_simply_supported_sliding_plate_under_pressure_converges_to_ritz(sim_factory):
    """Edges sliding in-plane (the normal displacement held, the tangential free, no shear traction):
    Q = 3000 on 11 x 11 and 21 x 21 against Rayleigh-Ritz with u = sum sin(p pi x) cos(q pi y).
    Ritz: w_c/h = 1.93436 sliding, 1.93718 held (sliding is the stiffer by 0.15 %; the DEM on
    21 x 21 gives that difference to 1.2 %); the x edges keep u = 0 while their v slides.
    Measured: errors -2.6e-3, -6.8e-4 (ratio 3.8); Richardson within 5e-5 of Ritz; Ritz's
    truncation (terms to 13 against 21) 3e-5."""
    Q = 3000.0
    wc_ref, eps_ref = ritz_plate(Q, inplane="sliding")
    wc_held, _ = ritz_plate(Q)
    # docs/theory/large_deflections.md: w_c/h "about 1.9", the sliding plate "the stiffer by 0.15 %"
    assert abs(wc_ref - 1.9) < 0.05 and 5e-4 < 1 - wc_ref / wc_held < 4.5e-3
    assert abs(ritz_plate(Q, terms=21, inplane="sliding")[0] / wc_ref - 1) < 5e-5
    err, wc = {}, {}
    for n in (11, 21):
        sim = sim_factory(ss_plate(n, "sliding"), loads=[td.PressureLoad(pressure_of(Q))], kinematics="von_karman")
        st = sim.static_state()
        assert st["relative_residual"] <= 1e-10 and st["newton_iterations"] <= 15
        c = n // 2
        wc[n] = st["w"][c, c] / HP
        err[n] = wc[n] / wc_ref - 1
        u, v = st["u"], st["v_inplane"]
        assert np.all(u[[0, -1], :] == 0) and np.all(v[:, [0, -1]] == 0)          # normal components
        assert np.max(np.abs(v[0, 1:-1])) > 0.05 * np.max(np.abs(v))              # the edges slide (0.1 measured)
        assert np.allclose(v, u.T, rtol=0, atol=1e-9 * np.max(np.abs(u)))
    extrapolated = (4 * wc[21] - wc[11]) / 3
    held = sim_factory(ss_plate(21, "held"), loads=[td.PressureLoad(pressure_of(Q))], kinematics="von_karman")
    difference = (wc[21] - held.static_state()["w"][10, 10] / HP) / (wc_ref - wc_held)
    print(f"sliding plate Q = {Q}: Ritz w_c/h = {wc_ref:.5f} (held {wc_held:.5f}); errors {err[11]:+.2e}, "
          f"{err[21]:+.2e}; Richardson {extrapolated / wc_ref - 1:+.1e}; sliding - held: DEM / Ritz = {difference:.3f}")
    assert abs(difference - 1) < 0.02
    assert abs(err[21]) < 8e-4
    assert 3.5 < err[11] / err[21] < 4.5
    assert abs(extrapolated / wc_ref - 1) < 1e-4


@pytest.mark.parametrize("kind", ["sliding", "held"])
def test_a_sliding_edge_lets_the_plate_slide_along_it_and_holds_it_across(sim_factory, kind):
    """Time stepping: x edges simply supported and sliding, y edges free. A rigid translation
    along the sliding edges (v = const) strains nothing: it stays as it is, no force, no energy.
    One across them (u = const) cannot start there (u = 0 is kept on the x edges), so it strains
    the plate next to them. With the x edges held, neither translation is free."""
    plate = td.Plate(size=(A, A), shape=(9, 9), thickness=HP, material=MAT,
                     edges={"x0": SS, "x1": SS, "y0": "free", "y1": "free"}, inplane={"x0": kind, "x1": kind})
    d = 1e-4 * A
    along = sim_factory(plate, kinematics="von_karman", initial_v=np.full(plate.shape, d))
    along.run(200 * along.dt, samples=5)
    s = along.snapshot()
    if kind == "sliding":
        assert np.all(np.abs(s["v_inplane"] - d) <= 1e-12 * d) and np.all(s["u"] == 0) and np.all(s["w"] == 0)
        assert along.energies()["elastic_energy"] == 0.0 and along.energies()["kinetic_energy"] == 0.0
    else:
        assert np.all(s["v_inplane"][[0, -1], :] == 0) and np.max(np.abs(s["v_inplane"] - d)) > 0.01 * d
    across = sim_factory(plate, kinematics="von_karman", initial_u=np.full(plate.shape, d))
    across.run(200 * across.dt, samples=5)
    s = across.snapshot()
    assert np.all(s["u"][[0, -1], :] == 0) and np.max(np.abs(s["u"] - d)) > 0.01 * d


STEEL_NU = 0.3


def test_a_plane_stress_plate_with_poisson_converges_to_ritz(sim_factory):
    """nu = 0.3, edges held, Q = p a^4 / (D h) = 3000 (D with nu), 11 x 11 and 21 x 21 against the
    Rayleigh-Ritz solution with the plane-stress membrane (w_c/h = 1.83790 with terms to 21; 1.93718
    at nu = 0). Measured: errors -3.48e-3, -8.84e-4 (ratio 3.9); Richardson within 2e-5; the centre
    N_x = E h (eps_x + nu eps_y) / (1 - nu^2) within 5e-4 on 21 x 21."""
    Q = 3000.0
    mat = td.Material(young=E, density=RHO, poisson=STEEL_NU)
    wc_ref, eps_ref = ritz_plate(Q, terms=21, nu=STEEL_NU)
    assert wc_ref == pytest.approx(1.838, abs=1e-3)       # docs/theory/large_deflections.md's w_c/h = 1.84
    err, err_n, wc = {}, {}, {}
    for n in (11, 21):
        plate = ss_plate(n, material=mat)
        sim = sim_factory(plate, loads=[td.PressureLoad(Q * plate.rigidity * HP / A**4)], kinematics="von_karman")
        st = sim.static_state()
        assert st["relative_residual"] <= 1e-10 and st["newton_iterations"] <= 15
        c = n // 2
        wc[n] = st["w"][c, c] / HP
        err[n] = wc[n] / wc_ref - 1
        # at the centre eps_x = eps_y (the square's symmetry) and w_x = 0: N_x = E h (1 + nu) u_x / (1 - nu^2)
        err_n[n] = st["N_x"][c, c] / (E * HP / (1 - STEEL_NU) * (HP / A) ** 2 * eps_ref) - 1
        assert np.allclose(st["w"], st["w"].T, rtol=0, atol=1e-9 * HP)
    extrapolated = (4 * wc[21] - wc[11]) / 3
    print(f"plate nu = {STEEL_NU}: Ritz w_c/h = {wc_ref:.5f}; errors {err[11]:+.2e}, {err[21]:+.2e}; Richardson "
          f"{extrapolated / wc_ref - 1:+.1e}; N_x centre errors {err_n[11]:+.2e}, {err_n[21]:+.2e}")
    assert abs(err[21]) < 1e-3
    assert 3.5 < err[11] / err[21] < 4.5
    assert abs(extrapolated / wc_ref - 1) < 5e-5
    assert abs(err_n[21]) < 7e-4


@pytest.mark.parametrize("nu", [0.0, STEEL_NU, 0.49])
def test_the_in_plane_tangent_at_rest_has_only_the_rigid_zero_modes(nu):
    """The membrane's in-plane stiffness at rest (the NumPy form of the kernel's energy; a plate free
    in-plane on every edge): its null space is the three rigid in-plane motions, and nothing else
    comes near zero (the smallest strained mode is far above round-off), for nu up to 0.49. The
    cells' coupling of mean strains is bounded by the joints' own energy, so it adds no mode."""
    from taichi_dem.run.statics import membrane_gradient_and_tangent

    plate = td.Plate(size=(A, 0.8 * A), shape=(7, 6), thickness=HP, material=td.Material(young=E, density=RHO, poisson=nu),
                     edges={e: "free" for e in ("x0", "x1", "y0", "y1")})
    n = plate.nx * plate.ny
    rest = np.zeros(plate.shape)
    _, K = membrane_gradient_and_tangent(plate, rest, rest, rest)
    lam = np.linalg.eigvalsh(K.toarray()[n:, n:])
    assert np.all(lam > -1e-9 * lam[-1])
    assert np.sum(lam < 1e-9 * lam[-1]) == 3
    assert lam[3] > 1e-3 * lam[-1]


def test_a_checkerboard_in_plane_start_stays_bounded_and_the_ledger_closes(sim_factory):
    """nu = 0.3, every edge free: an in-plane checkerboard u = +-d (the pattern a coupling of
    averaged strains could fail to see) oscillates and stays bounded over 4000 steps at the default
    step, with the energy ledger closed (kinetic + stored = initial) to 1e-9; and a simply supported
    plate under a pressure applied at once closes its ledger as one with nu = 0 does."""
    mat = td.Material(young=E, density=RHO, poisson=STEEL_NU)
    plate = td.Plate(size=(A, A), shape=(9, 9), thickness=HP, material=mat, edges={e: "free" for e in ("x0", "x1", "y0", "y1")})
    d = 1e-6 * A
    I, J = np.meshgrid(np.arange(9), np.arange(9), indexing="ij")
    board = d * (-1.0) ** (I + J)
    # (a zero pressure: the same compiled physics as the pressure tests above)
    sim = sim_factory(plate, loads=[td.PressureLoad(0.0)], kinematics="von_karman", initial_u=board, initial_v=-board)
    r = sim.run(4000 * sim.dt, samples=200)
    s = sim.snapshot()
    assert np.max(np.abs(s["u"])) < 3 * d and np.max(np.abs(s["v_inplane"])) < 3 * d
    assert np.max(np.abs(r.series["energy_error"])) < 1e-9
    # with deflection (the coupling's slope terms): a pressure applied at once, simply supported,
    # 1000 steps: the ledger closes as with nu = 0 (3.6e-5 measured, 3.7e-5 at nu = 0; 9e-2 when the
    # node update read the slopes from the deflections it was updating)
    ss = td.Plate(size=(A, 0.8 * A), shape=(15, 13), thickness=HP, material=mat, edges={e: SS for e in ("x0", "x1", "y0", "y1")})
    sim = sim_factory(ss, loads=[td.PressureLoad(2e5)], kinematics="von_karman")
    r = sim.run(1000 * sim.dt, samples=50)
    assert sim.snapshot()["w"].max() > 0.05 * HP
    assert np.max(np.abs(r.series["energy_error"])) < 2e-4


# ---------------------------------------------------------------------------- 3. small loads, state, inputs
def test_small_loads_give_the_linear_solution(sim_factory):
    """At w/h = 0.01 and 0.02 the von Karman solution differs from the linear one by c (w/h)^2."""
    beam = clamped_beam(21)
    diffs, ratios = [], []
    for P in (100.0, 200.0):
        loads = [td.PointLoad(at=(L / 2, B / 2), force=P)]
        lin = sim_factory(beam, loads=loads).static_deflection()
        vk = sim_factory(beam, loads=loads, kinematics="von_karman").static_deflection()
        ratios.append(np.max(lin) / H)
        diffs.append(np.max(np.abs(vk - lin)) / np.max(np.abs(lin)))
    print(f"small loads: w/h = {ratios[0]:.3f}, {ratios[1]:.3f}: relative differences {diffs[0]:.2e}, {diffs[1]:.2e}")
    assert 0.005 < ratios[0] < 0.02
    assert diffs[0] < ratios[0] ** 2
    assert diffs[1] / diffs[0] == pytest.approx(4.0, rel=0.02)   # quadratic in the load


def test_ends_free_in_plane_carry_no_membrane_force(sim_factory):
    """A hinged beam whose ends are both free in-plane: the rigid axial motion is the free mode the
    solve fixes (mean u = 0); the joints can stretch freely, N = 0, and w is the linear solution."""
    beam = td.Plate(size=(L, B), shape=(21, 1), thickness=H, material=MAT, edges={"x0": SS, "x1": SS},
                    inplane={"x0": "free", "x1": "free"})
    loads = [td.PointLoad(at=(0.3, B / 2), force=2e4)]
    lin = sim_factory(beam, loads=loads).static_deflection(rtol=1e-13)
    st = sim_factory(beam, loads=loads, kinematics="von_karman").static_state()
    assert np.max(lin) / H > 1.0
    assert np.max(np.abs(st["w"] - lin)) <= 1e-9 * np.max(lin)
    assert np.max(np.abs(st["N_x"])) <= 1e-9 * E * H
    assert abs(st["u"].mean()) <= 1e-12 * H and np.max(np.abs(st["u"])) > 1e-5 * H


def test_the_static_solve_leaves_the_simulation_as_it_was(sim_factory):
    def make():
        ramp = td.PointLoad(at=(L / 2, B / 2), force=lambda t: 3e4 * min(1, t / 1e-3))
        return sim_factory(clamped_beam(21), loads=[ramp], kinematics="von_karman")

    a, b = make(), make()
    for s in (a, b):
        s.run(300 * s.dt, samples=3)
    before = a.snapshot()
    e_before = a.energies()
    st = a.static_state()
    assert np.max(np.abs(st["w"] - before["w"])) > 0.2 * np.max(np.abs(st["w"]))   # far from the current state
    after = a.snapshot()
    assert before.keys() == after.keys()
    for key in before:
        assert np.array_equal(before[key], after[key]), key
    assert a.energies() == e_before
    ra, rb = (s.run(600 * s.dt, probes={"mid": (L / 2, B / 2)}, samples=6) for s in (a, b))
    assert np.array_equal(ra.probes["mid"], rb.probes["mid"])
    for key in ra.series:
        assert np.array_equal(ra.series[key], rb.series[key]), key
    assert np.array_equal(a.snapshot()["u"], b.snapshot()["u"])


def test_bad_inputs_are_refused(sim_factory):
    sim = sim_factory(clamped_beam(21), loads=[td.PointLoad(at=(L / 2, B / 2), force=3.5e4)], kinematics="von_karman")
    for bad, allowed in ((0.0, "must be > 0.0"), (-1e-10, "must be > 0.0"), (1.0, "must be < 1.0"),
                         (2.0, "must be < 1.0"), (math.nan, "must be finite")):
        with raises_clearly(ValueError, parameter="rtol", value=f"got {bad!r}", allowed=allowed):
            sim.static_state(rtol=bad)
    with raises_clearly(TypeError, parameter="rtol", value="got 'tight'", allowed="must be a real number"):
        sim.static_deflection(rtol="tight")
    for bad in (0, -3):
        with raises_clearly(ValueError, parameter="max_iter", value=f"got {bad!r}", allowed="must be an integer >= 1"):
            sim.static_state(max_iter=bad)
    with raises_clearly(TypeError, parameter="max_iter", value="got 2.5", allowed="must be an integer"):
        sim.static_state(max_iter=2.5)
    with pytest.raises(RuntimeError, match=r"did not converge in max_iter = 2 iterations: relative residual"):
        sim.static_state(max_iter=2)
    free = td.Plate(size=(L, B), shape=(21, 1), thickness=H, material=MAT, edges={"x0": "free", "x1": "free"})
    with raises_clearly(ValueError, parameter="edges", value="{'x0': 'free', 'x1': 'free'",
                        allowed="needs a supported plate (some clamped or simply supported edge, or Plate.supports)"):
        sim_factory(free, loads=[td.PointLoad(at=(L / 2, B / 2), force=1.0)], kinematics="von_karman").static_state()


# ---------------------------------------------------------------------------- outputs
def test_membrane_forces_in_snapshot_vtu_and_csv(tmp_path, sim_factory):
    import meshio

    plate = ss_plate(11)
    sim = sim_factory(plate, loads=[td.PressureLoad([(0.0, 0.0), (2e-3, pressure_of(2000.0))])],
                      kinematics="von_karman")
    st = sim.static_state()
    for key, ref in zip(("N_x", "N_y", "N_xy"), membrane_resultants_numpy(plate, st["w"], st["u"], st["v_inplane"])):
        assert st[key].shape == plate.shape
        assert np.max(np.abs(st[key] - ref)) <= 1e-9 * np.max(np.abs(ref)), key
    res = sim.run(300 * sim.dt, frames=2, out_dir=tmp_path / "run", samples=10)
    snap = sim.snapshot()
    refs = membrane_resultants_numpy(plate, snap["w"], snap["u"], snap["v_inplane"])
    for key, ref in zip(("N_x", "N_y", "N_xy"), refs):
        assert snap[key].shape == plate.shape
        assert np.max(np.abs(ref)) > 0, key
        assert np.max(np.abs(snap[key] - ref)) <= 1e-9 * np.max(np.abs(ref)), key
    frames = sorted((tmp_path / "run").glob("plate_*.vtu"))
    assert len(frames) == 3
    mesh = meshio.read(frames[-1])
    for key in ("N_x", "N_y", "N_xy", "u", "v_inplane"):
        assert mesh.point_data[key].shape == (plate.nx * plate.ny,), key
        assert np.array_equal(mesh.point_data[key], snap[key].ravel()), key
    assert meshio.read(frames[0]).point_data["N_x"].shape == (plate.nx * plate.ny,)
    res.to_csv(tmp_path / "history.csv")
    header = (tmp_path / "history.csv").read_text().splitlines()[0].split(",")
    assert "membrane_energy [J]" in header and "elastic_energy [J]" in header
    data = np.loadtxt(tmp_path / "history.csv", delimiter=",", skiprows=1)
    col = data[:, header.index("membrane_energy [J]")]
    assert np.array_equal(col, res.series["membrane_energy"]) and col[-1] > 0
    # the beam has N_x only (N_y = N_xy = 0)
    beam = sim_factory(clamped_beam(21), loads=[td.PointLoad(at=(L / 2, B / 2), force=3.5e4)], kinematics="von_karman")
    sb = beam.static_state()
    nx_ref = membrane_resultants_numpy(beam.plate, sb["w"], sb["u"], sb["v_inplane"])[0]
    assert np.max(np.abs(sb["N_x"] - nx_ref)) <= 1e-9 * np.max(np.abs(nx_ref))
    assert not sb["N_y"].any() and not sb["N_xy"].any()


@pytest.mark.parametrize("nu", [0.0, 0.3])
def test_the_newton_model_is_the_kernels_energy(sim_factory, nu):
    """The statics' NumPy membrane gradient plus the program's bending operator and the loads give the
    kernel's own nodal forces at a random state, the probed bending matrix is that operator, and the
    membrane tangent is the derivative of its gradient (central differences): what makes Newton
    converge quadratically on the kernel's residual. With nu = 0.3 the kernel's Poisson coupling
    of the cells (forces gathered at the nodes) is the gradient of the NumPy energy's coupling."""
    from taichi_dem.run.statics import bending_matrix, membrane_gradient_and_tangent

    plate = ss_plate(11, material=td.Material(young=E, density=RHO, poisson=nu))
    rng = np.random.default_rng(3)
    shape = plate.shape
    p = pressure_of(500.0)
    sim = sim_factory(plate, loads=[td.PressureLoad(p)], kinematics="von_karman",
                      initial_deflection=HP * rng.standard_normal(shape),
                      initial_u=1e-4 * HP * rng.standard_normal(shape),
                      initial_v=1e-4 * HP * rng.standard_normal(shape))
    snap = sim.snapshot()                 # its diagnostics pass writes the nodal forces
    c = sim._group.slots[sim._k]
    force = [sim.program.read(f, c, sim.plate.shape).ravel() for f in ("force", "fux", "fuy")]
    n = plate.nx * plate.ny
    z = np.concatenate([snap[k].ravel() for k in ("w", "u", "v_inplane")])
    g, K = membrane_gradient_and_tangent(plate, snap["w"], snap["u"], snap["v_inplane"])
    free_w, free_u = ~sim.case.fixed.ravel(), ~plate.held_mask().ravel()
    bending = np.zeros(n)
    apply = sim._stiffness_operator()
    bending[free_w] = apply(z[:n][free_w])
    # the bending matrix the Newton tangent probes from the same operator with 25 colours
    Kb = bending_matrix(apply, ~sim.case.fixed)
    assert np.max(np.abs(Kb @ z[:n][free_w] - bending[free_w])) <= 1e-12 * np.max(np.abs(bending))
    assert abs(Kb - Kb.T).max() <= 1e-12 * abs(Kb).max()
    loads = p * np.outer(plate.tributary_x(), plate.tributary_y()).ravel()
    expect = [(loads - bending - g[:n])[free_w], -g[n:2 * n][free_u], -g[2 * n:][free_u]]
    for got, want, mask in zip(force, expect, (free_w, free_u, free_u)):
        assert np.max(np.abs(got[mask] - want)) <= 1e-11 * np.max(np.abs(want))
    d = np.concatenate([HP * rng.standard_normal(n), 1e-4 * HP * rng.standard_normal(2 * n)])
    h = 1e-5      # the gradient is cubic: the central difference is off by h^2/6 of its third derivative
    fd = (membrane_gradient_and_tangent(plate, *(z + h * d).reshape(3, *shape))[0]
          - membrane_gradient_and_tangent(plate, *(z - h * d).reshape(3, *shape))[0]) / (2 * h)
    assert np.max(np.abs(K @ d - fd)) <= 1e-8 * np.max(np.abs(fd))
