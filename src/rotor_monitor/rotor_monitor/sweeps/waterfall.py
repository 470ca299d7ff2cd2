"""Waterfall: spectra over a swept parameter or over the spin speed of a run-up, and the table of
the frequency components that appear in each range (the way rub-impact studies tabulate them).

Every spectrum is the full (two-sided) amplitude spectrum of the whirl z = x + i y
(:func:`.orbit_data.whirl_spectrum`, Hann window): a circular whirl a·e^{iωt} reads a; positive
frequencies whirl forward (with the spin), negative ones backward.  Its lines are named as
**orders** of the spin frequency f_s = Ω/2π: a line at f (interpolated between bins) is ``p/qX`` when f is within
:data:`ORDER_TOL_BINS` bins of p/q · f_s for a fraction with q ≤ :data:`MAX_DENOMINATOR` (``1X``, ``2X``,
``1/2X``, ``1/3X``, ``-1X`` for the backward whirl, ...), otherwise ``n.s.`` (non-synchronous:
a free whirl, a torus' second frequency).  A line counts when it is a local maximum, at least
:data:`LINE_FLOOR` of the largest line and :data:`NOISE_FACTOR` times the spectrum's median
around it (its local floor).  A spectrum is ``continuous`` when its median bin within ±:data:`BAND_ORDERS`
orders is above :data:`CONTINUOUS_FLOOR` of its largest line: a broadband spectrum (chaos) rather than lines
and their window leakage.

:func:`component_table` merges neighbouring spectra with the same components into intervals
of the parameter (or of the speed), one table row each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

#: Denominators of the orders named (sub-harmonics down to X/6).
MAX_DENOMINATOR = 6
#: The highest order named (a line beyond it is n.s.: at low speed, a free whirl is a high "order").
MAX_ORDER = 12
#: The highest fractional order named (sub-harmonics and their low multiples: 1/3X ... 3/2X, 5/3X):
#: beyond it a line near p/q is a torus' combination tone (e.g. 27/5X) by chance within the tolerance.
MAX_FRACTIONAL_ORDER = 2.0
#: A line is an order when its (interpolated) frequency is within this many bins of p/q · f_s: the
#: default for spectra of whole revolutions, where every order with q | n_rev falls on a bin.
ORDER_TOL_BINS = 0.15
#: ... for short-time spectra of a run, whose speed changes within a window (a line a bin wide);
#: their floor is taken over the whole spectrum (at low speed ±BAND_ORDERS holds little but lines).
RUN_ORDER_TOL_BINS = 1.0
#: A line counts when it holds at least this share of the largest line's amplitude (−40 dB).
LINE_FLOOR = 1e-2
#: ... and is this many times the local floor, the median amplitude within ±FLOOR_BINS bins.
NOISE_FACTOR = 10.0
FLOOR_BINS = 16
#: Bins next to 0 Hz that hold no line (the mean and what is left of a slow trend).
DC_BINS = 2.5
#: A spectrum is continuous when its median bin within ±BAND_ORDERS orders is above this share
#: of its largest line (−90 dB): measured on the off_quasi σ sweep, tori and periodic orbits 2e-7
#: or less (window leakage and round-off), chaos 7e-4 to 8e-4.
CONTINUOUS_FLOOR = 3e-5
BAND_ORDERS = 6.0
#: The orders whose amplitudes the CSV tabulates, in this order (p, q): p/q X; negative p backward.
CSV_ORDERS = ((1, 6), (1, 5), (1, 4), (1, 3), (1, 2), (2, 3), (1, 1), (3, 2), (2, 1), (3, 1), (4, 1), (5, 1),
              (-1, 2), (-1, 1), (-2, 1), (-3, 1))
#: the name of a line that is no order of the spin
NON_SYNCHRONOUS = "n.s."
CONTINUOUS = "continuous"


def order_name(p: int, q: int) -> str:
    """``1X``, ``2X``, ``1/2X``, ``-1X``, ``-1/3X``."""
    return f"{p}X" if q == 1 else f"{p}/{q}X"


def order_of(ratio: float, tol: float, max_q: int = MAX_DENOMINATOR) -> tuple[int, int] | None:
    """(p, q), q ≤ ``max_q``, the fraction nearest ``ratio`` (f/f_s) within ``tol``, or None.

    Only denominators that the resolution ``tol`` tells apart are tried (fractions of
    denominator ≤ q lie at least 1/q² apart: q ≤ √(1/(2 tol))), and only |p/q| ≤ MAX_ORDER,
    a fraction only up to MAX_FRACTIONAL_ORDER."""
    if not np.isfinite(ratio) or abs(ratio) > MAX_ORDER + tol or tol <= 0:
        return None
    max_q = min(max_q, int(math.sqrt(0.5 / tol)))
    if max_q < 1:
        return None
    fr = Fraction(float(ratio)).limit_denominator(max_q)
    if fr.numerator == 0 or abs(float(fr) - ratio) > tol:
        return None
    if fr.denominator > 1 and abs(fr) > MAX_FRACTIONAL_ORDER:  # a torus' combination tone, not a sub-harmonic
        return None
    return fr.numerator, fr.denominator


@dataclass(frozen=True)
class Line:
    """One spectral line: frequency [Hz], f/f_s, amplitude [m] and its name (an order or n.s.)."""

    freq_hz: float
    ratio: float
    amplitude_m: float
    name: str


@dataclass
class Components:
    """What one spectrum holds: its lines, the named components and whether it is continuous."""

    lines: list[Line]
    floor: float  # the spectrum's median bin over its largest line
    names: tuple[str, ...] = field(default=())

    @property
    def continuous(self) -> bool:
        return CONTINUOUS in self.names


def _local_maxima(a: np.ndarray, half: int = 2) -> np.ndarray:
    """Indices of bins that are the largest within ±half bins."""
    pad = np.pad(a, half, mode="constant", constant_values=-np.inf)
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)
    return np.flatnonzero(a >= win.max(axis=1))


def _refined(a: np.ndarray, k: int) -> float:
    """The line's offset from bin k in bins (Gaussian interpolation of the log amplitude; Hann)."""
    if k == 0 or k == a.size - 1 or min(a[k - 1], a[k], a[k + 1]) <= 0:
        return 0.0
    lm, l0, lp = np.log(a[k - 1]), np.log(a[k]), np.log(a[k + 1])
    den = lm - 2 * l0 + lp
    return float(0.5 * (lm - lp) / den) if den < 0 else 0.0


