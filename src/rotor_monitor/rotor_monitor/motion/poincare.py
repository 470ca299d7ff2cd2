"""Poincaré sections of a sampled orbit, and the period found in them.

Two sections (MODEL.md §4 asks for the first):

* :func:`stroboscopic`: one point per shaft revolution at the fixed shaft phase ``phase0``,
  for data whose forcing (shaft) phase is known.  The section time is found from the phase
  samples by linear interpolation (exact at constant speed: the phase is linear in t between
  samples), and the state there from the piecewise cubic Hermite interpolant of the samples.
  The Hermite slopes are the measured velocities when given (error O(h⁴), no extra
  assumption); otherwise the slopes of the not-a-knot cubic spline of the positions (the
  interpolant then *is* that spline, also O(h⁴)).  At the twin's 1 kHz and Ω = 410 rad/s there
  are 15.3 samples per revolution (Ω h = 0.41): a linear interpolant would err by ≈ (Ω h)²/8
  = 2 % of the orbit, the cubic by ≈ (Ω h)⁴/384 = 7e-5 of the 1X component.
* :func:`crossing_section`: for data with no known forcing period (an autonomous system), the
  upward crossings of the orbit through its principal axis: s(t) = 0 with ds/dt > 0, where s
  is the displacement from the mean along the direction of largest variance.  A crossing
  counts only after s went below −:data:`CROSSING_HYSTERESIS` × rms(s), so noise cannot
  produce chattering double crossings.  The crossing time is the root of the same cubic
  interpolant (Newton from the linear guess).

The samples of the two sections are complex numbers so that one distance serves both: the
stroboscopic point is x + i y; the crossing point is w + i a R ω_r (τ − τ_med), where w is the
transverse displacement at the crossing, τ the return time to the next crossing, τ_med its
median, ω_r = 2π/τ_med and R the orbit's rms radius: a timing error counts as the distance the
orbit travels in it, weighted by a = :data:`ALONG_WEIGHT`.  (The crossing speed ṡ would be
the natural second coordinate, but without measured velocities it comes from differentiating
noisy positions: 1 % noise then put ≈ 5 % scatter into the points.  The return time is only
perturbed by the noise on s.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from rotor_monitor.motion.series import MotionSeries

#: Hysteresis of the crossing section, in rms(s): a crossing is armed only when s went below
#: −0.05 rms first.  1 % measurement noise moves s by ≈ 0.01 rms, so it cannot re-arm a
#: crossing; orbit loops that dip less than 5 % below the axis are ignored consistently.
CROSSING_HYSTERESIS = 0.05

#: Weight of the timing coordinate of a crossing point.  A return time carries the timing
#: errors of two crossings, each the noise on s over the crossing speed: at 1 % noise the
#: 90th percentile of its error (in R ω_r τ units) measured 0.026-0.040 R on period-12
#: orbits, against 0.009-0.013 R for w, so it is weighted 1/3 to give both the same noise.
#: It is still large enough to tell apart crossings that share w but not their timing.
ALONG_WEIGHT = 1.0 / 3.0

#: Quantile of the return distances |P(j+n) − P(j)| used by :func:`find_period`.  0.9 rather
#: than the median: intermittent motion with bursts in more than 10 % of the window is not
#: called periodic, while Gaussian noise only raises the statistic from 1.18 σ to 2.15 σ.
RETURN_QUANTILE = 0.9


@dataclass(frozen=True)
class Section:
    """Section points of one series.

    Attributes
    ----------
    t : (m,) s, time of each point
    z : (m,) complex, the points (m, or m and m/s scaled to m; see the module notes)
    kind : "stroboscopic" or "crossing"
    weight : (m,) the interpolation error of each point relative to the midpoint bound,
        16 u²(1 − u)² at its position u in [0, 1] between two samples (the cubic Hermite
        error term is f⁗ h⁴ u²(1 − u)²/24): 0 for a point on a sample, 1 midway; None: 1
    """

    t: np.ndarray
    z: np.ndarray
    kind: str
    weight: np.ndarray | None = None

    def interpolation_weight(self, mask=None) -> float:
        """rms of :attr:`weight` over the points (selected by ``mask``); 1 when unknown or empty."""
        if self.weight is None:
            return 1.0
        w = self.weight if mask is None else self.weight[mask]
        return float(np.sqrt(np.mean(w * w))) if len(w) else 1.0

    def between(self, t0: float, t1: float) -> np.ndarray:
        """Points with t0 <= t < t1."""
        i0, i1 = np.searchsorted(self.t, [t0, t1])
        return self.z[i0:i1]


@dataclass(frozen=True)
class PeriodResult:
    """Outcome of :func:`find_period`.

    ``period`` is the smallest n whose return distances (short lag n and long lag L, a
    multiple of n near half the points) are within the tolerance, or None.  ``distances[n-1]``
    is the short-lag statistic for every n tried, in units of the orbit scale.
    """

    period: int | None
    distance: float
    long_distance: float
    distances: list[float]


# -- interpolation ----------------------------------------------------------------------
def node_slopes(series: MotionSeries) -> np.ndarray:
    """dz/dt at the samples: measured velocity if present, else the cubic spline's slope."""
    if series.v is not None:
        return series.v
    spline = CubicSpline(series.t, np.column_stack((series.x, series.y)), axis=0)
    d = spline(series.t, 1)
    return d[:, 0] + 1j * d[:, 1]


