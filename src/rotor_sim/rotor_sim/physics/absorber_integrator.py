"""Fixed-step RK4 of the disk with a passive absorber (MODEL.md §4, §5.3): eight states, the disk
(x, y, vx, vy) and the absorber (x_a, y_a, vx_a, vy_a), SI, fixed frame.

:func:`make_rk4_absorber` is :func:`rotor_sim.physics.integrators.make_rk4` with the absorber's two
degrees of freedom added: the same law interface (the pole currents from the *disk's* state and a
law vector ``G``), the same step (the shaft phase φ0 + Ω0 s + ½ Ω̇ s² exact inside it), the same
arithmetic for the disk's four states, and the same contact splitting (:mod:`.contact_event`: the
switch r_s = c0 is a function of the disk's position only; the absorber rides on the disk and
never touches the stator).  The disk's acceleration is :func:`.plant.accel` plus F_a / m, the
absorber's −F_a / m_a, F_a the coupling force of :func:`.absorber_force.absorber_force`.

A consequence the tests check: with every coupling constant zero the disk's trajectory is that of the
4-state kernel bit for bit (adding 0.0 changes no bit), through rub crossings too.  The continuous-law
variant (``make_rk4_absorber(pd_currents)``) is the offline 8-state loop of
``rotor_controller.offline.absorber_loop`` and the sweeps' kernel.

:data:`rk4_absorber_held` is the held-current (zero-order hold) kernel of the simulator
(:class:`rotor_sim.engine.sim_engine.SimEngine`) and of the offline sampled-data reference.  The
plant vector it takes is :func:`loaded_plant`: the shaft carries the absorber's weight (the
assumption of :func:`.absorber_force.loaded_gravity`).  Pure module: no ROS, no state.
"""

from __future__ import annotations

import numpy as np

from rotor_sim.jit import njit
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.absorber_force import A_C, A_K, A_K3, A_M, absorber_force, loaded_gravity, loaded_sag
from rotor_sim.physics.contact_event import MAX_EVENTS, MAX_ITER, TOL, crosses, gap
from rotor_sim.physics.integrators import held_currents
from rotor_sim.physics.plant import P_G, P_M, P_YS, accel, pack_plant


def loaded_plant(p: TwinParams) -> np.ndarray:
    """:func:`~rotor_sim.physics.plant.pack_plant` with the absorber's weight on the disk: the sag of m + m_a and
    the gravity that makes the disk's weight term (m + m_a) g.  Without an absorber exactly ``pack_plant(p)``."""
    P = pack_plant(p)
    if p.absorber.kind != "none":
        P[P_G] = loaded_gravity(p)
        P[P_YS] = loaded_sag(p)
    return P