def components(freq_hz: np.ndarray, amp: np.ndarray, f_spin_hz: float, tol_bins: float = ORDER_TOL_BINS,
               band_orders: float | None = BAND_ORDERS) -> Components:
    """The lines of one spectrum (``freq_hz`` ascending and even, ``amp`` in m) named as orders of
    ``f_spin_hz`` within ``tol_bins`` bins (0 or less: every line is n.s.), and its floor: the
    median bin within ±``band_orders`` orders (None: of the whole spectrum)."""
    from scipy.ndimage import median_filter

    freq_hz = np.asarray(freq_hz, float)
    amp = np.asarray(amp, float)
    if not np.all(np.isfinite(amp)):  # an unbounded point: no spectrum
        return Components([], float("nan"), ())
    df = float(freq_hz[1] - freq_hz[0]) if freq_hz.size > 1 else 1.0
    a = np.where(np.abs(freq_hz) < DC_BINS * df, 0.0, amp)  # not the mean, nor a trend the window leaves
    top = float(a.max(initial=0.0))
    if top <= 0.0:
        return Components([], 0.0, ())
    local = median_filter(a, size=2 * FLOOR_BINS + 1, mode="nearest")
    idx = _local_maxima(a)
    idx = idx[(a[idx] >= LINE_FLOOR * top) & (a[idx] > NOISE_FACTOR * local[idx])]
    lines = []
    for k in idx:
        f = freq_hz[k] + _refined(a, int(k)) * df
        ratio = f / f_spin_hz if f_spin_hz > 0 else float("nan")
        pq = order_of(ratio, tol_bins * df / f_spin_hz) if f_spin_hz > 0 else None
        lines.append(Line(float(f), float(ratio), float(a[k]), order_name(*pq) if pq else NON_SYNCHRONOUS))
    band = np.ones(a.size, dtype=bool)
    near = np.abs(freq_hz) <= (band_orders or 0.0) * f_spin_hz
    if band_orders is not None and np.sum(near) > 2 * FLOOR_BINS:
        band = near
    floor = float(np.median(a[band]) / top)
    names = tuple(sorted({ln.name for ln in lines}, key=_name_key))
    if floor > CONTINUOUS_FLOOR:
        names = names + (CONTINUOUS,)
    return Components(lines, floor, names)


