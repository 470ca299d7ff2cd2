"""Motion classifier: periodic-n, quasi-periodic, chaotic, transient or unbounded (pure).

:func:`classify_window` judges one window of samples; :func:`classify_series` slides windows
over a whole series and returns a :class:`Verdict`.  The rule is documented in
docs/CLASSIFIER.md; every threshold is a named constant below with its reason.

Units of the window: revolutions of the shaft when the shaft phase is known (``forced``);
otherwise periods of the dominant spectral line ("dominant revolutions"), and the period n
is then counted in those.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from rotor_monitor.motion import poincare
from rotor_monitor.motion.poincare import Section
from rotor_monitor.motion.series import MotionSeries, SeriesError, make_series
from rotor_monitor.motion.spectrum import SpectrumResult, analyse
from rotor_monitor.motion.zero_one import zero_one_test

# -- windows --------------------------------------------------------------------------------
#: Default window, revolutions.  128 holds >= 10 repetitions of the longest period named (12),
#: so the long-lag return test (lag ≈ 64) spans >= 5 periods; it gives the 0-1 test 128 section
#: points (n_cut = 12), on which the windows of tests/test_classifier_synthetic.py give
#: K >= 0.97 when chaotic and K <= 0.22 when quasi-periodic (stroboscopic section; up to 0.56
#: on crossing sections, where the broadband share decides); and a spectral resolution of
#: Ω/128, so the lines of a period-12 family (Ω/12 apart) are 10.7 bins apart, more than a
#: line's ±5 bins.  At the default rig's 65 Hz it is 2.0 s of data.
WINDOW_REV = 128
#: Default hop, revolutions: a new verdict every 32 revolutions (0.5 s at 65 Hz), each sample
#: seen by four windows.
HOP_REV = 32
#: Shortest window accepted, revolutions (the 0-1 test needs 32 points, the period test 3
#: repetitions: periods up to 10 are still found).
MIN_WINDOW_REV = 32
#: Without a shaft phase, the dominant line sets the window unit only if it holds at least
#: 10 % of the power; on a continuous spectrum the strongest bin is a random feature.
DOMINANT_SHARE = 0.1
#: Section points kept in each window's evidence (the latest ones; the count is complete).
POINTS_IN_EVIDENCE = 64

# -- periodicity ----------------------------------------------------------------------------
#: Longest period looked for in general, revolutions (the periods the paper reports go up to 10).
PERIOD_MAX = 12
#: Longest period looked for when the return tolerance is at most LONG_PERIOD_TOL (clean data,
#: e.g. the twin's own output, where rub windows hold orbits of period 13–59).  The chance that
#: a torus section returns within the tolerance by accident at some lag n <= N grows like
#: N × tolerance; at 1 % noise (tolerance ≈ 0.04) N = 12 is the limit, at 1e-2 N = 64 still
#: leaves the long lag (>= 2 n for n > 12, :func:`poincare.find_period`) to reject the rest.
PERIOD_MAX_LONG = 64
LONG_PERIOD_TOL = 1e-2
#: The return tolerance is adapted to each window (:func:`return_tolerance`): a period-n
#: return distance (90th percentile of |P(j+n) − P(j)|, in orbit rms radii) must be below
#: NOISE_MARGIN × RAYLEIGH_Q90 × e, where e is the estimated error of one section point: the
#: white noise per sample (the spectrum's median bin) and the interpolation error bound of the
#: lines, added in quadrature.  Two points with independent errors of rms e differ by a
#: Rayleigh-distributed distance whose 90th percentile is √(2 ln 10) e = 2.15 e.  The margin 2
#: puts the tolerance at twice the expected statistic (the 90th percentile of >= 32 pairs
#: scatters by ~15 %): 1 % noise gives ≈ 0.043.
RAYLEIGH_Q90 = float(np.sqrt(2 * np.log(10)))
NOISE_MARGIN = 2.0
#: Floor of the tolerance: 1e-4 of the orbit radius, for noise-free data.  The twin's settled
#: periodic orbits repeat to 1e-12 of their radius in its dense output (section-locked
#: samples), and the structure to be resolved there (light-rub chaos, period-n rub orbits, a
#: torus just born from a period-1 orbit) starts at a few 1e-4; 8 decades above round-off
#: leave room for orbits still settling at a Floquet multiplier close to 1.
TOL_MIN = 1e-4
#: Ceiling of the tolerance: 0.1 of the orbit radius, the closest a quasi-periodic section of
#: the synthetic set comes to a period-n return away from a resonance.  Noise of 2.3 % of the
#: orbit radius reaches it; periodic windows fail once the statistic itself (2.15 × noise)
#: passes it, from ≈ 4.5 % (docs/CLASSIFIER.md §7: 8 of 8 right at 3 %, 4 of 8 at 5 %).
TOL_MAX = 0.1
#: Cluster radius for the cluster count (evidence), in units of the return tolerance: twice
#: it, so the noisy repeats of one periodic point fall into one cluster.
CLUSTER_FACTOR = 2.0

# -- quasi-periodic versus chaotic ------------------------------------------------------------
#: 0-1 test: K above 0.5 means diffusive translation variables, i.e. chaos (K -> 1 for chaos,
#: -> 0 for regular motion; 0.5 is the midpoint, and the measured groups are far from it).
K_CHAOTIC = 0.5
#: A chaotic window must also have broadband power: at least NOISE_BROADBAND_FACTOR = 5x the
#: share of the measured white-noise floor (the spectrum's median bin), so that a noise-pushed K
#: on a line spectrum cannot make chaos (at 1 % noise: 5e-4) ...
NOISE_BROADBAND_FACTOR = 5.0
#: ... and at least BROADBAND_MIN_CHAOS in any case, for noise-free data: on the twin's own
#: output (bench/classifier_agreement.py, docs/CLASSIFIER.md §6) every torus window with
#: K >= 0.5 has B < 1e-5, and 93 % of the light-rub chaos windows have B >= 1e-5 (a thin
#: margin, chosen on that data; the rest is reported quasi-periodic).
BROADBAND_MIN_CHAOS = 1e-5
#: A continuous spectrum holding 1e-3 of the power, and at least BROADBAND_NOISE_RATIO = 10x
#: the white-noise floor's share, is chaos even if K is low.  A line spectrum plus white noise
#: has B ≈ the noise share (the noise outside the lines; <= 2x measured on the synthetic set),
#: so the ratio cannot be reached by noise; the twin's tori measure B <= 3e-4 at a ratio <= 6,
#: its large-amplitude chaos (the up-sweep at σ = 0.9–1.1, whose section rotates like a torus
#: and gives K ≈ 0.1) B >= 1.5e-3 at a ratio >= 20.
BROADBAND_CHAOTIC = 1e-3
BROADBAND_NOISE_RATIO = 10.0
#: ... and a continuous spectrum holding 5 % of the power is chaos whatever the floor: a
#: chaotic continuum that reaches the median bin (Duffing, Lorenz: B ≈ 0.1–0.3) raises the
#: measured floor with it, while white noise would need 22 % of the orbit radius to reach it.
BROADBAND_CHAOTIC_ANY = 0.05

# -- transient and unbounded ---------------------------------------------------------------
#: Segments per window for the envelope (rms radius about each segment's own mean).
N_SEGMENTS = 8
#: Envelope trend: Kendall's τ over the segments at least 0.7 (a random sequence of 8 reaches
#: it with probability < 1 %; chaotic amplitude bursts are not monotonic) ...
TREND_TAU = 0.7
#: ... and a change of at least 25 % between the first and last segment.
TREND_CHANGE = 1.25
#: Growth that does not slow down and exceeds 2x over one window is divergence: the
#: increase over the last quarter is at least half the average quarter increase.
GROWTH_UNBOUNDED = 2.0
#: r/c0 beyond 2 means the rotor is a whole clearance inside the stator: the contact model
#: is left and the motion is treated as divergent.
RHO_UNBOUNDED = 2.0

#: Settling (transient into a period-n orbit): the second half of the window is period-n
#: while the first half's return distance (lag n or its long lag) is at least twice the period
#: tolerance.  A stationary near-resonant quasi-periodic section is equally close to periodic
#: in both halves, so it cannot meet both conditions except by a factor-2 fluke.
SETTLE_FACTOR = 2.0

CLASSES = ("periodic", "quasi-periodic", "chaotic", "transient", "unbounded")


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


@dataclass(frozen=True)
class WindowResult:
    """Class of one window, with its confidence in [0, 1] and the evidence."""

    t_start: float
    t_end: float
    cls: str
    period: int | None
    confidence: float
    reason: str
    evidence: Evidence

    def to_dict(self) -> dict:
        return {"t_start": self.t_start, "t_end": self.t_end, "class": self.cls, "period": self.period,
                "confidence": self.confidence, "reason": self.reason, "evidence": self.evidence.to_dict()}


@dataclass(frozen=True)
class Verdict:
    """Whole-series class: exactly one of :data:`CLASSES`, the period for periodic motion."""

    cls: str
    period: int | None
    confidence: float
    reason: str
    forced: bool
    window_rev: float
    hop_rev: float
    skipped_transient: int
    rub_fraction: float | None
    windows: list[WindowResult] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"class": self.cls, "period": self.period, "confidence": self.confidence, "reason": self.reason,
                "forced": self.forced, "window_rev": self.window_rev, "hop_rev": self.hop_rev,
                "skipped_transient_windows": self.skipped_transient, "rub_fraction": self.rub_fraction,
                "windows": [w.to_dict() for w in self.windows]}


# -- helpers ------------------------------------------------------------------------------
def _clip01(v: float) -> float:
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


def _uniform(series: MotionSeries, slopes: np.ndarray) -> tuple[np.ndarray, float]:
    """z on a uniform grid (resampled with the section's interpolant if the steps vary > 0.1 %)."""
    dt = np.diff(series.t)
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) <= 1e-3 * h:
        return series.z, h
    tq = series.t[0] + h * np.arange(int((series.t[-1] - series.t[0]) / h) + 1)
    zq, _ = poincare.interpolate(series.t, series.z, slopes, tq)
    return zq, h


