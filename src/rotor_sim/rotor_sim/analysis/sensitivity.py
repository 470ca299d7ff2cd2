"""The sensitivity of the twin's sampled loop at standstill, in closed form (docs/COMMISSIONING.md).

What a commissioning engineer measures by injecting a current e_k into the control current of one
axis (after the delay line, before the amplifier; :mod:`.excitation`), here computed exactly for
the linearised loop:

* plant: eq. (1) at standstill (Ω = 0: no unbalance), linearised at its static equilibrium under
  the proportional part of the law.  That equilibrium is not the bearing centre: at the shaft's
  angle at rest φ0 the asymmetric shaft leaves the sag's force −(Δk y_s + Δk_n y_s³)(sin 2φ0, −cos 2φ0)
  of eq. (15), so the rotor sits at q_e ≠ 0 (found by Newton on the kernel's own forces).  There the
  shaft stiffness is the 2×2 Jacobian of the kernel's shaft force (mean, cubic and asymmetric parts
  at (x_e, y_e + y_s) and φ0: x–y coupled unless sin 2φ0 = 0), and the bearing of each axis has its
  own k_s = −∂F/∂q and k_i = −∂F/∂i at (q_e, i_e = k_p q_e) (the force law in use, Maclaurin or
  exact, with the clamp); at q = 0 these are eq. (11) (:func:`rotor_sim.analysis.linear.linear_bearing`);
* zero-order hold over T: (A_d, B_d) = exp([[A, B], [0, 0]] T), exact;
* controller: the command c_k = k_p q_k + k_d v_k from sample k, with v_k the measured (state)
  velocity, what the controller reads by default (velocity_source: measured), or the filtered
  derivative of eq. (21) with ``derivative_cutoff_hz``; a delay line of D = ``delay_periods``;
* injection: the held current u_k = c_{k−D} + e_k b_a on axis a;
* an absorber (MODEL.md §5.3): its states join the plant's (:func:`plant_matrices`), the rotor rests
  on the shaft loaded with m + m_a, the absorber at rest on it.

With w the loop state (plant, delay line, filter): w_{k+1} = F w_k + G e_k, u_k = H w_k + e_k b_a, so
the 2×2 sensitivity matrix is I + H (zI − F)^{-1} G and the sensitivity of axis a is its (a, a)
element: the transfer from the current injected on a to the total control current of a with the
other axis closed.  G_o = 1/S − 1; the compliance is x_a over the injected force −k_i,a e_k.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq, minimize_scalar

from rotor_sim.analysis.linear import absorber_coupling, absorber_states
from rotor_sim.model.groups import effective_bias, effective_gains, pole_constant
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import loaded_sag
from rotor_sim.physics.absorber_integrator import loaded_plant
from rotor_sim.physics.amb_force import amb_force
from rotor_sim.physics.plant import P_DU, P_KU, shaft_force
from rotor_sim.physics.ump_force import ump_force, ump_stiffness

#: ISO 14839-3 zone limits of the peak sensitivity (linear): A/B, B/C, C/D (9.5, 12, 14 dB)
ISO_ZONE_LIMITS = (3.0, 4.0, 5.0)


def db(x):
    """20 log10 |x|."""
    return 20.0 * np.log10(np.abs(x))


# -- the operating point ------------------------------------------------------------------------
@dataclass(frozen=True)
class Equilibrium:
    """Static equilibrium at standstill and the loop's linearisation there (SI, per axis x, y)."""

    q_m: np.ndarray  # (2,) x_e, y_e from the bearing centre
    control_current_a: np.ndarray  # (2,) i_e = k_p q_e
    shaft_stiffness_n_per_m: np.ndarray  # (2, 2) −∂F_shaft/∂q
    k_s_n_per_m: np.ndarray  # (2,) −∂F_m/∂q (negative: the bearing's negative stiffness)
    k_i_n_per_a: np.ndarray  # (2,) −∂F_m/∂i
    phase_rad: float