def _name_key(name: str) -> tuple[float, str]:
    """Orders by |ratio| (forward before backward), then n.s."""
    if name in (NON_SYNCHRONOUS, CONTINUOUS):
        return (1e9, name)
    num = name[:-1]
    r = float(Fraction(num))
    return (abs(r) + (0.001 if r < 0 else 0.0), name)


def hann_gain(delta: float) -> float:
    """The Hann window's amplitude response to a line ``delta`` bins off a bin centre (1 at 0)."""
    if abs(delta) < 1e-12:
        return 1.0
    return float(np.sinc(delta) / (1.0 - delta * delta))


def order_amplitude(freq_hz: np.ndarray, amp: np.ndarray, f_spin_hz: float, p: int, q: int) -> float:
    """The amplitude [m] at the order p/q: the largest bin within ±1 bin of p/q · f_s, corrected
    for the Hann window's scalloping when the line falls between bins (:func:`hann_gain` at the
    interpolated offset); NaN out of range."""
    f = p / q * f_spin_hz
    df = float(freq_hz[1] - freq_hz[0])
    if f_spin_hz <= 0 or f < freq_hz[0] or f > freq_hz[-1]:
        return float("nan")
    k0 = int(round((f - freq_hz[0]) / df))
    lo = max(0, k0 - 1)
    k = lo + int(np.argmax(amp[lo: k0 + 2]))
    delta = min(0.5, abs(_refined(amp, k)))
    return float(amp[k] / hann_gain(delta))


