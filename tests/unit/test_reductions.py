"""The dimensional plant equals the analysis form (MODEL.md eq. 17), and eq. 17 reduces to its
special cases exactly.

Tolerance: 1e-12 relative to Σ|terms| of the equation (analysis_form.term_scale).  Both sides
are O(30) floating-point operations on doubles (ε = 1.1e-16); the worst cancellation is the
static balance k y_s + k_n y_s³ + m g = 0, which is in the scale, and the shaft phase, which
the two sides compute in different orders (an error ε|φ|, kept small by short τ).  Round-off
is therefore ≲ 1e-14 of the scale (measured worst: 3.6e-14 over 4,800 random states); 1e-12
leaves a factor ~30, while any wrong coefficient, sign or factor of a term changes the result
by that term's size, i.e. by 1e-4 or more of the scale at the random states used (a 0.1 %
change of the quadratic coefficient already fails).  Random gains are kept to |p|, |d| ≲ 4:
the bearing is evaluated through the pole currents I0(1 ∓ j), whose squares cancel to leave
the force, so round-off grows like ε j² and would exceed 1e-12 for j ~ 50.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_sim.analysis.dimensionless_form import rhs17, term_scale
from rotor_sim.model.groups import Groups, groups, natural_frequency
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.integrators import make_rk4
from rotor_sim.physics.plant import pack_plant

RTOL = 1e-12
deriv = make_rk4(pd_currents).deriv


def random_point(rng, *, mode="pd", gravity=True, asym=True, cubic=True) -> TwinParams:
    """A random physical rig (SI), all terms of MODEL.md §1 switched on unless told."""
    k = rng.uniform(5e4, 2e6)
    kn = rng.uniform(0.0, 3e11) if cubic else 0.0
    m, i0, c0 = rng.uniform(0.5, 20.0), rng.uniform(0.2, 3.0), rng.uniform(2e-4, 1e-3)
    # gains drawn as p in [-1, 3], d in [-1, 4] (the defaults are p = 1.2, d = 2.7)
    kp, kd = rng.uniform(-1.0, 3.0) * i0 / c0, rng.uniform(-1.0, 4.0) * i0 / (c0 * math.sqrt(k / m))
    return TwinParams().replace(
        rotor=dict(mass_kg=m, damping_ns_per_m=rng.uniform(0.0, 300.0),
                   stiffness_n_per_m=k, cubic_stiffness_n_per_m3=kn,
                   stiffness_asymmetry_n_per_m=rng.uniform(0.0, 0.3) * k if asym else 0.0,
                   cubic_stiffness_asymmetry_n_per_m3=rng.uniform(0.0, 1.0) * kn if asym else 0.0,
                   eccentricity_m=rng.uniform(0.0, 3e-4), spin_speed_rad_s=rng.uniform(10.0, 2000.0),
                   gravity_m_s2=rng.uniform(1.0, 20.0) if gravity else 0.0),
        amb=dict(turns=int(rng.integers(50, 500)), pole_area_m2=rng.uniform(1e-4, 1e-3),
                 bias_current_a=i0, air_gap_m=c0),
        contact=dict(stiffness_n_per_m=rng.uniform(0.0, 50.0) * k, friction=rng.uniform(0.0, 0.5)),
        controller=dict(mode=mode, kp_a_per_m=kp, kd_as_per_m=kd),
    )


def random_states(rng, n):
    """(u, v, u', v') with ρ up to 1.7 (about a third of them in contact), τ and φ0.

    The shaft phase φ0 + Ω̄τ is covered by φ0; τ stays short because the two sides compute
    the phase in different orders, an error of ε|φ| that grows with τ (and is not physics).
    """
    z = np.vstack([rng.uniform(-1.2, 1.2, (2, n)), rng.uniform(-2.0, 2.0, (2, n))])
    return z, rng.uniform(0.0, 2.0, n), rng.uniform(0.0, 2 * math.pi, n)


def plant_dimensionless(p: TwinParams, z, tau, phase0):
    """The dimensional plant under the continuous PD law, rescaled to (u', v', u'', v'')."""
    P, G = pack_plant(p), law_vector(p)
    c0, ws, Om = p.amb.air_gap_m, natural_frequency(p), p.rotor.spin_speed_rad_s
    out = np.empty_like(z)
    for j in range(z.shape[1]):
        x, y, vx, vy = z[0, j] * c0, z[1, j] * c0, z[2, j] * c0 * ws, z[3, j] * c0 * ws
        phase = phase0[j] + Om * tau[j] / ws  # φ = φ0 + Ω t, t = τ/ω_s
        dx, dy, ax, ay = deriv(x, y, vx, vy, G, phase, Om, 0.0, P)
        out[:, j] = dx / (c0 * ws), dy / (c0 * ws), ax / (c0 * ws**2), ay / (c0 * ws**2)
    return out


def assert_rhs_equal(actual, expected, scale):
    assert_allclose(actual[:2], expected[:2], rtol=1e-15, atol=0.0)
    err = np.abs(actual[2:] - expected[2:]) / scale
    assert err.max() <= RTOL, f"max relative disagreement {err.max():.3g} > {RTOL:g}"


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("mode", ["pd", "bias_only", "off"])
def test_plant_equals_eq17(seed, mode):
    rng = np.random.default_rng(1000 * seed + len(mode))
    p = random_point(rng, mode=mode)
    g = groups(p)
    z, tau, ph0 = random_states(rng, 200)
    assert np.any(np.hypot(z[0], z[1]) > 1.0) and np.any(np.hypot(z[0], z[1]) < 1.0)
    expected = rhs17(tau, z, g, ph0)
    # the vectorised call gives the numbers of one call per state (SIMD sin/cos may differ by an ulp)
    one_by_one = np.stack([rhs17(tau[j], z[:, j], g, ph0[j]) for j in range(z.shape[1])], axis=1)
    assert_allclose(expected, one_by_one, rtol=1e-14, atol=1e-14)
    scale = term_scale(tau, z, g, ph0)
    assert_rhs_equal(plant_dimensionless(p, z, tau, ph0), expected, scale)


def test_comparison_is_sensitive():
    """The exact force law is not eq. 17: the check above would see a wrong bearing term."""
    rng = np.random.default_rng(7)
    p = random_point(rng).replace(amb={"force_model": "exact"})
    z = np.array([[0.5], [-0.3], [0.2], [0.1]])
    tau, ph0 = np.array([1.0]), np.array([0.0])
    diff = plant_dimensionless(p, z, tau, ph0) - rhs17(tau, z, groups(p))
    assert np.abs(diff[2:]).max() / term_scale(tau, z, groups(p)).max() > 1e-4


# --- the special cases of MODEL.md §2, each written out independently -------------------------
def base_groups(rng, **fixed) -> Groups:
    g = dict(mu=rng.uniform(0, 0.3), alpha=rng.uniform(0, 0.3), delta=rng.uniform(-0.4, 0),
             lambda1=rng.uniform(0, 0.2), lambda3=rng.uniform(0, 0.1), f=rng.uniform(0, 0.5),
             Gamma=rng.uniform(0, 3), p=rng.uniform(-1, 3), d=rng.uniform(-1, 4), beta=rng.uniform(0, 50),
             mu_r=rng.uniform(0, 0.4), Omega=rng.uniform(0.1, 4))
    g.update(fixed)
    return Groups(**g)


def _contact(g, u, v):
    rho = np.hypot(u, v)
    pen = np.where(rho > 1, 1 - 1 / np.maximum(rho, 1), 0.0)
    return g.beta * pen * (u - g.mu_r * v), g.beta * pen * (v + g.mu_r * u)


def no_amb(tau, z, g):
    """Γ = 0: the uncontrolled asymmetric rotor with sag and rub."""
    u, v, du, dv = z
    ph = g.Omega * tau
    wx2, wy2 = 1 + g.alpha * g.delta**2, 1 + 3 * g.alpha * g.delta**2
    S = g.lambda1 + g.lambda3 * (u**2 + (v + g.delta) ** 2)
    rx, ry = _contact(g, u, v)
    au = (g.f * g.Omega**2 * np.cos(ph) - g.mu * du - wx2 * u - 2 * g.alpha * g.delta * u * v
          - g.alpha * (u**2 + v**2) * u - S * (u * np.cos(2 * ph) + (v + g.delta) * np.sin(2 * ph)) - rx)
    av = (g.f * g.Omega**2 * np.sin(ph) - g.mu * dv - wy2 * v - g.alpha * g.delta * (u**2 + 3 * v**2)
          - g.alpha * (u**2 + v**2) * v - S * (u * np.sin(2 * ph) - (v + g.delta) * np.cos(2 * ph)) - ry)
    return np.array([du, dv, au, av])


def symmetric_shaft(tau, z, g):
    """λ1 = λ3 = 0: no parametric excitation; the AMB terms stay."""
    u, v, du, dv = z
    ph = g.Omega * tau
    G, p, d, a, dl = g.Gamma, g.p, g.d, g.alpha, g.delta
    rx, ry = _contact(g, u, v)

    def amb(q, dq):  # Γ[(1−p)q − d q′ + (2 − 3p + p²) q³ + (2p − 3) d q² q′ + d² q q′²]
        return G * ((1 - p) * q - d * dq + (2 - 3 * p + p * p) * q**3
                    + (2 * p - 3) * d * q * q * dq + d * d * q * dq**2)

    au = (g.f * g.Omega**2 * np.cos(ph) - g.mu * du - (1 + a * dl**2) * u - 2 * a * dl * u * v
          - a * (u**2 + v**2) * u + amb(u, du) - rx)
    av = (g.f * g.Omega**2 * np.sin(ph) - g.mu * dv - (1 + 3 * a * dl**2) * v - a * dl * (u**2 + 3 * v**2)
          - a * (u**2 + v**2) * v + amb(v, dv) - ry)
    return np.array([du, dv, au, av])


def vertical_rotor(tau, z, g):
    """δ = 0: no sag, so no quadratic terms and no 2Ω forcing; ω_x = ω_y = 1."""
    u, v, du, dv = z
    ph = g.Omega * tau
    G, p, d, a = g.Gamma, g.p, g.d, g.alpha
    S = g.lambda1 + g.lambda3 * (u**2 + v**2)
    rx, ry = _contact(g, u, v)

    def amb(q, dq):
        return G * ((1 - p) * q - d * dq + (2 - 3 * p + p * p) * q**3
                    + (2 * p - 3) * d * q * q * dq + d * d * q * dq**2)

    au = (g.f * g.Omega**2 * np.cos(ph) - g.mu * du - u - a * (u**2 + v**2) * u + amb(u, du)
          - S * (u * np.cos(2 * ph) + v * np.sin(2 * ph)) - rx)
    av = (g.f * g.Omega**2 * np.sin(ph) - g.mu * dv - v - a * (u**2 + v**2) * v + amb(v, dv)
          - S * (u * np.sin(2 * ph) - v * np.cos(2 * ph)) - ry)
    return np.array([du, dv, au, av])


def jeffcott_rub(tau, z, g):
    """α = λ = Γ = δ = 0: the classic rub-impact Jeffcott rotor (Chu & Zhang 1998 form),
    u″ + 2ζu′ + u + β H(ρ−1)(1 − 1/ρ)(u − μ_r v) = f Ω̄² cos Ω̄τ, 2ζ = μ, β = k_r/k."""
    u, v, du, dv = z
    rho = np.hypot(u, v)
    h = (rho > 1) * (1 - 1 / np.maximum(rho, 1))
    au = g.f * g.Omega**2 * np.cos(g.Omega * tau) - g.mu * du - u - g.beta * h * (u - g.mu_r * v)
    av = g.f * g.Omega**2 * np.sin(g.Omega * tau) - g.mu * dv - v - g.beta * h * (v + g.mu_r * u)
    return np.array([du, dv, au, av])


REDUCTIONS = {
    "Gamma=0": (no_amb, dict(Gamma=0.0)),
    "lambda=0": (symmetric_shaft, dict(lambda1=0.0, lambda3=0.0)),
    "delta=0": (vertical_rotor, dict(delta=0.0)),
    "jeffcott": (jeffcott_rub, dict(alpha=0.0, lambda1=0.0, lambda3=0.0, Gamma=0.0, delta=0.0)),
}


@pytest.mark.parametrize("case", REDUCTIONS)
@pytest.mark.parametrize("seed", range(5))
def test_eq17_reduces(case, seed):
    reduced, fixed = REDUCTIONS[case]
    rng = np.random.default_rng(seed)
    g = base_groups(rng, **fixed)
    z, tau, _ = random_states(rng, 300)
    assert_rhs_equal(rhs17(tau, z, g), reduced(tau, z, g), term_scale(tau, z, g))


@pytest.mark.parametrize("case", REDUCTIONS)
def test_plant_reduces(case):
    """The same special cases realised on a physical rig (mode off for Γ = 0, g = 0 for δ = 0)."""
    reduced, fixed = REDUCTIONS[case]
    rng = np.random.default_rng(42)
    p = random_point(rng, mode="off" if "Gamma" in fixed else "pd",
                     gravity="delta" not in fixed, asym="lambda1" not in fixed, cubic="alpha" not in fixed)
    g = groups(p)
    for name, value in fixed.items():
        assert getattr(g, name) == value, name
    z, tau, _ = random_states(rng, 200)
    ph0 = np.zeros_like(tau)
    assert_rhs_equal(plant_dimensionless(p, z, tau, ph0), reduced(tau, z, g), term_scale(tau, z, g))
