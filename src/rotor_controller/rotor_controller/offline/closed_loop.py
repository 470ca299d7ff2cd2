"""Offline closed loops: the plant of ``rotor_sim`` under the PD law of :mod:`.pd_law`.

* :func:`simulate_continuous`: the paper's loop, the law evaluated at every RK4 stage.
* :func:`simulate_sampled`: the twin's loop, sampled once per control period, zero-order
  hold, ``delay`` periods of transport delay.  This is the offline reference that the
  lockstep twin reproduces bit for bit.
* :func:`batch_poincare`: many parameter points at once (continuous law), one Poincaré
  point per revolution each, for sweeps.

With a passive absorber (``absorber.kind`` tmd or nes, MODEL.md §5.3) the two single-trajectory loops
integrate the eight states with the kernels of :mod:`rotor_sim.physics.absorber_integrator` (the
sampled one the simulator's, so lockstep stays bit for bit), the shaft carrying the absorber's weight,
the absorber starting at rest relative to the disk; they return an :class:`AbsorberTrajectory`.
:func:`batch_poincare` integrates the four states of §1 only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rotor_sim.engine.trajectory import Trajectory
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import absorber_vector
from rotor_sim.physics.absorber_integrator import absorber_at_rest, loaded_plant, make_rk4_absorber, rk4_absorber_held
from rotor_sim.physics.integrators import as_state, make_rk4, make_rk4_batch, rk4_held
from rotor_sim.physics.plant import N_PLANT, pack_plant
from rotor_sim.physics.shaft import Shaft

from rotor_controller.law.pd_law import SampledPD, law_vector, pd_currents, pole_currents

rk4_pd = make_rk4(pd_currents)
#: The batch kernel of the continuous PD loop (see rotor_sim.physics.integrators.make_rk4_batch), public for
#: analyses that drive it themselves (reference_labels: Benettin pairs).
batch_pd = make_rk4_batch(pd_currents)
#: the continuous PD loop of the disk with an absorber (8 states, rub steps split)
rk4_pd_absorber = make_rk4_absorber(pd_currents)


@dataclass
class AbsorberTrajectory(Trajectory):
    """A :class:`Trajectory` of the disk with ``absorber`` (n, 4): x_a, y_a (m), vx_a, vy_a (m/s) at the same
    instants, fixed frame (MODEL.md §5.3)."""

    absorber: np.ndarray | None = None


def _check_periods(n_periods) -> int:
    if int(n_periods) != n_periods or n_periods < 1:
        raise ValueError(f"n_periods: expected a whole number >= 1, got {n_periods!r}")
    return int(n_periods)


def _run(p: TwinParams, state0, n_periods, phase0, step_period, absorber_state0=None):
    """``step_period(k, s, sa, phase, P, A)`` advances the disk ``s`` (and the absorber ``sa``, None without
    one) over period k and returns the currents it held."""
    n = _check_periods(n_periods)
    T = p.control_period_s
    shaft = Shaft(p.rotor.spin_speed_rad_s, T, phase0)
    s = as_state(np.zeros(4) if state0 is None else state0)
    fitted = p.absorber.kind != "none"
    if absorber_state0 is not None and not fitted:
        raise ValueError("absorber_state0: absorber.kind is none (no absorber to start)")
    sa = (as_state(absorber_at_rest(s) if absorber_state0 is None else absorber_state0)) if fitted else None
    out = np.empty((n + 1, 4))
    hist = np.empty((n + 1, 4)) if fitted else None
    cur = np.full((n + 1, 4), np.nan)
    phase = np.empty(n + 1)
    out[0] = s
    if fitted:
        hist[0] = sa
    P, A = (loaded_plant(p), absorber_vector(p)) if fitted else (pack_plant(p), None)
    for k in range(n):
        phase[k] = shaft.phase
        cur[k] = step_period(k, s, sa, shaft.phase, P, A)
        shaft.advance()
        out[k + 1] = s
        if fitted:
            hist[k + 1] = sa
    phase[n] = shaft.phase
    t = np.arange(n + 1) * T
    kw = dict(t=t, state=out, phase=phase, omega=np.full(n + 1, shaft.omega), currents=cur, air_gap_m=p.amb.air_gap_m)
    return AbsorberTrajectory(**kw, absorber=hist) if fitted else Trajectory(**kw)


def simulate_continuous(p: TwinParams, state0=None, n_periods: int = 1000, phase0: float = 0.0,
                        step_s: float | None = None, absorber_state0=None) -> Trajectory:
    """Continuous PD loop, recorded once per control period (``p.controller.rate_hz``).

    ``step_s`` (default ``p.numerics.step_s``) must divide the control period.  With an absorber its
    initial state is ``absorber_state0`` (default: at rest relative to the disk's).
    """
    h = p.numerics.step_s if step_s is None else step_s
    n_sub = int(round(p.control_period_s / h))
    if n_sub < 1 or abs(n_sub * h - p.control_period_s) > 1e-9 * p.control_period_s:
        raise ValueError(f"step_s: {h!r} s does not divide the control period {p.control_period_s!r} s")
    G = law_vector(p)
    omega = p.rotor.spin_speed_rad_s

    def period(k, s, sa, phi, P, A):
        c = pole_currents(s, G)
        if sa is None:
            rk4_pd(s, G, phi, omega, 0.0, h, n_sub, P)
        else:
            rk4_pd_absorber(s, sa, G, phi, omega, 0.0, h, n_sub, P, A)
        return c

    return _run(p, state0, n_periods, phase0, period, absorber_state0)


def simulate_sampled(p: TwinParams, state0=None, n_periods: int = 1000, phase0: float = 0.0,
                     delay: int | None = None, held_kernel=None, absorber_state0=None) -> Trajectory:
    """Sampled-data PD loop with zero-order hold and ``delay`` periods (default from ``p``).

    ``held_kernel``: the RK4 kernel of a period with held currents, with the signature of
    :data:`rotor_sim.physics.integrators.rk4_held` (the default; a benchmark passes another), or with an
    absorber that of :data:`rotor_sim.physics.absorber_integrator.rk4_absorber_held` (the default then).
    ``absorber_state0``: the absorber's initial state (default: at rest relative to the disk's, as
    :class:`~rotor_sim.engine.sim_engine.SimEngine` starts it).
    """
    ctl = SampledPD(law_vector(p), p.controller.delay_periods if delay is None else delay)
    h, n_sub, omega = p.numerics.step_s, p.substeps, p.rotor.spin_speed_rad_s
    fitted = p.absorber.kind != "none"
    rk4 = (rk4_absorber_held if fitted else rk4_held) if held_kernel is None else held_kernel

    def period(k, s, sa, phi, P, A):
        c = ctl.sample(s)
        if sa is None:
            rk4(s, c, phi, omega, 0.0, h, n_sub, P)
        else:
            rk4(s, sa, c, phi, omega, 0.0, h, n_sub, P, A)
        return c

    return _run(p, state0, n_periods, phase0, period, absorber_state0)


def batch_poincare(points: list[TwinParams], n_rev: int, steps_per_rev: int = 400, states0=None,
                   phase0: float | np.ndarray = 0.0):
    """Integrate many parameter points (continuous law) and sample each once per revolution.

    Returns ``(poincare, final)``: poincare (N, n_rev, 4) is the state at shaft phase
    ``phase0`` + 2πj after revolution j + 1, final (N, 4) the last state, to continue a sweep.
    """
    npts = len(points)
    if npts == 0:
        raise ValueError("points: expected at least one parameter point")
    P, G, omega = batch_inputs(points)
    if np.any(omega <= 0):
        raise ValueError("points: every point needs rotor.spin_speed_rad_s > 0 for a Poincaré section")
    states = np.zeros((npts, 4)) if states0 is None else np.array(states0, dtype=np.float64).reshape(npts, 4)
    phi = np.broadcast_to(np.asarray(phase0, dtype=np.float64), (npts,)).copy()
    out = np.empty((npts, int(n_rev), 4))
    batch_pd(states, G, phi, omega, int(steps_per_rev), int(n_rev), P, out)
    return out, states


def batch_inputs(points: list[TwinParams]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The per-point inputs of :data:`batch_pd`: plant vectors P (N, N_PLANT), law vectors
    G (N, 3) and spin speeds (N,) rad/s."""
    P = np.stack([pack_plant(q) for q in points]).reshape(len(points), N_PLANT)
    G = np.stack([law_vector(q) for q in points])
    return P, G, np.array([q.rotor.spin_speed_rad_s for q in points])


def poincare_phases(points: list[TwinParams]) -> np.ndarray:
    """The section phase ``numerics.poincare_phase_rad`` of each point (N,) rad."""
    return np.array([q.numerics.poincare_phase_rad for q in points])
