"""The layered section's fibre law written out in NumPy, every fibre at every state (no elastic
shortcut): the independent reference of tests/test_section.py and tests/test_hardening.py."""
import numpy as np

from taichi_dem.sim.forces.section import LAYERS, layer_heights


def fibre_by_fibre(eps, kappa, *, young, yield_stress, thickness, width, hardening_modulus=0.0):
    """N, M, cumulative plastic work and stored energy of a section (width b, thickness h) driven
    through (eps[q], kappa[q]); linear isotropic hardening sigma_y = sigma_0 + H a (H = 0: perfectly
    plastic), plastic work int sigma_y da (exact per step for a linear law)."""
    E, S0, hm, B = young, yield_stress, hardening_modulus, width
    z = layer_heights(thickness)
    wk = thickness / LAYERS
    ep, al = np.zeros(LAYERS), np.zeros(LAYERS)
    out = {k: np.zeros(len(eps)) for k in ("N", "M", "plastic_work", "energy")}
    wp = 0.0
    for q, (e, k) in enumerate(zip(eps, kappa)):
        s = E * (e + z * k - ep)
        y = S0 + hm * al
        over = np.abs(s) > y
        d = np.where(over, (np.abs(s) - y) / (E + hm), 0.0)
        ep = ep + np.sign(s) * d
        wp += B * np.sum(0.5 * (y + y + hm * d) * d * wk)
        al = al + d
        s = s - np.sign(s) * E * d
        out["N"][q], out["M"][q] = B * wk * s.sum(), B * wk * (s * z).sum()
        out["plastic_work"][q], out["energy"][q] = wp, 0.5 * B / E * wk * (s * s).sum()
    return out
