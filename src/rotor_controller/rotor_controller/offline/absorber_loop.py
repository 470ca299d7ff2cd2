"""Offline loop of the rotor with a passive absorber (MODEL.md §5.3): fixed-step RK4 over the eight
states (x, y, vx, vy, x_a, y_a, vx_a, vy_a) under the continuous PD law.

The disk's acceleration is :func:`rotor_sim.physics.plant.accel` (every force of §1, §5.1, §5.2) with
the pole currents of :func:`rotor_controller.law.pd_law.pd_currents` at every RK4 stage, plus the
coupling force of :func:`rotor_sim.physics.absorber_force.absorber_force`; the absorber feels its
opposite.  An optional harmonic force (F_x cos ωt, F_y cos ωt) on the disk serves the frequency
response checks.  The plant vector is that of :func:`absorber_plant`: the shaft carries the
absorber's weight too (the assumption of :func:`rotor_sim.physics.absorber_force.loaded_gravity`).

Scope: constant spin speed; a step that touches or leaves the stator is *not* split at the crossing
as the 4-state kernels do (MODEL.md §4), so through a rub the step is plain RK4.  The simulator
node, the sweeps and the commissioning do not carry the absorber yet.  Compiled with numba
(:mod:`rotor_sim.jit`): measured 0.6 µs per RK4 step (four derivatives) on a 2-core machine, after
about 4 s of compilation on first use; with ``ROTOR_TWIN_NO_JIT`` it runs as plain Python at about
50 µs per step (some 85 times slower).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rotor_sim.jit import njit
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import (
    A_C,
    A_K,
    A_K3,
    A_M,
    A_ON,
    absorber_force,
    absorber_vector,
    loaded_gravity,
    loaded_sag,
)
from rotor_sim.physics.plant import P_G, P_M, P_YS, accel, pack_plant

from rotor_controller.law.pd_law import law_vector, pd_currents

N_STATE = 8


def absorber_plant(p: TwinParams) -> np.ndarray:
    """:func:`~rotor_sim.physics.plant.pack_plant` with the absorber's weight on the disk: the sag of m + m_a and
    the gravity that makes the disk's own weight term (m + m_a) g.  Without an absorber exactly ``pack_plant(p)``."""
    P = pack_plant(p)
    if p.absorber.kind != "none":
        P[P_G] = loaded_gravity(p)
        P[P_YS] = loaded_sag(p)
    return P


@njit
def deriv8(x, y, vx, vy, xa, ya, vxa, vya, G, phase, omega, t, P, A, F):
    """Time derivative of the eight states (SI) at time t (s) from the start, shaft phase ``phase``."""
    i1, i2, i3, i4 = pd_currents(x, y, vx, vy, G)
    ax, ay = accel(x, y, vx, vy, i1, i2, i3, i4, phase, omega, 0.0, P)
    axa = 0.0
    aya = 0.0
    m = P[P_M]
    if A[A_ON] > 0.5:
        fx, fy = absorber_force(x, y, vx, vy, xa, ya, vxa, vya, A[A_C], A[A_K], A[A_K3])
        ax += fx / m
        ay += fy / m
        axa = -fx / A[A_M]
        aya = -fy / A[A_M]
    if F[0] != 0.0 or F[1] != 0.0:
        cw = math.cos(F[2] * t)
        ax += F[0] * cw / m
        ay += F[1] * cw / m
    return vx, vy, ax, ay, vxa, vya, axa, aya


@njit
def step8(s, G, phi0, omega, t, h, P, A, F):
    """One RK4 step of ``h`` s from time ``t``: returns the new state (float64[8])."""
    hh = 0.5 * h
    ph0 = phi0 + omega * t
    phm = phi0 + omega * (t + hh)
    ph1 = phi0 + omega * (t + h)
    k1 = np.array(deriv8(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], G, ph0, omega, t, P, A, F))
    z = s + hh * k1
    k2 = np.array(deriv8(z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], G, phm, omega, t + hh, P, A, F))
    z = s + hh * k2
    k3 = np.array(deriv8(z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], G, phm, omega, t + hh, P, A, F))
    z = s + h * k3
    k4 = np.array(deriv8(z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], G, ph1, omega, t + h, P, A, F))
    return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit
