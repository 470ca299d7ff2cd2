"""Contact-event location for the RK4 kernel: a step is split where the rotor touches or
leaves the stator (docs/NUMERICS.md §3).

The rub force k_r (r − c0) H(r − c0) (:mod:`.rub_force`) is continuous at r = c0 but its slope
jumps by k_r, so an RK4 step whose stages straddle the switch loses its order: on a ramp
(s − ε)₊ the RK4/Simpson weights err by ≈ h ε / 6, an error *first* order in the distance ε
from the kink to the step boundary.  :func:`make_contact_split` retakes the steps that cross
the switch so that no part of them straddles it by more than ``TOL`` of its length.

Method, per step of h seconds from state s0 (only when k_r > 0):

1. Take the full step.  If s0 and the end lie on the same side of r = c0 (in contact iff
   r² > c0², the switch of :func:`.rub_force.rub_force` up to rounding, where the force is
   nil anyway), accept it (:func:`crosses`): a step that crosses nothing costs two squared
   radii more.
2. Otherwise locate the crossing on the step fraction θ ∈ (0, 1) by Illinois (modified
   regula falsi) on g(θ) = r(θ)² − c0², where r(θ) is the radius reached by an RK4 step of θ h
   **re-taken from s0**.  A step that ends before the crossing never sees the kink, so the
   crossing is that of the integrator's own 4th-order trajectory.  The iteration keeps a
   bracket [a, b] with a on the old side and b on the new one and stops when b − a ≤ ``TOL``
   (or after ``MAX_ITER`` evaluations; about 5 are needed); the secant point is kept
   ``TOL``/4 inside the bracket, so a root at an end still closes it.
3. Accept the step to θ = b (on the new side by construction, so the rest of the step starts
   where its state says it is), then take the rest of the step, checked the same way (an
   impact shorter than a step crosses twice); after ``MAX_EVENTS`` crossings in one step the
   rest is taken unsplit.  A contact that begins and ends inside one step (both ends on the
   same side) is not seen; none occurs on the rig's rubbing points (docs/NUMERICS.md §3).

Why not dense output (a cubic Hermite of the position from the full step's end points)?  It
costs no extra evaluation to locate, but the full step straddles the kink, so its end point,
and the cubic through it, carry that step's O(k_r/m · h³) error: on preset ``off`` it places
the crossing 2e-5 of a step off (median; 8e-5 at most), and the error being first order in ε,
that much of the kink error would stay.  The re-taken steps cost 4 right-hand sides each, but
only on the few steps per revolution that cross (≈ 7 RK4 steps for such a step instead of 1;
the measured overhead is in docs/NUMERICS.md §3).

Everything is a function of the state alone (fixed tolerance, fixed caps): the result is
deterministic and the same compiled or not (``ROTOR_TWIN_NO_JIT``, :mod:`rotor_sim.jit`).
"""

from __future__ import annotations

from rotor_sim.jit import njit
from rotor_sim.physics.plant import P_C0, P_KR, P_XIX, P_XIY

#: bracket width on the step fraction at which a crossing is accepted: a part of a step then
#: straddles the kink by at most TOL of its length, leaving ~2 TOL of an unsplit step's kink error
TOL = 1e-10
#: cap on the Illinois evaluations per crossing (about 5 are needed)
MAX_ITER = 60
#: crossings handled within one step; beyond, the rest of the step is taken unsplit
MAX_EVENTS = 4


@njit
def gap(x, y, P):
    """r_s² − c0² (m²), r_s = |(x, y) − ξ| from the stator centre (MODEL.md §5.2): > 0 in contact
    (the switch of :func:`.rub_force.rub_force`, r_s > c0)."""
    u = x - P[P_XIX]
    v = y - P[P_XIY]
    c0 = P[P_C0]
    return u * u + v * v - c0 * c0


@njit
def crosses(x, y, x1, y1, P):
    """Whether a step from (x, y) to (x1, y1) m crosses r_s = c0 (never when k_r = 0)."""
    return P[P_KR] != 0.0 and (gap(x, y, P) > 0.0) != (gap(x1, y1, P) > 0.0)


def make_contact_split(step):
    """From ``step(x, y, vx, vy, G, phi0, omega0, omega_dot, t, h, P) -> (x, y, vx, vy)`` (one
    RK4 step of h s from t s after ``phi0``), the function ``split(..., t, h, P, x1, y1, vx1,
    vy1)`` that retakes a step whose full-step end (x1..vy1) :func:`crosses` r = c0 in parts
    split at the crossings (module docstring).  Only crossing steps pay for it."""

    @njit
    def locate(x, y, vx, vy, G, phi0, omega0, omega_dot, t, h, P, g0, x1, y1, vx1, vy1):
        """Crossing of a step of h s from (x, y, vx, vy) whose end (x1..vy1) is on the other
        side: ``(θ, state at θ h)`` with θ the bracket end on the new side."""
        new_side = gap(x1, y1, P) > 0.0
        a, ga = 0.0, g0
        b, gb = 1.0, gap(x1, y1, P)
        last = 0
        for _ in range(MAX_ITER):
            if b - a <= TOL:
                break
            th = (a * gb - b * ga) / (gb - ga)
            if not th > a + 0.25 * TOL:  # also catches NaN
                th = a + 0.25 * TOL
            elif th > b - 0.25 * TOL:
                th = b - 0.25 * TOL
            xt, yt, vxt, vyt = step(x, y, vx, vy, G, phi0, omega0, omega_dot, t, th * h, P)
            gt = gap(xt, yt, P)
            if (gt > 0.0) == new_side:
                b, gb = th, gt
                x1, y1, vx1, vy1 = xt, yt, vxt, vyt
                if last == 1:  # Illinois: the same end moved twice, halve the other's value
                    ga *= 0.5
                last = 1
            else:
                a, ga = th, gt
                if last == -1:
                    gb *= 0.5
                last = -1
        return b, x1, y1, vx1, vy1

    @njit
    def split(x, y, vx, vy, G, phi0, omega0, omega_dot, t, h, P, x1, y1, vx1, vy1):
        """The step of h s from (x, y, vx, vy) whose full-step end (x1..vy1) is across r = c0,
        taken in parts split at the crossings."""
        g0 = gap(x, y, P)
        done = 0.0  # time of the step already taken (s)
        for _ in range(MAX_EVENTS):
            if (gap(x1, y1, P) > 0.0) == (g0 > 0.0):
                break
            th, x, y, vx, vy = locate(x, y, vx, vy, G, phi0, omega0, omega_dot, t + done, h - done, P, g0,
                                      x1, y1, vx1, vy1)
            done += th * (h - done)
            g0 = gap(x, y, P)
            x1, y1, vx1, vy1 = step(x, y, vx, vy, G, phi0, omega0, omega_dot, t + done, h - done, P)
        return x1, y1, vx1, vy1

    return split
