"""Offline commissioning: measure the sensitivity of one axis on the nonlinear twin at standstill.

What an AMB engineer does on the machine (docs/COMMISSIONING.md): inject a test current e_k into
the control current of one axis, at the controller output before the amplifier, record the control
current after the injection point u_k and the displacement, and read per frequency

* the sensitivity S = U/E, the open-loop gain G_o = 1/S − 1,
* the closed-loop compliance X/(−k_i E) (displacement over the force the injected current makes),
* the coherence |Σ U E*|² / (Σ|U|² Σ|E|²) over the averaging blocks,

then grade the peak |S| by ISO 14839-3 and compare it with the closed-form model
(:mod:`rotor_sim.analysis.sensitivity`).

The loop is the twin's own: :class:`rotor_sim.engine.sim_engine.SimEngine` integrates each period
with the held pole currents (``rk4_held``, the nonlinear plant), the PD law of
:mod:`rotor_controller.law.pd_law` answers each sample, the answer goes through the engine's
:class:`DelayLine`, and the test current is added to what the amplifiers hold.  With a zero signal
and ``state0`` given this is :func:`rotor_controller.offline.closed_loop.simulate_sampled` sample for
sample.  With a passive absorber (MODEL.md §5.3) the engine carries it (the 8-state kernel, the absorber
starting at rest on the disk) and the model's plant has its states (:func:`sampled_loop`), so the
measurement and :func:`model_curve` both see the TMD's two modes.  Per frequency the single-bin DFT of
every averaging block (whole cycles: no leakage) is taken at the block's frequency, referred to the
phase origin of its segment, and the blocks are averaged (H1: S = Σ U E* / Σ |E|²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from rotor_sim.analysis.excitation import AXES, Multisine, SteppedSine, stepped_sine
from rotor_sim.analysis.sensitivity import (
    ISO_ZONE_LIMITS,
    db,
    iso_zone,
    margins_from_samples,
    model_summary,
    response,
    sampled_loop,
    standstill_equilibrium,
)
from rotor_sim.engine.delay_line import DelayLine
from rotor_sim.engine.injection import Injection
from rotor_sim.engine.sim_engine import SimEngine
from rotor_sim.model.groups import effective_bias
from rotor_sim.model.params import TwinParams

from rotor_controller.law.derivative_filter import FilteredDerivative
from rotor_controller.law.pd_law import law_vector, pole_currents

#: settle each frequency until the slowest closed-loop mode has decayed to this fraction
SETTLE_DECAY = 1e-4


def standstill(p: TwinParams) -> TwinParams:
    """The same rig at rest: spin speed 0 (no unbalance force, a constant stiffness matrix)."""
    return p.replace(rotor={"spin_speed_rad_s": 0.0})


#: below this coherence a point is not the response to the test signal alone (unbalance, its harmonics, the
#: sidebands at speed, noise): the summary lists those frequencies (``low_coherence_hz``)
LOW_COHERENCE = 0.9
MODEL_AT_REST = "standstill, shaft at rest at phi0"
MODEL_AT_SPEED = "mean shaft stiffness at standstill (the 0th harmonic of the periodic loop, docs/COMMISSIONING.md §5)"


def model_params(p: TwinParams) -> TwinParams:
    """The linear model a measurement of ``p`` is compared with: the loop at standstill, and at speed the
    loop averaged over the shaft angle (the asymmetries zeroed), what a single-bin measurement at f reads
    of the periodic-time-varying loop to first order."""
    if p.rotor.spin_speed_rad_s == 0.0:
        return p
    return standstill(p).replace(rotor={"stiffness_asymmetry_n_per_m": 0.0, "cubic_stiffness_asymmetry_n_per_m3": 0.0})


def model_curve(p: TwinParams, frequency_hz, axis: int, n: int = 600):
    """The model's response (:func:`model_params`) on ``n`` log-spaced frequencies over the span of
    ``frequency_hz`` (one frequency: that one): ``(frequencies, Response)``, to draw under measured points."""
    f = np.asarray(frequency_hz, dtype=float)
    dense = np.geomspace(f.min(), f.max(), n) if f.min() < f.max() else f[:1]
    return dense, response(sampled_loop(model_params(p)), dense, axis)


@dataclass
class Recording:
    """Per sample k: injected current ``e`` (A), control currents after the injection ``u`` (n, 2)
    (i_x, i_y = (I₋ − I₊)/2 of the held pole currents), displacement ``q`` (n, 2) m at t_k, the held
    pole currents (n, 4) A (None when read from a bag: the simulator publishes e and u), the largest r/c0."""

    e: np.ndarray
    u: np.ndarray
    q: np.ndarray
    currents: np.ndarray | None
    rho_max: float


def run_injection(p: TwinParams, plan, phase0: float = 0.0, derivative_cutoff_hz: float | None = None,
                  state0=None) -> Recording:
    """Run the twin's sampled loop for ``plan.n_periods`` periods with the plan's current added to the
    held control current of its axis.  ``p`` is used as given (see :func:`standstill`).

    ``state0`` None: start at the static equilibrium with the delay line holding its commands (no
    start-up transient); a state: start there with the delay line at the bias currents (the twin).
    """
    G = law_vector(p)
    if state0 is None:
        eq = standstill_equilibrium(p, phase0)
        s0 = np.array([eq.q_m[0], eq.q_m[1], 0.0, 0.0])
        eng = SimEngine(p, state0=s0, phase0=phase0)
        eng.line = DelayLine(p.controller.delay_periods, pole_currents(s0, G))
    else:
        eng = SimEngine(p, state0=state0, phase0=phase0)
    filters = None
    if derivative_cutoff_hz is not None:
        filters = [FilteredDerivative(p.control_period_s, derivative_cutoff_hz) for _ in range(2)]
    eng.injection = inj = Injection(plan)
    n, a = plan.n_periods, plan.axis
    e, u, q, cur = np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 4))
    for k in range(n):
        s = eng.state.copy()
        q[k] = s[:2]
        if filters is not None:
            s[2], s[3] = filters[0].update(s[0]), filters[1].update(s[1])
        held = eng.line.push(pole_currents(s, G))
        if not eng.tick(held):
            raise RuntimeError(f"commissioning: the motion became unbounded at sample {k} (r/c0 > "
                               f"{eng.unbounded_rho:g}); lower the amplitude or the gains")
        e[k], u[k], cur[k] = inj.e[a], inj.u, inj.held
    return Recording(e, u, q, cur, eng.rho_max)


@dataclass
class Estimate:
    """Per measured frequency: S, G_o, the compliance (m/N), the coherence of U with E."""

    frequency_hz: np.ndarray
    sensitivity: np.ndarray
    open_loop: np.ndarray
    compliance_m_per_n: np.ndarray
    coherence: np.ndarray
    n_blocks: np.ndarray


def block_dft(signals, frequency_hz: float, period_s: float, offset: int) -> list[complex]:
    """The single-bin DFT at ``frequency_hz`` of each signal over one averaging block (its mean removed),
    the phase referred to ``offset`` samples before the block's first (its segment's origin)."""
    n = len(signals[0])
    w = np.exp(-2j * np.pi * frequency_hz * period_s * (np.arange(n) + offset))
    return [complex(np.dot(np.asarray(x) - np.mean(x), w)) for x in signals]


def estimate(rec: Recording, plan, k_i_n_per_a: float) -> Estimate:
    """Block-averaged single-bin DFTs at each frequency of ``plan`` (H1 estimator)."""
    f = plan.frequencies_hz
    T, a = plan.period_s, plan.axis
    nf = len(f)
    ue, ee, uu, xe = (np.zeros(nf, complex), np.zeros(nf), np.zeros(nf), np.zeros(nf, complex))
    nb = np.zeros(nf, int)
    for blk in plan.blocks():
        ks = slice(blk.start, blk.start + blk.length)
        for i in blk.lines:
            E, U, X = block_dft((rec.e[ks], rec.u[ks, a], rec.q[ks, a]), f[i], T, blk.start - blk.origin)
            ue[i] += U * np.conj(E)
            ee[i] += abs(E) ** 2
            uu[i] += abs(U) ** 2
            xe[i] += X * np.conj(E)
            nb[i] += 1
    S = ue / ee
    comp = xe / ee / -k_i_n_per_a if k_i_n_per_a != 0 else np.full(nf, np.nan + 0j)
    return Estimate(f, S, 1.0 / S - 1.0, comp, np.abs(ue) ** 2 / (uu * ee), nb)


def default_plan(p: TwinParams, axis: int = 0, f_min_hz: float = 5.0, f_max_hz: float = 200.0, n: int = 20,
                 amplitude_fraction: float = 0.02, phase0: float = 0.0, derivative_cutoff_hz: float | None = None,
                 min_settle_s: float = 0.1, max_settle_s: float = 5.0, **kw) -> SteppedSine:
    """A stepped sine of ``amplitude_fraction`` × the bias current, each frequency settled until the
    slowest mode of the model loop has decayed to :data:`SETTLE_DECAY` (at least ``min_settle_s``)."""
    T = p.control_period_s
    rho = sampled_loop(standstill(p), phase0, derivative_cutoff_hz).spectral_radius
    need = math.log(SETTLE_DECAY) / math.log(rho) if 0.0 < rho < 1.0 else math.inf
    settle = int(min(max(math.ceil(need), math.ceil(min_settle_s / T)), math.ceil(max_settle_s / T)))
    amp = amplitude_fraction * effective_bias(p)
    if amp <= 0:
        raise ValueError("commissioning: the coils carry no bias current (controller.mode off): nothing to inject")
    return stepped_sine(axis, amp, T, f_min_hz, f_max_hz, n, settle_periods=settle, **kw)


@dataclass
class CommissioningResult:
    """Measured and model frequency responses of the injected axis, the recording and the summary."""

    estimate: Estimate
    model_sensitivity: np.ndarray
    model_open_loop: np.ndarray
    model_compliance_m_per_n: np.ndarray
    recording: Recording
    plan: dict
    summary: dict = field(default_factory=dict)


def commission(p: TwinParams, plan: SteppedSine | Multisine | None = None, axis: int = 0, phase0: float = 0.0,
               derivative_cutoff_hz: float | None = None, limits: tuple[float, float, float] = ISO_ZONE_LIMITS,
               **plan_kw) -> CommissioningResult:
    """Measure S, G_o and the compliance of ``axis`` on the nonlinear twin at standstill (the spin
    speed of ``p`` is set to 0), grade the peak and compare with the closed-form model.

    ``plan`` default: :func:`default_plan` (``plan_kw`` passed on).  The summary holds the measured
    ``peak_sensitivity`` (linear, max over the measured frequencies), ``peak_sensitivity_db``,
    ``peak_frequency_hz``, ``zone``, ``gain_margin_db`` and ``phase_margin_deg`` (read from the
    measured G_o between the measured points), ``model_max_diff_db`` (largest
    |20 log10 |S_meas| − 20 log10 |S_model|| over the measured frequencies), ``min_coherence``, and
    the model's own figures under ``model_…`` (peak over (0, Nyquist], margins, stability).
    """
    q = standstill(p)
    if plan is None:
        plan = default_plan(q, axis, phase0=phase0, derivative_cutoff_hz=derivative_cutoff_hz, **plan_kw)
    if abs(plan.period_s - q.control_period_s) > 1e-12 * q.control_period_s:
        raise ValueError(f"plan: sampled every {plan.period_s} s, the loop every {q.control_period_s} s")
    return analyse(q, plan, run_injection(q, plan, phase0, derivative_cutoff_hz), phase0, derivative_cutoff_hz,
                   limits)


def analyse(p: TwinParams, plan, rec: Recording, phase0: float = 0.0, derivative_cutoff_hz: float | None = None,
            limits: tuple[float, float, float] = ISO_ZONE_LIMITS) -> CommissioningResult:
    """Estimate S, G_o and the compliance from a recording of ``plan`` (offline, or the simulator's
    /amb/injection and /rotor/displacement of a run), grade the peak and compare with the model of the
    loop at standstill (``p`` at spin speed 0: at speed the loop is periodic-time-varying and the model
    its reference is the loop averaged over the shaft angle, :func:`model_params`; ``time_varying`` and
    ``model`` in the summary say which)."""
    q = model_params(p)
    loop = sampled_loop(q, phase0, derivative_cutoff_hz)
    ki = float(loop.equilibrium.k_i_n_per_a[plan.axis])
    est = estimate(rec, plan, ki)
    model = response(loop, est.frequency_hz, plan.axis)
    mag = np.abs(est.sensitivity)
    j = int(np.argmax(mag))
    m = margins_from_samples(est.frequency_hz, est.open_loop)
    ms = model_summary(q, plan.axis, phase0, derivative_cutoff_hz, limits)
    summary = {
        "axis": "xy"[plan.axis], "amplitude_a": plan.amplitude_a, "n_frequencies": len(est.frequency_hz),
        "f_min_hz": float(est.frequency_hz.min()), "f_max_hz": float(est.frequency_hz.max()),
        "spin_speed_rad_s": p.rotor.spin_speed_rad_s,
        "time_varying": p.rotor.spin_speed_rad_s != 0.0 and (p.rotor.stiffness_asymmetry_n_per_m != 0.0
                                                               or p.rotor.cubic_stiffness_asymmetry_n_per_m3 != 0.0),
        "peak_sensitivity": float(mag[j]), "peak_sensitivity_db": float(db(mag[j])),
        "peak_frequency_hz": float(est.frequency_hz[j]), "zone": iso_zone(float(mag[j]), limits),
        "gain_margin_db": m.gain_margin_db, "phase_margin_deg": m.phase_margin_deg,
        "model_max_diff_db": float(np.max(np.abs(db(est.sensitivity) - db(model.sensitivity)))),
        "min_coherence": float(est.coherence.min()), "rho_max": rec.rho_max, "k_i_n_per_a": ki,
        "low_coherence_hz": est.frequency_hz[est.coherence < LOW_COHERENCE].tolist(),
        "zone_limits": list(limits), "model": MODEL_AT_SPEED if p.rotor.spin_speed_rad_s else MODEL_AT_REST,
    }
    summary.update({f"model_{k}": v for k, v in ms.items() if k not in ("zone_limits",)})
    return CommissioningResult(est, model.sensitivity, model.open_loop, model.compliance_m_per_n, rec,
                               plan.to_dict(), summary)


def injection_options(p: TwinParams, axis: str = "x", f_min_hz: float = 5.0, f_max_hz: float = 200.0,
                      points: int = 20, amplitude_a: float | None = None, kind: str = "stepped_sine",
                      start_s: float | None = None) -> dict:
    """The simulator's ``injection_*`` options for a measurement of ``p``'s loop: each frequency settled as
    :func:`default_plan` settles it, the amplitude 2 % of the bias current unless given, the test current
    starting once the start-up transient has decayed as much (at least 0.5 s).  The simulator, and the
    analysis, make the plan from them (:func:`rotor_sim.analysis.excitation.plan_from_options`)."""
    plan = default_plan(standstill(p), AXES.index(axis), f_min_hz, f_max_hz, 1)  # its settling time
    settle = plan.segments[0].settle
    T = p.control_period_s
    amp = plan.amplitude_a if amplitude_a is None else float(amplitude_a)
    return {"injection": kind, "injection_axis": axis, "injection_amplitude_a": amp,
            "injection_f_min_hz": float(f_min_hz), "injection_f_max_hz": float(f_max_hz),
            "injection_points": int(points), "injection_settle_s": settle * T, "injection_block_s": 0.1,
            "injection_blocks": 4, "injection_start_s": max(0.5, settle * T) if start_s is None else float(start_s)}