def _ump_jacobian(p: TwinParams, q) -> np.ndarray:
    """∂F_u/∂(x, y) of a motor's pull (physics.ump_force) at q: k(1 + 5r²/4δ²) I + (5k/2δ²) q qᵀ."""
    k, d = ump_stiffness(p), p.motor.air_gap_m
    q = np.asarray(q, float)
    return k * (1.0 + 1.25 * (q @ q) / d**2) * np.eye(2) + 2.5 * k / d**2 * np.outer(q, q)


def _shaft_jacobian(p: TwinParams, q, phase) -> np.ndarray:
    """∂F/∂(x, y) of the kernel's shaft force (plant.shaft_force) at q, shaft phase φ, and of a
    motor's pull (MODEL.md §5.1)."""
    return _spring_jacobian(p, q, phase) + _ump_jacobian(p, q)


def _spring_jacobian(p: TwinParams, q, phase) -> np.ndarray:
    """∂F_shaft/∂(x, y) of the kernel's shaft force (plant.shaft_force) at q, shaft phase φ."""
    r = p.rotor
    k, kn, dk, dkn = (r.stiffness_n_per_m, r.cubic_stiffness_n_per_m3, r.stiffness_asymmetry_n_per_m,
                      r.cubic_stiffness_asymmetry_n_per_m3)
    x, Y = q[0], q[1] + loaded_sag(p)  # the sag of m + m_a with an absorber (MODEL.md §5.3)
    r2, c2, s2 = x * x + Y * Y, math.cos(2 * phase), math.sin(2 * phase)
    lin, s = k + kn * r2, dk + dkn * r2
    ax, ay = x * c2 + Y * s2, x * s2 - Y * c2  # the asymmetric brackets of eq. (1)
    return np.array([[-lin - 2 * kn * x * x - s * c2 - 2 * dkn * x * ax, -2 * kn * x * Y - s * s2 - 2 * dkn * Y * ax],
                     [-2 * kn * x * Y - s * s2 - 2 * dkn * x * ay, -lin - 2 * kn * Y * Y + s * c2 - 2 * dkn * Y * ay]])


def _bearing_derivatives(p: TwinParams, q, i) -> tuple[np.ndarray, np.ndarray]:
    """(∂F/∂q, ∂F/∂i) of each axis at displacement q and control current i (arrays of 2), for the
    pole currents I0 ∓ i through the clamp and the force law of amb_force."""
    a = p.amb
    eta, c0, i0 = pole_constant(p), a.air_gap_m, effective_bias(p)
    P, N = i0 - i, i0 + i
    dP, dN = -np.ones(2), np.ones(2)
    if a.saturate:
        dP, dN = dP * ((P > 0) & (P < a.max_current_a)), dN * ((N > 0) & (N < a.max_current_a))
        P, N = np.clip(P, 0.0, a.max_current_a), np.clip(N, 0.0, a.max_current_a)
    if a.force_model == "exact":
        g = a.min_gap_fraction * c0
        gp, gn = np.maximum(c0 - q, g), np.maximum(c0 + q, g)
        dq = eta * (2 * P**2 / gp**3 * (c0 - q > g) + 2 * N**2 / gn**3 * (c0 + q > g))
        fP, fN = 2 * eta * P / gp**2, -2 * eta * N / gn**2
    else:
        u, b, e = q / c0, 0.5 * (P + N), eta / c0**2
        dq = e / c0 * (6 * u * (P**2 - N**2) + 2 * (P**2 + N**2) + 24 * u**2 * b**2)
        fP = e * (2 * P * (1 + 3 * u**2) + 4 * u * P + 8 * u**3 * b)
        fN = e * (-2 * N * (1 + 3 * u**2) + 4 * u * N + 8 * u**3 * b)
    return dq, fP * dP + fN * dN


