"""Whirl spectrum of an orbit: windowed FFT of z = x + i y, peaks, and their meaning.

The complex signal separates the whirl directions: a forward (co-rotating) whirl at Ω has its
line at +Ω, a backward whirl at −Ω.  An elliptical orbit has both.

* Window: 4-term Blackman–Harris (sidelobes −92 dB, main lobe ±4 bins).  A strong 1X line
  therefore leaks less than 1e-9 of its power beyond ±:data:`PEAK_HALF_WIDTH` bins, so the
  broadband measure is not polluted by leakage, and weak lines 60 dB below it stay visible.
* Peaks: local maxima over ±:data:`LOCAL_MAX_HALF_WIDTH` bins that stand :data:`PEAK_PROMINENCE`
  above the local background (the :data:`BACKGROUND_PERCENTILE` th percentile over
  :data:`BACKGROUND_BINS` bins) and above :data:`PEAK_FLOOR` of the largest peak.  Frequencies
  are refined by a parabola through the log power of the three top bins.
* Broadband measure: the share of the (mean-removed) signal power outside ±PEAK_HALF_WIDTH
  bins of every peak.  Lines (periodic, quasi-periodic motion) give ≈ 0, plus the noise
  power share; a continuous (chaotic) spectrum gives a substantial share.
* Noise floor: the median bin of the periodogram.  The lines of a periodic or quasi-periodic
  orbit, and the continuum of a chaotic one, fill a few hundred of the window's thousands of
  bins near the low harmonics; the median bin lies in the empty rest of the band, where
  only white measurement noise has power.  The periodogram of white noise is exponentially
  distributed about σ² Σw² (σ² = E|n|² per sample), so its median is ln 2 of that:
  ``noise_rms`` = √(median / (ln 2 Σw²)) is the noise per sample, ``noise_share`` its share
  of the window's power.  Noise-free data give a floor of numerical dust (≈ 1e-7 of the
  orbit radius at −92 dB sidelobes).
* Interpolation error: the section points are interpolated between samples with cubic
  Hermite polynomials (:mod:`.poincare`), whose error on a line A e^{iωt} is at most
  (5/384) A (ω dt)⁴ with the spline's slopes (1/384 with exact ones; the larger is used).
  ``interpolation_error`` sums this bound over the lines, in units of the window's rms
  radius, so the classifier can size its return tolerance from the data (:mod:`.classifier`).
* Peaks are named relative to a reference frequency (the synchronous Ω/2π when the shaft
  phase is known, else the dominant line): 1X, kX (super-harmonic), p/qX with q <= Q_MAX
  (sub-harmonic family Ω/q), or incommensurate (no such ratio within half a bin).  With a
  window of N revolutions the ratio resolution is only ≈ 1/N, so these names describe the
  spectrum; the periodic/non-periodic decision is made on the Poincaré section (see
  :mod:`.classifier`).  The incommensurate lines are reduced to a set of base frequencies:
  a line is explained when f ≈ (p/L) f_ref + Σ m_i b_i (|m_i| <= :data:`COMBINATION_ORDER`,
  L the least common multiple of the sub-harmonic denominators found); otherwise it becomes
  a new base.  Two or three bases are the spectral signature of a 2- or 3-torus.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.ndimage import maximum_filter, percentile_filter

#: Bins either side of a line that belong to it (BH4 main lobe is ±4 bins; one bin of margin
#: for a line between bins).
PEAK_HALF_WIDTH = 5
#: A line is a local maximum over ±2 bins: the BH4 main lobe falls monotonically to its first
#: null at ±4 bins, so one line cannot give two maxima, while two lines 3 bins apart (closer
#: than a line's own ±5-bin region) are both found and both counted as lines.
LOCAL_MAX_HALF_WIDTH = 2
#: A line must stand 20 dB (×100) above the local background.  A chaotic (continuous)
#: periodogram fluctuates like an exponential variable: its maxima exceed the 10th
#: percentile by ≈ 13 dB, and exceed 20 dB with probability ≈ e^-10.5 per bin.
PEAK_PROMINENCE = 100.0
BACKGROUND_PERCENTILE = 10
#: Background estimated over ±50 bins: wide enough that a cluster of lines (a dense
#: combination-tone comb of a 3-torus) does not raise its own background.
BACKGROUND_BINS = 101
#: Lines below −60 dB of the largest are ignored (numerical dust, noise floor).
PEAK_FLOOR = 1e-6
#: Largest denominator named in a ratio p/q (the classifier looks for periods up to 12).
Q_MAX = 12
#: Largest integer coefficient in the combination tones that explain a line.
COMBINATION_ORDER = 4
#: At most this many incommensurate base frequencies are searched for (a 3-torus).
MAX_BASES = 3
#: Lines reported in the evidence (all of them count for the broadband measure).
MAX_REPORTED_PEAKS = 16
#: Error bound of the not-a-knot cubic spline, (5/384) h⁴ max|f⁗| (de Boor).  Hermite
#: interpolation with exact slopes is 5x tighter, but measured velocities are not always
#: consistent with the positions to that bound (the twin's sampled PD law, whose force steps
#: at every sample: 4e-4 of the radius at Ω h = 0.41), so the spline's bound is used for both.
INTERPOLATION_BOUND = 5.0 / 384.0


@dataclass(frozen=True)
class Peak:
    """One spectral line.  ``freq_hz`` > 0: forward whirl, < 0: backward whirl."""

    freq_hz: float
    power_fraction: float
    ratio: float | None
    label: str
    kind: str  # synchronous | super-harmonic | sub-harmonic | incommensurate | static

    @property
    def direction(self) -> str:
        return "forward" if self.freq_hz > 0 else "backward" if self.freq_hz < 0 else "none"

    def to_dict(self) -> dict:
        return {**asdict(self), "direction": self.direction}


@dataclass(frozen=True)
class SpectrumResult:
    """Summary of the whirl spectrum of one window."""

    reference_hz: float | None
    reference: str  # "synchronous" | "dominant" | "none"
    resolution_hz: float
    dominant_hz: float
    broadband: float
    peaks: list[Peak] = field(default_factory=list)
    n_peaks: int = 0
    bases_hz: list[float] = field(default_factory=list)
    noise_rms: float = 0.0  # white noise per sample (units of z), from the median bin
    noise_share: float = 0.0  # its share of the window's power
    interpolation_error: float = 0.0  # cubic interpolation error bound, in rms radii of z

    @property
    def incommensurate_pairs(self) -> list[tuple[float, float]]:
        """Pairs of base frequencies with no small-integer ratio (a torus of dimension >= 2)."""
        return list(itertools.combinations(self.bases_hz, 2))

    def to_dict(self) -> dict:
        return {
            "reference_hz": self.reference_hz, "reference": self.reference,
            "resolution_hz": self.resolution_hz, "dominant_hz": self.dominant_hz,
            "broadband": self.broadband, "n_peaks": self.n_peaks,
            "peaks": [p.to_dict() for p in self.peaks],
            "bases_hz": list(self.bases_hz), "noise_rms": self.noise_rms, "noise_share": self.noise_share,
            "interpolation_error": self.interpolation_error,
            "incommensurate_pairs": [list(p) for p in self.incommensurate_pairs],
        }


def blackman_harris(n: int) -> np.ndarray:
    """4-term Blackman–Harris window (Harris 1978, −92 dB sidelobes), periodic form."""
    a = (0.35875, 0.48829, 0.14128, 0.01168)
    k = 2 * np.pi * np.arange(n) / n
    return a[0] - a[1] * np.cos(k) + a[2] * np.cos(2 * k) - a[3] * np.cos(3 * k)


def power_spectrum(z: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies Hz ascending from −fs/2, power) of the mean-removed, windowed z."""
    n = len(z)
    w = blackman_harris(n)
    spec = np.fft.fftshift(np.fft.fft((z - z.mean()) * w))
    freqs = np.fft.fftshift(np.fft.fftfreq(n, dt))
    return freqs, spec.real**2 + spec.imag**2


