"""Is the loop safe at this operating point?  The check of a live change (docs/MODEL_CHOICES.md).

:func:`check` linearises the twin about the bearing centre at the current spin speed and
analyses the loop as the twin samples it:

* plant: eq. (1) linearised at ``x = y = 0`` (the sagged centre, assumption A1): the shaft
  stiffness at the sag ``K(φ)`` *including* the rotating asymmetry (the 2Ω parametric terms,
  linear and cubic asymmetry at the sag), viscous damping, the bearing linearised at the centre
  (``F = −k_s q − k_i i``, eq. (11), the same for the Maclaurin and the exact law), and as
  inputs the unbalance ``m e Ω² (cos φ, sin φ)`` and the sag's 2Ω forcing of eq. (15);
* controller: eq. (20), the PD law sampled every ``T``, zero-order hold and ``D`` periods of
  transport delay (a delay line of ``2 D`` states), and with ``filter_cutoff_hz`` the filtered
  derivative of eq. (21) (4 more states) instead of the measured velocity.

The plant is periodic in the shaft phase with period ``π/Ω``; the sampled loop is periodic
only if ``M π/Ω = N T`` for whole M, N.  :func:`commensurate` picks the pair (``M ≤ 24``,
``N ≤ 600``) nearest to the true speed and the loop is analysed at ``Ω' = M π/(N T)``,
which differs from Ω by the reported ``speed_rel_error`` (< 0.2 % at the presets; the
parametric instability tongues are ~λ1 ω/2 wide, i.e. several %).  Each control period's
transition matrix is the RK4 integral of the linear periodic ODE (at least the twin's own
step), batched over the N periods; the closed-loop map of period k acts on (plant, delay
line, filter, forcing phasors).  Stability is the Floquet test: the spectral radius of the
monodromy matrix ``F_{N−1} ⋯ F_0`` (plant and controller states) must be below 1.  Below
``Ω T < π / 600`` (spin too slow to matter within the loop's memory) the phase is frozen and
the sampled LTI loop is checked at 8 shaft phases instead.

The steady forced orbit of the same linear loop (unbalance and sag forcing, periodic with
the forcing) is computed exactly at the sample instants; its peak radius must stay below
``ORBIT_LIMIT · c0`` and below ``SADDLE_FRACTION`` of the bearing's softening saddle
(:func:`saddle_radius`): the linear prediction does not hold beyond it (the softening Maclaurin
or exact bearing pulls the rotor to the stator).  And the slowest mode must decay at least at
``MIN_DECAY_PER_S``: a barely damped loop (``k_d = 0``, ``bias_only``, a slow derivative filter)
is linearly stable, yet any disturbance carries its orbit over the saddle.  The check depends on
the target set only, never on the path to it.

A passive absorber (MODEL.md §5.3) joins the plant with the states of
:func:`rotor_sim.analysis.linear.absorber_coupling` (a TMD's four, a NES's two velocities: with no
linear spring at d = 0 a NES is a mass on its damper), the shaft linearised at the sag of m + m_a.
A NES's one new mode is the real relaxation of the sink's velocity on the disk; it moves the sink,
not the rotor, so the decay requirement leaves it out (:func:`rotor_radius`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rotor_sim.analysis.linear import absorber_coupling
from rotor_sim.model.groups import effective_bias, effective_gains, pole_constant
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import loaded_sag
from rotor_sim.physics.ump_force import ump_stiffness

#: the largest r/c0 a predicted orbit may reach (the stator is at 1)
N_FROZEN_PHASES = 8  # shaft phases of a loop too slow to be periodic within its memory
ORBIT_LIMIT = 0.9
#: ... and this fraction of the bearing's softening saddle: near the saddle the linear prediction
#: underestimates the softening loop (default rig: the nonlinear twin is lost from the pd orbit for
#: k_d <= 0.75 A s/m, where the linear transition reaches 0.69 = 1.0 saddle; 0.9 refuses k_d < 2)
SADDLE_FRACTION = 0.9
#: largest parametric periods M and control periods N of the common period
M_MAX, N_MAX = 24, 600
#: the slowest closed-loop mode must decay at least this fast (1/s): an e-fold within 55 ms.  A loop
#: that is linearly stable but barely damped is lost to the softening bearing once a disturbance
#: carries the orbit over its saddle: from the pd orbit of the default rig the nonlinear twin is lost
#: at k_d = 0.75 A s/m (17 /s) and holds at k_d = 1 (20 /s); bias_only (8.5 /s) and a derivative
#: filter below about 20 Hz (9.4 /s at 20 Hz) fall short too, the default loop decays at 76 /s
MIN_DECAY_PER_S = 18.0


@dataclass
class Report:
    stable: bool
    reasons: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)


def bearing_linear(p: TwinParams) -> tuple[float, float]:
    """(k_s, k_i) of the bearing at the centre, with the pole currents the amplifiers carry."""
    eta, c0 = pole_constant(p), p.amb.air_gap_m
    i0 = effective_bias(p)
    if p.amb.saturate and i0 >= p.amb.max_current_a:
        return -4.0 * eta * p.amb.max_current_a**2 / c0**3, 0.0  # clamped: no current authority left
    return -4.0 * eta * i0**2 / c0**3, 4.0 * eta * i0 / c0**2


def shaft_matrices(p: TwinParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Linearised shaft force at the sag: ``F = −(K0 + cos 2φ Kc + sin 2φ Ks) q + sin/cos 2φ f2``
    (K0 less a motor's negative stiffness α_u k_u, MODEL.md §5.1; at the sag of m + m_a with an absorber).

    Returns (K0, Kc, Ks, f2) with f2 such that the pure 2Ω forcing of eq. (15) is
    ``f2[0] (sin 2φ, −cos 2φ)`` (N)."""
    r = p.rotor
    ys = loaded_sag(p)
    k, kn, dk, dkn = (r.stiffness_n_per_m, r.cubic_stiffness_n_per_m3, r.stiffness_asymmetry_n_per_m,
                      r.cubic_stiffness_asymmetry_n_per_m3)
    s0 = dk + dkn * ys**2
    s0y = s0 + 2.0 * dkn * ys**2
    ku = ump_stiffness(p)  # a motor's magnetic pull, a negative stiffness (MODEL.md §5.1)
    K0 = np.diag([k + kn * ys**2 - ku, k + 3.0 * kn * ys**2 - ku])
    Kc = np.array([[s0, 0.0], [0.0, -s0y]])
    Ks = np.array([[0.0, s0y], [s0, 0.0]])
    return K0, Kc, Ks, np.array([-s0 * ys])


