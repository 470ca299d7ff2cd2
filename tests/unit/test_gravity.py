"""Gravity sag (MODEL.md §1.3): released at rest from the undeformed-shaft position, with the
coils off, no unbalance, no spin and a symmetric shaft, the rotor settles where the cubic
spring carries the weight, k y + k_n y³ = −m g, i.e. at the bearing centre (x, y relative = 0).

The sag is solved here independently of :func:`rotor_sim.model.groups.static_sag` (numpy's cubic
roots), both in SI and in the dimensionless form κδ + αδ³ = −g/(c0 ω_s²), κ = 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_sim.model.groups import groups, natural_frequency, sag_of
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.integrators import make_rk4
from rotor_sim.physics.plant import pack_plant

rk4 = make_rk4(pd_currents)


def real_root(coeffs):
    r = np.roots(coeffs)
    real = r[np.abs(r.imag) < 1e-12 * np.abs(r).max()].real
    assert real.size == 1  # a hardening cubic has one real root
    return float(real[0])


@pytest.mark.parametrize("kn, damping", [(7.0e10, 300.0), (0.0, 300.0), (5.0e11, 600.0)])
def test_settles_at_static_sag(kn, damping):
    """Damping raised from 51 to 300–600 N s/m (μ ≈ 0.3–0.6) so 0.5 s is > 25 decay times
    (e^(−μ ω_s t/2) < 1e-11 of the initial 0.17 c0).  The settled position is then exact to
    round-off; tolerance 1e-9 of the sag (the Newton root and np.roots agree to ~1e-15)."""
    p = TwinParams().replace(
        rotor=dict(cubic_stiffness_n_per_m3=kn, damping_ns_per_m=damping, eccentricity_m=0.0,
                   spin_speed_rad_s=0.0, stiffness_asymmetry_n_per_m=0.0, cubic_stiffness_asymmetry_n_per_m3=0.0),
        controller=dict(mode="off"))
    r = p.rotor
    m, k, g, c0 = r.mass_kg, r.stiffness_n_per_m, r.gravity_m_s2, p.amb.air_gap_m
    y_s = real_root([kn, 0.0, k, m * g])  # k y + k_n y³ + m g = 0
    assert y_s < 0
    assert_allclose(sag_of(p), y_s, rtol=1e-12)
    # dimensionless: δ + α δ³ = −g/(c0 ω_s²)
    gr, ws = groups(p), natural_frequency(p)
    assert gr.Gamma == 0.0
    delta = real_root([gr.alpha, 0.0, 1.0, g / (c0 * ws**2)])
    assert_allclose(gr.delta, delta, rtol=1e-12)
    assert_allclose(delta * c0, y_s, rtol=1e-12)

    # release at rest from the undeformed shaft: absolute y = 0, i.e. y = −y_s from the centre
    s = np.array([0.0, -y_s, 0.0, 0.0])
    P, G = pack_plant(p), law_vector(p)
    assert not G.any()  # coils de-energised
    h = p.numerics.step_s
    rho_max = 0.0
    for _ in range(100):  # 100 chunks of 5 ms
        rk4(s, G, 0.0, 0.0, 0.0, h, int(round(0.005 / h)), P)
        rho_max = max(rho_max, math.hypot(s[0], s[1]) / c0)
    assert rho_max < 1.0  # never in contact: the swing is at most |δ| ≈ 0.17
    assert_allclose(s[1] + sag_of(p), y_s, rtol=1e-9)  # absolute position: the sag
    assert abs(s[1]) < 1e-9 * abs(y_s) and s[0] == 0.0
    assert abs(s[3]) < 1e-9 * abs(y_s) * ws


def test_linear_sag_limit():
    """With k_n = 0 the sag is −m g / k exactly (3 kg, 350 kN/m: −84.09 µm)."""
    p = TwinParams().replace(rotor=dict(cubic_stiffness_n_per_m3=0.0, cubic_stiffness_asymmetry_n_per_m3=0.0))
    assert sag_of(p) == pytest.approx(-3.0 * 9.81 / 3.5e5, rel=1e-15)
    assert math.isclose(groups(p).delta, -3.0 * 9.81 / 3.5e5 / 5e-4, rel_tol=1e-14)
