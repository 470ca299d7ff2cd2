"""The linear analysis, the live check and the commissioning with a passive absorber (MODEL.md §5.3).

(a) kind none: frequencies() and stability() are the numbers of the code before the absorber entered them;
(b) the TMD's two modes in linear.frequencies() are absorber_linear.natural_frequencies (the same closed form
    reached two ways: rounding, 1e-12), and the continuous loop's eigenvalues its eigenvalues (1e-9); a NES,
    linearised a mass on its damper, has a mode at 0 and the disk's;
(c) three implementations of the sampled loop with an absorber agree: sensitivity.sampled_loop (both axes,
    state x, y, ẋ, ẏ, then the absorber's), linear.sampled_spectral_radius (one axis, q, q̇, q_a, q̇_a) to
    rounding (1e-12), and the live check's period maps (RK4 of the periodic ODE at ω h ≤ 0.2) to 1e-6;
(d) the live check refuses a lightly damped TMD (its slow mode) and does not refuse a lightly damped NES
    for its sink's relaxation, which moves no rotor;
(e) the measured sensitivity with a TMD (and a NES) is the model's within the 0.5 dB of
    tests/unit/test_offline_commissioning.py, and it is not the model without the absorber: near the tuning
    the two differ by several dB, so a model that ignored the absorber would fail the same tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_controller.offline.commissioning import commission, model_curve, run_injection, standstill
from rotor_sim.analysis import absorber_linear as al
from rotor_sim.analysis.linear import continuous_eigenvalues, frequencies, sampled_spectral_radius, stability
from rotor_sim.analysis.operating_point import MIN_DECAY_PER_S, check, live_refusal
from rotor_sim.analysis.sensitivity import db, sampled_loop
from rotor_sim.model.presets import preset

TOL_DB = 0.5  # the tolerance of tests/unit/test_offline_commissioning.py
TMD = {"kind": "tmd"}  # the defaults: m_a = 0.15 kg, Den Hartog's tuning for the default loop (36.8 Hz)
NES = {"kind": "nes", "stiffness_n_per_m": 0.0, "cubic_stiffness_n_per_m3": 1e12}
#: a symmetric vertical rotor at rest: no sag, no asymmetry, so each axis is its own LTI loop
SYMMETRIC = {"spin_speed_rad_s": 0.0, "gravity_m_s2": 0.0, "stiffness_asymmetry_n_per_m": 0.0,
             "cubic_stiffness_asymmetry_n_per_m3": 0.0, "eccentricity_m": 0.0}

#: preset default, computed with the code before the absorber entered linear.py
GOLDEN_FREQUENCIES = {
    "omega_s_rad_s": 341.56502553198663, "open_loop_x_rad_s": 341.8057614405223,
    "open_loop_y_rad_s": 342.2867253173463, "bias_only_x_rad_s": 242.45023306061523,
    "bias_only_y_rad_s": 243.12782499270594, "closed_loop_x_rad_s": 242.45023306061523,
    "closed_loop_y_rad_s": 243.12782499270594, "closed_loop_damping_ratio_x": 0.2744854570882207}
GOLDEN_STABILITY = (2531.57038330738, 399.29437825673165, -66.54906304278862, 0.9270557667802826)


class Silent:
    """A plan that injects nothing."""

    axis, n_periods = 0, 300

    def current(self, k):
        return 0.0


# -- (a) ---------------------------------------------------------------------------------------
def test_without_an_absorber_the_linear_report_is_as_before():
    for p in (preset("default"), preset("default").replace(absorber={"mass_kg": 9.0, "damping_ns_per_m": 1.0})):
        assert frequencies(p) == GOLDEN_FREQUENCIES
        st = stability(p)
        assert st.stable and (st.kp_margin_a_per_m, st.total_damping_ns_per_m, st.continuous_max_real_1_per_s,
                              st.sampled_spectral_radius) == GOLDEN_STABILITY


# -- (b) ---------------------------------------------------------------------------------------
def test_the_tmd_s_two_modes_enter_frequencies():
    p = preset("default").replace(absorber=TMD)
    fr = frequencies(p)
    assert fr["absorber_tuning_rad_s"] == pytest.approx(math.sqrt(8e3 / 0.15), rel=1e-15)
    for axis, name in enumerate("xy"):
        expect = al.natural_frequencies(p, axis)
        got = [fr[f"absorber_mode_low_{name}_rad_s"], fr[f"absorber_mode_high_{name}_rad_s"]]
        assert got == pytest.approx(expect, rel=1e-12)
        # the primary's frequency lies between them (the TMD splits it), and the loop's eigenvalues are the 4-DOF's
        assert got[0] < fr[f"closed_loop_{name}_rad_s"] < got[1]
        lam = continuous_eigenvalues(p, axis)
        assert np.sort_complex(lam) == pytest.approx(np.sort_complex(al.eigenvalues(p, axis)), rel=1e-9)
        z = [fr[f"absorber_mode_low_damping_ratio_{name}"], fr[f"absorber_mode_high_damping_ratio_{name}"]]
        osc = sorted((w for w in lam if w.imag > 0), key=abs)
        assert z == pytest.approx([-w.real / abs(w) for w in osc], rel=1e-12) and 0 < min(z)
    # the disk's keys are the primary at the loaded sag: the absorber's weight stiffens the cubic shaft a little
    bare = frequencies(preset("default"))
    assert 0 < fr["open_loop_x_rad_s"] / bare["open_loop_x_rad_s"] - 1 < 1e-3


def test_a_nes_linearised_is_a_mass_on_its_damper():
    p = preset("default").replace(absorber=NES)
    fr = frequencies(p)
    assert fr["absorber_tuning_rad_s"] == 0.0 and fr["absorber_mode_low_x_rad_s"] == 0.0
    assert fr["absorber_mode_high_x_rad_s"] == pytest.approx(fr["closed_loop_x_rad_s"], rel=1e-14)
    lam = continuous_eigenvalues(p, 0)
    assert lam.shape == (3,) and np.all(lam.real < 0)  # the sink's position (neutral, on no spring) left out
    full = al.eigenvalues(p, 0)  # the 4-state model keeps it: one eigenvalue 0
    assert np.min(np.abs(full)) < 1e-9 * np.max(np.abs(full))
    assert np.sort_complex(lam) == pytest.approx(np.sort_complex(full[np.abs(full) > 1e-6]), rel=1e-9)
    # the relaxation of the sink's velocity on the disk: real, at about c_a (1/m_a + 1/m) for a light sink
    relax = lam[lam.imag == 0].real
    assert relax.shape == (1,) and -relax[0] == pytest.approx(8.8 * (1 / 0.15 + 1 / 3.0), rel=0.05)


# -- (c) ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("absorber", [TMD, NES])
@pytest.mark.parametrize("delay", [0, 1, 3])
def test_three_sampled_loops_with_an_absorber_agree(absorber, delay):
    p = preset("default").replace(absorber=absorber, rotor=SYMMETRIC, controller={"delay_periods": delay})
    rho = max(sampled_spectral_radius(p, axis) for axis in (0, 1))
    assert sampled_loop(p).spectral_radius == pytest.approx(rho, rel=1e-12)
    assert check(p).figures["spectral_radius"] == pytest.approx(rho, rel=1e-6)  # measured 1.4e-7
    bare = max(sampled_spectral_radius(p.replace(absorber={"kind": "none"}), axis) for axis in (0, 1))
    assert abs(rho - bare) > 1e-3  # the absorber's states change the loop


# -- (d) ---------------------------------------------------------------------------------------
def test_the_live_check_knows_the_absorber():
    p = preset("default")
    assert live_refusal(p.replace(absorber=TMD), ["absorber.kind"]) is None
    # a TMD on a feeble damper rings: its slow mode decays at 8.9 /s (as sampled, at speed), and the check says so
    why = live_refusal(p.replace(absorber=dict(TMD, damping_ns_per_m=0.3)), ["absorber.damping_ns_per_m"])
    assert why is not None and "slowest closed-loop mode decays" in why
    # a NES on a feeble damper: its sink relaxes at about c_a (1/m_a + 1/m) = 14 /s (13.3 /s as sampled), below
    # the 18 /s asked of the rotor's modes, but it moves the sink, not the rotor; the rotor's modes decay at
    # 76.2 /s, as without it (75.8 /s)
    q = p.replace(absorber=dict(NES, damping_ns_per_m=2.0))
    r = check(q)
    assert r.stable, r.reasons
    T = q.control_period_s
    assert -math.log(r.figures["radius_per_period"]) / T < MIN_DECAY_PER_S < r.figures["decay_per_s"]
    assert r.figures["decay_per_s"] == pytest.approx(check(p).figures["decay_per_s"], rel=0.05)


# -- (e) ---------------------------------------------------------------------------------------
def test_the_commissioning_loop_carries_the_absorber():
    p = preset("default").replace(absorber=TMD)
    rec = run_injection(p, Silent(), state0=np.zeros(4))
    tr = simulate_sampled(p, n_periods=Silent.n_periods)
    assert np.array_equal(rec.q, tr.state[:-1, :2]) and np.array_equal(rec.currents, tr.currents[:-1])


@pytest.mark.parametrize("absorber, axis, apart_db", [(TMD, 0, 5.0), (NES, 1, 1.0)])
def test_the_measured_sensitivity_with_an_absorber_is_the_model_s(absorber, axis, apart_db):
    """Stepped sine at 2 % of the bias around the tuning (36.8 Hz).  Measured against the model with the
    absorber: 0.03 dB (TMD, x), 0.07 dB (NES, y: its cubic spring at the stroke the test current makes) at
    most.  The model without it is 7.8 dB (TMD, at 40 Hz) and 1.3 dB (NES, at 37 Hz) off."""
    p = preset("default").replace(absorber=absorber)
    f = np.array([10.0, 25.0, 34.0, 37.0, 40.0, 43.0, 50.0, 80.0, 150.0])
    r = commission(p, axis=axis, frequencies_hz=f, n_blocks=2)
    meas = db(r.estimate.sensitivity)
    assert r.summary["model_max_diff_db"] < TOL_DB and r.estimate.coherence.min() > 1 - 1e-6
    assert r.summary["rho_max"] < 0.1 and r.summary["model_stable"]
    rest = standstill(p)  # what commission() measures and analyses
    curve = np.array([model_curve(rest, [fi], axis)[1].sensitivity[0] for fi in f])  # what the Bode figure draws
    assert np.abs(meas - db(curve)).max() < TOL_DB
    without = np.array([model_curve(standstill(preset("default")), [fi], axis)[1].sensitivity[0] for fi in f])
    assert np.abs(meas - db(without)).max() > max(apart_db, TOL_DB)