def saddle_radius(p: TwinParams, n: int = 400) -> float:
    """Smallest r/c0 in (0, 1) at which the static restoring force along the shaft's soft axis
    (k_x − Δk at the sag, cubic k_n − Δk_n) no longer exceeds the pull of the bearing under the
    proportional law (the force law and clamp in use): beyond it the softening bearing pulls the
    rotor to the stator.  1 if there is none."""
    r, a = p.rotor, p.amb
    c0 = a.air_gap_m
    K0, Kc, _, _ = shaft_matrices(p)
    x = c0 * np.arange(1, n) / n
    ump_cubic = 1.25 * ump_stiffness(p) / p.motor.air_gap_m**2  # the pull softens further (MODEL.md §5.1)
    cubic = r.cubic_stiffness_n_per_m3 - r.cubic_stiffness_asymmetry_n_per_m3 - ump_cubic
    shaft = (K0[0, 0] - abs(Kc).max()) * x + cubic * x**3
    i0 = effective_bias(p)
    kp, _ = effective_gains(p)
    ip, im = i0 - kp * x, i0 + kp * x
    if a.saturate:
        ip, im = np.clip(ip, 0.0, a.max_current_a), np.clip(im, 0.0, a.max_current_a)
    eta, u = pole_constant(p), x / c0
    if a.force_model == "exact":
        g = a.min_gap_fraction * c0
        pull = eta * (ip**2 / np.maximum(c0 - x, g)**2 - im**2 / np.maximum(c0 + x, g)**2)
    else:
        b = 0.5 * (ip + im)
        pull = eta / c0**2 * ((ip**2 - im**2) * (1 + 3 * u**2) + 2 * u * (ip**2 + im**2) + 8 * u**3 * b**2)
    bad = np.nonzero(shaft - pull <= 0.0)[0]
    return float(u[bad[0]]) if len(bad) else 1.0