def _bearing_force(p: TwinParams, q, i):
    a = p.amb
    i0 = effective_bias(p)
    return amb_force(q[0], q[1], i0 - i[0], i0 - i[1], i0 + i[0], i0 + i[1], pole_constant(p), a.air_gap_m,
                     a.force_model == "exact", a.saturate, a.max_current_a, a.min_gap_fraction * a.air_gap_m)


def standstill_equilibrium(p: TwinParams, phase_rad: float = 0.0) -> Equilibrium:
    """The rotor at rest with the shaft at angle ``phase_rad``: Newton on the kernel's forces (with an
    absorber those of the plant carrying its weight; the absorber rests on the disk, d = 0)."""
    P = loaded_plant(p)
    kp, _ = effective_gains(p)
    q = np.zeros(2)

    def force(q):
        return (np.array(shaft_force(q[0], q[1], phase_rad, P)) + np.array(_bearing_force(p, q, kp * q))
                + np.array(ump_force(q[0], q[1], P[P_KU], P[P_DU])))

    for _ in range(60):
        dq_m, di_m = _bearing_derivatives(p, q, kp * q)
        J = _shaft_jacobian(p, q, phase_rad) + np.diag(dq_m + kp * di_m)
        step = np.linalg.solve(J, -force(q))
        q = q + step
        if np.abs(step).max() <= 1e-14 * p.amb.air_gap_m:
            break
    else:
        raise ValueError("standstill equilibrium: Newton did not converge (no static equilibrium in the gap?)")
    dq_m, di_m = _bearing_derivatives(p, q, kp * q)
    return Equilibrium(q, kp * q, -_shaft_jacobian(p, q, phase_rad), -dq_m, -di_m, float(phase_rad))


# -- the sampled loop -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SampledLoop:
    """w_{k+1} = F w_k + G e_k, u_k = H w_k + e_k, q_k = C w_k (e, u: the two control currents)."""

    F: np.ndarray
    G: np.ndarray  # (n, 2)
    H: np.ndarray  # (2, n)
    C: np.ndarray  # (2, n)
    period_s: float
    delay: int
    equilibrium: Equilibrium
    derivative_cutoff_hz: float | None = None
    Ad: np.ndarray = field(default=None, repr=False)
    Bd: np.ndarray = field(default=None, repr=False)

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(np.linalg.eigvals(self.F)).max())


def plant_matrices(p: TwinParams, eq: Equilibrium) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) at the equilibrium: state (x, y, ẋ, ẏ), then an absorber's (x_a, y_a, ẋ_a, ẏ_a) (tmd)
    or (ẋ_a, ẏ_a) (nes: a mass on its damper, no linear spring at d = 0); input the control currents (A)."""
    m, c = p.rotor.mass_kg, p.rotor.damping_ns_per_m
    n = 4 + 2 * absorber_states(p)
    A = np.zeros((n, n))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = -(eq.shaft_stiffness_n_per_m + np.diag(eq.k_s_n_per_m)) / m
    A[2:4, 2:4] = -c / m * np.eye(2)
    B = np.zeros((n, 2))
    B[2:4] = -np.diag(eq.k_i_n_per_a) / m
    return (A + absorber_coupling(p) if n > 4 else A), B


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation over T s."""
    n, m = B.shape
    M = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * T)
    return M[:n, :n], M[:n, n:]


