"""Four-pole AMB force (MODEL.md §1.1): the exact law, its third-order Maclaurin form, and
per-pole amplifier saturation.  Scalar kernels (numba-compilable); SI units throughout.

Poles 1/3 act along +x/−x and poles 2/4 along +y/−y.  One axis is described by the
displacement ``q`` along it, the current ``i_pos`` of the pole on the +q side (gap c0 − q) and
``i_neg`` of the pole on the −q side (gap c0 + q).
"""

from __future__ import annotations

from rotor_sim.jit import njit


@njit
def clamp_current(i, saturate, i_max):
    """Amplifier saturation of one pole current to [0, i_max] A (identity when off)."""
    if not saturate:
        return i
    if i < 0.0:
        return 0.0
    if i > i_max:
        return i_max
    return i


@njit
def axis_force_exact(q, i_pos, i_neg, eta, c0, min_gap):
    """η [i_pos²/(c0 − q)² − i_neg²/(c0 + q)²] in N.

    Each gap is floored at ``min_gap`` (m): the law is singular at |q| = c0 and rub contact
    lets the rotor penetrate the clearance slightly (documented choice, MODEL.md leaves it open).
    """
    gp = c0 - q
    gn = c0 + q
    if gp < min_gap:
        gp = min_gap
    if gn < min_gap:
        gn = min_gap
    return eta * (i_pos * i_pos / (gp * gp) - i_neg * i_neg / (gn * gn))


@njit
def axis_force_maclaurin3(q, i_pos, i_neg, eta, c0):
    """Third-order Maclaurin form in N, written with the pole currents.

    With b = (i_pos + i_neg)/2 and i = (i_neg − i_pos)/2 (so i_pos = b − i, i_neg = b + i),
    (η/c0²)[(i_pos² − i_neg²)(1 + 3u²) + 2u(i_pos² + i_neg²) + 8u³ b²] equals the paper's
    (η b²/c0²)[4u − 4j + 8u³ − 12u²j + 4uj²], u = q/c0, j = i/b, term by term.  When a pole
    saturates, b is the mean of the clamped currents.
    """
    u = q / c0
    p2 = i_pos * i_pos
    n2 = i_neg * i_neg
    b = 0.5 * (i_pos + i_neg)
    return eta / (c0 * c0) * ((p2 - n2) * (1.0 + 3.0 * u * u) + 2.0 * u * (p2 + n2) + 8.0 * u * u * u * b * b)


@njit
def amb_force(x, y, i1, i2, i3, i4, eta, c0, exact, saturate, i_max, min_gap):
    """Bearing force (F_mx, F_my) in N on the rotor at (x, y) m from the bearing centre.

    ``i1..i4`` are the commanded pole currents (A) of poles +x, +y, −x, −y.
    """
    i1 = clamp_current(i1, saturate, i_max)
    i2 = clamp_current(i2, saturate, i_max)
    i3 = clamp_current(i3, saturate, i_max)
    i4 = clamp_current(i4, saturate, i_max)
    if exact:
        return (axis_force_exact(x, i1, i3, eta, c0, min_gap), axis_force_exact(y, i2, i4, eta, c0, min_gap))
    return (axis_force_maclaurin3(x, i1, i3, eta, c0), axis_force_maclaurin3(y, i2, i4, eta, c0))
