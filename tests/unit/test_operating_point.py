"""The operating-point check of live changes (rotor_sim.analysis.operating_point) against the kernel
and the nonlinear twin (offline simulate_sampled, the loop lockstep reproduces bit for bit).

Tolerances: the linearisation is compared with central differences of the kernel's shaft force
(step 1e-9 m on a 0.5 mm gap: truncation ~(1e-9/8e-5)² ≈ 1e-10 relative, rounding ~1e-7), rtol 1e-5.
The forced orbit at 1 % of the preset eccentricity (r/c0 ≈ 0.007–0.013, where the cubic terms
are ~r² ≈ 1e-4 of the linear ones) is compared with the nonlinear twin's steady orbit at rtol 2e-3
(measured 4e-4 and 1e-4; what is left is the orbit's maximum taken at the 1 kHz samples only, and
Ω' ≠ Ω by 6e-4 resp. 1e-4).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_sim.analysis.operating_point import check, live_refusal, loop_and_orbit, shaft_matrices
from rotor_sim.model.groups import sag_of
from rotor_sim.model.params import ParameterError
from rotor_sim.model.presets import preset
from rotor_sim.physics.plant import pack_plant, shaft_force


@pytest.mark.parametrize("phase", [0.0, 0.4, 1.3, 2.9])
def test_linearised_shaft_is_the_kernels(phase):
    p = preset("pd_tuned")  # λ1 = 0.15, sag δ = −0.1: every term of the linearisation is there
    P = pack_plant(p)
    K0, Kc, Ks, f2 = shaft_matrices(p)
    K = K0 + np.cos(2 * phase) * Kc + np.sin(2 * phase) * Ks
    h = 1e-9
    J = np.empty((2, 2))
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        J[:, j] = (np.array(shaft_force(*d, phase, P)) - np.array(shaft_force(*-d, phase, P))) / (2 * h)
    assert_allclose(-J, K, rtol=1e-5, atol=1e-5 * np.abs(K).max())
    f0 = np.array(shaft_force(0.0, 0.0, phase, P))  # the sag's 2Ω forcing, eq. (15)
    assert_allclose(f0, f2[0] * np.array([np.sin(2 * phase), -np.cos(2 * phase)]), rtol=1e-9, atol=1e-9)
    assert sag_of(p) < 0


def steady_rho(p, n=6000, last=2000):
    return simulate_sampled(p, n_periods=n).rho[-last:].max()


@pytest.mark.parametrize("name", ["default", "pd_tuned"])
def test_forced_orbit_is_the_twins_at_small_unbalance(name):
    p = preset(name)
    p = p.replace(rotor={"eccentricity_m": 0.01 * p.rotor.eccentricity_m})
    _, X, _ = loop_and_orbit(p)
    lin = np.hypot(X[0], X[1]).max() / p.amb.air_gap_m
    assert_allclose(lin, steady_rho(p), rtol=2e-3)


@pytest.mark.parametrize("name", ["default", "pd", "pd_tuned"])
def test_presets_pass(name):
    p = preset(name)
    r = check(p)
    assert r.stable, r.reasons
    assert 0.0 < r.figures["margin"] < 1.0 and r.figures["speed_rel_error"] < 2e-3


def test_kd_zero_is_refused_and_is_lost_in_the_twin():
    """From the pd orbit, k_d = 0 escapes over the softening bearing's saddle (nonlinear twin) and
    the check refuses it; k_d = 3 stays bounded and passes.  The twin's boundary from this orbit
    lies between k_d = 0.75 and 1 A s/m, and so does the check's (its decay floor, 18 /s)."""
    p = preset("default")
    tr = simulate_sampled(p, n_periods=2000)
    for kd, lost in ((0.0, True), (3.0, False)):
        q = p.replace(controller={"kd_as_per_m": kd})
        rho = simulate_sampled(q, state0=tr.state[-1], phase0=tr.phase[-1], n_periods=1500).rho
        assert (not np.isfinite(rho).all() or np.nanmax(rho) > 1.0) == lost
        why = live_refusal(q, ["controller.kd_as_per_m"])
        assert (why is not None) == lost, why
    assert "controller.kd_as_per_m" in why if why else True
    assert live_refusal(p.replace(controller={"mode": "bias_only"}), ["controller.mode"]) is not None
    assert check(p, 0.1).stable is False  # a 0.1 Hz derivative filter
    assert check(p.replace(controller={"kd_as_per_m": 0.75})).stable is False
    assert check(p.replace(controller={"kd_as_per_m": 1.0})).stable is True


def test_a_change_and_its_undoing_are_both_judged_by_their_target():
    """The check depends on the target set only: undoing an accepted change is always accepted."""
    p = preset("default")
    for q in (p.replace(controller={"kp_a_per_m": 1491.0}), p.replace(rotor={"eccentricity_m": 0.0}),
              p.replace(controller={"kd_as_per_m": 3.0})):
        assert live_refusal(q, ["x"]) is None and live_refusal(p, ["x"]) is None


