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
"""

from __future__ import annotations

import math

import numpy as np

from rotor_sim.engine.delay_line import DelayLine
from rotor_sim.engine.injection import Injection
from rotor_sim.model.groups import effective_bias
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.integrators import as_state, rk4_held
from rotor_sim.physics.plant import P_ME, contact_force, pack_plant
from rotor_sim.physics.shaft import Shaft

FAILSAFES = ("hold", "bias_only", "coils_off")


class SimEngine:
    def __init__(self, p: TwinParams, state0=None, phase0: float = 0.0, unbounded_rho: float = 10.0,
                 omega0: float | None = None):
        self.p = p
        self.P = pack_plant(p)
        self.h = p.numerics.step_s
        self.n_sub = p.substeps
        omega0 = p.rotor.spin_speed_rad_s if omega0 is None else omega0
        self.shaft = Shaft(omega0, p.control_period_s, phase0)
        self.state = as_state(np.zeros(4) if state0 is None else state0)
        self.bias_currents = np.full(4, effective_bias(p))
        self.line = DelayLine(p.controller.delay_periods, self.bias_currents)
        self.unbounded_rho = float(unbounded_rho)
        self.unbounded = False
        self.rho_max = 0.0
        self.rub_periods = 0
        self.injection: Injection | None = None  # a commissioning test current (off: nothing changes)

    def warmup(self) -> None:
        """Compile the kernel now (numba) instead of inside the first real-time tick."""
        rk4_held(self.state.copy(), self.bias_currents, 0.0, 0.0, 0.0, self.h, 0, self.P)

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
        rk4_held(self.state, currents, sh.phase, sh.omega, sh.omega_dot(),
                 self.h, self.n_sub, self.P)
        sh.advance()
        rho = self.rho
        if not (np.all(np.isfinite(self.state)) and rho <= self.unbounded_rho):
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
