"""Colour a sweep by the sliding-window classifier (:mod:`rotor_monitor.classifier`) instead of
the reference labels: each point is run on from its final state and the dense samples are
classified the way the monitor classifies a live or recorded series.

This is the bridge between the two: the reference labels (long runs, strict period, Lyapunov
exponent) are the ground truth, the window classifier is what the twin can afford online.
Comparing both colourings of one sweep shows where the classifier disagrees.
"""

from __future__ import annotations

import math

import numpy as np
from rotor_sim.params import TwinParams

from .dense_orbit import dense_orbit

#: the classifier's class names → the diagram's (``transient`` is drawn as unresolved)
_NAMES = {"quasi-periodic": "quasi-periodic", "chaotic": "chaotic", "unbounded": "unbounded",
          "transient": "unresolved"}


def available() -> bool:
    """Whether the window classifier module is installed."""
    try:
        from . import classifier  # noqa: F401
    except ImportError:
        return False
    return True


def window_class(p: TwinParams, state_si, n_rev: int = 256, samples_per_rev: int = 20,
                 steps_per_rev: int = 400) -> str:
    """The window classifier's verdict on ``n_rev`` revolutions from ``state_si``, as a diagram
    class name (``periodic-n``, ``quasi-periodic``, ``chaotic``, ``unbounded``, ``unresolved``)."""
    from .classifier import classify

    if not np.all(np.isfinite(state_si)):
        return "unbounded"
    t, st = dense_orbit(p, state_si, n_rev, steps_per_rev, samples_per_rev)
    if not np.all(np.isfinite(st)):
        return "unbounded"
    om = p.rotor.spin_speed_rad_s
    phase = p.numerics.poincare_phase_rad + om * t
    v = classify(t, st[:, 0], st[:, 1], vx=st[:, 2], vy=st[:, 3], phase=phase, air_gap_m=p.amb.air_gap_m,
                 phase0=p.numerics.poincare_phase_rad % (2 * math.pi))
    if v.cls == "periodic":
        return f"periodic-{v.period}"
    return _NAMES.get(v.cls, "unresolved")


def sweep_window_classes(result, base: TwinParams, n_rev: int = 256, progress=None) -> np.ndarray:
    """Window-classifier names (n_branch, N) for every point of a
    :class:`~rotor_monitor.bifurcation.SweepResult` (run on from ``result.final``)."""
    from .bifurcation import point_at
    from .scaling import to_si

    out = np.empty(result.rho.shape[:2], dtype=object)
    for k, v in enumerate(result.values):
        p = point_at(base, result.param, v, result.fixed)
        for b in range(len(result.directions)):
            out[b, k] = window_class(p, to_si(result.final[b, k], p), n_rev)
            if progress is not None:
                progress(1)
    return out
