"""Offline loop of the rotor with a passive absorber (MODEL.md §5.3): fixed-step RK4 over the eight
states (x, y, vx, vy, x_a, y_a, vx_a, vy_a) under the continuous PD law.

The disk's acceleration is :func:`rotor_sim.physics.plant.accel` (every force of §1, §5.1, §5.2) with
the pole currents of :func:`rotor_controller.law.pd_law.pd_currents` at every RK4 stage, plus the
coupling force of :func:`rotor_sim.physics.absorber_force.absorber_force`; the absorber feels its
opposite.  An optional harmonic force (F_x cos ωt, F_y cos ωt) on the disk serves the frequency
response checks.  The plant vector is that of :func:`absorber_plant`: the shaft carries the
absorber's weight too (the assumption of :func:`rotor_sim.physics.absorber_force.loaded_gravity`).

Scope: constant spin speed.  A step that touches or leaves the stator (r_s = c0, the disk's radius from
the stator centre) is split at the crossing as the 4-state kernels split it (MODEL.md §4,
:mod:`rotor_sim.physics.contact_event`: the same Illinois search, tolerance and caps, on the eight-state
step re-taken from the step's start), so RK4 keeps its order through a rub; with ``absorber.kind`` none
the disk's trajectory is the 4-state kernel's bit for bit, through a rub too.

:func:`batch_poincare_absorber` runs many parameter points at once, one Poincaré point per revolution (the
sweeps' kernel for points with an absorber), on the twin's 8-state kernel
(:mod:`rotor_sim.physics.absorber_integrator`), whose arithmetic this module's step repeats: the two agree
bit for bit, through rub too (``tests/unit/test_absorber_sweeps.py``).  This module keeps its own step for
the harmonic force on the disk, which that kernel does not take.  Compiled with numba
(:mod:`rotor_sim.jit`): measured 0.6 µs per RK4 step (four derivatives) on a 2-core machine, after
about 4 s of compilation on first use; with ``ROTOR_TWIN_NO_JIT`` it runs as plain Python at about
50 µs per step (some 85 times slower).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rotor_sim.jit import njit, prange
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
from rotor_sim.physics.contact_event import MAX_EVENTS, MAX_ITER, TOL, crosses, gap
from rotor_sim.physics.plant import N_PLANT, P_G, P_M, P_YS, accel, pack_plant

from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_controller.offline.closed_loop import rk4_pd_absorber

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
def _locate8(s, G, phi0, omega, t, h, P, A, F, g0, s1):
    """The crossing of r_s = c0 inside a step of h s from ``s`` whose end ``s1`` is on the other side:
    ``(θ, state at θ h)``, θ the end of the Illinois bracket on the new side (as ``contact_event``'s locate)."""
    new_side = gap(s1[0], s1[1], P) > 0.0
    a, ga = 0.0, g0
    b, gb = 1.0, gap(s1[0], s1[1], P)
    last = 0
    for _ in range(MAX_ITER):
        if b - a <= TOL:
            break
        th = (a * gb - b * ga) / (gb - ga)
        if not th > a + 0.25 * TOL:  # also catches NaN
            th = a + 0.25 * TOL
        elif th > b - 0.25 * TOL:
            th = b - 0.25 * TOL
        st = step8(s, G, phi0, omega, t, th * h, P, A, F)
        gt = gap(st[0], st[1], P)
        if (gt > 0.0) == new_side:
            b, gb = th, gt
            s1 = st
            if last == 1:  # Illinois: the same end moved twice, halve the other's value
                ga *= 0.5
            last = 1
        else:
            a, ga = th, gt
            if last == -1:
                gb *= 0.5
            last = -1
    return b, s1


@njit
def split8(s, G, phi0, omega, t, h, P, A, F, s1):
    """The step of h s from ``s`` whose full-step end ``s1`` is across r_s = c0, taken in parts split at the
    crossings (at most ``MAX_EVENTS``; the rest unsplit), as ``contact_event``'s split."""
    g0 = gap(s[0], s[1], P)
    done = 0.0  # time of the step already taken (s)
    for _ in range(MAX_EVENTS):
        if (gap(s1[0], s1[1], P) > 0.0) == (g0 > 0.0):
            break
        th, s = _locate8(s, G, phi0, omega, t + done, h - done, P, A, F, g0, s1)
        done += th * (h - done)
        g0 = gap(s[0], s[1], P)
        s1 = step8(s, G, phi0, omega, t + done, h - done, P, A, F)
    return s1


@njit
def advance8(s, G, phi0, omega, t, h, P, A, F):
    """One step of ``h`` s from time ``t``, split at the stator crossings (:func:`split8`) when it has any."""
    s1 = step8(s, G, phi0, omega, t, h, P, A, F)
    if crosses(s[0], s[1], s1[0], s1[1], P):
        s1 = split8(s, G, phi0, omega, t, h, P, A, F, s1)
    return s1


@njit
def rk4_absorber(state, G, phi0, omega, h, n, every, P, A, F, out):
    """Advance ``state`` (float64[8]) in place by ``n`` steps of ``h`` s; ``out[j]`` = the state after j·every steps."""
    s = state.copy()
    out[0] = s
    j = 1
    for k in range(n):
        s = advance8(s, G, phi0, omega, k * h, h, P, A, F)
        if (k + 1) % every == 0:
            out[j] = s
            j += 1
    state[:] = s


@njit(parallel=True)
def batch_absorber(states, G, phi0, omega, steps_per_rev, n_rev, P, A, out):
    """Many independent points, as ``make_rk4_batch``'s kernel: ``states`` (N, 8) advanced in place by ``n_rev``
    revolutions of ``steps_per_rev`` steps at the speeds ``omega`` (N,) rad/s, each revolution from the section
    phase ``phi0`` (N,); ``out`` (N, n_rev, 8) gets the state after each.  ``G``, ``P``, ``A`` are per point.
    The step is the twin's one 8-state kernel (:data:`~rotor_controller.offline.closed_loop.rk4_pd_absorber`,
    :mod:`rotor_sim.physics.absorber_integrator`), the same arithmetic as :func:`advance8`."""
    for i in prange(states.shape[0]):
        s = states[i, :4].copy()
        sa = states[i, 4:].copy()
        h = 2.0 * math.pi / (omega[i] * steps_per_rev)
        for r in range(n_rev):
            rk4_pd_absorber(s, sa, G[i], phi0[i], omega[i], 0.0, h, steps_per_rev, P[i], A[i])
            out[i, r, :4] = s
            out[i, r, 4:] = sa
        states[i, :4] = s
        states[i, 4:] = sa


def absorber_inputs(points: list[TwinParams]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The per-point inputs of :func:`batch_absorber`: plant vectors P (N, N_PLANT) of :func:`absorber_plant`,
    law vectors G (N, 3), spin speeds (N,) rad/s and absorber vectors A (N, N_ABSORBER)."""
    P = np.stack([absorber_plant(q) for q in points]).reshape(len(points), N_PLANT)
    G = np.stack([law_vector(q) for q in points])
    A = np.stack([absorber_vector(q) for q in points])
    return P, G, np.array([q.rotor.spin_speed_rad_s for q in points]), A


def batch_poincare_absorber(points: list[TwinParams], n_rev: int, steps_per_rev: int = 400, states0=None,
                            phase0: float | np.ndarray = 0.0):
    """:func:`rotor_controller.offline.closed_loop.batch_poincare` for points with an absorber: ``(poincare, final)``,
    poincare (N, n_rev, 8) the eight states after each revolution at the section phase, final (N, 8)."""
    n = len(points)
    if n == 0:
        raise ValueError("points: expected at least one parameter point")
    P, G, omega, A = absorber_inputs(points)
    if np.any(omega <= 0):
        raise ValueError("points: every point needs rotor.spin_speed_rad_s > 0 for a Poincaré section")
    states = np.zeros((n, N_STATE)) if states0 is None else np.array(states0, dtype=np.float64).reshape(n, N_STATE)
    phi = np.broadcast_to(np.asarray(phase0, dtype=np.float64), (n,)).copy()
    out = np.empty((n, int(n_rev), N_STATE))
    batch_absorber(states, G, phi, omega, int(steps_per_rev), int(n_rev), P, A, out)
    return out, states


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