def commensurate(omega: float, T: float) -> tuple[int, int, float]:
    """(M, N, Ω') with M π/Ω' = N T, Ω' nearest to Ω; (0, 1, 0) if the phase is frozen."""
    if omega * T < math.pi / N_MAX:
        return 0, 1, 0.0
    best = None
    for m in range(1, M_MAX + 1):
        n = max(1, round(m * math.pi / (omega * T)))
        if n > N_MAX:
            break
        w = m * math.pi / (n * T)
        err = abs(w - omega) / omega
        if best is None or err < best[3] - 1e-12:
            best = (m, n, w, err)
        if err < 1e-4:
            break
    return best[0], best[1], best[2]


def _rotation(omega: float, t: float) -> np.ndarray:
    """How the phasors (cos φ, sin φ, cos 2φ, sin 2φ) advance in the time t."""
    E = np.zeros((4, 4))
    for j, w in ((0, omega), (2, 2.0 * omega)):
        c, s = math.cos(w * t), math.sin(w * t)
        E[j:j + 2, j:j + 2] = [[c, -s], [s, c]]
    return E


def _period_maps(p: TwinParams, omega: float, phases: np.ndarray) -> np.ndarray:
    """Transition matrices over one control period, one per start phase: (N, 10, 10) on
    (x, y, vx, vy, i_x, i_y, cos φ, sin φ, cos 2φ, sin 2φ); the currents are held.  An absorber's
    states follow vy (:func:`rotor_sim.analysis.linear.absorber_coupling`; (N, 10 + n_a, 10 + n_a)).

    RK4 of the linear periodic ODE for the plant rows; the phasors' rows are exact rotations."""
    m, c = p.rotor.mass_kg, p.rotor.damping_ns_per_m
    K0, Kc, Ks, f2 = shaft_matrices(p)
    ks, ki = bearing_linear(p)
    T = p.control_period_s
    Fe = np.zeros((2, 4))  # forcing per unit phasor, over m
    Fe[0, 0] = Fe[1, 1] = p.rotor.eccentricity_m * omega**2  # unbalance m e Ω² (cos φ, sin φ)
    Fe[0, 3], Fe[1, 2] = f2[0] / m, -f2[0] / m  # sag forcing, eq. (15)
    w_fast = max(math.sqrt(abs(K0[1, 1] + abs(Kc).max() + ks) / m) + c / m, 2.0 * omega)
    Ac = absorber_coupling(p)
    npl = Ac.shape[0]  # the plant's states: 4, or 4 + the absorber's
    if npl > 4:  # the absorber's own rates: √(k_a/μ) + c_a/μ, 1/μ = 1/m_a + 1/m
        a = p.absorber
        inv_mu = 1.0 / a.mass_kg + 1.0 / m
        w_fast = max(w_fast, math.sqrt(a.stiffness_n_per_m * inv_mu) + a.damping_ns_per_m * inv_mu)
    nw = npl + 6
    n_sub = max(2, math.ceil(T * w_fast / 0.2))
    h = T / n_sub
    N = len(phases)
    Y = np.zeros((N, npl, nw))
    Y[:, :, :npl] = np.eye(npl)
    ts = 0.5 * h * np.arange(2 * n_sub + 1)
    ph = 2.0 * (phases[None, :] + omega * ts[:, None])  # (stage time, phase)
    Kt = ((K0 + ks * np.eye(2))[None, None] + np.cos(ph)[..., None, None] * Kc + np.sin(ph)[..., None, None] * Ks) / m
    G = np.zeros((len(ts), 2, nw))  # the inputs: held currents, forcing phasors
    G[:, :, npl:npl + 2] = -ki / m * np.eye(2)
    G[:, :, npl + 2:] = np.stack([Fe @ _rotation(omega, t) for t in ts])
    cm = c / m

    def f(Y, j):
        d = np.empty_like(Y)
        d[:, 0:2] = Y[:, 2:4]
        d[:, 2:4] = G[j] - Kt[j] @ Y[:, 0:2] - cm * Y[:, 2:4]
        if npl > 4:
            d[:, 4:] = 0.0
            d += Ac @ Y
        return d

    for j in range(n_sub):
        k1 = f(Y, 2 * j)
        k2 = f(Y + 0.5 * h * k1, 2 * j + 1)
        k3 = f(Y + 0.5 * h * k2, 2 * j + 1)
        k4 = f(Y + h * k3, 2 * j + 2)
        Y += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    out = np.zeros((N, nw, nw))
    out[:, :npl] = Y
    out[:, npl:npl + 2, npl:npl + 2] = np.eye(2)
    out[:, npl + 2:, npl + 2:] = _rotation(omega, T)
    return out


