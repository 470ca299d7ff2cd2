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

A passive absorber (``absorber.kind`` tmd or nes, MODEL.md §5.3) adds its states to each axis:
the shaft is linearised at the sag of m + m_a (:func:`loaded_shaft_stiffness`), a TMD adds
(q_a, q̇_a) coupled by k_a and c_a, and :func:`frequencies` reports the two modes that replace
the disk's one.  A NES has no linear spring (k_a = 0, k_a3 |d|² vanishes to first order at d = 0):
linearised it is a mass coupled to the disk by its damper only, so its position enters nothing and
only its velocity q̇_a is kept (the neutral mode of its position on the disk is left out).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import expm

from rotor_sim.model.groups import effective_bias, effective_gains, natural_frequency, pole_constant, sag_of
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import carried_mass, loaded_sag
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


def loaded_shaft_stiffness(p: TwinParams) -> tuple[float, float]:
    """:func:`shaft_stiffness_at_sag` at the static sag of m + m_a: the disk carries an absorber's weight
    (MODEL.md §5.3).  Without an absorber exactly :func:`shaft_stiffness_at_sag`."""
    if carried_mass(p) == 0.0:
        return shaft_stiffness_at_sag(p)
    r = p.rotor
    ys, ku = loaded_sag(p), ump_stiffness(p)
    return (r.stiffness_n_per_m + r.cubic_stiffness_n_per_m3 * ys**2 - ku,
            r.stiffness_n_per_m + 3.0 * r.cubic_stiffness_n_per_m3 * ys**2 - ku)


def absorber_states(p: TwinParams) -> int:
    """States an absorber adds to each axis of the linear model: 0 (none), 2 (tmd: q_a, q̇_a), 1 (nes: q̇_a;
    with no linear spring its position enters nothing)."""
    return {"none": 0, "tmd": 2, "nes": 1}[p.absorber.kind]


def absorber_coupling(p: TwinParams) -> np.ndarray:
    """The absorber's part of the continuous state matrix of both axes, on (x, y, ẋ, ẏ) then the absorber's
    (x_a, y_a, ẋ_a, ẏ_a) (tmd) or (ẋ_a, ẏ_a) (nes): the coupling force F = c_a (v_a − v) + k_a (q_a − q) over
    m on the disk's accelerations, −F / m_a on the absorber's, and q̇_a = v_a.  Zeros (4, 4) without one."""
    na = 2 * absorber_states(p)
    n = 4 + na
    A = np.zeros((n, n))
    if na == 0:
        return A
    a, I2, Fm = p.absorber, np.eye(2), np.zeros((2, n))
    Fm[:, 2:4], Fm[:, n - 2:] = -a.damping_ns_per_m * I2, a.damping_ns_per_m * I2
    if na == 4:
        Fm[:, 0:2], Fm[:, 4:6] = -a.stiffness_n_per_m * I2, a.stiffness_n_per_m * I2
        A[4:6, 6:8] = I2
    A[2:4] = Fm / p.rotor.mass_kg
    A[n - 2:] = -Fm / a.mass_kg
    return A


def axis_matrices(p: TwinParams, axis: int):
    """Continuous (A, B) of one axis with the coils at bias: ẋ = A x + B i, state (q, q̇), and with an
    absorber (q, q̇, q_a, q̇_a) (tmd) or (q, q̇, q̇_a) (nes, see :func:`absorber_states`)."""
    m, c = p.rotor.mass_kg, p.rotor.damping_ns_per_m
    k_axis = loaded_shaft_stiffness(p)[axis]
    lb = linear_bearing(p)
    A = np.array([[0.0, 1.0], [-(k_axis + lb.k_s_n_per_m) / m, -c / m]])
    B = np.array([[0.0], [-lb.k_i_n_per_a / m]])
    na = absorber_states(p)
    if na == 0:
        return A, B
    a = p.absorber
    ma, ca, ka = a.mass_kg, a.damping_ns_per_m, (a.stiffness_n_per_m if na == 2 else 0.0)
    Aa = np.zeros((2 + na, 2 + na))
    Aa[:2, :2] = A
    Aa[1, :2] -= (ka / m, ca / m)
    Aa[1, -1] = ca / m  # the coupling force on the disk: k_a (q_a − q) + c_a (q̇_a − q̇)
    Aa[-1, :2] = ka / ma, ca / ma
    Aa[-1, -1] = -ca / ma
    if na == 2:
        Aa[1, 2] = ka / m
        Aa[2, 3] = 1.0
        Aa[3, 2] = -ka / ma
    return Aa, np.vstack([B, np.zeros((na, 1))])