def rk4_absorber(state, G, phi0, omega, h, n, every, P, A, F, out):
    """Advance ``state`` (float64[8]) in place by ``n`` steps of ``h`` s; ``out[j]`` = the state after j·every steps."""
    s = state.copy()
    out[0] = s
    j = 1
    for k in range(n):
        s = step8(s, G, phi0, omega, k * h, h, P, A, F)
        if (k + 1) % every == 0:
            out[j] = s
            j += 1
    state[:] = s


@dataclass(frozen=True)
class AbsorberRun:
    """A trajectory of the eight states: ``t`` (N,) s, ``state`` (N, 8) SI, disk then absorber."""

    t: np.ndarray
    state: np.ndarray

    @property
    def disk(self) -> np.ndarray:
        return self.state[:, :4]

    @property
    def absorber(self) -> np.ndarray:
        return self.state[:, 4:]


def simulate_absorber(p: TwinParams, state0=None, duration_s: float = 1.0, step_s: float | None = None,
                      force: tuple[float, float, float] | None = None, record_every: int = 1,
                      phase0: float = 0.0) -> AbsorberRun:
    """Integrate the rotor with its absorber (``p.absorber``) under the continuous PD law of ``p``.

    ``state0``: 8 values (default rest; 4 values: the disk's, the absorber at the same place and
    velocity).  ``force``: (F_x, F_y, ω) for a force (F_x cos ωt, F_y cos ωt) N on the disk.
    ``step_s`` defaults to ``numerics.step_s``; the run has round(duration_s/step_s) steps, recorded every
    ``record_every``.
    """
    h = p.numerics.step_s if step_s is None else float(step_s)
    every = int(record_every)
    if h <= 0 or every < 1:
        raise ValueError(f"step_s, record_every: expected > 0 and >= 1, got {h!r}, {record_every!r}")
    n = int(round(duration_s / h))
    n -= n % every
    s = np.zeros(N_STATE)
    if state0 is not None:
        s0 = np.array(state0, dtype=np.float64).reshape(-1)
        if s0.shape == (4,):
            s0 = np.concatenate([s0, s0])
        if s0.shape != (N_STATE,) or not np.all(np.isfinite(s0)):
            raise ValueError(f"state0: expected 4 or 8 finite values, got {np.shape(state0)}")
        s = s0
    F = np.zeros(3) if force is None else np.array(force, dtype=np.float64).reshape(3)
    out = np.empty((n // every + 1, N_STATE))
    rk4_absorber(s, law_vector(p), float(phase0), p.rotor.spin_speed_rad_s, h, n, every,
                 absorber_plant(p), absorber_vector(p), F, out)
    return AbsorberRun(t=np.arange(out.shape[0]) * (h * every), state=out)


def harmonic_amplitude(run: AbsorberRun, omega: float, column: int = 0, periods: int = 20) -> complex:
    """Complex amplitude X (m) of ``state[:, column]`` ≈ Re(X e^{iωt}) over the last ``periods`` forcing periods
    of the run (least squares on cos, sin and a constant)."""
    t_end = run.t[-1]
    sel = run.t >= t_end - periods * 2.0 * math.pi / omega
    t, q = run.t[sel], run.state[sel, column]
    basis = np.column_stack([np.cos(omega * t), np.sin(omega * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, q, rcond=None)
    return complex(a, -b)


def dissipation(run: AbsorberRun, p: TwinParams) -> tuple[float, float]:
    """Energy (J) dissipated over the run by the absorber's damper, ∫ c_a |v_a − v|² dt, and by the disk's own
    viscous damping, ∫ c |v|² dt (trapezoidal at the recording rate; the bearing's share is not included)."""
    d = run.state
    rel2 = (d[:, 6] - d[:, 2]) ** 2 + (d[:, 7] - d[:, 3]) ** 2
    own2 = d[:, 2] ** 2 + d[:, 3] ** 2
    c_a = 0.0 if p.absorber.kind == "none" else p.absorber.damping_ns_per_m
    return float(c_a * np.trapezoid(rel2, run.t)), float(p.rotor.damping_ns_per_m * np.trapezoid(own2, run.t))
