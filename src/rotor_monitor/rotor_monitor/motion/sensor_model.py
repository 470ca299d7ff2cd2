"""What a pair of displacement probes makes of an orbit: the sensor model of the classifier's
real-sensor validation (docs/CLASSIFIER.md §6, "Real sensors").  Pure numpy, seeded.

Two probes at 0 and 90° (x and y) read the rotor's displacement.  Each reading is, in this
order:

1. **Runout** (mechanical and electrical): the probe sees the target surface, whose radius
   varies with the shaft angle under the probe.  A once-per-revolution term (an eccentric
   target) and a twice-per-revolution term (ovality), e(φ) = a cos(φ + θ1) + b cos(2φ + θ2), φ
   the shaft phase: the x probe reads e(φ), the y probe (90° on) e(φ − π/2).  a and b are
   fractions of the air gap c0; θ1, θ2 drawn from the seed unless given.  Runout is
   synchronous: it moves every stroboscopic section point by the same amount and leaves the
   class unchanged (an added periodic-1 signal).
2. **White noise**: Gaussian, independent per probe and sample, of ``noise`` × that
   coordinate's standard deviation (of the true motion plus runout).
3. **Quantisation**: an ADC of ``bits`` bits over ±``range`` (default ±c0): the reading is
   rounded to a step of 2 range / 2^bits and saturates at the ends of the range.

Probes measure positions only: :func:`sense` returns no velocities (the classifier then
interpolates the section with the spline's slopes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorModel:
    """Errors of the probes (see the module notes).  Lengths relative to the air gap c0."""

    noise: float = 0.0  # white noise rms, fraction of each coordinate's standard deviation
    bits: int | None = None  # ADC resolution (None: not quantised)
    range_c0: float = 1.0  # ADC range ±range_c0 × c0
    runout_1x: float = 0.0  # amplitude a of the once-per-revolution runout, fraction of c0
    runout_2x: float = 0.0  # amplitude b of the twice-per-revolution runout, fraction of c0
    runout_phase: tuple[float, float] | None = None  # (θ1, θ2) rad; None: drawn from the seed

    @property
    def label(self) -> str:
        """A short name of the model, e.g. ``noise 5 %, 12 bit, runout 2+1 % c0``."""
        parts = [f"noise {100 * self.noise:g} %"] if self.noise else []
        if self.bits:
            parts.append(f"{self.bits} bit")
        if self.runout_1x or self.runout_2x:
            parts.append(f"runout {100 * self.runout_1x:g}+{100 * self.runout_2x:g} % c0")
        return ", ".join(parts) or "clean"


def runout(phase: np.ndarray, a: float, b: float, theta: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) runout of the two probes (same unit as a, b) at shaft phase ``phase`` (rad)."""
    phase = np.asarray(phase, float)

    def e(phi):
        return a * np.cos(phi + theta[0]) + b * np.cos(2 * phi + theta[1])

    return e(phase), e(phase - np.pi / 2)


def quantise(v: np.ndarray, bits: int, full_scale: float) -> np.ndarray:
    """Round to the ADC step 2 full_scale / 2^bits and saturate at [−full_scale, full_scale − step]."""
    step = 2.0 * full_scale / 2**bits
    codes = np.clip(np.round(np.asarray(v, float) / step), -(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    return codes * step


def sense(x, y, phase, air_gap_m: float, model: SensorModel, rng: np.random.Generator | int | None = 0):
    """The probes' readings ``(x, y)`` (m) of the true displacements ``x``, ``y`` (m) at shaft
    phase ``phase`` (rad), under ``model``; ``rng`` a Generator or a seed (reproducible)."""
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    x, y = np.array(x, float), np.array(y, float)
    theta = model.runout_phase
    if theta is None:
        theta = tuple(rng.uniform(0.0, 2 * np.pi, 2))
    if model.runout_1x or model.runout_2x:
        rx, ry = runout(phase, model.runout_1x * air_gap_m, model.runout_2x * air_gap_m, theta)
        x, y = x + rx, y + ry
    if model.noise:
        x = x + rng.normal(size=x.shape) * (model.noise * x.std())
        y = y + rng.normal(size=y.shape) * (model.noise * y.std())
    if model.bits:
        full = model.range_c0 * air_gap_m
        x, y = quantise(x, model.bits, full), quantise(y, model.bits, full)
    return x, y


def saturated_share(x, y, air_gap_m: float, model: SensorModel) -> float:
    """Share of the readings at either end of the ADC range (0 without quantisation)."""
    if not model.bits:
        return 0.0
    full = model.range_c0 * air_gap_m
    step = 2.0 * full / 2**model.bits
    v = np.concatenate([np.asarray(x, float), np.asarray(y, float)])
    return float(np.mean((v <= -full + 0.5 * step) | (v >= full - 1.5 * step)))
