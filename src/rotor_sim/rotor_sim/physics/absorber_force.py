"""Passive absorbers riding on the disk (MODEL.md §5.3): a tuned mass damper (TMD) or a nonlinear
energy sink (NES) of mass m_a at (x_a, y_a) in the fixed frame, coupled to the disk at (x, y) by a
damper c_a and a spring, linear (TMD, k_a) or purely cubic (NES, k_a3):

    m_a ẍ_a + c_a (ẋ_a − ẋ) + k_a (x_a − x) + k_a3 [(x_a − x)² + (y_a − y)²] (x_a − x) = 0   (and y)

and the disk's equation gains the equal and opposite force.  (x_a, y_a) is measured from the
absorber's static rest, which coincides with the disk's (see :func:`loaded_gravity`).

:func:`den_hartog` is the classic optimum tuning of a TMD on an undamped primary.  Pure module:
no ROS, no state.
"""

from __future__ import annotations

import math

import numpy as np

from rotor_sim.jit import njit
from rotor_sim.model.groups import static_sag

# indices into the packed absorber vector
A_ON, A_M, A_C, A_K, A_K3 = range(5)
N_ABSORBER = 5


@njit
def absorber_force(x, y, vx, vy, xa, ya, vxa, vya, c_a, k_a, k_a3):
    """Coupling force (F_x, F_y) in N that the absorber exerts on the disk; the absorber feels (−F_x, −F_y).

    F = c_a (v_a − v) + [k_a + k_a3 |d|²] d with d = (x_a − x, y_a − y): the spring and damper pull
    the disk towards the absorber.
    """
    dx = xa - x
    dy = ya - y
    s = k_a + k_a3 * (dx * dx + dy * dy)
    return c_a * (vxa - vx) + s * dx, c_a * (vya - vy) + s * dy


def absorber_vector(p) -> np.ndarray:
    """``[on, m_a, c_a, k_a, k_a3]`` (SI) for the kernels; ``on`` is 0 for ``absorber.kind`` none, and then
    every coupling constant is 0 whatever the other fields hold."""
    a = p.absorber
    v = np.zeros(N_ABSORBER)
    if a.kind == "none":
        v[A_M] = 1.0  # a placeholder mass: nothing acts on it
        return v
    v[A_ON] = 1.0
    v[A_M] = a.mass_kg
    v[A_C] = a.damping_ns_per_m
    v[A_K] = a.stiffness_n_per_m
    v[A_K3] = a.cubic_stiffness_n_per_m3
    return v


def carried_mass(p) -> float:
    """m_a in kg if an absorber is fitted (``absorber.kind`` tmd or nes), else 0."""
    return 0.0 if p.absorber.kind == "none" else p.absorber.mass_kg


def loaded_gravity(p) -> float:
    """The gravity (m/s²) that, acting on the disk's mass m alone, gives the weight (m + m_a) g the shaft carries.

    Assumption (MODEL.md §5.3): the absorber's weight m_a g is carried by the disk, so the shaft's static
    sag is that of m + m_a, and the absorber hangs at its static rest relative to the disk; its coupling
    spring is measured from there.  For the TMD this is exact (the linear spring's static deflection
    −m_a g/k_a is an offset that drops out of the dynamics); for the NES it assumes the cubic spring is
    centred at the absorber's static rest (a gravity-compensated sink).
    """
    r = p.rotor
    return r.gravity_m_s2 * (r.mass_kg + carried_mass(p)) / r.mass_kg


def loaded_sag(p) -> float:
    """Static sag y_s (m, < 0) of the shaft under the disk and the absorber it carries (eq. (2) with m + m_a)."""
    r = p.rotor
    return static_sag(r.mass_kg + carried_mass(p), r.stiffness_n_per_m, r.cubic_stiffness_n_per_m3, r.gravity_m_s2)


def den_hartog(mass_ratio: float, primary_stiffness: float, primary_mass: float) -> tuple[float, float]:
    """Den Hartog's optimum TMD on an undamped primary (k, m): ``(k_a, c_a)`` in N/m and N s/m.

    With μ_a = m_a/m: frequency ratio f = ω_a/ω_p = 1/(1 + μ_a), damping ratio
    ζ_a = √(3 μ_a / (8 (1 + μ_a)³)) with c_a = 2 ζ_a m_a ω_a; the peak of the primary's response is then
    flattened to √(1 + 2/μ_a) times its static response (:func:`den_hartog_peak`).
    """
    if not (mass_ratio > 0 and primary_stiffness > 0 and primary_mass > 0):
        raise ValueError("den_hartog: mass_ratio, primary_stiffness and primary_mass must be > 0, got "
                         f"{mass_ratio!r}, {primary_stiffness!r}, {primary_mass!r}")
    mu = float(mass_ratio)
    m_a = mu * primary_mass
    w_a = math.sqrt(primary_stiffness / primary_mass) / (1.0 + mu)
    zeta = math.sqrt(3.0 * mu / (8.0 * (1.0 + mu) ** 3))
    return m_a * w_a * w_a, 2.0 * zeta * m_a * w_a


def den_hartog_peak(mass_ratio: float) -> float:
    """√(1 + 2/μ_a): the height of the two fixed points P, Q of the tuned primary, over its static response."""
    return math.sqrt(1.0 + 2.0 / mass_ratio)


def den_hartog_fixed_points(mass_ratio: float) -> tuple[float, float]:
    """Frequency ratios ω/ω_p of the fixed points P, Q (response independent of c_a) at f = 1/(1 + μ_a):
    g² = (1 ∓ √(μ_a/(2 + μ_a))) / (1 + μ_a)."""
    mu = float(mass_ratio)
    r = math.sqrt(mu / (2.0 + mu))
    return math.sqrt((1.0 - r) / (1.0 + mu)), math.sqrt((1.0 + r) / (1.0 + mu))
