"""The simulator's per-period logic without ROS: what ``sim_node`` does each tick.

Each control period k the engine exposes sample k (the state at t_k = k T) and integrates
[t_k, t_k+1) with one set of pole currents held constant (zero-order hold), in
``substeps`` RK4 steps.  Which currents is the node's business:

* lockstep: the controller's answer to sample k, through a :class:`DelayLine` of
  ``controller.delay_periods`` (exactly the offline :func:`simulate_sampled`);
* real time: the newest currents received, or a fail-safe when the watchdog fired;

plus, when an :class:`Injection` is set, a commissioning test current (not on a fail-safe).

A state that is not finite or leaves ``unbounded_rho`` × c0 stops the integration
(flagged, never a crash): the Maclaurin bearing law and friction-driven whirl can run away.

With a passive absorber (``absorber.kind`` tmd or nes, MODEL.md §5.3) each period is the 8-state
kernel :data:`rotor_sim.physics.absorber_integrator.rk4_absorber_held` (the same step, hold and
contact splitting) on the plant that carries the absorber's weight, and :attr:`SimEngine.absorber_state`
holds (x_a, y_a, vx_a, vy_a) (SI, fixed frame); :attr:`SimEngine.state` stays the disk's four states.
Without one (kind none) it is None and the engine is the 4-state kernel exactly as before.
"""

from __future__ import annotations

import math

import numpy as np

from rotor_sim.engine.delay_line import DelayLine
from rotor_sim.engine.injection import Injection
from rotor_sim.model.groups import effective_bias
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import absorber_vector
from rotor_sim.physics.absorber_integrator import absorber_at_rest, loaded_plant, rk4_absorber_held
from rotor_sim.physics.integrators import as_state, rk4_held
from rotor_sim.physics.plant import P_KU, P_ME, contact_force, pack_plant
from rotor_sim.physics.shaft import Shaft
from rotor_sim.physics.ump_force import ump_stiffness

FAILSAFES = ("hold", "bias_only", "coils_off")


class SimEngine:
    def __init__(self, p: TwinParams, state0=None, phase0: float = 0.0, unbounded_rho: float = 10.0,
                 omega0: float | None = None, absorber_state0=None):
        self.p = p
        fitted = p.absorber.kind != "none"
        self.P = loaded_plant(p) if fitted else pack_plant(p)
        self.h = p.numerics.step_s
        self.n_sub = p.substeps
        omega0 = p.rotor.spin_speed_rad_s if omega0 is None else omega0
        self.shaft = Shaft(omega0, p.control_period_s, phase0)
        self.state = as_state(np.zeros(4) if state0 is None else state0)
        #: the absorber's (x_a, y_a, vx_a, vy_a) in m and m/s, fixed frame (MODEL.md §5.3), or None without
        #: one; it starts at rest relative to the disk's initial state (d = 0, no relative velocity) unless
        #: ``absorber_state0`` is given.  x_a − x, y_a − y is the absorber's displacement on the disk.
        self.absorber_state: np.ndarray | None = None
        self.A: np.ndarray | None = None
        if fitted:
            self.A = absorber_vector(p)
            self.absorber_state = as_state(absorber_at_rest(self.state) if absorber_state0 is None
                                           else absorber_state0)
        elif absorber_state0 is not None:
            raise ValueError("absorber_state0: absorber.kind is none (no absorber to start)")
        self.bias_currents = np.full(4, effective_bias(p))
        self.line = DelayLine(p.controller.delay_periods, self.bias_currents)
        self.unbounded_rho = float(unbounded_rho)
        self.unbounded = False
        self.rho_max = 0.0
        self.rub_periods = 0
        self.injection: Injection | None = None  # a commissioning test current (off: nothing changes)

    def warmup(self) -> None:
        """Compile the kernel now (numba) instead of inside the first real-time tick."""
        if self.absorber_state is None:
            rk4_held(self.state.copy(), self.bias_currents, 0.0, 0.0, 0.0, self.h, 0, self.P)
        else:
            rk4_absorber_held(self.state.copy(), self.absorber_state.copy(), self.bias_currents, 0.0, 0.0, 0.0,
                              self.h, 0, self.P, self.A)

    @property
    def k(self) -> int:
        return self.shaft.k

    @property
    def rho(self) -> float:
        return math.hypot(self.state[0], self.state[1]) / self.p.amb.air_gap_m

    @property
    def in_contact(self) -> bool:
        """The rotor is in the stator: |(x, y) − ξ| > c0, ξ the stator offset (MODEL.md §5.2)."""
        st = self.p.stator
        return math.hypot(self.state[0] - st.offset_x_m, self.state[1] - st.offset_y_m) > self.p.amb.air_gap_m

    @property
    def absorber_displacement(self) -> np.ndarray | None:
        """(x_a − x, y_a − y) in m: the absorber's displacement relative to the disk, or None without one."""
        if self.absorber_state is None:
            return None
        return self.absorber_state[:2] - self.state[:2]

    def contact(self) -> tuple[float, float]:
        """Rub-impact force (N) at the current state."""
        return contact_force(self.state, self.P)

    def failsafe_currents(self, kind: str, last) -> np.ndarray:
        if kind == "hold":
            return np.array(last, dtype=np.float64)
        if kind == "bias_only":
            return np.full(4, self.p.amb.bias_current_a)
        if kind == "coils_off":
            return np.zeros(4)
        raise ValueError(f"failsafe: expected one of {', '.join(FAILSAFES)}, got {kind!r}")

    def tick(self, currents, inject: bool = True) -> bool:
        """Integrate one period with ``currents`` (A) held, plus the test current of :attr:`injection`
        when there is one and ``inject`` (not on a fail-safe); False once the motion is unbounded."""
        if self.unbounded:
            return False
        sh = self.shaft
        currents = np.asarray(currents, dtype=np.float64)
        if self.injection is not None:
            currents = self.injection.apply(sh.k, currents, inject)
        if self.absorber_state is None:
            rk4_held(self.state, currents, sh.phase, sh.omega, sh.omega_dot(),
                     self.h, self.n_sub, self.P)
            finite = np.all(np.isfinite(self.state))
        else:
            rk4_absorber_held(self.state, self.absorber_state, currents, sh.phase, sh.omega, sh.omega_dot(),
                              self.h, self.n_sub, self.P, self.A)
            finite = np.all(np.isfinite(self.state)) and np.all(np.isfinite(self.absorber_state))
        sh.advance()
        rho = self.rho
        if not (finite and rho <= self.unbounded_rho):
            self.unbounded = True
            return False
        self.rho_max = max(self.rho_max, rho)
        self.rub_periods += self.in_contact
        return True

    def tick_lockstep(self, answer) -> bool:
        """Lockstep: the controller's answer to the current sample goes through the delay line."""
        return self.tick(self.line.push(answer))

    def set_spin(self, target: float, ramp_rate: float = 0.0) -> None:
        self.shaft.command(target, ramp_rate)

    def set_eccentricity(self, e: float) -> None:
        if not (math.isfinite(e) and e >= 0.0):
            raise ValueError(f"rotor.eccentricity_m: expected a finite value >= 0 m, got {e!r}")
        self.P[P_ME] = self.p.rotor.mass_kg * e

    def set_pull(self, p: TwinParams) -> None:
        """A motor's magnetic pull (MODEL.md §5.1) as ``p``'s motor section gives it, from the next period on
        (a live change of ``motor.field_current_a``; the static sag does not depend on it)."""
        self.P[P_KU] = ump_stiffness(p)