@dataclass
class Loop:
    """The sampled closed loop over its common period: maps (N, n, n) on
    (plant ``n_plant``, delay line 2D, filter 4 or 0, forcing phasors 4); ``nc`` = n − 4.  The plant is
    (x, y, vx, vy), then an absorber's states."""

    maps: np.ndarray
    nc: int
    M: int
    N: int
    omega: float
    phases: np.ndarray
    dt: float
    n_plant: int = 4


def closed_loop(p: TwinParams, filter_cutoff_hz: float | None = None, phase0: float = 0.0) -> Loop:
    T = p.control_period_s
    M, N, w = commensurate(p.rotor.spin_speed_rad_s, T)
    phases = phase0 + w * T * np.arange(N) if M else phase0 + np.arange(N_FROZEN_PHASES) * math.pi / N_FROZEN_PHASES
    Phi = _period_maps(p, w, phases)
    npl = Phi.shape[1] - 6
    kp, kd = effective_gains(p)
    D = p.controller.delay_periods
    filt = filter_cutoff_hz is not None and p.controller.mode == "pd"
    idl, iqf = npl, npl + 2 * D  # the plant is at 0:npl
    ie = iqf + (4 if filt else 0)
    n = ie + 4
    R = np.zeros((2, n))  # the command i_k computed from the state at sample k
    R[:, 0:2] = kp * np.eye(2)
    L = np.zeros((n, n))
    if filt:
        a = math.exp(-2.0 * math.pi * filter_cutoff_hz * T)
        b = (1.0 - a) / T
        V = np.zeros((2, n))  # v_k = a v_{k-1} + b (q_k − q_{k-1})
        V[:, 0:2] = b * np.eye(2)
        V[:, iqf:iqf + 2] = -b * np.eye(2)
        V[:, iqf + 2:iqf + 4] = a * np.eye(2)
        R += kd * V
        L[iqf:iqf + 2, 0:2] = np.eye(2)
        L[iqf + 2:iqf + 4] = V
    else:
        R[:, 2:4] += kd * np.eye(2)
    U = R if D == 0 else np.eye(2, n, idl)  # held over the period: i_k, or the oldest in the line
    for j in range(D - 1):
        L[idl + 2 * j:idl + 2 * j + 2, idl + 2 * j + 2:idl + 2 * j + 4] = np.eye(2)
    if D:
        L[idl + 2 * D - 2:idl + 2 * D] = R
    F = np.broadcast_to(L, (len(phases), n, n)).copy()
    F[:, 0:npl, 0:npl] = Phi[:, 0:npl, 0:npl]
    F[:, 0:npl] += Phi[:, 0:npl, npl:npl + 2] @ U
    F[:, 0:npl, ie:] += Phi[:, 0:npl, npl + 2:]
    F[:, ie:, ie:] = Phi[:, npl + 2:, npl + 2:]
    return Loop(F, ie, M, N, w, phases, T, npl)