def make_rk4_absorber(law, contact_events=True):
    """Compile the 8-state RK4 kernel for ``law`` (``law(x, y, vx, vy, G) -> 4 pole currents``).

    ``rk4(state, absorber, G, phi0, omega0, omega_dot, h, n, P, A)`` advances ``state`` (float64[4], the
    disk) and ``absorber`` (float64[4]) in place by ``n`` steps of ``h`` s from shaft phase ``phi0`` (rad)
    and speed ``omega0`` (rad/s); ``P`` is the plant vector (:func:`loaded_plant`), ``A`` the absorber
    vector (:func:`rotor_sim.physics.absorber_force.absorber_vector`).  A step in which the disk touches or
    leaves the stator is split at the crossing as in :func:`rotor_sim.physics.integrators.make_rk4`
    (``contact_events=False``: plain RK4).  ``rk4.deriv`` is the right-hand side, ``rk4.step`` one step.
    """

    @njit
    def deriv(s, G, phase, omega, omega_dot, P, A):
        x, y, vx, vy, xa, ya, vxa, vya = s
        i1, i2, i3, i4 = law(x, y, vx, vy, G)
        ax, ay = accel(x, y, vx, vy, i1, i2, i3, i4, phase, omega, omega_dot, P)
        fx, fy = absorber_force(x, y, vx, vy, xa, ya, vxa, vya, A[A_C], A[A_K], A[A_K3])
        m = P[P_M]
        ma = A[A_M]
        return vx, vy, ax + fx / m, ay + fy / m, vxa, vya, -fx / ma, -fy / ma

    @njit
    def stage(s, k, a):
        return (s[0] + a * k[0], s[1] + a * k[1], s[2] + a * k[2], s[3] + a * k[3],
                s[4] + a * k[4], s[5] + a * k[5], s[6] + a * k[6], s[7] + a * k[7])

    @njit
    def step(s, G, phi0, omega0, omega_dot, t, h, P, A):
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
        k1 = deriv(s, G, ph0, om0, omega_dot, P, A)
        k2 = deriv(stage(s, k1, hh), G, phm, omm, omega_dot, P, A)
        k3 = deriv(stage(s, k2, hh), G, phm, omm, omega_dot, P, A)
        k4 = deriv(stage(s, k3, h), G, ph1, om1, omega_dot, P, A)
        c = h / 6.0
        return (s[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                s[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                s[2] + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
                s[3] + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
                s[4] + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
                s[5] + c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
                s[6] + c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
                s[7] + c * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]))

    @njit
    def locate(s, G, phi0, omega0, omega_dot, t, h, P, A, g0, s1):
        """:func:`.contact_event.make_contact_split`'s Illinois search on the eight states: the crossing of
        the step of h s from ``s`` whose end ``s1`` is on the other side, ``(θ, state at θ h)``."""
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
            st = step(s, G, phi0, omega0, omega_dot, t, th * h, P, A)
            gt = gap(st[0], st[1], P)
            if (gt > 0.0) == new_side:
                b, gb = th, gt
                s1 = st
                if last == 1:
                    ga *= 0.5
                last = 1
            else:
                a, ga = th, gt
                if last == -1:
                    gb *= 0.5
                last = -1
        return b, s1

    @njit
    def split(s, G, phi0, omega0, omega_dot, t, h, P, A, s1):
        """The step whose full-step end ``s1`` is across r_s = c0, taken in parts split at the crossings."""
        g0 = gap(s[0], s[1], P)
        done = 0.0
        for _ in range(MAX_EVENTS):
            if (gap(s1[0], s1[1], P) > 0.0) == (g0 > 0.0):
                break
            th, s = locate(s, G, phi0, omega0, omega_dot, t + done, h - done, P, A, g0, s1)
            done += th * (h - done)
            g0 = gap(s[0], s[1], P)
            s1 = step(s, G, phi0, omega0, omega_dot, t + done, h - done, P, A)
        return s1

    @njit
    def rk4(state, absorber, G, phi0, omega0, omega_dot, h, n, P, A):
        s = (state[0], state[1], state[2], state[3], absorber[0], absorber[1], absorber[2], absorber[3])
        for k in range(n):
            t = k * h
            s1 = step(s, G, phi0, omega0, omega_dot, t, h, P, A)
            if contact_events and crosses(s[0], s[1], s1[0], s1[1], P):
                s1 = split(s, G, phi0, omega0, omega_dot, t, h, P, A, s1)
            s = s1
        for j in range(4):
            state[j] = s[j]
            absorber[j] = s[4 + j]

    rk4.deriv = deriv
    rk4.step = step
    return rk4


#: the held-current (zero-order hold) kernel: ``G`` = the four pole currents (A)
rk4_absorber_held = make_rk4_absorber(held_currents)


def absorber_at_rest(state) -> np.ndarray:
    """The absorber at its static rest relative to the disk at ``state`` (x, y, vx, vy): at the disk's place
    (the coupling spring relaxed, d = 0: (x_a, y_a) is measured from the static rest, MODEL.md §5.3) and
    moving with it (no relative velocity)."""
    return np.array(state, dtype=np.float64).reshape(4).copy()
