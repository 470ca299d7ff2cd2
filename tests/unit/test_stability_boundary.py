"""Stability boundary of the PD loop (MODEL.md §2): the controlled linear stiffness is
ω_x² + Γ(p − 1), so the centre loses stability at p = 1 − ω_x²/Γ.  Γ = 2.5 puts the boundary
at p ≈ 0.6 > 0 (for Γ < ω_x² any p ≥ 0 is stable).

The linearised eigenvalues of :mod:`rotor_sim.analysis.linear` must change sign there, and the
nonlinear simulation (continuous law) must agree: a small initial offset decays just above the
boundary and grows just below, at the rate of the linear eigenvalue.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_sim.analysis.linear import continuous_eigenvalues, critical_kp
from rotor_sim.model.groups import groups, natural_frequency, params_from_groups
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.integrators import make_rk4
from rotor_sim.physics.plant import pack_plant

GAMMA, D = 2.5, 0.2
rk4 = make_rk4(pd_currents)


def point(p_gain, **extra):
    return params_from_groups({"Gamma": GAMMA, "p": p_gain, "d": D, **extra}, TwinParams(), mode="pd")


def p_crit(g, axis=0):
    w2 = g.omega_x2 if axis == 0 else g.omega_y2
    return 1.0 - w2 / GAMMA


@pytest.mark.parametrize("axis", [0, 1])
def test_eigenvalues_change_sign_at_boundary(axis):
    """With gravity (ω_x² ≠ ω_y²): max Re λ crosses zero at p_crit of each axis, to 1e-9 in p
    (the eigenvalue of a 2×2 matrix is exact to ~1e-13 relative, and at p_crit(1 ± 1e-9) the
    real eigenvalue is ±Γ·1e-9·ω_s/(μ+Γd) ≈ ±5e-7 1/s, far outside that)."""
    g0 = groups(point(0.6))
    assert g0.delta < 0 and g0.omega_y2 > g0.omega_x2 > 1.0
    pc = p_crit(g0, axis)
    assert 0.55 < pc < 0.62
    above = max(continuous_eigenvalues(point(pc * (1 + 1e-9)), axis).real)
    below = max(continuous_eigenvalues(point(pc * (1 - 1e-9)), axis).real)
    assert above < 0.0 < below
    # away from the boundary the loop is the one of eq. (17): s² + (μ + Γd)s + ω² + Γ(p − 1) = 0
    p = point(0.9)
    g, ws = groups(p), natural_frequency(p)
    w2 = g.omega_x2 if axis == 0 else g.omega_y2
    expected = np.roots([1.0, g.mu + g.Gamma * g.d, w2 + g.Gamma * (g.p - 1.0)]) * ws
    assert_allclose(np.sort_complex(continuous_eigenvalues(p, axis)), np.sort_complex(expected), rtol=1e-10)


def test_critical_kp_is_the_boundary():
    p = point(0.8)
    g = groups(p)
    assert_allclose(critical_kp(p) * p.amb.air_gap_m / p.amb.bias_current_a, p_crit(g), rtol=1e-12)


def growth_rate(p, t_end=0.2, x0_c0=1e-5):
    """Log-slope (1/s) of the x amplitude from a small offset, no gravity / unbalance / spin.

    Both eigenvalues are real here; the fast one (≈ −170…−200 1/s) is gone to < 1e-6 of the slow
    mode by t_end/2, and the slope is fitted to log|x| over [t_end/2, t_end]."""
    P, G = pack_plant(p), law_vector(p)
    c0, h = p.amb.air_gap_m, 2.5e-5
    s = np.array([x0_c0 * c0, 0.0, 0.0, 0.0])
    n = int(round(t_end / h))
    xs = np.empty(n // 100)
    for k in range(n // 100):
        rk4(s, G, 0.0, 0.0, 0.0, h, 100, P)
        xs[k] = s[0]
    assert abs(s[1]) < 1e-12 * c0  # no coupling into y without gravity / asymmetry
    t = (np.arange(n // 100) + 1) * 100 * h
    late = t >= t_end / 2
    return np.polyfit(t[late], np.log(np.abs(xs[late])), 1)[0], np.abs(xs).max() / c0


@pytest.mark.parametrize("offset", [+0.01, -0.01])
def test_simulation_agrees_near_boundary(offset):
    """No gravity (δ = 0, so ω_x² = 1, p_crit = 0.6), no asymmetry, no unbalance, no spin.

    p = p_crit ± 0.01 gives a real eigenvalue ≈ ∓Γ·0.01/(μ + Γd) ω_s ≈ ∓16 1/s (the other one
    ≈ −190 1/s): over 0.2 s an offset of 1e-5 c0 shrinks or grows by e^(∓3).  The measured
    log-slope matches the linear eigenvalue to 2 %: the cubic terms add ≲ u² < 1e-7 relative
    (u stays < 1e-3), the fast mode is gone; measured agreement is ~1e-6.  (At ±0.005 the
    agreement is the same; at +0.03 the two real roots come within 20 % of each other and a
    one-exponential fit no longer applies.)"""
    base = dict(delta=0.0, lambda1=0.0, lambda3=0.0, f=0.0, Omega=0.0)
    pc = p_crit(groups(point(0.6, **base)))
    assert pc == pytest.approx(0.6, abs=1e-15)
    p = point(pc + offset, **base)
    assert p.rotor.gravity_m_s2 == 0.0 and p.rotor.spin_speed_rad_s == 0.0 and p.rotor.eccentricity_m == 0.0
    rate, peak = growth_rate(p)
    lam = max(continuous_eigenvalues(p, 0).real)
    assert math.copysign(1.0, rate) == -math.copysign(1.0, offset)
    assert peak < 0.01
    assert_allclose(rate, lam, rtol=0.02)
