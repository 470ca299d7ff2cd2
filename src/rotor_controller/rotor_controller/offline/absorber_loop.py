"""Offline loop of the rotor with a passive absorber (MODEL.md §5.3): the eight states (x, y, vx, vy,
x_a, y_a, vx_a, vy_a) under the continuous PD law, on the twin's one 8-state kernel
(:data:`~rotor_controller.offline.closed_loop.rk4_pd_absorber`, :mod:`rotor_sim.physics.absorber_integrator`).

The disk's acceleration is :func:`rotor_sim.physics.plant.accel` (every force of §1, §5.1, §5.2) with
the pole currents of :func:`rotor_controller.law.pd_law.pd_currents` at every RK4 stage, plus the
coupling force of :func:`rotor_sim.physics.absorber_force.absorber_force`; the absorber feels its
opposite.  The plant vector is :func:`~rotor_sim.physics.absorber_integrator.loaded_plant`: the shaft
carries the absorber's weight too.  A step that touches or leaves the stator is split at the crossing
as the 4-state kernels split it (MODEL.md §4); with ``absorber.kind`` none the disk's trajectory is the
4-state kernel's bit for bit.  The frequency-response checks force the disk harmonically through its
unbalance (m e Ω² at the spin speed Ω, the forcing frequency).

:func:`simulate_absorber` is one trajectory (constant spin speed), recorded every ``record_every`` steps;
:func:`batch_poincare_absorber` many parameter points at once, one Poincaré point per revolution (the
sweeps' kernel for points with an absorber).  Compiled with numba (:mod:`rotor_sim.jit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from rotor_sim.jit import njit, prange
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import absorber_vector
from rotor_sim.physics.absorber_integrator import loaded_plant
from rotor_sim.physics.plant import N_PLANT

from rotor_controller.law.pd_law import law_vector
from rotor_controller.offline.closed_loop import rk4_pd_absorber

N_STATE = 8


@njit(parallel=True)
def batch_absorber(states, G, phi0, omega, steps_per_rev, n_rev, P, A, out):
    """Many independent points, as ``make_rk4_batch``'s kernel: ``states`` (N, 8) advanced in place by ``n_rev``
    revolutions of ``steps_per_rev`` steps at the speeds ``omega`` (N,) rad/s, each revolution from the section
    phase ``phi0`` (N,); ``out`` (N, n_rev, 8) gets the state after each.  ``G``, ``P``, ``A`` are per point.
    The step is the twin's one 8-state kernel (:data:`~rotor_controller.offline.closed_loop.rk4_pd_absorber`)."""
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
    """The per-point inputs of :func:`batch_absorber`: plant vectors P (N, N_PLANT) of :func:`loaded_plant`,
    law vectors G (N, 3), spin speeds (N,) rad/s and absorber vectors A (N, N_ABSORBER)."""
    P = np.stack([loaded_plant(q) for q in points]).reshape(len(points), N_PLANT)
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
                      record_every: int = 1, phase0: float = 0.0) -> AbsorberRun:
    """Integrate the rotor with its absorber (``p.absorber``) under the continuous PD law of ``p``.

    ``state0``: 8 values (default rest; 4 values: the disk's, the absorber at the same place and
    velocity).  ``step_s`` defaults to ``numerics.step_s``; the run has round(duration_s/step_s) steps,
    recorded every ``record_every`` (each record one call of the kernel from the shaft phase reached).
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
    disk, absorber = s[:4].copy(), s[4:].copy()
    G, P, A, omega = law_vector(p), loaded_plant(p), absorber_vector(p), p.rotor.spin_speed_rad_s
    out = np.empty((n // every + 1, N_STATE))
    out[0] = s
    for j in range(n // every):
        rk4_pd_absorber(disk, absorber, G, float(phase0) + omega * ((j * every) * h), omega, 0.0, h, every, P, A)
        out[j + 1, :4], out[j + 1, 4:] = disk, absorber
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
