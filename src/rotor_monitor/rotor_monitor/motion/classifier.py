"""Motion classifier: periodic-n, quasi-periodic, chaotic, transient or unbounded.

:func:`classify_window` measures one window of samples (docs/CLASSIFIER.md §2) and judges it
by the rule of :mod:`.window_rule` (§3) with the return tolerance of :mod:`.tolerance`;
:func:`classify_series` slides windows over a whole series and returns a :class:`Verdict`
(§4).  :data:`CLASSES` and :class:`Evidence` are importable from here too.

Units of the window: revolutions of the shaft when the shaft phase is known (``forced``);
otherwise periods of the dominant spectral line ("dominant revolutions"), and the period n
is then counted in those.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np

from rotor_monitor.motion import poincare
from rotor_monitor.motion.denoise import denoise, noise_rms
from rotor_monitor.motion.poincare import Section
from rotor_monitor.motion.series import MotionSeries, SeriesError, make_series
from rotor_monitor.motion.spectrum import analyse
from rotor_monitor.motion.tolerance import longest_period, return_tolerance
from rotor_monitor.motion.window_rule import CLASSES, Evidence, clip01, decide, envelope, kendall_tau, unbounded_growth
from rotor_monitor.motion.window_vote import WindowVote, class_name
from rotor_monitor.motion.zero_one import zero_one_test

__all__ = ["CLASSES", "HOP_REV", "WINDOW_REV", "Evidence", "Verdict", "WindowResult", "classify", "classify_series",
           "classify_window"]

# -- windows (docs/CLASSIFIER.md §4) ----------------------------------------------------------
#: Default window, revolutions (§4: the reasons for 128).
WINDOW_REV = 128
#: Default hop, revolutions: a new verdict every 32 revolutions (§4).
HOP_REV = 32
#: Shortest window accepted, revolutions (§4, "The shortest window").
MIN_WINDOW_REV = 32
#: Without a shaft phase the dominant line sets the window unit only if it holds this share
#: of the power (§1).
DOMINANT_SHARE = 0.1
#: Section points kept in each window's evidence (the latest ones; the count is complete; §4 JSON).
POINTS_IN_EVIDENCE = 64
#: Cluster radius of the cluster count, in return tolerances (§3, "Cluster radius 2δ").
CLUSTER_FACTOR = 2.0
#: Settling: the first half's return distance is at least this many tolerances (§3, "Settling").
SETTLE_FACTOR = 2.0
#: White noise (per sample, in orbit rms radii) from which the series is denoised before it is
#: sectioned (§2, "Denoising"): 2.5e-3 gives a raw tolerance of 0.011, above LONG_PERIOD_TOL.
DENOISE_MIN = 2.5e-3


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
def _uniform(series: MotionSeries, slopes: np.ndarray) -> tuple[np.ndarray, float]:
    """z on a uniform grid (resampled with the section's interpolant if the steps vary > 0.1 %)."""
    dt = np.diff(series.t)
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) <= 1e-3 * h:
        return series.z, h
    tq = series.t[0] + h * np.arange(int((series.t[-1] - series.t[0]) / h) + 1)
    zq, _ = poincare.interpolate(series.t, series.z, slopes, tq)
    return zq, h


def _denoised(series: MotionSeries) -> tuple[MotionSeries, float]:
    """(series to section, residual noise factor): the positions denoised (:mod:`.denoise`)
    when the white noise exceeds DENOISE_MIN of the orbit radius and the samples are uniform,
    else the series itself and 1."""
    z = series.z
    dt = np.diff(series.t)
    h = float(np.median(dt))
    scale = float(np.sqrt(np.mean(np.abs(z - z.mean()) ** 2)))
    if not scale > 0 or np.max(np.abs(dt - h)) > 1e-3 * h:
        return series, 1.0
    sigma = noise_rms(z)
    if sigma < DENOISE_MIN * scale:
        return series, 1.0
    d = denoise(z, sigma)
    return replace(series, x=d.z.real.copy(), y=d.z.imag.copy()), d.gain


def _speed_change(series: MotionSeries) -> float | None:
    """|Ω of the last quarter − Ω of the first| / mean Ω of the window, from the shaft phase (None
    without it): a run-up or a coast-down (docs/CLASSIFIER.md §3, "Growth ≥ 2×")."""
    if series.phase is None or len(series.t) < 8:
        return None
    n = len(series.t)
    q = n // 4
    t, ph = series.t, series.phase
    w0 = (ph[q] - ph[0]) / (t[q] - t[0])
    w1 = (ph[-1] - ph[n - 1 - q]) / (t[-1] - t[n - 1 - q])
    mean = (ph[-1] - ph[0]) / (t[-1] - t[0])
    return float(abs(w1 - w0) / abs(mean)) if mean != 0 else None


def _rho(series: MotionSeries) -> np.ndarray | None:
    """r/c0 of every sample, None without an air gap."""
    return None if series.air_gap_m is None else np.abs(series.z) / series.air_gap_m


def _rub_share(series: MotionSeries) -> float | None:
    """The share of the samples in contact with the stator, |z − ξ| > c0 (None without an air gap)."""
    return None if series.air_gap_m is None else float(np.mean(np.abs(series.z - series.stator_m) > series.air_gap_m))


def _orbit_period_in_dominant(points_t: np.ndarray, m: int, f_dom: float) -> int:
    """Crossing section with period m: the orbit period in periods of the dominant line."""
    if len(points_t) <= m or f_dom == 0:
        return max(1, m)
    T = float(np.median(points_t[m:] - points_t[:-m]))
    return max(1, int(round(T * abs(f_dom))))