def find_peaks(power: np.ndarray) -> np.ndarray:
    """Indices of the spectral lines (see the module notes), strongest first."""
    n = len(power)
    if n < 4 * PEAK_HALF_WIDTH or power.max() <= 0:
        return np.empty(0, int)
    size = min(BACKGROUND_BINS, n - (n + 1) % 2)
    background = percentile_filter(power, BACKGROUND_PERCENTILE, size=size, mode="wrap")
    local_max = maximum_filter(power, size=2 * LOCAL_MAX_HALF_WIDTH + 1, mode="wrap")
    cand = np.flatnonzero((power == local_max) & (power > PEAK_PROMINENCE * background)
                          & (power >= PEAK_FLOOR * power.max()))
    return cand[np.argsort(power[cand])[::-1]]


def _refine(freqs: np.ndarray, power: np.ndarray, k: int, df: float) -> float:
    n = len(power)
    a, b, c = (np.log(max(power[(k + d) % n], 1e-300)) for d in (-1, 0, 1))
    den = a - 2 * b + c
    delta = 0.5 * (a - c) / den if den < 0 else 0.0
    return float(freqs[k] + max(-0.5, min(0.5, delta)) * df)


def rational(ratio: float, tol: float, q_max: int = Q_MAX) -> tuple[int, int] | None:
    """Smallest-denominator p/q (q <= q_max) within ``tol`` of ``ratio``, or None."""
    for q in range(1, q_max + 1):
        p = round(ratio * q)
        if abs(ratio - p / q) <= tol:
            g = math.gcd(p, q)
            return p // g, q // g
    return None


