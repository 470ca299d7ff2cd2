"""The rotor plant in SI units (MODEL.md §1, with the optional terms of §5.1 and §5.2):
``accel(state, pole currents, shaft phase) → (ẍ, ÿ)``.

State: ``x, y`` (m) are the disk's displacement from the bearing/stator centre, which sits at
the static sag (assumption A1 of MODEL.md §1.3), and ``vx, vy`` (m/s).  The shaft itself
deflects by ``(x, y + y_s)``, which is what the cubic and asymmetric springs see.

Inputs: the four commanded pole currents (A) of poles +x, +y, −x, −y, and the shaft phase φ
(rad), speed Ω = φ̇ (rad/s) and acceleration Ω̇ (rad/s²).  A speed ramp adds the tangential
unbalance force m e Ω̇ (sin φ, −cos φ) to the centrifugal one m e Ω² (cos φ, sin φ).

A motor's magnetic pull (:mod:`.ump_force`, off at zero field current) and a stator offset ξ
(the rub of :mod:`.rub_force` at (x − ξ_x, y − ξ_y)) are optional; with both off every term is
computed exactly as without them.

The physical parameters are packed once into a float64 vector (:func:`pack_plant`) so the
same kernel serves one trajectory and a batch of parameter points.
"""

from __future__ import annotations

import math

import numpy as np

from rotor_sim.jit import njit
from rotor_sim.model.groups import pole_constant, sag_of
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.amb_force import amb_force
from rotor_sim.physics.rub_force import rub_force
from rotor_sim.physics.ump_force import ump_force, ump_stiffness

# indices into the packed plant vector
(P_M, P_C, P_K, P_KN, P_DK, P_DKN, P_ME, P_G, P_YS, P_ETA, P_C0, P_EXACT, P_SAT, P_IMAX,
 P_MINGAP, P_KR, P_MUR, P_KU, P_DU, P_XIX, P_XIY) = range(21)
N_PLANT = 21


def pack_plant(p: TwinParams) -> np.ndarray:
    """The plant's parameters as the float64 vector the kernels read."""
    r, a, c = p.rotor, p.amb, p.contact
    v = np.zeros(N_PLANT)
    v[P_M] = r.mass_kg
    v[P_C] = r.damping_ns_per_m
    v[P_K] = r.stiffness_n_per_m
    v[P_KN] = r.cubic_stiffness_n_per_m3
    v[P_DK] = r.stiffness_asymmetry_n_per_m
    v[P_DKN] = r.cubic_stiffness_asymmetry_n_per_m3
    v[P_ME] = r.mass_kg * r.eccentricity_m
    v[P_G] = r.gravity_m_s2
    v[P_YS] = sag_of(p)
    v[P_ETA] = pole_constant(p)
    v[P_C0] = a.air_gap_m
    v[P_EXACT] = 1.0 if a.force_model == "exact" else 0.0
    v[P_SAT] = 1.0 if a.saturate else 0.0
    v[P_IMAX] = a.max_current_a
    v[P_MINGAP] = a.min_gap_fraction * a.air_gap_m
    v[P_KR] = c.stiffness_n_per_m
    v[P_MUR] = c.friction
    v[P_KU] = ump_stiffness(p)  # MODEL.md §5.1; 0: no pull
    v[P_DU] = p.motor.air_gap_m
    v[P_XIX] = p.stator.offset_x_m  # MODEL.md §5.2
    v[P_XIY] = p.stator.offset_y_m
    return v


@njit
def shaft_force(x, y, phase, P):
    """Restoring force of the shaft (linear + cubic + rotating asymmetry) in N, minus m g.

    ``y`` is measured from the sagged centre; the spring sees y + y_s.  The static part
    k y_s + k_n y_s³ + m g vanishes by construction of y_s (rounding only).
    """
    ya = y + P[P_YS]
    r2 = x * x + ya * ya
    c2 = math.cos(2.0 * phase)
    s2 = math.sin(2.0 * phase)
    s = P[P_DK] + P[P_DKN] * r2
    lin = P[P_K] + P[P_KN] * r2
    fx = -lin * x - s * (x * c2 + ya * s2)
    fy = -lin * ya - s * (x * s2 - ya * c2) - P[P_M] * P[P_G]
    return fx, fy


@njit
def accel(x, y, vx, vy, i1, i2, i3, i4, phase, omega, omega_dot, P):
    """(ẍ, ÿ) in m/s² of the disk under all forces of MODEL.md §1."""
    fx, fy = shaft_force(x, y, phase, P)
    cph = math.cos(phase)
    sph = math.sin(phase)
    me = P[P_ME]
    fx += me * (omega * omega * cph + omega_dot * sph) - P[P_C] * vx
    fy += me * (omega * omega * sph - omega_dot * cph) - P[P_C] * vy
    mx, my = amb_force(x, y, i1, i2, i3, i4, P[P_ETA], P[P_C0], P[P_EXACT] > 0.5, P[P_SAT] > 0.5,
                       P[P_IMAX], P[P_MINGAP])
    rx, ry = rub_force(x - P[P_XIX], y - P[P_XIY], P[P_KR], P[P_MUR], P[P_C0])
    if P[P_KU] != 0.0:
        ux, uy = ump_force(x, y, P[P_KU], P[P_DU])
        fx += ux
        fy += uy
    m = P[P_M]
    return (fx + mx + rx) / m, (fy + my + ry) / m


def contact_force(state, P) -> tuple[float, float]:
    """Rub-impact force (N) at a state, for publishing (the stator offset ξ of MODEL.md §5.2 applied)."""
    return rub_force(float(state[0]) - P[P_XIX], float(state[1]) - P[P_XIY], P[P_KR], P[P_MUR], P[P_C0])


def stator_rho(x, y, P):
    """|(x, y) − ξ| / c0: > 1 in contact with the stator (arrays or scalars)."""
    return np.hypot(np.asarray(x) - P[P_XIX], np.asarray(y) - P[P_XIY]) / P[P_C0]
