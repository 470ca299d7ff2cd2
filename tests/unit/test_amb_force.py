"""The four-pole bearing force (MODEL.md §1.1): the Maclaurin form is the Taylor polynomial of
the exact law, its stated error at large displacement, saturation, and the linearised k_s, k_i.

Forces are compared in units of η I0²/c0², in which the cubic form reads
4u − 4j + 8u³ − 12u²j + 4uj², u = x/c0, j = i_x/I0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rotor_sim.analysis.linear import linear_bearing
from rotor_sim.model.groups import effective_bias, pole_constant
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.amb_force import amb_force, axis_force_exact, axis_force_maclaurin3, clamp_current
from rotor_sim.physics.plant import P_IMAX, P_SAT, pack_plant

ETA, C0, I0 = 3.5e-6, 5e-4, 1.25
UNIT = ETA * I0**2 / C0**2
NO_FLOOR = 1e-9 * C0  # the exact law's gap floor, far below every gap used here


def exact(u, j):
    return axis_force_exact(u * C0, I0 * (1 - j), I0 * (1 + j), ETA, C0, NO_FLOOR) / UNIT


def mac3(u, j):
    return axis_force_maclaurin3(u * C0, I0 * (1 - j), I0 * (1 + j), ETA, C0) / UNIT


def test_maclaurin3_is_the_papers_polynomial():
    # the kernel is written with pole currents; it must equal the printed form (round-off only)
    for u, j in np.random.default_rng(0).uniform(-0.9, 0.9, (50, 2)):
        assert_allclose(mac3(u, j), 4 * u - 4 * j + 8 * u**3 - 12 * u**2 * j + 4 * u * j**2, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("direction", [(1.0, 0.0), (1.0, 0.5), (0.6, -1.0), (-0.3, 0.8), (0.5, 1.0)])
def test_residual_is_beyond_third_order(direction):
    """exact − mac3 → 0 faster than any cubic along every ray (u, j) = s (a, b).

    The exact law is odd under (u, j) → (−u, −j), so its 4th-order Taylor terms vanish too and
    the residual is 5th order: halving s divides it by 2⁵ = 32, not 16.  (A 16 would mean a
    non-zero 4th-order term, i.e. an error in the even part.)  Leading residual, from the
    series: 12u⁵ − 20u⁴j + 8u³j² (along u = 0 the law is exactly −4j); at s = 0.04 the next (7th-order) term changes the
    ratio by ~1e-3 relative, and round-off in the difference (≈1e-16 · 4s) is far below the
    residual (≈10 s⁵ ≈ 3e-8); the accepted ratio 32 ± 0.5 is therefore generous but would reject
    a 4th-order residual.
    """
    a, b = direction
    res = [exact(s * a, s * b) - mac3(s * a, s * b) for s in (0.04, 0.02, 0.01)]
    ratios = [res[0] / res[1], res[1] / res[2]]
    assert_allclose(ratios, 32.0, atol=0.5)
    # and the coefficient of the leading term matches the series
    s = 0.01
    lead = 12 * a**5 - 20 * a**4 * b + 8 * a**3 * b**2
    if abs(lead) > 0.1:
        assert_allclose(res[2] / s**5, lead, rtol=0.01)


def test_series_coefficients_from_exact_law():
    """Fit a full polynomial through 7th order to the exact law on a small grid: the 1st- and
    3rd-order coefficients are the paper's, the 0th, 2nd and 4th vanish.  (Least squares on
    |u|, |j| ≤ 0.05: the 9th-order truncation, ~50·0.05⁹ ≈ 1e-10, spoils a 4th-order
    coefficient by ~1e-10/0.05⁴ ≈ 2e-5; tolerance 1e-4.)"""
    g = np.linspace(-0.05, 0.05, 15)
    U, J = (a.ravel() for a in np.meshgrid(g, g))
    powers = [(i, k) for n in range(8) for i in range(n + 1) for k in [n - i]]
    A = np.stack([U**i * J**k for i, k in powers], axis=1)
    F = np.array([exact(u, j) for u, j in zip(U, J)])
    coef = dict(zip(powers, np.linalg.lstsq(A, F, rcond=None)[0]))
    paper = {(1, 0): 4, (0, 1): -4, (3, 0): 8, (2, 1): -12, (1, 2): 4, (0, 3): 0}
    for (i, k), c in coef.items():
        if i + k <= 4:
            assert abs(c - paper.get((i, k), 0.0)) < 1e-4, ((i, k), c)


@pytest.mark.parametrize("u, underestimate", [(0.5, 0.16), (0.9, 0.90)])
def test_underestimate_at_large_displacement(u, underestimate):
    # MODEL.md: the cubic form under-estimates by 16 % at u = 0.5 and 90 % at u = 0.9 (j = 0);
    # the exact figures are 15.6 % and 90.5 %, so ±0.01 checks the stated (rounded) numbers.
    ratio = mac3(u, 0.0) / exact(u, 0.0)
    assert 1.0 - ratio == pytest.approx(underestimate, abs=0.01)


def test_saturation_clamps_pole_currents():
    imax = 2.0
    args = (ETA, C0)
    x, y = 1e-4, -2e-4
    for exact_law in (False, True):
        sat = amb_force(x, y, -1.0, 3.5, 0.7, 9.0, *args, exact_law, True, imax, NO_FLOOR)
        ref = amb_force(x, y, 0.0, imax, 0.7, imax, *args, exact_law, False, imax, NO_FLOOR)
        assert sat == ref
        # without saturation the commanded (negative / excessive) currents act as they are
        raw = amb_force(x, y, -1.0, 3.5, 0.7, 9.0, *args, exact_law, False, imax, NO_FLOOR)
        assert raw != sat
    assert [clamp_current(i, True, imax) for i in (-0.1, 0.0, 1.0, 2.0, 2.1)] == [0.0, 0.0, 1.0, 2.0, 2.0]
    assert clamp_current(-7.0, False, imax) == -7.0


def test_saturation_off_by_default():
    p = TwinParams()
    assert p.amb.saturate is False
    P = pack_plant(p)
    assert P[P_SAT] == 0.0 and P[P_IMAX] == p.amb.max_current_a
    assert pack_plant(p.replace(amb={"saturate": True}))[P_SAT] == 1.0


@pytest.mark.parametrize("bias", [0.5, 1.25, 3.0])
def test_linearised_stiffness_and_current_gain(bias):
    """k_s = −∂F/∂x and k_i = −∂F/∂i at the centre (F = −k_s x − k_i i) against central
    differences of the exact law.  Step 1e-4 of c0 and I0: truncation ≈ (1e-4)² ≈ 1e-8
    relative (the odd symmetry removes the 2nd-order term), round-off ≈ 1e-16/1e-4; rtol 1e-6."""
    p = TwinParams().replace(amb={"bias_current_a": bias, "force_model": "exact"})
    lb = linear_bearing(p)
    eta, c0, i0 = pole_constant(p), p.amb.air_gap_m, effective_bias(p)
    floor = p.amb.min_gap_fraction * c0

    def F(x, i):
        return axis_force_exact(x, i0 - i, i0 + i, eta, c0, floor)

    hx, hi = 1e-4 * c0, 1e-4 * i0
    dFdx = (F(hx, 0.0) - F(-hx, 0.0)) / (2 * hx)
    dFdi = (F(0.0, hi) - F(0.0, -hi)) / (2 * hi)
    assert_allclose(-dFdx, lb.k_s_n_per_m, rtol=1e-6)
    assert_allclose(-dFdi, lb.k_i_n_per_a, rtol=1e-6)
    assert lb.k_s_n_per_m < 0 < lb.k_i_n_per_a
    # and the PD loop's bearing stiffness / damping follow from them
    kp, kd = p.controller.kp_a_per_m, p.controller.kd_as_per_m
    assert_allclose(lb.k_bearing_n_per_m, lb.k_i_n_per_a * kp + lb.k_s_n_per_m, rtol=1e-14)
    assert_allclose(lb.c_bearing_ns_per_m, lb.k_i_n_per_a * kd, rtol=1e-14)
    assert_allclose(lb.k_s_n_per_m, -4 * eta * i0**2 / c0**3, rtol=1e-14)
    assert math.isclose(pole_constant(p), 4e-7 * math.pi * 200**2 * 3e-4 * math.cos(math.pi / 8) / 4, rel_tol=1e-14)