# -- one window -----------------------------------------------------------------------------
def classify_window(series: MotionSeries, phase0: float = 0.0, section: Section | None = None,
                    slopes: np.ndarray | None = None, denoised: MotionSeries | None = None,
                    noise_gain: float = 1.0) -> WindowResult:
    """Classify one window of samples.

    Parameters
    ----------
    series : the window's samples
    phase0 : rad, section phase (forced data only)
    section : the section of (at least) this window, optional; computed when absent
    slopes : node slopes of ``series`` (see :func:`poincare.node_slopes`), optional
    denoised : the same samples denoised (:func:`_denoised`, §2 "Denoising"), when ``section``
        was taken from them; None: the section is of ``series`` itself
    noise_gain : the white noise left by the denoiser relative to the series' (``denoised`` only)
    With ``section`` absent, the window is denoised (or not) and sectioned here.
    """
    slopes = poincare.node_slopes(series) if slopes is None else slopes
    if section is None:
        den, noise_gain = _denoised(series)
        denoised = None if den is series else den
        section = poincare.section(series if denoised is None else denoised, phase0,
                                   slopes if denoised is None else poincare.node_slopes(denoised))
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
    if denoised is not None:  # the spectrum the section sees, with the noise the denoiser left
        raw_noise = spec.noise_rms
        spec = analyse(denoised.z, dt, f_sync)
        left = noise_gain * raw_noise
        spec = replace(spec, noise_rms=left, noise_share=min(1.0, (left / scale) ** 2) if scale > 0 else 0.0)
    rev_hz = f_sync if f_sync else abs(spec.dominant_hz)
    n_rev = (t1 - t0) * rev_hz if rev_hz else float(len(P))
    rho = _rho(series)
    rub = _rub_share(series)
    rho_max = None if rho is None else float(rho.max())
    env = envelope(series)
    tau = kendall_tau(env)
    err, tol = return_tolerance(spec, scale, section.interpolation_weight(in_win))
    n_max = longest_period(tol)
    per = poincare.find_period(P, scale, n_max, tol)
    if denoised is not None and per.period is not None:  # n clusters or a multiple (§3, "Multiples")
        per = poincare.resolve_multiple(P, scale, n_max, tol, per)
    settles = None
    if per.period is None and len(P) >= 2 * MIN_WINDOW_REV:
        # settling: the second half is periodic, the first half clearly not (docs/CLASSIFIER.md §3)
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
        speed_change=_speed_change(series),
        section_period=per.period, denoised=denoised is not None)
    cls, period, conf, reason = decide(ev, per.period)
    if cls == "periodic" and not series.forced:
        period = _orbit_period_in_dominant(Pt, period, spec.dominant_hz)
    return WindowResult(t0, t1, cls, period, conf, reason, ev)


# -- whole series ---------------------------------------------------------------------------
def _window_bounds(series: MotionSeries, section: Section, window: float, hop: float):
    """(i0, i1) sample ranges of the windows."""
    t = series.t
    if series.forced:
        ph = series.phase
        rev = (ph - ph[0]) / (2 * np.pi)
        total = rev[-1]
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
        return [(0, len(t))]
    starts = list(np.arange(0.0, total - window + 1e-9, hop))
    if starts[-1] + window < total - 1e-9:
        starts.append(total - window)
    bounds = []
    for s in starts:
        i0, i1 = np.searchsorted(grid, [s, s + window])
        bounds.append((int(i0), int(min(i1 + 1, len(t)))))
    return bounds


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
    den, gain = _denoised(series)  # the section of the denoised positions (§2, "Denoising")
    section = poincare.section(den, phase0, slopes if den is series else poincare.node_slopes(den))
    bounds = _window_bounds(series, section, float(window_rev), float(hop_rev))
    windows = [classify_window(series.slice(i0, i1), phase0, section, slopes[i0:i1],
                               None if den is series else den.slice(i0, i1), gain) for i0, i1 in bounds]
    rub = _rub_share(series)
    common = dict(forced=series.forced, window_rev=float(window_rev), hop_rev=float(hop_rev), rub_fraction=rub,
                  windows=windows)
    last = windows[-1]
    if last.cls == "unbounded":
        return Verdict("unbounded", None, last.confidence, "the last window diverges: " + last.reason,
                       skipped_transient=0, **common)
    if len(windows) > 1:  # steady (e.g. linear) growth slows down relative to each window
        growing = unbounded_growth(envelope(series))
        if growing is not None:
            return Verdict("unbounded", None, growing[0], "over the whole series the " + growing[1],
                           skipped_transient=0, **common)
    vote = WindowVote()
    for w in windows:
        vote.add(w.cls, w.period, w.confidence)
    v = vote.result()
    skip, cls, period, conf = v.skipped, v.cls, v.period, v.confidence
    rest = windows[skip:]
    if not rest:
        return Verdict("transient", None, conf, "every window is transient", skipped_transient=skip, **common)
    agree = [w for w in rest if w.cls == cls and w.period == period]
    reason = (f"{v.agree} of {v.voting} windows after {skip} leading transient window(s); "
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
            return Verdict("quasi-periodic", None, 0.5 + 0.5 * clip01(drift / tol - 1),
                           f"{v.agree} of {v.voting} windows are {class_name(cls, period)}, but over the series the "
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
