"""The input of the motion classifier: one sampled orbit, validated once at the boundary.

Pure (numpy only).  Every later stage may assume what :func:`make_series` checks: 1-D
finite arrays of one length, strictly increasing time, and a shaft phase that is either
absent (no known forcing period) or strictly increasing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Fewest samples accepted at all (a spectrum and a section need a few revolutions anyway).
MIN_SAMPLES = 16


class SeriesError(ValueError):
    """The data cannot be classified; the message names the field (and the file, when known)."""


@dataclass(frozen=True)
class MotionSeries:
    """A sampled rotor orbit in SI units.

    Attributes
    ----------
    t : (n,) s, strictly increasing
    x, y : (n,) m, rotor centre from the bearing centre (the probes' zero)
    vx, vy : (n,) m/s or None (then sections interpolate positions only)
    phase : (n,) rad, unwrapped and strictly increasing, or None (no known forcing period)
    air_gap_m : clearance c0 for ρ = r/c0, or None (no rub measure)
    stator_m : the stator centre ξ_x + i ξ_y from the bearing centre (m; MODEL.md §5.2): the rotor rubs
        where |x + i y − ξ| > c0 (0 for a centred stator)
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray | None = None
    vy: np.ndarray | None = None
    phase: np.ndarray | None = None
    air_gap_m: float | None = None
    stator_m: complex = 0j

    @property
    def z(self) -> np.ndarray:
        """x + i y (m): forward whirl has positive, backward whirl negative frequencies."""
        return self.x + 1j * self.y

    @property
    def v(self) -> np.ndarray | None:
        return None if self.vx is None else self.vx + 1j * self.vy

    @property
    def forced(self) -> bool:
        """True when the shaft phase (the forcing period) is known."""
        return self.phase is not None

    def __len__(self) -> int:
        return len(self.t)

    def slice(self, i0: int, i1: int) -> MotionSeries:
        """Samples ``i0:i1`` (no copy)."""
        def cut(a):
            return None if a is None else a[i0:i1]
        return MotionSeries(self.t[i0:i1], self.x[i0:i1], self.y[i0:i1], cut(self.vx), cut(self.vy),
                            cut(self.phase), self.air_gap_m, self.stator_m)


def _vector(name: str, a, n: int | None) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise SeriesError(f"{name}: expected numbers") from None
    if arr.ndim != 1:
        raise SeriesError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if n is not None and len(arr) != n:
        raise SeriesError(f"{name}: expected {n} values (as many as t), got {len(arr)}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise SeriesError(f"{name}: value {i} is not finite ({arr[i]!r}); {int(bad.sum())} such values")
    return arr


def phase_from_omega(t: np.ndarray, omega) -> np.ndarray:
    """Shaft phase (rad) from a constant or per-sample spin speed, phase 0 at the first sample.

    A per-sample speed is integrated with the trapezoidal rule.
    """
    om = np.asarray(omega, dtype=np.float64)
    if om.ndim == 0:
        return float(om) * (t - t[0])
    inc = 0.5 * (om[1:] + om[:-1]) * np.diff(t)
    return np.concatenate(([0.0], np.cumsum(inc)))


def make_series(t, x, y, vx=None, vy=None, phase=None, omega=None, air_gap_m=None, stator_m=0j) -> MotionSeries:
    """Validate arrays into a :class:`MotionSeries`.

    Parameters
    ----------
    t, x, y : (n,) s, m, m
    vx, vy : (n,) m/s, optional (both or neither)
    phase : (n,) rad, optional; unwrapped here if it was wrapped to one turn
    omega : scalar or (n,) rad/s, optional; used only when ``phase`` is absent
    air_gap_m : float, optional
    stator_m : complex, the stator centre ξ_x + i ξ_y (m), optional (0: centred)

    Raises
    ------
    SeriesError
        naming the offending field.
    """
    t = _vector("t", t, None)
    n = len(t)
    if n == 0:
        raise SeriesError("t: no samples (the series is empty)")
    if n < MIN_SAMPLES:
        raise SeriesError(f"t: only {n} samples; at least {MIN_SAMPLES} are needed")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise SeriesError(f"t: not strictly increasing at sample {i + 1} (t = {t[i + 1]!r} after {t[i]!r})")
    x = _vector("x", x, n)
    y = _vector("y", y, n)
    if (vx is None) != (vy is None):
        raise SeriesError("vx, vy: give both velocity components or neither")
    if vx is not None:
        vx, vy = _vector("vx", vx, n), _vector("vy", vy, n)
    if phase is not None:
        phase = np.unwrap(_vector("phase", phase, n))
        if phase[-1] < phase[0]:
            phase = -phase  # clockwise spin: the section logic wants an increasing phase
        if np.any(np.diff(phase) <= 0):
            i = int(np.argmax(np.diff(phase) <= 0))
            raise SeriesError(f"phase: the shaft phase does not advance at sample {i + 1}; "
                              "a Poincaré section needs a turning shaft")
    elif omega is not None:
        om = np.asarray(omega, dtype=np.float64)
        om = _vector("omega", om, n) if om.ndim else _vector("omega", om.reshape(1), 1)[0]
        if np.any(np.asarray(om) <= 0):
            raise SeriesError("omega: the spin speed must be > 0 rad/s for a Poincaré section")
        phase = phase_from_omega(t, om)
    if air_gap_m is not None:
        air_gap_m = float(air_gap_m)
        if not (np.isfinite(air_gap_m) and air_gap_m > 0):
            raise SeriesError(f"air_gap_m: expected a positive length in m, got {air_gap_m!r}")
    stator_m = complex(stator_m)
    if not (np.isfinite(stator_m.real) and np.isfinite(stator_m.imag)):
        raise SeriesError(f"stator_m: expected a finite stator centre in m, got {stator_m!r}")
    return MotionSeries(t, x, y, vx, vy, phase, air_gap_m, stator_m)
