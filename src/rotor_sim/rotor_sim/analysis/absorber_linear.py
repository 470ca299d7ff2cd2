"""The rotor with a passive absorber, linearised (MODEL.md §5.3): per axis two degrees of freedom,
disk q and absorber q_a, under the continuous PD law:

    m q̈ + (c + c_b) q̇ + (k_q + k_b) q + c_a (q̇ − q̇_a) + k_a (q − q_a) = F
    m_a q̈_a + c_a (q̇_a − q̇) + k_a (q_a − q) = 0

k_q is the shaft linearised at the static sag of m + m_a (the disk carries the absorber's weight,
:func:`rotor_sim.physics.absorber_force.loaded_sag`) less a motor's magnetic pull; k_b, c_b the
linearised bearing (:func:`rotor_sim.analysis.linear.linear_bearing`).  With x and y this is the 4-DOF
linear system of the rotor with a TMD.  A NES has no linear spring (k_a = 0): linearised it is a mass
coupled by its damper only.  As in :mod:`.linear` the mean shaft stiffness is used (no 2Ω parametric
terms of the asymmetry).
"""

from __future__ import annotations

import numpy as np

from rotor_sim.analysis.linear import linear_bearing, shaft_stiffness_at_sag
from rotor_sim.model.groups import sag_of
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import carried_mass, loaded_sag


def primary_stiffness(p: TwinParams, axis: int = 0) -> float:
    """k_q + k_b in N/m: the disk's linear stiffness of one axis (0 = x, 1 = y) with the absorber's weight on it."""
    k_axis = shaft_stiffness_at_sag(p)[axis]
    ys, ys_a = sag_of(p), loaded_sag(p)
    k_axis += (1.0 if axis == 0 else 3.0) * p.rotor.cubic_stiffness_n_per_m3 * (ys_a**2 - ys**2)
    return k_axis + linear_bearing(p).k_bearing_n_per_m


def primary_damping(p: TwinParams) -> float:
    """c + c_b in N s/m: the disk's damping to ground under the PD law."""
    return p.rotor.damping_ns_per_m + linear_bearing(p).c_bearing_ns_per_m


def axis_mck(p: TwinParams, axis: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices (M, C, K) of one axis, coordinates (q, q_a).

    Without an absorber (``absorber.kind`` none) the 1×1 matrices of the disk alone.
    """
    m = p.rotor.mass_kg
    k, c = primary_stiffness(p, axis), primary_damping(p)
    if carried_mass(p) == 0.0:
        return np.array([[m]]), np.array([[c]]), np.array([[k]])
    a = p.absorber
    ma, ca, ka = a.mass_kg, a.damping_ns_per_m, a.stiffness_n_per_m
    M = np.diag([m, ma])
    C = np.array([[c + ca, -ca], [-ca, ca]])
    K = np.array([[k + ka, -ka], [-ka, ka]])
    return M, C, K


def state_matrix(p: TwinParams, axis: int = 0) -> np.ndarray:
    """First-order form ż = A z of one axis, z = (q, q_a, q̇, q̇_a) (or (q, q̇) without an absorber)."""
    M, C, K = axis_mck(p, axis)
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])


def eigenvalues(p: TwinParams, axis: int = 0) -> np.ndarray:
    """Eigenvalues (1/s) of one axis, sorted by |imaginary part| then real part."""
    lam = np.linalg.eigvals(state_matrix(p, axis))
    return lam[np.lexsort((lam.real, np.abs(lam.imag)))]


def natural_frequencies(p: TwinParams, axis: int = 0) -> np.ndarray:
    """Undamped natural frequencies (rad/s, ascending) of one axis: with a TMD the two modes that replace the
    disk's one (√ of the eigenvalues of M⁻¹K; a non-positive one is returned as nan)."""
    M, C, K = axis_mck(p, axis)
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    return np.where(w2 > 0, np.sqrt(np.abs(w2)), np.nan)


def frf(p: TwinParams, omega, axis: int = 0) -> np.ndarray:
    """Receptance X/F (m/N, complex) of the disk for a harmonic force F e^{iωt} on the disk, at ω (rad/s,
    scalar or array): X = [K − ω² M + iω C]⁻¹₀₀ F."""
    M, C, K = axis_mck(p, axis)
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    out = np.empty(w.shape, dtype=np.complex128)
    e0 = np.zeros(M.shape[0])
    e0[0] = 1.0
    for j, wj in enumerate(w):
        out[j] = np.linalg.solve(K - wj * wj * M + 1j * wj * C, e0)[0]
    return out if np.ndim(omega) else out[0]


def absorber_frf(p: TwinParams, omega, axis: int = 0) -> np.ndarray:
    """Receptance X_a/F (m/N, complex) of the absorber for the same force on the disk."""
    M, C, K = axis_mck(p, axis)
    if M.shape[0] == 1:
        raise ValueError("absorber_frf: absorber.kind is none (no absorber)")
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    out = np.array([np.linalg.solve(K - wj * wj * M + 1j * wj * C, np.array([1.0, 0.0]))[1] for wj in w])
    return out if np.ndim(omega) else out[0]


def dissipation_shares(p: TwinParams, z0, axis: int = 0) -> tuple[float, float]:
    """Energy (J) the linear model of one axis dissipates over a free decay from z0 = (q, q_a, q̇, q̇_a): in the
    absorber's damper, ∫ c_a (q̇ − q̇_a)² dt, and in the disk's damping to ground, ∫ (c + c_b) q̇² dt.

    Exact for the linear system: ∫ z zᵀ dt = W solves A W + W Aᵀ = −z0 z0ᵀ (A must be stable; a NES's free
    position q_a, on no spring, is left out).
    """
    from scipy.linalg import solve_continuous_lyapunov

    A = state_matrix(p, axis)
    if A.shape[0] != 4:
        raise ValueError("dissipation_shares: absorber.kind is none (no absorber)")
    z0 = np.asarray(z0, dtype=np.float64).reshape(4)
    keep = [0, 1, 2, 3] if p.absorber.stiffness_n_per_m > 0 else [0, 2, 3]  # k_a = 0: q_a enters nothing
    A, z0 = A[np.ix_(keep, keep)], z0[keep]
    W = solve_continuous_lyapunov(A, -np.outer(z0, z0))
    rel = np.zeros(len(keep))
    rel[-2:] = 1.0, -1.0
    c_a = p.absorber.damping_ns_per_m
    return float(c_a * rel @ W @ rel), float(primary_damping(p) * W[-2, -2])