def _spectral_radius(loop: Loop) -> float:
    nc = loop.nc
    if not loop.M:  # frozen phase: each phase is its own LTI loop
        return float(max(np.abs(np.linalg.eigvals(loop.maps[:, :nc, :nc])).max(axis=1)))
    Mono, log_scale = np.eye(nc), 0.0
    for F in loop.maps:
        Mono = F[:nc, :nc] @ Mono
        big = np.abs(Mono).max()
        if big > 1e100:  # a violently unstable loop: rescale (eigenvalues scale with the matrix)
            Mono, log_scale = Mono / big, log_scale + math.log(big)
    if not np.isfinite(Mono).all():
        return math.inf
    return float(np.abs(np.linalg.eigvals(Mono)).max() * math.exp(min(log_scale, 700.0)))


def rotor_radius(loop: Loop) -> float:
    """The spectral radius over the modes that move the rotor: a NES's relaxation (an eigenvector whose sink
    velocity ẋ_a, ẏ_a outweighs the disk's ẋ, ẏ: the sink sliding on a disk nearly at rest) left out.  The
    monodromy's, or with a frozen phase the largest of each phase's."""
    nc, npl = loop.nc, loop.n_plant
    maps = loop.maps[:, :nc, :nc]
    if loop.M:  # the monodromy F_{N−1} ⋯ F_0 (the loop is stable here: no rescaling needed)
        Mono = np.eye(nc)
        for F in maps:
            Mono = F @ Mono
        maps = [Mono]
    best = 0.0
    for F in maps:
        lam, W = np.linalg.eig(F)
        rotor = np.linalg.norm(W[2:4], axis=0) >= np.linalg.norm(W[npl - 2:npl], axis=0)
        best = max(best, float(np.abs(lam[rotor]).max(initial=0.0)))
    return best


def orbit(loop: Loop) -> np.ndarray:
    """Augmented states (n, K) of the steady forced orbit at the samples of one forcing cycle
    (2N samples when M is odd: the unbalance changes sign over N T)."""
    nc, n = loop.nc, loop.maps.shape[1]
    if not loop.M:
        return np.zeros((n, 1))  # at rest the unbalance does not turn
    P = np.eye(n)
    for F in loop.maps:
        P = F @ P
    Mono, W = P[:nc, :nc], P[:nc, nc:]
    ph = loop.phases[0]
    e0 = np.array([math.cos(ph), math.sin(ph), math.cos(2 * ph), math.sin(2 * ph)])
    s = np.array([-1.0 if loop.M % 2 else 1.0, -1.0 if loop.M % 2 else 1.0, 1.0, 1.0])
    c0 = np.zeros(nc)
    for j in range(4):  # (s_j I − Mono) Π_j = W_j  with  e_N = diag(s) e_0
        c0 += np.linalg.solve(s[j] * np.eye(nc) - Mono, W[:, j]) * e0[j]
    X = np.concatenate([c0, e0])
    reps = 2 if loop.M % 2 else 1
    out = np.empty((n, reps * loop.N))
    for k in range(reps * loop.N):
        out[:, k] = X
        X = loop.maps[k % loop.N] @ X
    return out


def loop_and_orbit(p: TwinParams, filter_cutoff_hz: float | None = None, phase0: float = 0.0):
    """(loop, its steady orbit, its spectral radius), cached: a live check's ``before`` is usually the
    set the previous check accepted."""
    loop = closed_loop(p, filter_cutoff_hz, phase0)
    rho = _spectral_radius(loop)
    return loop, (orbit(loop) if rho < 1.0 else None), rho


