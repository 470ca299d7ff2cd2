"""The dimensionless analysis form of MODEL.md §2, eq. (17a, b): the paper's Maclaurin
bearing under the continuous PD law, written term by term as printed.

This is an independent statement of the model, used to check the dimensional plant
(:mod:`rotor_sim.physics.plant` with :func:`rotor_controller.law.pd_law.pd_currents`) and for analysis.
It is plain numpy and vectorised over states; it is not the simulator's kernel.

Scales: u = x/c0, v = ỹ/c0 (ỹ from the sagged bearing centre), τ = ω_s t with
ω_s = √(k/m), ′ = d/dτ, so u′ = ẋ/(c0 ω_s) and u″ = ẍ/(c0 ω_s²).  The shaft phase is
φ = φ0 + Ω̄ τ.
"""

from __future__ import annotations

import numpy as np

from rotor_sim.model.groups import Groups

#: names of the terms returned by :func:`terms17`, in the order of eq. (17)
TERM_NAMES = ("damping", "linear", "quadratic", "cubic_shaft", "amb_cubic", "parametric", "rub")


def terms17(tau, z, g: Groups, phase0: float = 0.0) -> tuple[dict, np.ndarray]:
    """The left-hand-side terms of eq. (17) (all but u″, v″) and the unbalance forcing.

    Parameters
    ----------
    tau : float or ndarray
        Dimensionless time τ = ω_s t (1); broadcast against ``z[0]``.
    z : array_like, shape (4, ...)
        (u, v, u′, v′): displacement over the air gap c0 (1) and its τ-derivative (1).
    g : Groups
        The dimensionless groups (:func:`rotor_sim.model.groups.groups`).
    phase0 : float, optional
        Shaft phase φ0 (rad) at τ = 0.

    Returns
    -------
    terms : dict of str -> ndarray, shape (2, ...)
        Each term of the left-hand side, u-row then v-row (1), keyed by :data:`TERM_NAMES`.
    forcing : ndarray, shape (2, ...)
        The right-hand side f Ω̄² (cos φ, sin φ) (1).
    """
    u, v, du, dv = (np.asarray(c, dtype=np.float64) for c in z)
    u, v, du, dv, tau = np.broadcast_arrays(u, v, du, dv, np.asarray(tau, dtype=np.float64))
    a, dl, G, p, d = g.alpha, g.delta, g.Gamma, g.p, g.d
    phi = phase0 + g.Omega * tau
    c1, s1 = np.cos(phi), np.sin(phi)
    c2, s2 = np.cos(2.0 * phi), np.sin(2.0 * phi)
    r2 = u * u + v * v
    rho = np.sqrt(r2)
    S = g.lambda1 + g.lambda3 * (r2 + 2.0 * dl * v + dl * dl)
    # H(ρ − 1)(1 − 1/ρ); ρ is replaced by 1 where out of contact, so no division by zero
    pen = np.where(rho > 1.0, 1.0 - 1.0 / np.where(rho > 1.0, rho, 1.0), 0.0)
    k_lin = G * (1.0 - p)
    k3 = G * (1.0 - p) * (2.0 - p)
    terms = {
        "damping": np.stack([(g.mu + G * d) * du, (g.mu + G * d) * dv]),
        "linear": np.stack([(g.omega_x2 - k_lin) * u, (g.omega_y2 - k_lin) * v]),
        "quadratic": np.stack([2.0 * a * dl * u * v, a * dl * (u * u + 3.0 * v * v)]),
        "cubic_shaft": np.stack([a * r2 * u, a * r2 * v]),
        "amb_cubic": np.stack([
            -k3 * u**3 + G * d * (3.0 - 2.0 * p) * u * u * du - G * d * d * u * du * du,
            -k3 * v**3 + G * d * (3.0 - 2.0 * p) * v * v * dv - G * d * d * v * dv * dv,
        ]),
        "parametric": np.stack([S * (u * c2 + (v + dl) * s2), S * (u * s2 - (v + dl) * c2)]),
        "rub": np.stack([g.beta * pen * (u - g.mu_r * v), g.beta * pen * (v + g.mu_r * u)]),
    }
    forcing = g.f * g.Omega**2 * np.stack([c1, s1])
    return terms, forcing


def rhs17(tau, z, g: Groups, phase0: float = 0.0) -> np.ndarray:
    """Right-hand side z′ of eq. (17a, b) as a first-order system.

    Parameters
    ----------
    tau : float or ndarray
        Dimensionless time τ = ω_s t (1).
    z : array_like, shape (4, ...)
        (u, v, u′, v′) (1); any trailing shape, e.g. (4, N) for N states.
    g : Groups
        The dimensionless groups.
    phase0 : float, optional
        Shaft phase φ0 (rad) at τ = 0.

    Returns
    -------
    ndarray, shape (4, ...)
        (u′, v′, u″, v″) (1).  Usable as ``scipy.integrate.solve_ivp(lambda t, z: rhs17(t, z, g), ...)``.
    """
    terms, forcing = terms17(tau, z, g, phase0)
    acc = forcing - sum(terms.values())
    z = np.asarray(z, dtype=np.float64)
    return np.concatenate([np.broadcast_to(z[2:4], acc.shape), acc])


def term_scale(tau, z, g: Groups, phase0: float = 0.0) -> np.ndarray:
    """Σ|term| per equation, shape (2, ...): the magnitude against which a round-off-level
    disagreement of two evaluations of eq. (17) is judged.  The static balance δ + αδ³ of the
    sagged spring and gravity (cancelled analytically in eq. (17)) is included, since a
    dimensional evaluation carries both before they cancel."""
    terms, forcing = terms17(tau, z, g, phase0)
    static = abs(g.delta) * (1.0 + g.alpha * g.delta**2)
    return sum(np.abs(t) for t in terms.values()) + np.abs(forcing) + static
