"""Unbalanced magnetic pull of a motor/generator on the shaft (MODEL.md §5.1).

The field of a machine of rotor radius R, active length L, mean gap δ_u, field current I_j and
fundamental-MMF coefficient K_j pulls the rotor towards the narrow side of its gap, radially
outwards from the machine's stator centre (here the bearing centre, where the disk rests):

    k_u = π μ0 R L (K_j I_j)² / (2 δ_u³),   ε = r / δ_u,
    F_u = α_u k_u δ_u (ε + 5 ε³ / 4) (x, y) / r = α_u k_u (1 + 5 r² / (4 δ_u²)) (x, y).

Linearised it is a negative stiffness α_u k_u (:func:`ump_stiffness`) added to the shaft's; the
cubic part softens further.  Zero at r = 0, smooth everywhere (no division by r).
"""

from __future__ import annotations

import math

from rotor_sim.jit import njit

MU0 = 4e-7 * math.pi  # vacuum permeability, H/m (the SI value to 1e-10)


def ump_stiffness(p) -> float:
    """α_u k_u in N/m: the negative stiffness of the pull (0 with no field current)."""
    m = p.motor
    k_u = math.pi * MU0 * m.radius_m * m.length_m * (m.mmf_coefficient * m.field_current_a) ** 2 / (
        2.0 * m.air_gap_m**3)
    return m.variation_coefficient * k_u


@njit
def ump_force(x, y, k_lin, delta_u):
    """(F_ux, F_uy) in N at (x, y) m from the machine's centre, with ``k_lin`` = α_u k_u (N/m)."""
    s = k_lin * (1.0 + 1.25 * (x * x + y * y) / (delta_u * delta_u))
    return s * x, s * y
