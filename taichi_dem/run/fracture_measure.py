"""Fracture over a length (Material.fracture_length), read on the host: where a plate's bending joints
are, and the average of their strains the kernels compute (sim/forces/fracture_length.py), here
directly as a 2D sum (what the snapshot gives as "nonlocal_strain_x", "nonlocal_strain_y", and what
the tests hold the kernels to). NumPy only."""
from __future__ import annotations

import math

import numpy as np

from ..model.plate import CLAMPED


def joints_exist(p):
    """(nx, ny) masks of where a plate's x and y bending joints are (an edge row has them where it is
    clamped: its mirror ghost; a beam's y mask is all False)."""
    nx, ny = p.shape
    ex = np.ones((nx, ny), bool)
    ey = np.zeros((nx, ny), bool) if p.is_beam else np.ones((nx, ny), bool)
    ex[0, :] = p.edge_code("x0") == CLAMPED
    ex[-1, :] = p.edge_code("x1") == CLAMPED
    if not p.is_beam:
        ey[:, 0] = p.edge_code("y0") == CLAMPED
        ey[:, -1] = p.edge_code("y1") == CLAMPED
    return ex, ey


def nonlocal_average(s, exists, x, y, length):
    """The average the kernels compute, on the host, directly (no recurrence, no rows skipped): s,
    exists: (nx, ny) arrays of a joint family's strains and where its joints are; x, y: the
    points' coordinates [m]; length: l [m]. Returns the (nx, ny) averages (0 where no joint is)."""

    def weights(z):
        d = np.abs(np.subtract.outer(z, z))
        g = np.exp(-2.0 * (d / length) ** 2) - math.exp(-2.0)
        g[d > length * (1.0 + 1e-12)] = 0.0
        return g

    gx, gy = weights(np.asarray(x, float)), weights(np.asarray(y, float))
    e = np.asarray(exists, float)
    num = gx @ (e * np.asarray(s, float)) @ gy.T
    den = gx @ e @ gy.T
    return np.where(e > 0, num / np.where(den > 0, den, 1.0), 0.0)
