"""The scales of the dimensionless form (MODEL.md §2) for states of the SI kernels.

The kernels integrate (x, y, ẋ, ẏ) in m and m/s from the sagged bearing centre; the analysis
works in (u, v, u′, v′) = (x/c0, y/c0, ẋ/(c0 ω_s), ẏ/(c0 ω_s)) with ω_s = √(k/m) and time
τ = ω_s t.  Distances between states (period detection, Lyapunov exponents) and continuation
from one parameter point to the next are done in these units, so they mean the same thing at
every point of a sweep even when a swept group (δ, α) changes ω_s.  A point with an absorber
(MODEL.md §5.3) has eight states, the disk's then the absorber's (x_a, y_a, ẋ_a, ẏ_a), scaled alike.
"""

from __future__ import annotations

import math

import numpy as np
from rotor_sim.model.groups import natural_frequency
from rotor_sim.model.params import TwinParams


def state_scale(p: TwinParams) -> np.ndarray:
    """(c0, c0, c0 ω_s, c0 ω_s): divide an SI state by it to get (u, v, u′, v′)."""
    c0 = p.amb.air_gap_m
    ws = natural_frequency(p)
    return np.array([c0, c0, c0 * ws, c0 * ws])


def scale_of(p: TwinParams, width: int = 4) -> np.ndarray:
    """:func:`state_scale` for states of ``width`` values: 4 (the disk) or 8 (the disk, then the absorber)."""
    if width not in (4, 8):
        raise ValueError(f"state width: expected 4 or 8 values, got {width}")
    return state_scale(p) if width == 4 else np.tile(state_scale(p), 2)


def to_scaled(state, p: TwinParams) -> np.ndarray:
    """SI state(s) (..., 4 or 8) → (u, v, u′, v′[, u_a, v_a, u_a′, v_a′])."""
    s = np.asarray(state, dtype=np.float64)
    return s / scale_of(p, s.shape[-1])


def to_si(z, p: TwinParams) -> np.ndarray:
    """(u, v, u′, v′[, absorber]) (..., 4 or 8) → SI state(s) (m, m/s)."""
    z = np.asarray(z, dtype=np.float64)
    return z * scale_of(p, z.shape[-1])


def revolution_tau(p: TwinParams) -> float:
    """One shaft revolution in units of τ = ω_s t: 2π/Ω̄."""
    return 2.0 * math.pi * natural_frequency(p) / p.rotor.spin_speed_rad_s