def check(p: TwinParams, filter_cutoff_hz: float | None = None, phase0: float = 0.0) -> Report:
    """Stability and orbit of the sampled loop at the operating point of ``p``.

    ``filter_cutoff_hz``: the controller differentiates the displacement (eq. (21)) with this
    cut-off; None: it uses the measured velocity.  The check depends on the target only, so a
    return to an operating point that passed always passes again."""
    c0 = p.amb.air_gap_m
    loop, X, rho = loop_and_orbit(p, filter_cutoff_hz, phase0)
    periods = loop.N if loop.M else 1
    fig = {"spectral_radius": rho, "periods": periods, "parametric_periods": loop.M,
           "speed_analysed_rad_s": loop.omega,
           "speed_rel_error": abs(loop.omega / p.rotor.spin_speed_rad_s - 1.0) if loop.M else 0.0,
           "radius_per_period": rho ** (1.0 / periods) if rho > 0 else 0.0}
    fig["margin"] = 1.0 - fig["radius_per_period"]  # per control period, comparable between speeds
    reasons = []
    if not rho < 1.0:
        reasons.append(f"the sampled loop ({p.controller.rate_hz:g} Hz, {p.controller.delay_periods} period(s) "
                       f"of delay) is unstable at {p.rotor.spin_speed_rad_s:g} rad/s with the 2Ω parametric "
                       f"terms: Floquet spectral radius {rho:.4g} >= 1")
        return Report(False, reasons, fig)
    saddle = saddle_radius(p)
    limit = min(ORBIT_LIMIT, SADDLE_FRACTION * saddle)
    why = (f"{SADDLE_FRACTION:g} x the bearing's softening saddle at {saddle:.3g}" if limit < ORBIT_LIMIT
           else "the stator is at 1")
    fig.update(saddle_rho=saddle, orbit_limit_rho=limit)
    r_orbit = float(np.hypot(X[0], X[1]).max()) / c0
    fig["orbit_rho"] = r_orbit
    if r_orbit >= limit:
        reasons.append(f"predicted steady orbit r/c0 = {r_orbit:.3g} >= {limit:.3g} ({why})")
    per_period = fig["radius_per_period"]
    if p.absorber.kind == "nes":  # the sink's relaxation moves no rotor (rotor_radius)
        r = rotor_radius(loop)
        per_period = fig["rotor_radius_per_period"] = r ** (1.0 / periods) if r > 0 else 0.0
    decay = -math.log(per_period) / p.control_period_s if per_period > 0 else math.inf
    fig["decay_per_s"] = decay
    if decay < MIN_DECAY_PER_S:
        reasons.append(f"the slowest closed-loop mode decays at {decay:.3g} /s < {MIN_DECAY_PER_S:g} /s "
                       "(too little damping: a disturbance carries the orbit over the bearing's saddle)")
    return Report(not reasons, reasons, fig)


def live_refusal(candidate: TwinParams, changed: list[str], filter_cutoff_hz: float | None = None,
                 speeds: tuple[float, ...] = ()) -> str | None:
    """The one-line reason to refuse a live change to ``candidate``, or None: :func:`check` of it;
    with ``speeds`` (a speed ramp) the loop at those speeds on the way too."""
    sets = [candidate.replace(rotor={"spin_speed_rad_s": float(w)}) for w in speeds] + [candidate]
    reasons = [r for q in sets for r in check(q, filter_cutoff_hz).reasons]
    if not reasons:
        return None
    return f"{', '.join(changed) or 'the change'}: refused by the live check: " + "; ".join(dict.fromkeys(reasons))


def warm() -> None:
    """Run the check once on the default set (first-call costs of numpy/LAPACK paths, caches)."""
    p = TwinParams()
    check(p, 200.0)
    live_refusal(p, [], speeds=(p.rotor.spin_speed_rad_s,))