def _feedback(p: TwinParams, n: int) -> np.ndarray:
    """The PD law as a row on an axis state of ``n`` (the law reads the disk's q, q̇ only)."""
    K = np.zeros((1, n))
    K[0, :2] = effective_gains(p)
    return K


def continuous_eigenvalues(p: TwinParams, axis: int = 0) -> np.ndarray:
    """Eigenvalues (1/s) of the continuous PD loop of one axis (0 = x, 1 = y), with an absorber's modes."""
    A, B = axis_matrices(p, axis)
    return np.linalg.eigvals(A + B @ _feedback(p, A.shape[0]))


def sampled_spectral_radius(p: TwinParams, axis: int = 0, delay: int | None = None) -> float:
    """Spectral radius of the sampled PD loop (ZOH, ``delay`` periods); < 1 is stable."""
    d = p.controller.delay_periods if delay is None else int(delay)
    A, B = axis_matrices(p, axis)
    na = A.shape[0]  # 2, or 2 + the absorber's states
    T = p.control_period_s
    M = expm(np.block([[A, B], [np.zeros((1, na + 1))]]) * T)
    Ad, Bd = M[:na, :na], M[:na, na:]
    K = _feedback(p, na)
    # state: plant (na), then the d commands in the delay line, oldest first
    n = na + d
    F = np.zeros((n, n))
    if d == 0:
        F[:na, :na] = Ad + Bd @ K
    else:
        F[:na, :na] = Ad
        F[:na, na:na + 1] = Bd
        for j in range(d - 1):
            F[na + j, na + 1 + j] = 1.0
        F[n - 1, :na] = K[0]
    return float(max(abs(np.linalg.eigvals(F))))


def critical_kp(p: TwinParams) -> float:
    """k_p (A/m) below which the x axis (the weaker one) loses stiffness: p = 1 − ω_x²/Γ."""
    lb = linear_bearing(p)
    if lb.k_i_n_per_a == 0.0:
        return -math.inf
    kx = loaded_shaft_stiffness(p)[0]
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
    """Is the linearised loop stable, continuous and as sampled by the twin (with its delay)?  With an
    absorber its states are in both loops (:func:`axis_matrices`); the net stiffness and damping to ground
    are the disk's (the absorber adds none)."""
    lb = linear_bearing(p)
    reasons = []
    kp, kd = effective_gains(p)
    kx, _ = loaded_shaft_stiffness(p)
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
    """Natural frequencies (rad/s) open loop, bias only and closed loop, and ζ of the closed loop.

    With an absorber these are the disk's (the primary: the disk alone at the loaded sag, what the
    absorber is tuned to), and :func:`absorber_modes` adds the modes of the axis with the absorber."""
    m = p.rotor.mass_kg
    kx, ky = loaded_shaft_stiffness(p)
    lb = linear_bearing(p)
    ks = -4.0 * pole_constant(p) * p.amb.bias_current_a**2 / p.amb.air_gap_m**3

    def w(k):
        return math.sqrt(k / m) if k > 0 else float("nan")

    c_tot = p.rotor.damping_ns_per_m + lb.c_bearing_ns_per_m
    k_cl = kx + lb.k_bearing_n_per_m
    out = {
        "omega_s_rad_s": natural_frequency(p),
        "open_loop_x_rad_s": w(kx),
        "open_loop_y_rad_s": w(ky),
        "bias_only_x_rad_s": w(kx + ks),
        "bias_only_y_rad_s": w(ky + ks),
        "closed_loop_x_rad_s": w(k_cl),
        "closed_loop_y_rad_s": w(ky + lb.k_bearing_n_per_m),
        "closed_loop_damping_ratio_x": c_tot / (2.0 * math.sqrt(m * k_cl)) if k_cl > 0 else float("nan"),
    }
    if carried_mass(p) > 0.0:
        out.update(absorber_modes(p))
    return out


