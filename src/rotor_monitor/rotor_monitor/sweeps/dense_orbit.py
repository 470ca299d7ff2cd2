"""Densely sampled trajectories under the continuous PD law, for orbit figures and for the
contact statistics of the reference labels.

:func:`rotor_controller.offline.closed_loop.batch_poincare` returns one state per revolution; to see
the orbit between sections (and whether it touches the stator between them) the same RK4
kernel (``closed_loop.rk4_pd``, contact steps split at r = c0) is stepped here
``steps_per_rev`` times per revolution and sampled every ``stride`` steps.  The shaft phase of
every chunk is computed from the whole step count modulo one revolution, so it does not drift,
and a trajectory integrated in several calls of whole revolutions (:func:`chunks`, to report
progress) is the one integrated in one call, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from rotor_controller.law.pd_law import law_vector
from rotor_controller.offline.closed_loop import batch_inputs, poincare_phases, rk4_pd, rk4_pd_absorber
from rotor_sim.jit import njit, prange
from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.physics.absorber_force import absorber_vector
from rotor_sim.physics.absorber_integrator import absorber_at_rest, loaded_plant
from rotor_sim.physics.integrators import as_state
from rotor_sim.physics.plant import P_C0, P_XIX, P_XIY, pack_plant

#: revolutions per kernel call when progress is reported: a call on one thread costs a few µs,
#: a revolution of 400 RK4 steps ≈ 0.12 ms, so 20 revolutions per call cost < 1 % more
CHUNK_REV = 20


def chunks(n_rev: int, progress=None, size: int = CHUNK_REV):
    """``(first revolution, revolutions)`` of the kernel calls: one call without ``progress``,
    else calls of ``size`` revolutions (the last one shorter)."""
    n_rev = int(n_rev)
    step = n_rev if progress is None else int(size)
    return [(r0, min(step, n_rev - r0)) for r0 in range(0, n_rev, max(step, 1))]


def state_width(p: TwinParams) -> int:
    """The number of states of ``p``'s trajectory: 4 (the disk), 8 with an absorber (the disk, then the absorber)."""
    return 4 if p.absorber.kind == "none" else 8


def start_state(p: TwinParams, state0) -> np.ndarray:
    """``state0`` (SI) as a start state of ``p``'s width: 4 values given to a point with an absorber put the
    absorber at the disk's place, moving with it (its static rest relative to the disk)."""
    s = np.asarray(state0, dtype=np.float64).ravel()
    if state_width(p) == 8 and s.size == 4:
        s = np.concatenate([s, absorber_at_rest(s)])
    if s.size != state_width(p):
        raise ValueError(f"state0: expected {state_width(p)} values, got {s.size}")
    return s.copy()


@njit
def _dense(state, G, phi0, omega, steps_per_rev, stride, n_rev, P, out):
    h = 2.0 * math.pi / (omega * steps_per_rev)
    per_rev = steps_per_rev // stride
    k = 0
    for _ in range(n_rev):
        for j in range(per_rev):
            phi = phi0 + 2.0 * math.pi * (j * stride) / steps_per_rev
            rk4_pd(state, G, phi, omega, 0.0, h, stride, P)
            out[k, 0] = state[0]
            out[k, 1] = state[1]
            out[k, 2] = state[2]
            out[k, 3] = state[3]
            k += 1


@njit
def _dense8(state, G, phi0, omega, steps_per_rev, stride, n_rev, P, A, out):
    """:func:`_dense` on the eight states (the disk, then the absorber), advanced in place."""
    h = 2.0 * math.pi / (omega * steps_per_rev)
    per_rev = steps_per_rev // stride
    s = state[:4].copy()
    sa = state[4:].copy()
    k = 0
    for _ in range(n_rev):
        for j in range(per_rev):
            phi = phi0 + 2.0 * math.pi * (j * stride) / steps_per_rev
            rk4_pd_absorber(s, sa, G, phi, omega, 0.0, h, stride, P, A)
            out[k, :4] = s
            out[k, 4:] = sa
            k += 1
    state[:4] = s
    state[4:] = sa


@njit(parallel=True)
def _contact_stats(states, G, phi0, omega, steps_per_rev, n_rev, P, rho_max, contact):
    """Per member: largest r_s/c0 and fraction of steps with r_s > c0, sampled at every step (r_s from
    the stator centre: the bearing centre unless the stator is offset)."""
    for i in prange(states.shape[0]):
        s = states[i].copy()
        h = 2.0 * math.pi / (omega[i] * steps_per_rev)
        c0 = P[i, P_C0]
        big = 0.0
        n_in = 0
        for _ in range(n_rev):
            for j in range(steps_per_rev):
                phi = phi0[i] + 2.0 * math.pi * j / steps_per_rev
                rk4_pd(s, G[i], phi, omega[i], 0.0, h, 1, P[i])
                u = s[0] - P[i, P_XIX]  # from the stator centre (MODEL.md §5.2)
                w = s[1] - P[i, P_XIY]
                rr = math.sqrt(u * u + w * w) / c0
                if not rr <= big:  # also propagates NaN
                    big = rr
                if rr > 1.0:
                    n_in += 1
        rho_max[i] = big
        contact[i] = n_in / (n_rev * steps_per_rev)
        states[i, 0] = s[0]
        states[i, 1] = s[1]
        states[i, 2] = s[2]
        states[i, 3] = s[3]