def sampled_loop(p: TwinParams, phase_rad: float = 0.0, derivative_cutoff_hz: float | None = None,
                 delay: int | None = None) -> SampledLoop:
    """The twin's sampled loop at standstill, linearised at :func:`standstill_equilibrium`."""
    eq = standstill_equilibrium(p, phase_rad)
    T = p.control_period_s
    D = p.controller.delay_periods if delay is None else int(delay)
    Ad, Bd = zoh(*plant_matrices(p, eq), T)
    npl = Ad.shape[0]  # the plant's states: 4, or 4 + an absorber's
    kp, kd = effective_gains(p)
    filt = derivative_cutoff_hz is not None
    idl = npl
    ifl = idl + 2 * D
    n = ifl + (4 if filt else 0)
    I2 = np.eye(2)
    R = np.zeros((2, n))  # the command c_k = R w_k
    R[:, 0:2] = kp * I2
    L = np.zeros((n, n))
    if filt:
        a = math.exp(-2.0 * math.pi * derivative_cutoff_hz * T)
        b = (1.0 - a) / T
        V = np.zeros((2, n))  # v_k = a v_{k−1} + b (q_k − q_{k−1}), eq. (21)
        V[:, 0:2], V[:, ifl:ifl + 2], V[:, ifl + 2:ifl + 4] = b * I2, -b * I2, a * I2
        R += kd * V
        L[ifl:ifl + 2, 0:2] = I2
        L[ifl + 2:ifl + 4] = V
    else:
        R[:, 2:4] = kd * I2
    H = R if D == 0 else np.eye(2, n, idl)  # held: c_k, or the oldest command in the line
    for j in range(D - 1):
        L[idl + 2 * j:idl + 2 * j + 2, idl + 2 * j + 2:idl + 2 * j + 4] = I2
    if D:
        L[ifl - 2:ifl] = R
    F = L.copy()
    F[0:npl, 0:npl] += Ad
    F[0:npl] += Bd @ H
    G = np.zeros((n, 2))
    G[0:npl] = Bd
    C = np.eye(2, n)
    return SampledLoop(F, G, H, C, T, D, eq, derivative_cutoff_hz, Ad, Bd)


@dataclass(frozen=True)
class Response:
    """Frequency response of the loop injected on ``axis`` at ``frequency_hz`` (arrays)."""

    axis: int
    frequency_hz: np.ndarray
    sensitivity: np.ndarray  # S = u_a / e_a
    open_loop: np.ndarray  # G_o = 1/S − 1
    compliance_m_per_n: np.ndarray  # x_a / (−k_i,a e_a)
    sensitivity_matrix: np.ndarray  # (nf, 2, 2): u_i / e_j


def response(loop: SampledLoop, frequency_hz, axis: int = 0, chunk: int = 2048) -> Response:
    """S, G_o and the compliance at e^{j 2π f T} for each frequency (Hz)."""
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    n = loop.F.shape[0]
    Smat = np.empty((len(f), 2, 2), complex)
    Qmat = np.empty((len(f), 2, 2), complex)
    for s in range(0, len(f), chunk):
        z = np.exp(2j * np.pi * f[s:s + chunk] * loop.period_s)
        X = np.linalg.solve(z[:, None, None] * np.eye(n) - loop.F, np.broadcast_to(loop.G, (len(z), n, 2)))
        Smat[s:s + chunk] = np.eye(2) + loop.H @ X
        Qmat[s:s + chunk] = loop.C @ X
    S = Smat[:, axis, axis]
    ki = loop.equilibrium.k_i_n_per_a[axis]
    comp = Qmat[:, axis, axis] / -ki if ki != 0 else np.full(len(f), np.nan + 0j)
    return Response(axis, f, S, 1.0 / S - 1.0, comp, Smat)


def peak_sensitivity(loop: SampledLoop, axis: int = 0, f_min_hz: float | None = None,
                     f_max_hz: float | None = None, n: int = 4000) -> tuple[float, float]:
    """(max |S|, its frequency in Hz) over [f_min, f_max] (default (0, Nyquist]): a grid of ``n``
    points, refined around its maximum by a bounded scalar search."""
    nyq = 0.5 / loop.period_s
    lo = nyq / n if f_min_hz is None else f_min_hz
    hi = nyq if f_max_hz is None else f_max_hz
    f = np.linspace(lo, hi, n)
    mag = np.abs(response(loop, f, axis).sensitivity)
    j = int(np.argmax(mag))
    a, b = f[max(j - 1, 0)], f[min(j + 1, n - 1)]
    res = minimize_scalar(lambda x: -abs(response(loop, x, axis).sensitivity[0]), bounds=(a, b), method="bounded",
                          options={"xatol": 1e-9 * hi})
    if -res.fun > mag[j]:
        return float(-res.fun), float(res.x)
    return float(mag[j]), float(f[j])


