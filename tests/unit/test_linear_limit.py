"""Linear limit: with α = λ1 = λ3 = δ = β = 0 and a small unbalance, the simulated steady
whirl under the continuous PD law is the linear unbalance response of
:func:`rotor_sim.analysis.linear.unbalance_response` (amplitude and phase of x).

Tolerance 0.5 % (amplitude, relative) and 0.005 rad (phase).  What separates the two is
(a) the bearing's cubic terms, relative size ≲ (|Γ(1−p)(2−p)| + Γd²Ω̄²) u² / |ω_cl² − Ω̄² + iμ_tΩ̄|
≈ 1e-5 at u ≲ 3e-3 (f = 1e-3), (b) RK4 error, ≈ (ω h)⁴ ≈ 1e-8 at 600+ steps per
revolution, and (c) the left-over transient, e^(−ζωt) < 1e-6 after the settling time used.
All are far below 0.5 % (measured worst: 1.5e-6 in amplitude, 1.1e-6 rad in phase, at the
resonance); a wrong bearing stiffness sign (k_s) or gain (k_i) shifts the resonance by ~10 %
and fails it.  Light damping (d = 0.5, ζ ≈ 0.14) makes the resonance peak
part of the test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_sim.analysis.linear import unbalance_response
from rotor_sim.model.groups import groups, natural_frequency, params_from_groups
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.integrators import make_rk4
from rotor_sim.physics.plant import pack_plant

rk4 = make_rk4(pd_currents)
OMEGA_BARS = np.round(np.geomspace(0.3, 3.0, 12), 4)
LINEAR = dict(alpha=0.0, lambda1=0.0, lambda3=0.0, delta=0.0, beta=0.0, f=1e-3, d=0.5)


def steady_harmonic(p: TwinParams, settle_efolds=16.0, fit_revs=8, samples_per_rev=64):
    """(amplitude m, phase lag rad) of x at Ω, by least squares on cos, sin, 1 over
    ``fit_revs`` whole revolutions after ``settle_efolds`` e-folding times of the slowest mode."""
    g = groups(p)
    ws, Om = natural_frequency(p), p.rotor.spin_speed_rad_s
    zeta_w = 0.5 * (g.mu + g.Gamma * g.d) * ws  # decay rate of the closed loop (1/s), ζ ω_n
    T = 2 * math.pi / Om
    settle_revs = math.ceil(settle_efolds / zeta_w / T)
    sub = max(10, math.ceil(T / samples_per_rev / 2.5e-5))  # RK4 steps per sample, h <= 25 us
    h = T / (samples_per_rev * sub)
    P, G = pack_plant(p), law_vector(p)
    s = np.zeros(4)
    rk4(s, G, 0.0, Om, 0.0, h, settle_revs * samples_per_rev * sub, P)
    n = fit_revs * samples_per_rev
    xs = np.empty(n)
    phi0 = 2 * math.pi * settle_revs  # whole revolutions: the phase restarts at 0
    for k in range(n):
        xs[k] = s[0]
        rk4(s, G, phi0 + k * 2 * math.pi / samples_per_rev, Om, 0.0, h, sub, P)
    phase = np.arange(n) * 2 * math.pi / samples_per_rev
    A = np.stack([np.cos(phase), np.sin(phase), np.ones(n)], axis=1)
    (a, b, c), *_ = np.linalg.lstsq(A, xs, rcond=None)
    assert abs(c) < 1e-6 * math.hypot(a, b)  # no offset: δ = 0, nothing else biases x
    return math.hypot(a, b), math.atan2(b, a)  # x = A cos(Ωt − lag)


@pytest.fixture(scope="module")
def points():
    rig = TwinParams()
    return [params_from_groups({**LINEAR, "Omega": float(w)}, rig, mode="pd") for w in OMEGA_BARS]


def test_points_are_linear(points):
    g = groups(points[0])
    assert (g.alpha, g.lambda1, g.lambda3, g.delta, g.beta) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert g.Gamma > 0 and g.p > 1 - 1 / g.Gamma and g.d == pytest.approx(0.5)


def test_unbalance_response_matches_simulation(points):
    sim = np.array([steady_harmonic(p) for p in points])
    lin = np.array([unbalance_response(p, p.rotor.spin_speed_rad_s) for p in points])
    c0 = points[0].amb.air_gap_m
    assert sim[:, 0].max() / c0 < 5e-3  # small: the cubic terms are negligible (see above)
    assert sim[:, 0].max() / sim[:, 0].min() > 3  # the sweep crosses the resonance peak
    assert_allclose(sim[:, 0], lin[:, 0], rtol=5e-3)
    assert_allclose(sim[:, 1], lin[:, 1], atol=5e-3)
    assert lin[0, 1] < 0.5 < math.pi / 2 < lin[-1, 1]  # phase passes through 90 deg
