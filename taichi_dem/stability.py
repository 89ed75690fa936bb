"""Critical time step of the explicit scheme from the assembled operator.

The leapfrog is stable for dt < 2 / omega_max, omega_max^2 = lambda_max(M^-1 K). We estimate
lambda_max with a Lanczos iteration on the symmetric form M^-1/2 K M^-1/2, applying K with the
solver's own force kernel (so what is estimated is exactly what is integrated). Lanczos Ritz
values approach lambda_max from below; we stop when the estimate has settled to ``rtol``.
"""
from __future__ import annotations

import numpy as np


def lanczos_lambda_max(matvec, n: int, *, rtol: float = 1e-7, max_iter: int = 300, seed: int = 0) -> float:
    """Largest eigenvalue of the symmetric operator ``matvec`` (R^n -> R^n)."""
    if n == 0:
        return 0.0
    if n <= 64:  # tiny systems: dense
        a = np.column_stack([matvec(e) for e in np.eye(n)])
        return float(np.linalg.eigvalsh(0.5 * (a + a.T))[-1])
    rng = np.random.default_rng(seed)
    q = rng.standard_normal(n)
    q /= np.linalg.norm(q)
    q_prev = np.zeros(n)
    beta = 0.0
    alphas, betas = [], []
    basis = [q]
    last = None
    for it in range(max_iter):
        z = matvec(q)
        alpha = float(q @ z)
        z -= alpha * q + beta * q_prev
        # full reorthogonalisation keeps the estimate clean (n_iter is small)
        for b in basis:
            z -= (b @ z) * b
        alphas.append(alpha)
        beta = float(np.linalg.norm(z))
        t = np.diag(alphas) + np.diag(betas, 1) + np.diag(betas, -1)
        lam = float(np.linalg.eigvalsh(t)[-1])
        if last is not None and abs(lam - last) <= rtol * abs(lam) and it > 10:
            return lam
        last = lam
        if beta <= 1e-14 * abs(lam):
            return lam
        betas.append(beta)
        q_prev, q = q, z / beta
        basis.append(q)
    return float(last)


def contact_lambda_bound(k_contact: float, hertz: bool, ball_mass: float, ball_speed: float,
                         node_mass_min: float, n_contacts: int) -> float:
    """Upper bound of the contact's contribution to omega_max^2 [1/s^2].

    Hertz stiffens with indentation: the tangent stiffness is 3/2 K delta^(1/2). The largest
    indentation is bounded by putting all of the ball's kinetic energy into one contact,
    (2/5) K delta^(5/2) = m v^2 / 2. By Weyl's inequality the contact adds at most its own largest
    eigenvalue, which is bounded by k_t (1/m_node + n_contacts/m_ball).
    """
    if hertz:
        energy = 0.5 * ball_mass * ball_speed**2
        delta = (2.5 * energy / k_contact) ** 0.4 if energy > 0 else 0.0
        k_t = 1.5 * k_contact * np.sqrt(delta)
    else:
        k_t = k_contact
    return float(k_t * (1.0 / node_mass_min + n_contacts / ball_mass))