def absorber_modes(p: TwinParams) -> dict[str, float]:
    """The closed-loop axes with the absorber (continuous PD law): per axis the undamped natural frequencies
    (rad/s) of M⁻¹K with the bearing's k_b in K (``absorber_mode_low_*``, ``absorber_mode_high_*``), the
    damping ratios of the two modes of A + B K, and ``absorber_tuning_rad_s`` √(k_a/m_a).

    A TMD splits the disk's mode in two (an overdamped pair: ζ nan).  A NES has no linear spring: its low
    mode is at 0 (its position on the disk is neutral), its high mode is the disk's at √((k + k_b)/m), and
    the low mode's damped form is a real relaxation of the sink's velocity relative to the disk (ζ = 1).
    Empty without an absorber."""
    if carried_mass(p) == 0.0:
        return {}
    a, m = p.absorber, p.rotor.mass_kg
    tmd = a.kind == "tmd"
    ka = a.stiffness_n_per_m if tmd else 0.0
    lb = linear_bearing(p)
    out = {"absorber_tuning_rad_s": math.sqrt(ka / a.mass_kg)}
    for axis, name in enumerate("xy"):
        k = loaded_shaft_stiffness(p)[axis] + lb.k_bearing_n_per_m
        if tmd:
            w2 = np.sort(np.linalg.eigvals(np.array([[(k + ka) / m, -ka / m], [-ka / a.mass_kg, ka / a.mass_kg]])).real)
        else:
            w2 = np.array([0.0, k / m])
        lo, hi = (math.sqrt(v) if v >= 0 else float("nan") for v in w2)
        osc = sorted((z for z in continuous_eigenvalues(p, axis) if z.imag > 0), key=abs)
        zeta = [float(-z.real / abs(z)) for z in osc] + [float("nan")] * 2
        z_lo, z_hi = (zeta[0], zeta[1]) if tmd else (1.0, zeta[0])
        out.update({f"absorber_mode_low_{name}_rad_s": lo, f"absorber_mode_high_{name}_rad_s": hi,
                    f"absorber_mode_low_damping_ratio_{name}": z_lo, f"absorber_mode_high_damping_ratio_{name}": z_hi})
    return out


def unbalance_response(p: TwinParams, omega: float) -> tuple[float, float]:
    """Steady forced whirl of the linear loop (no asymmetry, sag or rub): amplitude (m) and
    phase lag (rad) of x behind the unbalance force m e Ω² cos Ωt.  With a passive absorber, the disk's
    receptance of the 4-DOF model (:func:`rotor_sim.analysis.absorber_linear.frf`, the shaft linearised
    at the sag of the disk and the absorber)."""
    m, e = p.rotor.mass_kg, p.rotor.eccentricity_m
    if p.absorber.kind != "none":
        from rotor_sim.analysis.absorber_linear import frf  # it builds on this module

        h = complex(frf(p, omega, 0))
        return abs(h) * m * e * omega**2, -math.atan2(h.imag, h.real)
    lb = linear_bearing(p)
    k_tot = p.rotor.stiffness_n_per_m - ump_stiffness(p) + lb.k_bearing_n_per_m
    c_tot = p.rotor.damping_ns_per_m + lb.c_bearing_ns_per_m
    h = 1.0 / complex(k_tot - m * omega**2, c_tot * omega)
    return abs(h) * m * e * omega**2, -math.atan2(h.imag, h.real)


def report(p: TwinParams) -> dict:
    """The bearing, :func:`frequencies` (with an absorber's modes) and :func:`stability`."""
    return {"bearing": asdict(linear_bearing(p)), "frequencies": frequencies(p),
            "stability": asdict(stability(p))}