def grows(p, n=3000):
    """Does an offset of 0.05 c0 grow in the nonlinear twin (no unbalance; the sag's 2Ω forcing
    alone holds r/c0 ≈ 0.006)?  Peak of the last third against the middle third."""
    q = p.replace(rotor={"eccentricity_m": 0.0})
    rho = simulate_sampled(q, state0=[0.05 * p.amb.air_gap_m, 0, 0, 0], n_periods=n).rho
    if not np.isfinite(rho).all():
        return True
    return rho[2 * n // 3:].max() > max(rho[n // 3:2 * n // 3].max(), 0.05)


def test_delay_boundary_matches_the_twin():
    """Adding delay periods: the Floquet radius crosses 1 where the nonlinear twin starts to grow
    (between 5 and 6 periods at the default gains); at 1 % unbalance the check refuses 5 periods
    already, for its decay floor (stable, but a disturbance decays at about 2 /s).  At the full
    unbalance the check refuses 3 and 4 periods already by the predicted orbit (0.73 > 0.9 x
    saddle), and the twin's steady orbit is that (within 3 %: the cubic terms at r/c0 ≈ 0.7;
    measured 0.4 % and 2 %)."""
    p = preset("default")
    rho = {d: check(p.replace(controller={"delay_periods": d})).figures["radius_per_period"] for d in (4, 5, 6, 7)}
    twin = {d: grows(p.replace(controller={"delay_periods": d})) for d in (4, 5, 6, 7)}
    assert [rho[d] < 1 for d in (4, 5, 6, 7)] == [not twin[d] for d in (4, 5, 6, 7)] == [True, True, False, False]
    small = p.replace(rotor={"eccentricity_m": 0.01 * p.rotor.eccentricity_m})
    reports = [check(small.replace(controller={"delay_periods": d})) for d in (4, 5, 6, 7)]
    assert [r.stable for r in reports] == [True, False, False, False]
    assert "decays at" in reports[1].reasons[0]  # 5 periods: stable, but too little damping (about 2 /s)
    for d in (3, 4):
        q = p.replace(controller={"delay_periods": d})
        r = check(q)
        assert not r.stable and "steady orbit" in r.reasons[0]
        assert_allclose(r.figures["orbit_rho"], steady_rho(q), rtol=0.03)


def test_parametric_terms_matter():
    """The rub rig spinning between its principal-axis criticals: unstable with the asymmetry, stable
    without it (what linear.stability, which leaves the 2Ω terms out, cannot see)."""
    p = preset("off_quasi")
    assert check(p).figures["spectral_radius"] > 1.0
    assert check(p.replace(rotor={"stiffness_asymmetry_n_per_m": 0.0,
                                  "cubic_stiffness_asymmetry_n_per_m3": 0.0})).figures["spectral_radius"] < 1.0


def test_absurd_speed_and_eccentricity_are_refused():
    """1 cm of eccentricity is refused by the check (the orbit); 1e5 rad/s by the parameter range.
    The check judges the target loop: a sudden jump to a speed whose steady loop is fine (1e4 rad/s
    from the pd orbit) is not refused, although the twin's transient then reaches the stator; a
    speed ramp (speed_ramp_rad_s2) is the physical way there."""
    p = preset("default")
    with pytest.raises(ParameterError, match="rotor.spin_speed_rad_s"):
        p.replace(rotor={"spin_speed_rad_s": 1e5})
    assert live_refusal(p.replace(rotor={"eccentricity_m": 0.01}), ["rotor.eccentricity_m"])
    assert live_refusal(p.replace(rotor={"spin_speed_rad_s": 400.0}), ["rotor.spin_speed_rad_s"]) is None


def test_fast_enough_for_the_parameter_callback():
    """Target 20 ms per live check (bench/bench_retune.py prints the figures); 60 ms here on a
    loaded shared machine."""
    p = preset("default")
    live_refusal(p.replace(controller={"kd_as_per_m": 4.5}), [])
    t = []
    for kd in (4.0, 4.2, 4.4, 6.0, 7.0):
        t0 = time.perf_counter()
        live_refusal(p.replace(controller={"kd_as_per_m": kd}), [])
        t.append(time.perf_counter() - t0)
    assert np.median(t) < 0.06, t


def test_a_violently_unstable_loop_is_refused_not_an_error():
    """158 A of bias (found by the node's parameter fuzzing): the monodromy overflows float64 unless
    it is rescaled; the check must refuse it, never raise."""
    r = check(preset("default").replace(amb={"bias_current_a": 158.0}))
    assert not r.stable and r.figures["spectral_radius"] > 1e100 and "unstable" in r.reasons[0]