def _orbit_period_in_dominant(points_t: np.ndarray, m: int, f_dom: float) -> int:
    """Crossing section with period m: the orbit period in periods of the dominant line."""
    if len(points_t) <= m or f_dom == 0:
        return max(1, m)
    T = float(np.median(points_t[m:] - points_t[:-m]))
    return max(1, int(round(T * abs(f_dom))))


# -- one window -----------------------------------------------------------------------------
def classify_window(series: MotionSeries, phase0: float = 0.0, section: Section | None = None,
                    slopes: np.ndarray | None = None) -> WindowResult:
    """Classify one window of samples.

    Parameters
    ----------
    series : the window's samples
    phase0 : rad, section phase (forced data only)
    section : the section of (at least) this window, optional; computed when absent
    slopes : node slopes of ``series`` (see :func:`poincare.node_slopes`), optional
    """
    slopes = poincare.node_slopes(series) if slopes is None else slopes
    if section is None:
        section = poincare.stroboscopic(series, phase0, slopes) if series.forced \
            else poincare.crossing_section(series, slopes)
    t0, t1 = float(series.t[0]), float(series.t[-1])
    in_win = (section.t >= t0) & (section.t <= t1)
    P, Pt = section.z[in_win], section.t[in_win]
    z = series.z
    scale = float(np.sqrt(np.mean(np.abs(z - z.mean()) ** 2)))
    zu, dt = _uniform(series, slopes)
    f_sync = None
    if series.forced:
        f_sync = float((series.phase[-1] - series.phase[0]) / (t1 - t0) / (2 * np.pi))
    spec = analyse(zu, dt, f_sync)
    rev_hz = f_sync if f_sync else abs(spec.dominant_hz)
    n_rev = (t1 - t0) * rev_hz if rev_hz else float(len(P))
    rho = None if series.air_gap_m is None else np.abs(z) / series.air_gap_m
    rub = None if rho is None else float(np.mean(rho > 1.0))
    rho_max = None if rho is None else float(rho.max())
    env = envelope(series)
    tau = kendall_tau(env)
    err, tol = return_tolerance(spec, scale, section.interpolation_weight(in_win))
    n_max = PERIOD_MAX_LONG if tol <= LONG_PERIOD_TOL else PERIOD_MAX
    per = poincare.find_period(P, scale, n_max, tol)
    settles = None
    if per.period is None and len(P) >= 2 * MIN_WINDOW_REV:
        # settling: the second half is periodic while the first half clearly is not (a
        # near-resonant quasi-periodic section is equally close to periodic in both halves)
        first, second = P[:len(P) // 2], P[len(P) // 2:]
        n_half = poincare.find_period(second, scale, n_max, tol).period
        if n_half is not None:
            lag = n_half * max(1, (len(first) // 2) // n_half)
            d_first = max(poincare.return_distance(first, n_half), poincare.return_distance(first, lag))
            if d_first >= SETTLE_FACTOR * tol * scale:
                settles = n_half
    K = zero_one_test(P).K if len(P) else float("nan")
    clusters = poincare.cluster_count(P, CLUSTER_FACTOR * tol * scale) if scale > 0 else min(1, len(P))
    keep = P[-POINTS_IN_EVIDENCE:]
    ev = Evidence(
        n_revolutions=float(n_rev), section_kind=section.kind, n_section_points=int(len(P)),
        section_points=[[float(p.real), float(p.imag)] for p in keep], cluster_count=int(clusters),
        return_distance=per.distance, long_return_distance=per.long_distance if per.period else None,
        return_distances=per.distances, return_tolerance=tol, point_error=err,
        zero_one_K=None if np.isnan(K) else float(K),
        broadband=spec.broadband, spectrum=spec, scale_m=scale, envelope_m=[float(e) for e in env],
        envelope_trend=tau, rub_fraction=rub, rho_max=rho_max, settles_to_period=settles,
        section_period=per.period)
    cls, period, conf, reason = decide(ev, per.period)
    if cls == "periodic" and not series.forced:
        period = _orbit_period_in_dominant(Pt, period, spec.dominant_hz)
    return WindowResult(t0, t1, cls, period, conf, reason, ev)


def return_tolerance(spec: SpectrumResult, scale: float, weight: float = 1.0) -> tuple[float, float]:
    """(e, tolerance): the estimated error of one section point and the period-return
    tolerance of a window, both in orbit rms radii (the rule at :data:`NOISE_MARGIN`).
    ``weight``: the section points' interpolation error relative to the spectrum's midpoint
    bound (:meth:`poincare.Section.interpolation_weight`; 0 when every point falls on a sample)."""
    if not scale > 0:
        return 0.0, TOL_MIN
    e = float(np.hypot(spec.noise_rms / scale, weight * spec.interpolation_error))
    return e, float(min(TOL_MAX, max(TOL_MIN, NOISE_MARGIN * RAYLEIGH_Q90 * e)))


def _growth(env: np.ndarray) -> tuple[float, str] | None:
    """(confidence, reason) when an envelope grows without slowing down, else None."""
    e0, e1 = max(env[0], 1e-300), max(env[-1], 1e-300)
    growth = e1 / e0
    q = max(1, len(env) // 4)
    last_inc = env[-1] - env[-1 - q]
    mean_inc = (env[-1] - env[0]) / ((len(env) - 1) / q)
    if kendall_tau(env) >= TREND_TAU and growth >= GROWTH_UNBOUNDED and last_inc >= 0.5 * mean_inc:
        conf = 0.5 + 0.5 * _clip01(np.log(growth / GROWTH_UNBOUNDED) / np.log(GROWTH_UNBOUNDED))
        return conf, f"envelope grew {growth:.3g}x without slowing down"
    return None


def broadband_min(ev: Evidence) -> float:
    """Broadband share a chaotic window needs besides K: 5x the noise floor's share, at least
    :data:`BROADBAND_MIN_CHAOS`."""
    return max(BROADBAND_MIN_CHAOS, min(BROADBAND_CHAOTIC_ANY, NOISE_BROADBAND_FACTOR * ev.spectrum.noise_share))


def _continuous(ev: Evidence) -> bool:
    """Whether the broadband share alone makes a non-periodic window chaotic."""
    B = ev.broadband
    return B >= BROADBAND_CHAOTIC_ANY or (B >= BROADBAND_CHAOTIC
                                          and B >= BROADBAND_NOISE_RATIO * ev.spectrum.noise_share)


def decide(ev: Evidence, period: int | None) -> tuple[str, int | None, float, str]:
    """The decision rule (docs/CLASSIFIER.md): (class, period, confidence, reason)."""
    env = np.array(ev.envelope_m)
    e0, e1 = max(env[0], 1e-300), max(env[-1], 1e-300)
    # 1. unbounded
    if ev.rho_max is not None and ev.rho_max > RHO_UNBOUNDED:
        return "unbounded", None, 1.0, f"r/c0 reached {ev.rho_max:.3g} > {RHO_UNBOUNDED:g}"
    growth = e1 / e0
    growing = _growth(env)
    if growing is not None:
        return "unbounded", None, growing[0], growing[1]
    # 2. a motionless rotor is a (trivial) period-1 orbit
    if ev.scale_m == 0.0:
        return "periodic", 1, 1.0, "no motion about the mean position"
    # 3. transient: a monotonic envelope trend
    change = max(growth, 1 / growth)
    if abs(ev.envelope_trend) >= TREND_TAU and change >= TREND_CHANGE:
        conf = 0.5 + 0.5 * min(_clip01((abs(ev.envelope_trend) - TREND_TAU) / (1 - TREND_TAU)),
                               _clip01(np.log(change / TREND_CHANGE) / np.log(TREND_CHANGE)))
        word = "grew" if growth > 1 else "decayed"
        return "transient", None, conf, f"envelope {word} {change:.3g}x monotonically (tau {ev.envelope_trend:.2f})"
    if period is None and ev.settles_to_period is not None:
        return "transient", None, 0.75, (f"not periodic over the window, but its second half is "
                                         f"period-{ev.settles_to_period}: settling")
    # 4. periodic
    tol = ev.return_tolerance
    if period is not None:
        d = max(ev.return_distance, ev.long_return_distance or 0.0)
        conf = 0.5 + 0.5 * _clip01(1 - d / tol)
        return "periodic", period, conf, (f"section returns after {period} points within {d:.3g} "
                                          f"(tol {tol:.3g}) of the orbit rms radius")
    # 5. quasi-periodic or chaotic (bounded, stationary, not periodic)
    K = ev.zero_one_K
    B = ev.broadband
    b_min = broadband_min(ev)
    m_p = _clip01(ev.return_distance / tol - 1)  # how clearly not periodic
    if K is None:  # too few section points for the 0-1 test: the spectrum alone decides
        if _continuous(ev):
            return "chaotic", None, 0.5 * (0.5 + 0.5 * m_p), f"continuous spectrum, broadband {B:.3g} (no 0-1 test)"
        return "quasi-periodic", None, 0.5 * (0.5 + 0.5 * m_p), f"not periodic, broadband {B:.3g} (no 0-1 test)"
    continuous = _continuous(ev)
    if (K >= K_CHAOTIC and B >= b_min) or continuous:
        m_k = _clip01((K - K_CHAOTIC) / (1 - K_CHAOTIC))
        m_b = _clip01(np.log10(max(B, 1e-300) / b_min) / 2)
        m = max(m_k, m_b) if continuous else min(m_k, m_b)
        return "chaotic", None, 0.5 + 0.5 * min(m, m_p), (f"0-1 test K = {K:.2f}, broadband {B:.3g} "
                                                          f"(min {b_min:.2g})")
    m_k = _clip01((K_CHAOTIC - K) / K_CHAOTIC)
    m_b = _clip01(np.log10(b_min / max(B, 1e-300)) / 2)
    return "quasi-periodic", None, 0.5 + 0.5 * min(m_p, max(m_k, m_b)), (
        f"not periodic; 0-1 test K = {K:.2f}, broadband {B:.3g}, {len(ev.spectrum.bases_hz)} base "
        f"frequenc{'y' if len(ev.spectrum.bases_hz) == 1 else 'ies'}")


# -- whole series ---------------------------------------------------------------------------
def _window_bounds(series: MotionSeries, section: Section, window: float, hop: float):
    """(i0, i1) sample ranges of the windows, and the revolution frequency used (Hz)."""
    t = series.t
    if series.forced:
        ph = series.phase
        rev = (ph - ph[0]) / (2 * np.pi)
        total = rev[-1]
        rev_hz = total / (t[-1] - t[0])
        grid = rev
    else:
        # the unit is the period of the dominant line if there is one (a line holding at least
        # DOMINANT_SHARE of the power, with MIN_WINDOW_REV periods in the series); otherwise
        # (a continuous spectrum, e.g. the Lorenz attractor) the mean time between crossings
        spec = analyse(*_uniform(series, poincare.node_slopes(series)))
        span = t[-1] - t[0]
        rev_hz = abs(spec.dominant_hz)
        share = spec.peaks[0].power_fraction if spec.peaks else 0.0
        if (share < DOMINANT_SHARE or rev_hz * span < MIN_WINDOW_REV) and len(section.t) > 1:
            rev_hz = (len(section.t) - 1) / (section.t[-1] - section.t[0])
        grid = (t - t[0]) * rev_hz
        total = grid[-1]
    if total < MIN_WINDOW_REV:
        unit = "revolutions" if series.forced else "periods of the dominant frequency"
        raise SeriesError(f"t: the series spans {total:.1f} {unit}; at least {MIN_WINDOW_REV} are needed")
    if total <= window:
        return [(0, len(t))], rev_hz
    starts = list(np.arange(0.0, total - window + 1e-9, hop))
    if starts[-1] + window < total - 1e-9:
        starts.append(total - window)
    bounds = []
    for s in starts:
        i0, i1 = np.searchsorted(grid, [s, s + window])
        bounds.append((int(i0), int(min(i1 + 1, len(t)))))
    return bounds, rev_hz


def classify_series(series: MotionSeries, window_rev: float = WINDOW_REV, hop_rev: float = HOP_REV,
                    phase0: float = 0.0) -> Verdict:
    """Classify every window and give the whole-series verdict.

    The verdict (docs/CLASSIFIER.md §4): "unbounded" if the last window is, or if the whole
    series' envelope grows 2x without slowing down; otherwise, after dropping the leading run
    of transient windows, the most frequent class of the remaining windows (a tie goes to the
    class seen last); "transient" if nothing remains.  The period is the most frequent period
    of the periodic windows (a tie goes to the latest); a periodic verdict whose latest run of
    windows drifts over its whole span (:func:`_series_drift` > their median return
    tolerance) becomes "quasi-periodic".
    """
    if not window_rev >= MIN_WINDOW_REV:
        raise SeriesError(f"window: {window_rev!r} revolutions; at least {MIN_WINDOW_REV} are needed")
    if not hop_rev > 0:
        raise SeriesError(f"hop: expected a positive number of revolutions, got {hop_rev!r}")
    slopes = poincare.node_slopes(series)
    section = poincare.stroboscopic(series, phase0, slopes) if series.forced \
        else poincare.crossing_section(series, slopes)
    bounds, _ = _window_bounds(series, section, float(window_rev), float(hop_rev))
    windows = [classify_window(series.slice(i0, i1), phase0, section, slopes[i0:i1]) for i0, i1 in bounds]
    rub = None
    if series.air_gap_m is not None:
        rub = float(np.mean(np.abs(series.z) / series.air_gap_m > 1.0))
    common = dict(forced=series.forced, window_rev=float(window_rev), hop_rev=float(hop_rev), rub_fraction=rub,
                  windows=windows)
    last = windows[-1]
    if last.cls == "unbounded":
        return Verdict("unbounded", None, last.confidence, "the last window diverges: " + last.reason,
                       skipped_transient=0, **common)
    if len(windows) > 1:  # steady (e.g. linear) growth slows down relative to each window
        growing = _growth(envelope(series))
        if growing is not None:
            return Verdict("unbounded", None, growing[0], "over the whole series the " + growing[1],
                           skipped_transient=0, **common)
    skip = 0
    while skip < len(windows) and windows[skip].cls == "transient":
        skip += 1
    rest = windows[skip:]
    if not rest:
        return Verdict("transient", None, float(np.mean([w.confidence for w in windows])),
                       "every window is transient", skipped_transient=skip, **common)
    votes = Counter(w.cls for w in rest)
    top = max(votes.values())
    cls = next(w.cls for w in reversed(rest) if votes[w.cls] == top)
    agree = [w for w in rest if w.cls == cls]
    period = None
    if cls == "periodic":
        pv = Counter(w.period for w in agree)
        ptop = max(pv.values())
        period = next(w.period for w in reversed(agree) if pv[w.period] == ptop)
    conf = len(agree) / len(rest) * float(np.mean([w.confidence for w in agree]))
    reason = (f"{len(agree)} of {len(rest)} windows after {skip} leading transient window(s); "
              f"latest: {agree[-1].reason}")
    if cls == "periodic":
        run = []  # the latest contiguous run of windows with this period
        for w in reversed(rest):
            if w.cls == "periodic" and w.period == period:
                run.append(w)
            elif run:
                break
        drift = _series_drift(section, run[::-1])
        tol = float(np.median([w.evidence.return_tolerance for w in run]))
        if drift is not None and drift > tol:
            return Verdict("quasi-periodic", None, 0.5 + 0.5 * _clip01(drift / tol - 1),
                           f"{len(agree)} of {len(rest)} windows are period-{period}, but over the series the "
                           f"section drifts {drift:.3g} (> {tol:.3g}) of the orbit radius: a rotation "
                           f"number near a ratio p/{period}", skipped_transient=skip, **common)
    return Verdict(cls, period, conf, reason, skipped_transient=skip, **common)


def _series_drift(section: Section, agree: list[WindowResult]) -> float | None:
    """Long-lag return distance of the section over the span of a run of periodic windows.

    Each window checks its own long lag (≈ half a window); a quasi-periodic rotation number
    within that resolution of p/n passes it.  The verdict repeats the check over the whole
    span of the latest run of agreeing windows with a lag of about three quarters of it (at
    least 10 point pairs), so a slow drift along the torus shows up.  None when the span adds
    nothing (a single window).
    """
    m = Counter(w.evidence.section_period for w in agree).most_common(1)[0][0]
    if m is None or len(agree) < 2:
        return None
    t0, t1 = min(w.t_start for w in agree), max(w.t_end for w in agree)
    P = section.between(t0, t1 + 1e-12)
    lag = m * ((len(P) - max(10, len(P) // 4)) // m)
    if lag <= max(w.evidence.n_section_points for w in agree) // 2:
        return None
    scale = float(np.median([w.evidence.scale_m for w in agree]))
    return poincare.return_distance(P, lag) / scale if scale > 0 else None


def classify(t, x, y, *, vx=None, vy=None, phase=None, omega=None, air_gap_m=None, window_rev=WINDOW_REV,
             hop_rev=HOP_REV, phase0: float = 0.0) -> Verdict:
    """Validate arrays (see :func:`rotor_monitor.motion.series.make_series`) and classify them."""
    return classify_series(make_series(t, x, y, vx, vy, phase, omega, air_gap_m), window_rev, hop_rev, phase0)