def dense_orbit(p: TwinParams, state0, n_rev: int, steps_per_rev: int = 400, samples_per_rev: int = 100,
                phase0: float | None = None, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """Integrate ``n_rev`` revolutions from ``state0`` (SI) sampled ``samples_per_rev`` times per
    revolution (must divide ``steps_per_rev``).

    Returns ``(t, states)``: t (n,) in s after the start (first sample one stride in), states
    (n, 4) SI, or (n, 8) with an absorber (the disk, then the absorber; ``state0`` of 4 values puts the
    absorber at the disk's place).  ``states[samples_per_rev - 1 :: samples_per_rev]`` are the Poincaré points.
    ``progress`` (optional) is called with the revolutions done after every
    :data:`CHUNK_REV`; the kernel then runs in whole revolutions per call, which gives the same
    numbers bit for bit (the phase of a step depends only on its place in its revolution).
    """
    if steps_per_rev % samples_per_rev:
        raise ValueError(f"samples_per_rev {samples_per_rev} must divide steps_per_rev {steps_per_rev}")
    stride = steps_per_rev // samples_per_rev
    phi = p.numerics.poincare_phase_rad if phase0 is None else phase0
    om = p.rotor.spin_speed_rad_s
    width = state_width(p)
    s = as_state(state0) if width == 4 else start_state(p, state0)
    out = np.empty((n_rev * samples_per_rev, width))
    G = law_vector(p)
    P = pack_plant(p) if width == 4 else loaded_plant(p)
    A = absorber_vector(p) if width == 8 else None
    for r0, m in chunks(n_rev, progress):
        rows = out[r0 * samples_per_rev:(r0 + m) * samples_per_rev]
        if A is None:
            _dense(s, G, float(phi), om, int(steps_per_rev), int(stride), m, P, rows)
        else:
            _dense8(s, G, float(phi), om, int(steps_per_rev), int(stride), m, P, A, rows)
        if progress is not None:
            progress(m)
    t = (np.arange(out.shape[0]) + 1) * stride * 2.0 * math.pi / (om * steps_per_rev)
    return t, out


def warm_up(p: TwinParams) -> None:
    """Compile the kernels of this module now (numba; a few seconds each), so that a progress
    bar started afterwards measures the integration and not the compilation."""
    G, P = law_vector(p), pack_plant(p)
    if state_width(p) == 8:
        _dense8(np.zeros(8), G, 0.0, float(p.rotor.spin_speed_rad_s), 4, 1, 0, loaded_plant(p), absorber_vector(p),
                np.empty((0, 8)))
        return
    _dense(np.zeros(4), G, 0.0, float(p.rotor.spin_speed_rad_s), 4, 1, 0, P, np.empty((0, 4)))
    contact_stats([p], np.zeros((1, 4)), 1, steps_per_rev=4)  # one revolution of four steps


def contact_stats(points: list[TwinParams], states0, n_rev: int, steps_per_rev: int = 400,
                  phase0=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point, ``n_rev`` revolutions from its state (SI, (N, 4)) in parallel, checked at
    every RK4 step: ``(rho_max, contact_fraction, final_states)``.

    Sampling at every step of 2π/steps_per_rev of shaft phase under-reads the peak of a smooth
    whirl by at most (π/steps_per_rev)²/2 relative (3e-5 at 400 steps); contact shorter than a
    step can be missed, which is why a grazing threshold is applied by the caller.
    """
    n = len(points)
    for q in points:  # the disk's four states only: it would ignore an absorber (MODEL.md §5.3)
        if q.absorber.kind != "none":
            raise ParameterError(f"absorber.kind: dense_orbit.contact_stats integrates the disk alone and would "
                                 f"ignore the {q.absorber.kind}; use absorber_labels.contact_stats8")
    P, G, om = batch_inputs(points)
    if phase0 is None:
        phase0 = poincare_phases(points)
    phi = np.broadcast_to(np.asarray(phase0, dtype=np.float64), (n,)).copy()
    s = np.array(states0, dtype=np.float64).reshape(n, 4).copy()
    rho_max = np.empty(n)
    frac = np.empty(n)
    _contact_stats(s, G, phi, om, int(steps_per_rev), int(n_rev), P, rho_max, frac)
    return rho_max, frac, s
