"""The decision rule of one window (docs/CLASSIFIER.md §3): the evidence a window's class rests
on, and the class, period, confidence and reason drawn from it.

The steps, first match wins: unbounded, motionless, transient (a monotonic envelope trend or
settling into a period), periodic, then chaotic or quasi-periodic.  The reasons of every
threshold are in docs/CLASSIFIER.md §3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotor_monitor.motion.series import MotionSeries
from rotor_monitor.motion.spectrum import SpectrumResult

#: The classes a window or a series can get.
CLASSES = ("periodic", "quasi-periodic", "chaotic", "transient", "unbounded")

# -- quasi-periodic versus chaotic (docs/CLASSIFIER.md §3) -----------------------------------
#: 0-1 test: K above this is chaos, with enough broadband power (§3, "K ≥ 0.5").
K_CHAOTIC = 0.5
#: With K, a chaotic window needs B >= this x the noise share (§3, "B ≥ 5 N_s with K") ...
NOISE_BROADBAND_FACTOR = 5.0
#: On denoised samples the factor is this (§3, "B ≥ N_s left after denoising"): the white noise
#: the denoiser leaves lies in the kept line bins, so lines plus noise give B below it.
DENOISED_BROADBAND_FACTOR = 1.0
#: ... and at least this, for noise-free data (§3, "B ≥ 5 N_s with K").
BROADBAND_MIN_CHAOS = 1e-5
#: B >= BROADBAND_CHAOTIC at >= BROADBAND_NOISE_RATIO x the noise share is chaos alone (§3, "B alone").
BROADBAND_CHAOTIC = 1e-3
BROADBAND_NOISE_RATIO = 10.0
#: B >= this is chaos whatever the noise floor (§3, "B alone").
BROADBAND_CHAOTIC_ANY = 0.05

# -- transient and unbounded (docs/CLASSIFIER.md §3) -----------------------------------------
#: Segments per window for the envelope (rms radius about each segment's own mean; §2).
N_SEGMENTS = 8
#: Envelope trend: Kendall's τ over the segments at least this ... (§3, "Envelope τ ≥ 0.7")
TREND_TAU = 0.7
#: ... and a change of at least this factor between the first and last segment (same bullet).
TREND_CHANGE = 1.25
#: Envelope growth (not slowing down) over one window that is divergence (§3, "Growth ≥ 2×").
GROWTH_UNBOUNDED = 2.0
#: r/c0 beyond which the motion is divergent (§3, "r/c0 > 2").
RHO_UNBOUNDED = 2.0
#: A spin speed that changes by more than this share over a window (a run-up or a coast-down) makes
#: the window a transient (§3): the forcing m e Ω² moves with it (a growing envelope is no divergence),
#: and its lines sweep across the spectrum (a smeared section and a broadband spectrum are no chaos).
SPEED_RAMP = 0.05


@dataclass(frozen=True)
class Evidence:
    """What a window's class rests on (lengths in m; distances in orbit rms radii)."""

    n_revolutions: float
    section_kind: str
    n_section_points: int
    section_points: list[list[float]]
    cluster_count: int
    return_distance: float
    long_return_distance: float | None
    return_distances: list[float]
    return_tolerance: float
    point_error: float
    zero_one_K: float | None
    broadband: float
    spectrum: SpectrumResult
    scale_m: float
    envelope_m: list[float]
    envelope_trend: float
    rub_fraction: float | None
    rho_max: float | None
    settles_to_period: int | None = None
    section_period: int | None = None
    denoised: bool = False  # the section and spectrum are of the denoised samples (§2, "Denoising")
    speed_change: float | None = None  # |Ω_last − Ω_first| / Ω over the window's quarters; None: no phase

    def to_dict(self) -> dict:
        def fin(v):
            return None if v is None or not np.isfinite(v) else float(v)
        return {
            "n_revolutions": self.n_revolutions, "section_kind": self.section_kind,
            "n_section_points": self.n_section_points, "section_points": self.section_points,
            "cluster_count": self.cluster_count, "return_distance": fin(self.return_distance),
            "long_return_distance": fin(self.long_return_distance),
            "return_distances": [fin(d) for d in self.return_distances],
            "return_tolerance": fin(self.return_tolerance), "point_error": fin(self.point_error),
            "zero_one_K": fin(self.zero_one_K), "broadband": self.broadband,
            "spectrum": self.spectrum.to_dict(), "scale_m": self.scale_m,
            "envelope_m": self.envelope_m, "envelope_trend": self.envelope_trend,
            "rub_fraction": self.rub_fraction, "rho_max": self.rho_max,
            "settles_to_period": self.settles_to_period, "section_period": self.section_period,
        }


