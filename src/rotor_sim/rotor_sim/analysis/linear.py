"""Linearised bearing and closed loop about the bearing centre (MODEL.md §1.1, §2).

About the centre the bearing force is F = −k_s x − k_i i with the (negative) position
stiffness k_s = −4 η I0²/c0³ and current gain k_i = 4 η I0/c0²; the PD law i = k_p x + k_d ẋ
makes it a spring k_i k_p + k_s and a damper k_i k_d.  The shaft, linearised at the sag,
has k_x = k + k_n y_s² and k_y = k + 3 k_n y_s² (ω_x², ω_y² of MODEL.md §2); a motor's magnetic
pull (MODEL.md §5.1) takes its negative stiffness α_u k_u off both.

The LTI analysis uses the mean shaft stiffness: the 2Ω parametric terms of the asymmetry
are left out (they are small for λ1 ≪ 1; the time-domain tests cover them).  The sampled
loop is analysed exactly for the linear plant: zero-order hold over one control period and
a delay of ``delay`` periods (:func:`sampled_spectral_radius`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import expm

from rotor_sim.model.groups import effective_bias, effective_gains, natural_frequency, pole_constant, sag_of
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.ump_force import ump_stiffness


@dataclass(frozen=True)
class LinearBearing:
    """Linearised four-pole bearing (SI)."""

    k_s_n_per_m: float
    k_i_n_per_a: float
    k_bearing_n_per_m: float
    c_bearing_ns_per_m: float


def linear_bearing(p: TwinParams) -> LinearBearing:
    eta, c0 = pole_constant(p), p.amb.air_gap_m
    i0 = effective_bias(p)
    kp, kd = effective_gains(p)
    ks = -4.0 * eta * i0**2 / c0**3
    ki = 4.0 * eta * i0 / c0**2
    return LinearBearing(ks, ki, ki * kp + ks, ki * kd)


def shaft_stiffness_at_sag(p: TwinParams) -> tuple[float, float]:
    """(k_x, k_y) in N/m: the cubic spring linearised at the static sag, less the negative stiffness
    α_u k_u of a motor's magnetic pull (MODEL.md §5.1; 0 without field current)."""
    r = p.rotor
    ys = sag_of(p)
    ku = ump_stiffness(p)
    return (r.stiffness_n_per_m + r.cubic_stiffness_n_per_m3 * ys**2 - ku,
            r.stiffness_n_per_m + 3.0 * r.cubic_stiffness_n_per_m3 * ys**2 - ku)


def axis_matrices(p: TwinParams, axis: int):
    """Continuous (A, B) of one axis with the coils at bias: ẋ = A x + B i, state (q, q̇)."""
    m, c = p.rotor.mass_kg, p.rotor.damping_ns_per_m
    k_axis = shaft_stiffness_at_sag(p)[axis]
    lb = linear_bearing(p)
    A = np.array([[0.0, 1.0], [-(k_axis + lb.k_s_n_per_m) / m, -c / m]])
    B = np.array([[0.0], [-lb.k_i_n_per_a / m]])
    return A, B


def continuous_eigenvalues(p: TwinParams, axis: int = 0) -> np.ndarray:
    """Eigenvalues (1/s) of the continuous PD loop of one axis (0 = x, 1 = y)."""
    A, B = axis_matrices(p, axis)
    kp, kd = effective_gains(p)
    return np.linalg.eigvals(A + B @ np.array([[kp, kd]]))


def sampled_spectral_radius(p: TwinParams, axis: int = 0, delay: int | None = None) -> float:
    """Spectral radius of the sampled PD loop (ZOH, ``delay`` periods); < 1 is stable."""
    d = p.controller.delay_periods if delay is None else int(delay)
    A, B = axis_matrices(p, axis)
    T = p.control_period_s
    M = expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    Ad, Bd = M[:2, :2], M[:2, 2:]
    kp, kd = effective_gains(p)
    K = np.array([[kp, kd]])
    # state: plant (2), then the d commands in the delay line, oldest first
    n = 2 + d
    F = np.zeros((n, n))
    if d == 0:
        F[:2, :2] = Ad + Bd @ K
    else:
        F[:2, :2] = Ad
        F[:2, 2:3] = Bd
        for j in range(d - 1):
            F[2 + j, 3 + j] = 1.0
        F[n - 1, :2] = K[0]
    return float(max(abs(np.linalg.eigvals(F))))


