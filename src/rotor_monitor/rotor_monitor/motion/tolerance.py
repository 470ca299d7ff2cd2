"""The return tolerance of a window and the range of periods looked for.

A period-n return distance (90th percentile of |P(j+n) − P(j)|, in orbit rms radii) must be
below the tolerance δ = :data:`NOISE_MARGIN` × :data:`RAYLEIGH_Q90` × e, clipped to
[:data:`TOL_MIN`, :data:`TOL_MAX`], where e is the estimated error of one section point: the
white noise per sample and the interpolation error bound of the lines, added in quadrature.
The reasons of every constant are in docs/CLASSIFIER.md §3.
"""

from __future__ import annotations

import numpy as np

from rotor_monitor.motion.spectrum import SpectrumResult

#: 90th percentile of the distance of two points with independent errors of rms 1, √(2 ln 10)
#: (docs/CLASSIFIER.md §3, "The return tolerance δ follows the data").
RAYLEIGH_Q90 = float(np.sqrt(2 * np.log(10)))
#: δ is twice the expected statistic (docs/CLASSIFIER.md §3, "The return tolerance δ follows the data").
NOISE_MARGIN = 2.0
#: Floor of δ, in orbit radii, for noise-free data (docs/CLASSIFIER.md §3, "Floor 1e-4").
TOL_MIN = 1e-4
#: Ceiling of δ, in orbit radii (docs/CLASSIFIER.md §3, "Ceiling 0.1").
TOL_MAX = 0.1
#: Longest period looked for in general, revolutions (docs/CLASSIFIER.md §3, "Periods up to 12").
PERIOD_MAX = 12
#: Longest period looked for when δ <= LONG_PERIOD_TOL (docs/CLASSIFIER.md §3, "Periods up to 64").
PERIOD_MAX_LONG = 64
LONG_PERIOD_TOL = 1e-2


def return_tolerance(spec: SpectrumResult, scale: float, weight: float = 1.0) -> tuple[float, float]:
    """(e, tolerance): the estimated error of one section point and the period-return
    tolerance of a window, both in orbit rms radii (the rule at :data:`NOISE_MARGIN`).
    ``weight``: the section points' interpolation error relative to the spectrum's midpoint
    bound (:meth:`poincare.Section.interpolation_weight`; 0 when every point falls on a sample).
    On denoised samples ``spec.noise_rms`` is the noise the denoiser left (§2, "Denoising")."""
    if not scale > 0:
        return 0.0, TOL_MIN
    e = float(np.hypot(spec.noise_rms / scale, weight * spec.interpolation_error))
    return e, float(min(TOL_MAX, max(TOL_MIN, NOISE_MARGIN * RAYLEIGH_Q90 * e)))


def longest_period(tol: float) -> int:
    """The longest period looked for at return tolerance ``tol``."""
    return PERIOD_MAX_LONG if tol <= LONG_PERIOD_TOL else PERIOD_MAX