def _name(pq: tuple[int, int] | None) -> tuple[str, str]:
    if pq is None:
        return "incommensurate", "incommensurate"
    p, q = pq
    if p == 0:
        return "0X", "static"
    if q == 1:
        return (f"{p}X", "synchronous") if abs(p) == 1 else (f"{p}X", "super-harmonic")
    return f"{p}/{q}X", "sub-harmonic"


def _explained(f: float, bases: list[float], f_unit: float, tol: float) -> bool:
    """Whether f = p f_unit + Σ m_i b_i for integers p, |m_i| <= COMBINATION_ORDER, within tol."""
    rng = range(-COMBINATION_ORDER, COMBINATION_ORDER + 1)
    for ms in itertools.product(rng, repeat=len(bases)):
        r = f - sum(m * b for m, b in zip(ms, bases))
        if abs(r - round(r / f_unit) * f_unit) <= tol:
            return True
    return False


def analyse(z: np.ndarray, dt: float, f_sync: float | None = None) -> SpectrumResult:
    """Whirl spectrum of uniformly sampled complex displacement ``z`` (step ``dt`` s).

    Parameters
    ----------
    z : (n,) complex, m
    dt : s
    f_sync : Hz, the synchronous (shaft) frequency if known; peaks are named relative to it,
        otherwise relative to the dominant line.
    """
    n = len(z)
    freqs, power = power_spectrum(z, dt)
    df = 1.0 / (n * dt)
    total = float(power.sum())
    floor = float(np.median(power)) / math.log(2)
    noise = dict(noise_rms=math.sqrt(floor / float(np.sum(blackman_harris(n) ** 2))),
                 noise_share=min(1.0, n * floor / total) if total > 0 else 0.0)
    idx = find_peaks(power)
    if total <= 0 or len(idx) == 0:
        return SpectrumResult(f_sync, "synchronous" if f_sync else "none", df, 0.0,
                              0.0 if total <= 0 else 1.0, **noise)
    in_peak = np.zeros(n, bool)
    for k in idx:
        in_peak[np.arange(k - PEAK_HALF_WIDTH, k + PEAK_HALF_WIDTH + 1) % n] = True
    broadband = float(power[~in_peak].sum() / total)
    f_peak = [_refine(freqs, power, k, df) for k in idx]
    frac = [float(power[np.arange(k - PEAK_HALF_WIDTH, k + PEAK_HALF_WIDTH + 1) % n].sum() / total) for k in idx]
    dominant = f_peak[0]
    interp = INTERPOLATION_BOUND * sum(math.sqrt(w) * (2 * math.pi * f * dt) ** 4 for f, w in zip(f_peak, frac))
    if f_sync:
        ref, ref_kind = float(f_sync), "synchronous"
    elif dominant != 0.0:
        ref, ref_kind = abs(dominant), "dominant"
    else:
        ref, ref_kind = None, "none"
    tol = 0.5 * df
    peaks, denominators, odd = [], [], []
    for f, pw in zip(f_peak, frac):
        pq = rational(f / ref, tol / ref) if ref else None
        label, kind = _name(pq)
        peaks.append(Peak(f, pw, f / ref if ref else None, label, kind))
        if pq is None:
            odd.append(f)
        elif pq[1] > 1:
            denominators.append(pq[1])
    bases: list[float] = []
    if ref:
        lcm = 1
        for q in denominators:
            lcm = lcm * q // math.gcd(lcm, q)
        unit = ref / lcm
        for f in odd:
            if len(bases) >= MAX_BASES:
                break
            if not _explained(f, bases, unit, 1.5 * df):
                bases.append(f)
        bases = [ref] + bases
    return SpectrumResult(ref, ref_kind, df, dominant, broadband, peaks[:MAX_REPORTED_PEAKS], len(peaks), bases,
                          interpolation_error=float(interp), **noise)