def critical_kp(p: TwinParams) -> float:
    """k_p (A/m) below which the x axis (the weaker one) loses stiffness: p = 1 − ω_x²/Γ."""
    lb = linear_bearing(p)
    if lb.k_i_n_per_a == 0.0:
        return -math.inf
    kx = shaft_stiffness_at_sag(p)[0]
    return (-lb.k_s_n_per_m - kx) / lb.k_i_n_per_a


@dataclass(frozen=True)
class StabilityReport:
    stable: bool
    reasons: tuple[str, ...]
    kp_margin_a_per_m: float
    total_damping_ns_per_m: float
    continuous_max_real_1_per_s: float
    sampled_spectral_radius: float


def stability(p: TwinParams) -> StabilityReport:
    """Is the linearised loop stable, continuous and as sampled by the twin (with its delay)?"""
    lb = linear_bearing(p)
    reasons = []
    kp, kd = effective_gains(p)
    kx, _ = shaft_stiffness_at_sag(p)
    k_tot = kx + lb.k_bearing_n_per_m
    c_tot = p.rotor.damping_ns_per_m + lb.c_bearing_ns_per_m
    if k_tot <= 0:
        reasons.append(f"net stiffness k_x + k_i k_p + k_s = {k_tot:.4g} N/m <= 0: raise "
                       f"controller.kp_a_per_m above {critical_kp(p):.4g} A/m")
    if c_tot <= 0:
        reasons.append(f"net damping c + k_i k_d = {c_tot:.4g} N s/m <= 0: raise controller.kd_as_per_m")
    re = max(max(continuous_eigenvalues(p, a).real) for a in (0, 1))
    rad = max(sampled_spectral_radius(p, a) for a in (0, 1))
    if rad >= 1.0:
        reasons.append(f"sampled loop at {p.controller.rate_hz:g} Hz with {p.controller.delay_periods} "
                       f"period(s) delay is unstable (spectral radius {rad:.4f} >= 1)")
    return StabilityReport(not reasons, tuple(reasons), kp - critical_kp(p), c_tot, re, rad)


def frequencies(p: TwinParams) -> dict[str, float]:
    """Natural frequencies (rad/s) open loop, bias only and closed loop, and ζ of the closed loop."""
    m = p.rotor.mass_kg
    kx, ky = shaft_stiffness_at_sag(p)
    lb = linear_bearing(p)
    ks = -4.0 * pole_constant(p) * p.amb.bias_current_a**2 / p.amb.air_gap_m**3

    def w(k):
        return math.sqrt(k / m) if k > 0 else float("nan")

    c_tot = p.rotor.damping_ns_per_m + lb.c_bearing_ns_per_m
    k_cl = kx + lb.k_bearing_n_per_m
    return {
        "omega_s_rad_s": natural_frequency(p),
        "open_loop_x_rad_s": w(kx),
        "open_loop_y_rad_s": w(ky),
        "bias_only_x_rad_s": w(kx + ks),
        "bias_only_y_rad_s": w(ky + ks),
        "closed_loop_x_rad_s": w(k_cl),
        "closed_loop_y_rad_s": w(ky + lb.k_bearing_n_per_m),
        "closed_loop_damping_ratio_x": c_tot / (2.0 * math.sqrt(m * k_cl)) if k_cl > 0 else float("nan"),
    }


def unbalance_response(p: TwinParams, omega: float) -> tuple[float, float]:
    """Steady forced whirl of the linear loop (no asymmetry, sag or rub): amplitude (m) and
    phase lag (rad) of x behind the unbalance force m e Ω² cos Ωt."""
    m, e = p.rotor.mass_kg, p.rotor.eccentricity_m
    lb = linear_bearing(p)
    k_tot = p.rotor.stiffness_n_per_m - ump_stiffness(p) + lb.k_bearing_n_per_m
    c_tot = p.rotor.damping_ns_per_m + lb.c_bearing_ns_per_m
    h = 1.0 / complex(k_tot - m * omega**2, c_tot * omega)
    return abs(h) * m * e * omega**2, -math.atan2(h.imag, h.real)


def report(p: TwinParams) -> dict:
    return {"bearing": asdict(linear_bearing(p)), "frequencies": frequencies(p),
            "stability": asdict(stability(p))}