def _hermite(z0, z1, v0, v1, h, u):
    """Cubic Hermite value and time derivative at u in [0, 1] of steps of length h."""
    u2, u3 = u * u, u * u * u
    val = (2 * u3 - 3 * u2 + 1) * z0 + (u3 - 2 * u2 + u) * h * v0 + (3 * u2 - 2 * u3) * z1 + (u3 - u2) * h * v1
    der = ((6 * u2 - 6 * u) * z0 + (3 * u2 - 4 * u + 1) * h * v0 + (6 * u - 6 * u2) * z1
           + (3 * u2 - 2 * u) * h * v1) / h
    return val, der


def interpolate(t: np.ndarray, z: np.ndarray, slopes: np.ndarray, tq: np.ndarray):
    """Piecewise cubic Hermite interpolation of complex samples at times ``tq`` inside [t0, t_end].

    Returns ``(value, derivative)``, complex arrays like ``tq``.
    """
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    h = t[i + 1] - t[i]
    u = (tq - t[i]) / h
    return _hermite(z[i], z[i + 1], slopes[i], slopes[i + 1], h, u)


# -- the two sections -------------------------------------------------------------------
def stroboscopic(series: MotionSeries, phase0: float = 0.0, slopes: np.ndarray | None = None) -> Section:
    """One point per revolution where the shaft phase equals ``phase0`` (mod 2π).

    Parameters
    ----------
    series : MotionSeries with a phase (raises ValueError without one)
    phase0 : rad, the section phase (the twin's ``numerics.poincare_phase_rad``)
    slopes : (n,) complex, optional precomputed :func:`node_slopes`
    """
    if series.phase is None:
        raise ValueError("stroboscopic: the series has no shaft phase; use crossing_section")
    ph, t = series.phase, series.t
    k0 = int(np.ceil((ph[0] - phase0) / (2 * np.pi)))
    k1 = int(np.floor((ph[-1] - phase0) / (2 * np.pi)))
    if k1 < k0:
        return Section(np.empty(0), np.empty(0, complex), "stroboscopic")
    targets = phase0 + 2 * np.pi * np.arange(k0, k1 + 1)
    i = np.clip(np.searchsorted(ph, targets, side="right") - 1, 0, len(ph) - 2)
    ts = t[i] + (targets - ph[i]) / (ph[i + 1] - ph[i]) * (t[i + 1] - t[i])
    slopes = node_slopes(series) if slopes is None else slopes
    zs, _ = interpolate(t, series.z, slopes, ts)
    return Section(ts, zs, "stroboscopic", _weight(np.clip((ts - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)))


def _weight(u: np.ndarray) -> np.ndarray:
    """16 u²(1 − u)²: the Hermite error at u relative to its midpoint value."""
    return 16.0 * u * u * (1.0 - u) * (1.0 - u)


def principal_axis(z: np.ndarray) -> tuple[complex, complex]:
    """(mean, unit direction of largest variance) of complex samples."""
    m = z.mean()
    d = z - m
    cxx, cyy, cxy = np.mean(d.real**2), np.mean(d.imag**2), np.mean(d.real * d.imag)
    theta = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    return m, np.exp(1j * theta)


def crossing_section(series: MotionSeries, slopes: np.ndarray | None = None) -> Section:
    """Upward crossings of the principal axis (for data without a known forcing period)."""
    t, z = series.t, series.z
    slopes = node_slopes(series) if slopes is None else slopes
    m, e = principal_axis(z)
    rot = np.conj(e)
    s = ((z - m) * rot).real
    level = CROSSING_HYSTERESIS * np.sqrt(np.mean(s * s))
    if level == 0.0:
        return Section(np.empty(0), np.empty(0, complex), "crossing")
    # arm below -level, fire on the next sign change to >= 0 (a short loop in Python over
    # the candidate crossings only)
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    low = np.flatnonzero(s < -level)
    keep = []
    prev = -1
    for i in up:
        j = np.searchsorted(low, i, side="right") - 1  # last sample <= i that was below -level
        if j >= 0 and low[j] > prev:
            keep.append(i)
            prev = i
    if not keep:
        return Section(np.empty(0), np.empty(0, complex), "crossing")
    i = np.array(keep)
    h = t[i + 1] - t[i]
    a, b = (z[i] - m) * rot, (z[i + 1] - m) * rot
    va, vb = slopes[i] * rot, slopes[i + 1] * rot
    u = np.clip(s[i] / (s[i] - s[i + 1]), 0.0, 1.0)  # linear guess, then Newton on the cubic
    for _ in range(4):
        val, der = _hermite(a.real, b.real, va.real, vb.real, h, u)
        step = np.where(np.abs(der) > 0, val / np.where(der == 0, 1.0, der) / h, 0.0)
        u = np.clip(u - step, 0.0, 1.0)
    val, _ = _hermite(a, b, va, vb, h, u)
    tc = t[i] + u * h
    if len(tc) < 2:
        return Section(np.empty(0), np.empty(0, complex), "crossing")
    tau = np.diff(tc)  # return time after each crossing (the last crossing has none)
    tau_med = float(np.median(tau))
    radius = float(np.sqrt(np.mean(np.abs(z - m) ** 2)))
    along = ALONG_WEIGHT * radius * (2 * np.pi / tau_med) * (tau - tau_med)
    w = _weight(u)  # a point carries the errors of its crossing and, in its timing, of the next
    return Section(tc[:-1], val.imag[:-1] + 1j * along, "crossing", np.maximum(w[:-1], w[1:]))


def section(series: MotionSeries, phase0: float = 0.0, slopes: np.ndarray | None = None) -> Section:
    """The section that suits the series: :func:`stroboscopic` at ``phase0`` when the shaft
    phase is known, else :func:`crossing_section`."""
    if series.forced:
        return stroboscopic(series, phase0, slopes)
    return crossing_section(series, slopes)


# -- periods and clusters ---------------------------------------------------------------
def return_distance(points: np.ndarray, lag: int, quantile: float = RETURN_QUANTILE) -> float:
    """The ``quantile`` of |P(j+lag) − P(j)| over j (inf when there are too few points)."""
    if lag >= len(points):
        return float("inf")
    return float(np.quantile(np.abs(points[lag:] - points[:-lag]), quantile))


#: Periods above this many points are accepted only with a long lag of at least 2 n (4
#: repetitions in the series), so that a long period is always checked over twice its length.
SHORT_PERIOD = 12


def find_period(points: np.ndarray, scale: float, n_max: int, tol: float, min_repeats: int = 3) -> PeriodResult:
    """Smallest period n <= n_max of a section series, or None.

    n qualifies when both the return distance at lag n and at a long lag L (the largest
    multiple of n not above half the points) are below ``tol`` × ``scale``: the long lag
    rejects a quasi-periodic rotation number close to p/n, which returns nearly after n
    points but drifts away over L.  Only n with at least ``min_repeats`` repetitions in
    the series are tried, and n > :data:`SHORT_PERIOD` only with L >= 2 n.
    """
    m = len(points)
    dist = []
    if scale <= 0:
        return PeriodResult(1, 0.0, 0.0, [0.0])
    for n in range(1, min(n_max, m // min_repeats) + 1):
        if n > SHORT_PERIOD and 4 * n > m:
            break
        d = return_distance(points, n) / scale
        dist.append(d)
        if d <= tol:
            lag = n * max(1, (m // 2) // n)
            d_long = return_distance(points, lag) / scale
            if d_long <= tol:
                return PeriodResult(n, d, d_long, dist)
    best = float(min(dist)) if dist else float("inf")
    return PeriodResult(None, best, float("inf"), dist)


#: Significance of the test of :func:`resolve_multiple` (per multiple tried; ≤ 11 multiples of a
#: period 1 are tried, so a noisy period-1 orbit is called period-kn in ≤ 1 % of the windows).
MULTIPLE_ALPHA = 1e-3


def phase_split_f(points: np.ndarray, n: int, q: int) -> tuple[float, float]:
    """(F, p-value) of the section split into q phases (P[k::q]) against n phases, q a multiple
    of n: the one-way analysis of variance of the q phase means within each n phase, for
    independent isotropic errors (complex points: two degrees of freedom per point)."""
    from scipy.stats import f as f_dist

    m = (len(points) // q) * q
    P = points[:m]

    def ss(k):
        g = P.reshape(-1, k)
        return float(np.sum(np.abs(g - g.mean(axis=0)) ** 2))

    ss_n, ss_q = ss(n), ss(q)
    d1, d2 = 2 * (q - n), 2 * (m - q)
    if d2 <= 0 or ss_q <= 0:
        return (float("inf"), 0.0) if ss_n > ss_q else (0.0, 1.0)
    F = ((ss_n - ss_q) / d1) / (ss_q / d2)
    return float(F), float(f_dist.sf(F, d1, d2))


def resolve_multiple(points: np.ndarray, scale: float, n_max: int, tol: float, found: PeriodResult,
                     min_repeats: int = 3, alpha: float = MULTIPLE_ALPHA) -> PeriodResult:
    """On noisy sections: the period n of ``found``, or its smallest multiple q = k n whose q
    phase means differ significantly (:func:`phase_split_f` at ``alpha``) and which passes
    the return test too; repeated from q.  A period-q orbit whose q points lie closer together
    than the noise's return distance passes the return test at n already (its points fall
    within the tolerance of each other); the means of its q phases still differ by the
    structure, while the noise on a mean shrinks with the number of its points."""
    m = len(points)
    res = found
    while res.period is not None:
        n = res.period
        better = None
        for q in range(2 * n, min(n_max, m // min_repeats) + 1, n):
            if q > SHORT_PERIOD and 4 * q > m:
                break
            if phase_split_f(points, n, q)[1] < alpha:
                d = return_distance(points, q) / scale
                d_long = return_distance(points, q * max(1, (m // 2) // q)) / scale
                if d <= tol and d_long <= tol:
                    better = PeriodResult(q, d, d_long, res.distances)
                break
        if better is None:
            return res
        res = better
    return res


def cluster_count(points: np.ndarray, radius: float) -> int:
    """Number of clusters of a greedy leader clustering with the given radius.

    Each point joins the first cluster whose leader is within ``radius``, else leads a new
    one.  A period-n orbit gives n clusters (fewer if two of its points are closer than the
    radius); a quasi-periodic or chaotic section gives about as many as it has points.
    """
    leaders: list[complex] = []
    arr = np.empty(len(points), complex)
    for p in points:
        k = len(leaders)
        if k and np.min(np.abs(arr[:k] - p)) <= radius:
            continue
        arr[k] = p
        leaders.append(p)
    return len(leaders)
