"""Rub-impact force against the stator (MODEL.md §1.2): a penalty normal force and Coulomb
friction opposing the surface sliding of the counter-clockwise spinning rotor."""

from __future__ import annotations

import math

from rotor_sim.jit import njit


@njit
def rub_force(x, y, k_r, mu_r, c0):
    """Contact force (F_rx, F_ry) in N at (x, y) m from the stator centre.

    F_n = k_r (r − c0) for r > c0, friction μ_r F_n along −θ:
    F_rx = −k_r (1 − c0/r)(x − μ_r y),  F_ry = −k_r (1 − c0/r)(y + μ_r x).
    """
    r = math.sqrt(x * x + y * y)
    if r <= c0:
        return (0.0, 0.0)
    s = k_r * (1.0 - c0 / r)
    return (-s * (x - mu_r * y), -s * (y + mu_r * x))