# -- margins and zones ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Margins:
    """Gain margin (dB) at the phase crossing nearest to instability and phase margin (deg) at the
    gain crossing nearest to it, with their frequencies (Hz); all crossings in ``gain_crossings_hz``
    (|G_o| = 1) and ``phase_crossings_hz`` (G_o real and negative)."""

    gain_margin_db: float
    gain_margin_hz: float
    phase_margin_deg: float
    phase_margin_hz: float
    gain_crossings_hz: tuple[float, ...] = ()
    phase_crossings_hz: tuple[float, ...] = ()


def _pick(values, freqs, key) -> tuple[float, float]:
    if not values:
        return math.inf, math.nan
    j = min(range(len(values)), key=lambda i: key(values[i]))
    return float(values[j]), float(freqs[j])


def _summarise(gain_f, gain_phase_deg, phase_f, phase_mag) -> Margins:
    pm = [180.0 - abs(ph) for ph in gain_phase_deg]
    gm = [-20.0 * math.log10(m) for m in phase_mag]
    gm_db, gm_f = _pick(gm, phase_f, abs)
    pm_deg, pm_f = _pick(pm, gain_f, abs)
    return Margins(gm_db, gm_f, pm_deg, pm_f, tuple(map(float, gain_f)), tuple(map(float, phase_f)))


def margins(open_loop: Callable[[np.ndarray], np.ndarray], f_max_hz: float, n: int = 4000) -> Margins:
    """Margins of a sampled-data G_o(f), f in [0, f_max_hz] (the Nyquist frequency 1/(2T)).

    Gain crossings are the roots of |G_o| = 1, phase crossings those of Im G_o = 0 with Re G_o < 0
    (the phase at −180° mod 360°), both bracketed on a grid of ``n`` points and refined by Brent's
    method; f = 0 and f = f_max, where a real-coefficient G_o(e^{jωT}) is real, count as phase
    crossings when G_o is negative there.  Phase margin at a gain crossing: 180° − |∠G_o| (the
    smallest rotation, lag or lead, that puts G_o on −1); gain margin at a phase crossing:
    −20 log10 |G_o| (positive: the gain may rise by that much, negative: it may fall).  The margins
    reported are those nearest to zero; no crossing gives inf.
    """
    def go(x):
        return complex(np.asarray(open_loop(np.array([x])))[0])

    f = np.linspace(0.0, f_max_hz, n + 1)
    g = np.asarray(open_loop(f))
    lm, im = np.log(np.maximum(np.abs(g), 1e-300)), g.imag  # G_o(0) = 0 without k_p
    gf, gph, pf, pmag = [], [], [], []
    for j in range(n):
        if np.sign(lm[j]) != np.sign(lm[j + 1]) and np.isfinite(lm[j] + lm[j + 1]):
            r = brentq(lambda x: math.log(max(abs(go(x)), 1e-300)), f[j], f[j + 1], xtol=1e-12 * f_max_hz)
            gf.append(r)
            gph.append(math.degrees(np.angle(go(r))))
        if j > 0 and np.sign(im[j]) != np.sign(im[j + 1]) and im[j] != 0.0:
            r = brentq(lambda x: go(x).imag, f[j], f[j + 1], xtol=1e-12 * f_max_hz)
            if go(r).real < 0:
                pf.append(r)
                pmag.append(abs(go(r)))
    for x in (0.0, f_max_hz):
        v = go(x)
        if v.real < 0 and abs(v.imag) <= 1e-9 * abs(v):
            pf.append(x)
            pmag.append(abs(v))
    return _summarise(gf, gph, pf, pmag)


