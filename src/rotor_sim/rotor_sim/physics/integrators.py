"""Fixed-step RK4 for the plant under a control law (MODEL.md §4).

A *law* is a compiled scalar function ``law(x, y, vx, vy, G) -> (i1, i2, i3, i4)`` giving the
four pole currents (A) from the state and a float64 vector ``G`` of its own parameters.
:func:`make_rk4` builds, from a law, the one RK4 kernel that every path uses:

* the real-time simulator applies held currents (zero-order hold): :data:`held_currents`
  with ``G`` = the four currents, :data:`rk4_held`;
* the paper's continuous PD evaluates the law at every RK4 stage (``rotor_controller``);
* :func:`make_rk4_batch` runs the same kernel over a batch of parameter points in parallel
  and samples one Poincaré point per revolution.

The shaft phase inside a step follows φ(s) = φ0 + Ω0 s + ½ Ω̇ s² exactly, so a speed ramp
is integrated without error in the phase.  A step in which the rotor touches or leaves the
stator is split at the crossing (:mod:`.contact_event`), which keeps RK4's 4th order through
the kink of the contact force; steps that cross nothing are the plain RK4 step.
"""

from __future__ import annotations

import math

import numpy as np

from rotor_sim.jit import njit, prange
from rotor_sim.physics.contact_event import crosses, make_contact_split
from rotor_sim.physics.plant import accel


@njit
def held_currents(x, y, vx, vy, G):
    """Zero-order hold: the currents are ``G[0:4]`` whatever the state."""
    return G[0], G[1], G[2], G[3]


def make_rk4(law, contact_events=True):
    """Compile an RK4 kernel for ``law``.

    The kernel ``rk4(state, G, phi0, omega0, omega_dot, h, n, P)`` advances ``state``
    (float64[4]: x, y, vx, vy) in place by ``n`` steps of ``h`` seconds, starting at shaft
    phase ``phi0`` (rad) and speed ``omega0`` (rad/s), with plant vector ``P``.

    With ``contact_events`` (the default, used by every path) a step during which the rotor
    touches or leaves the stator (r = c0) is split at the crossing
    (:mod:`.contact_event`), so that no RK4 stage straddles the kink of the contact force;
    the step count, the step boundaries and the steps that cross nothing are unchanged.
    ``contact_events=False`` gives the plain kernel, for comparison (bench/convergence_rub.py).
    ``rk4.deriv`` is the right-hand side, ``rk4.step`` one plain RK4 step.
    """

    @njit
    def deriv(x, y, vx, vy, G, phase, omega, omega_dot, P):
        i1, i2, i3, i4 = law(x, y, vx, vy, G)
        ax, ay = accel(x, y, vx, vy, i1, i2, i3, i4, phase, omega, omega_dot, P)
        return vx, vy, ax, ay

    @njit
    def step(x, y, vx, vy, G, phi0, omega0, omega_dot, t, h, P):
        """One RK4 step of ``h`` s from ``t`` s after the start (phase ``phi0``, speed ``omega0``)."""
        hh = 0.5 * h
        ph0 = phi0 + omega0 * t + 0.5 * omega_dot * t * t
        om0 = omega0 + omega_dot * t
        tm = t + hh
        phm = phi0 + omega0 * tm + 0.5 * omega_dot * tm * tm
        omm = omega0 + omega_dot * tm
        t1 = t + h
        ph1 = phi0 + omega0 * t1 + 0.5 * omega_dot * t1 * t1
        om1 = omega0 + omega_dot * t1
        k1x, k1y, k1u, k1v = deriv(x, y, vx, vy, G, ph0, om0, omega_dot, P)
        k2x, k2y, k2u, k2v = deriv(x + hh * k1x, y + hh * k1y, vx + hh * k1u, vy + hh * k1v,
                                   G, phm, omm, omega_dot, P)
        k3x, k3y, k3u, k3v = deriv(x + hh * k2x, y + hh * k2y, vx + hh * k2u, vy + hh * k2v,
                                   G, phm, omm, omega_dot, P)
        k4x, k4y, k4u, k4v = deriv(x + h * k3x, y + h * k3y, vx + h * k3u, vy + h * k3v,
                                   G, ph1, om1, omega_dot, P)
        s = h / 6.0
        return (x + s * (k1x + 2.0 * k2x + 2.0 * k3x + k4x), y + s * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
                vx + s * (k1u + 2.0 * k2u + 2.0 * k3u + k4u), vy + s * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))

    split = make_contact_split(step)

    @njit
    def rk4(state, G, phi0, omega0, omega_dot, h, n, P):
        x = state[0]
        y = state[1]
        vx = state[2]
        vy = state[3]
        for k in range(n):
            t = k * h
            x1, y1, vx1, vy1 = step(x, y, vx, vy, G, phi0, omega0, omega_dot, t, h, P)
            if contact_events and crosses(x, y, x1, y1, P):
                x1, y1, vx1, vy1 = split(x, y, vx, vy, G, phi0, omega0, omega_dot, t, h, P, x1, y1, vx1, vy1)
            x, y, vx, vy = x1, y1, vx1, vy1
        state[0] = x
        state[1] = y
        state[2] = vx
        state[3] = vy

    rk4.deriv = deriv
    rk4.step = step
    return rk4


rk4_held = make_rk4(held_currents)


def make_rk4_batch(law):
    """Compile a batch kernel for ``law``: one independent trajectory per parameter point.

    ``run(states, G, phi0, omega, steps_per_rev, n_rev, P, out)``: ``states`` (N, 4) is
    advanced in place by ``n_rev`` revolutions at constant speeds ``omega`` (N,) rad/s, with
    ``steps_per_rev`` RK4 steps of 2π/(Ω·steps_per_rev) s each, so every revolution ends
    exactly on the Poincaré phase ``phi0`` (N,); ``out`` (N, n_rev, 4) receives the state at
    each of those instants.  ``G`` (N, nG) and ``P`` (N, nP) are per point.
    """
    rk4 = make_rk4(law)

    @njit(parallel=True)
    def run(states, G, phi0, omega, steps_per_rev, n_rev, P, out):
        npts = states.shape[0]
        for i in prange(npts):
            s = states[i].copy()
            h = 2.0 * math.pi / (omega[i] * steps_per_rev)
            for r in range(n_rev):
                rk4(s, G[i], phi0[i], omega[i], 0.0, h, steps_per_rev, P[i])
                out[i, r, 0] = s[0]
                out[i, r, 1] = s[1]
                out[i, r, 2] = s[2]
                out[i, r, 3] = s[3]
            states[i, 0] = s[0]
            states[i, 1] = s[1]
            states[i, 2] = s[2]
            states[i, 3] = s[3]

    return run


def as_state(state) -> np.ndarray:
    """Validate and copy a state: finite float64 of shape (4,) (x, y in m; vx, vy in m/s)."""
    s = np.array(state, dtype=np.float64).reshape(-1)
    if s.shape != (4,):
        raise ValueError(f"state: expected 4 values (x, y, vx, vy), got shape {np.shape(state)}")
    if not np.all(np.isfinite(s)):
        raise ValueError(f"state: must be finite, got {s.tolist()}")
    return s