# -- helpers ------------------------------------------------------------------------------
def clip01(v: float) -> float:
    return float(min(1.0, max(0.0, v)))


def kendall_tau(v) -> float:
    """Kendall's τ of a sequence against its index (ties count zero)."""
    v = np.asarray(v, float)
    d = np.sign(v[None, :] - v[:, None])
    iu = np.triu_indices(len(v), 1)
    n = len(iu[0])
    return float(d[iu].sum() / n) if n else 0.0


def envelope(series: MotionSeries, n_seg: int = N_SEGMENTS) -> np.ndarray:
    """rms radius about each segment's own mean, for ``n_seg`` equal-time segments (m)."""
    edges = np.linspace(series.t[0], series.t[-1], n_seg + 1)
    idx = np.searchsorted(series.t, edges)
    idx[-1] = len(series.t)
    out = []
    for a, b in zip(idx[:-1], idx[1:]):
        seg = series.z[a:max(b, a + 1)]
        out.append(float(np.sqrt(np.mean(np.abs(seg - seg.mean()) ** 2))))
    return np.array(out)


def unbounded_growth(env: np.ndarray) -> tuple[float, str] | None:
    """(confidence, reason) when an envelope grows without slowing down, else None."""
    e0, e1 = max(env[0], 1e-300), max(env[-1], 1e-300)
    growth = e1 / e0
    q = max(1, len(env) // 4)
    last_inc = env[-1] - env[-1 - q]
    mean_inc = (env[-1] - env[0]) / ((len(env) - 1) / q)
    if kendall_tau(env) >= TREND_TAU and growth >= GROWTH_UNBOUNDED and last_inc >= 0.5 * mean_inc:
        conf = 0.5 + 0.5 * clip01(np.log(growth / GROWTH_UNBOUNDED) / np.log(GROWTH_UNBOUNDED))
        return conf, f"envelope grew {growth:.3g}x without slowing down"
    return None


def broadband_min(ev: Evidence) -> float:
    """Broadband share a chaotic window needs besides K: 5x the noise floor's share, at least
    :data:`BROADBAND_MIN_CHAOS` (1x the noise left, :data:`DENOISED_BROADBAND_FACTOR`, on denoised samples)."""
    factor = DENOISED_BROADBAND_FACTOR if ev.denoised else NOISE_BROADBAND_FACTOR
    return max(BROADBAND_MIN_CHAOS, min(BROADBAND_CHAOTIC_ANY, factor * ev.spectrum.noise_share))


def _continuous(ev: Evidence) -> bool:
    """Whether the broadband share alone makes a non-periodic window chaotic."""
    B = ev.broadband
    return B >= BROADBAND_CHAOTIC_ANY or (B >= BROADBAND_CHAOTIC
                                          and B >= BROADBAND_NOISE_RATIO * ev.spectrum.noise_share)


def decide(ev: Evidence, period: int | None) -> tuple[str, int | None, float, str]:
    """The decision rule (docs/CLASSIFIER.md §3): (class, period, confidence, reason)."""
    env = np.array(ev.envelope_m)
    e0, e1 = max(env[0], 1e-300), max(env[-1], 1e-300)
    # 1. unbounded
    if ev.rho_max is not None and ev.rho_max > RHO_UNBOUNDED:
        return "unbounded", None, 1.0, f"r/c0 reached {ev.rho_max:.3g} > {RHO_UNBOUNDED:g}"
    growth = e1 / e0
    if ev.speed_change is not None and ev.speed_change > SPEED_RAMP:  # not a steady regime
        conf = 0.5 + 0.5 * clip01((ev.speed_change - SPEED_RAMP) / SPEED_RAMP)
        return "transient", None, conf, (f"the spin speed changed by {100 * ev.speed_change:.0f} % over the window "
                                         "(a run-up or coast-down: the steady classes need a constant speed)")
    growing = unbounded_growth(env)
    if growing is not None:
        return "unbounded", None, growing[0], growing[1]
    # 2. a motionless rotor is a (trivial) period-1 orbit
    if ev.scale_m == 0.0:
        return "periodic", 1, 1.0, "no motion about the mean position"
    # 3. transient: a monotonic envelope trend
    change = max(growth, 1 / growth)
    if abs(ev.envelope_trend) >= TREND_TAU and change >= TREND_CHANGE:
        conf = 0.5 + 0.5 * min(clip01((abs(ev.envelope_trend) - TREND_TAU) / (1 - TREND_TAU)),
                               clip01(np.log(change / TREND_CHANGE) / np.log(TREND_CHANGE)))
        word = "grew" if growth > 1 else "decayed"
        return "transient", None, conf, f"envelope {word} {change:.3g}x monotonically (tau {ev.envelope_trend:.2f})"
    if period is None and ev.settles_to_period is not None:
        return "transient", None, 0.75, (f"not periodic over the window, but its second half is "
                                         f"periodic-{ev.settles_to_period}: settling")
    # 4. periodic
    tol = ev.return_tolerance
    if period is not None:
        d = max(ev.return_distance, ev.long_return_distance or 0.0)
        conf = 0.5 + 0.5 * clip01(1 - d / tol)
        return "periodic", period, conf, (f"section returns after {period} points within {d:.3g} "
                                          f"(tol {tol:.3g}) of the orbit rms radius")
    # 5. quasi-periodic or chaotic (bounded, stationary, not periodic)
    K = ev.zero_one_K
    B = ev.broadband
    b_min = broadband_min(ev)
    m_p = clip01(ev.return_distance / tol - 1)  # how clearly not periodic
    if K is None:  # too few section points for the 0-1 test: the spectrum alone decides
        if _continuous(ev):
            return "chaotic", None, 0.5 * (0.5 + 0.5 * m_p), f"continuous spectrum, broadband {B:.3g} (no 0-1 test)"
        return "quasi-periodic", None, 0.5 * (0.5 + 0.5 * m_p), f"not periodic, broadband {B:.3g} (no 0-1 test)"
    continuous = _continuous(ev)
    if (K >= K_CHAOTIC and B >= b_min) or continuous:
        m_k = clip01((K - K_CHAOTIC) / (1 - K_CHAOTIC))
        m_b = clip01(np.log10(max(B, 1e-300) / b_min) / 2)
        m = max(m_k, m_b) if continuous else min(m_k, m_b)
        return "chaotic", None, 0.5 + 0.5 * min(m, m_p), (f"0-1 test K = {K:.2f}, broadband {B:.3g} "
                                                          f"(min {b_min:.2g})")
    m_k = clip01((K_CHAOTIC - K) / K_CHAOTIC)
    m_b = clip01(np.log10(b_min / max(B, 1e-300)) / 2)
    return "quasi-periodic", None, 0.5 + 0.5 * min(m_p, max(m_k, m_b)), (
        f"not periodic; 0-1 test K = {K:.2f}, broadband {B:.3g}, {len(ev.spectrum.bases_hz)} base "
        f"frequenc{'y' if len(ev.spectrum.bases_hz) == 1 else 'ies'}")