@dataclass
class Waterfall:
    """Spectra along a swept quantity (a parameter value, or the instant of a run-up).

    ``axis`` (n,) is the swept quantity (named ``axis_name``, unit ``axis_unit``), ``f_spin_hz``
    (n,) the spin frequency of each spectrum, ``freq`` (m,) the common frequency grid, in Hz
    (``freq_unit`` "Hz": short-time spectra of a run) or in orders of each row's spin frequency
    ("X": steady-state spectra of whole revolutions), and ``amplitude_m`` (n, m) the spectra;
    ``classes`` (n,) the motion class of each row when known (a sweep's reference labels),
    else empty strings; ``times_s`` (n,) the instant of each row in a run, else None.
    """

    axis_name: str
    axis_unit: str
    axis: np.ndarray
    f_spin_hz: np.ndarray
    freq: np.ndarray
    freq_unit: str
    amplitude_m: np.ndarray
    classes: list[str]
    air_gap_m: float
    times_s: np.ndarray | None = None  # the instant of each row (a run's window centres), when it has one
    comps: list[Components] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.freq_unit not in ("Hz", "X"):
            raise ValueError(f"freq_unit: expected Hz or X, got {self.freq_unit!r}")
        if not self.comps:
            tol, band = (ORDER_TOL_BINS, BAND_ORDERS) if self.freq_unit == "X" else (RUN_ORDER_TOL_BINS, None)
            self.comps = [components(self.row_freq_hz(i), row, fs, tol, band)
                          for i, (row, fs) in enumerate(zip(self.amplitude_m, self.f_spin_hz))]

    def row_freq_hz(self, i: int) -> np.ndarray:
        """The frequency grid [Hz] of row i."""
        return self.freq if self.freq_unit == "Hz" else self.freq * self.f_spin_hz[i]

    def order_amplitudes(self) -> np.ndarray:
        """(n, len(CSV_ORDERS)) amplitudes [m] at the tabulated orders."""
        return np.array([[order_amplitude(self.row_freq_hz(i), row, fs, p, q) for p, q in CSV_ORDERS]
                         for i, (row, fs) in enumerate(zip(self.amplitude_m, self.f_spin_hz))])

    def to_csv(self, path) -> None:
        """One row per spectrum: the axis, f_s, the class, the amplitudes at the orders (in c0),
        the largest non-synchronous line, the broadband share and the components found."""
        amps = self.order_amplitudes() / self.air_gap_m
        head = [self.axis_name, "f_spin_hz", "class"] + [order_name(p, q) + "_c0" for p, q in CSV_ORDERS]
        head += ["ns_freq_hz", "ns_c0", "floor_re_top", "components"]
        with open(path, "w") as fh:
            fh.write(",".join(head) + "\n")
            for i, c in enumerate(self.comps):
                ns = [ln for ln in c.lines if ln.name == NON_SYNCHRONOUS]
                big = max(ns, key=lambda ln: ln.amplitude_m) if ns else None
                row = [f"{self.axis[i]:.10g}", f"{self.f_spin_hz[i]:.6g}", self.classes[i]]
                row += [f"{a:.6g}" for a in amps[i]]
                row += [f"{big.freq_hz:.6g}" if big else "", f"{big.amplitude_m / self.air_gap_m:.6g}" if big else ""]
                row += [f"{c.floor:.4g}", " ".join(c.names)]
                fh.write(",".join(row) + "\n")

    def to_npz(self, path) -> None:
        np.savez_compressed(path, axis_name=self.axis_name, axis_unit=self.axis_unit, axis=self.axis,
                            f_spin_hz=self.f_spin_hz, freq=self.freq, freq_unit=self.freq_unit,
                            amplitude_m=self.amplitude_m,
                            classes=np.array(self.classes, dtype=str), air_gap_m=self.air_gap_m,
                            times_s=self.times_s if self.times_s is not None else np.zeros(0),
                            orders=np.array([order_name(p, q) for p, q in CSV_ORDERS]),
                            order_amplitude_m=self.order_amplitudes())


@dataclass(frozen=True)
class Interval:
    """A range of the swept quantity over which the spectra hold the same components."""

    start: float
    end: float
    n: int
    names: tuple[str, ...]
    classes: tuple[str, ...]


def component_table(wf: Waterfall) -> list[Interval]:
    """Neighbouring spectra with the same components merged into intervals (in axis order)."""
    out: list[Interval] = []
    order = np.argsort(wf.axis, kind="stable")
    for i in order:
        names, cls = wf.comps[i].names, wf.classes[i]
        if out and out[-1].names == names:
            last = out[-1]
            classes = last.classes + ((cls,) if cls and cls not in last.classes else ())
            out[-1] = Interval(last.start, float(wf.axis[i]), last.n + 1, names, classes)
        else:
            out.append(Interval(float(wf.axis[i]), float(wf.axis[i]), 1, names, (cls,) if cls else ()))
    return out


def table_markdown(wf: Waterfall, rows: list[Interval]) -> str:
    """The component table as Markdown: interval, spectra, components, continuous, classes."""
    unit = f" [{wf.axis_unit}]" if wf.axis_unit else ""
    out = [f"| {wf.axis_name}{unit} | spectra | components | continuous | class |", "|---|---|---|---|---|"]
    for r in rows:
        span = f"{r.start:.4g}" if r.start == r.end else f"{r.start:.4g} … {r.end:.4g}"
        comps = ", ".join(n for n in r.names if n != CONTINUOUS) or "none"
        cont = "yes" if CONTINUOUS in r.names else "no"
        out.append(f"| {span} | {r.n} | {comps} | {cont} | {', '.join(r.classes) or '–'} |")
    return "\n".join(out) + "\n"