def margins_from_samples(frequency_hz, open_loop) -> Margins:
    """The same reading of measured G_o at discrete frequencies: log |G_o| and the unwrapped phase
    interpolated linearly in log f between neighbouring points (coarse where the points are)."""
    f = np.asarray(frequency_hz, dtype=float)
    g = np.asarray(open_loop, dtype=complex)
    lm, ph, lf = np.log(np.abs(g)), np.unwrap(np.angle(g)), np.log(f)
    gf, gph, pf, pmag = [], [], [], []
    for j in range(len(f) - 1):
        if np.sign(lm[j]) != np.sign(lm[j + 1]):
            t = lm[j] / (lm[j] - lm[j + 1])
            gf.append(math.exp(lf[j] + t * (lf[j + 1] - lf[j])))
            a = ph[j] + t * (ph[j + 1] - ph[j])
            gph.append(math.degrees(math.remainder(a, 2 * math.pi)))
        lo, hi = sorted((ph[j], ph[j + 1]))
        for m in range(math.ceil((lo - math.pi) / (2 * math.pi)), math.floor((hi - math.pi) / (2 * math.pi)) + 1):
            target = math.pi + 2 * math.pi * m  # −180° mod 360°
            if ph[j + 1] == ph[j]:
                continue
            t = (target - ph[j]) / (ph[j + 1] - ph[j])
            if 0.0 <= t < 1.0 or (t == 1.0 and j == len(f) - 2):
                pf.append(math.exp(lf[j] + t * (lf[j + 1] - lf[j])))
                pmag.append(math.exp(lm[j] + t * (lm[j + 1] - lm[j])))
    return _summarise(gf, gph, pf, pmag)


def iso_zone(peak_sensitivity: float, limits: tuple[float, float, float] = ISO_ZONE_LIMITS) -> str:
    """ISO 14839-3 zone of a peak sensitivity (linear |S|): A up to limits[0], B up to limits[1],
    C up to limits[2], D above (a value on a limit belongs to the better zone)."""
    ab, bc, cd = limits
    if not 0 < ab < bc < cd:
        raise ValueError(f"zone limits: expected 0 < A/B < B/C < C/D, got {limits!r}")
    for zone, lim in zip("ABC", limits):
        if peak_sensitivity <= lim:
            return zone
    return "D"


def model_summary(p: TwinParams, axis: int = 0, phase_rad: float = 0.0, derivative_cutoff_hz: float | None = None,
                  limits: tuple[float, float, float] = ISO_ZONE_LIMITS, f_min_hz: float | None = None,
                  f_max_hz: float | None = None) -> dict:
    """Peak |S| (over [f_min, f_max], default (0, Nyquist]), its zone, the margins and the stability
    of the linearised loop, as plain floats and strings."""
    loop = sampled_loop(p, phase_rad, derivative_cutoff_hz)
    peak, fp = peak_sensitivity(loop, axis, f_min_hz, f_max_hz)
    m = margins(lambda f: response(loop, f, axis).open_loop, 0.5 / loop.period_s)
    eq = loop.equilibrium
    return {"peak_sensitivity": peak, "peak_sensitivity_db": float(db(peak)), "peak_frequency_hz": fp,
            "zone": iso_zone(peak, limits), "gain_margin_db": m.gain_margin_db, "gain_margin_hz": m.gain_margin_hz,
            "phase_margin_deg": m.phase_margin_deg, "phase_margin_hz": m.phase_margin_hz,
            "spectral_radius": loop.spectral_radius, "stable": loop.spectral_radius < 1.0,
            "equilibrium_m": eq.q_m.tolist(), "k_s_n_per_m": eq.k_s_n_per_m.tolist(),
            "k_i_n_per_a": eq.k_i_n_per_a.tolist(), "zone_limits": list(limits)}
