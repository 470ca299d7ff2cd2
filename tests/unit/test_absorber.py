"""Passive absorbers on the disk (MODEL.md §5.3), against their closed forms.

(a) the 4-DOF linear model of the rotor with a TMD (:mod:`rotor_sim.analysis.absorber_linear`) against
    the 8-state simulation (:mod:`rotor_controller.offline.absorber_loop`) of the full plant at small
    amplitude: steady harmonic amplitudes to 0.5 %, and the two modes against the 2-DOF closed form;
(b) Den Hartog's tuning on an undamped primary: the fixed points P, Q at √(1 + 2/μ_a) for any damping,
    the peak of the tuned response within 1 % above them, and one simulated point;
(c) the NES: in a free decay its damper's share of the dissipated energy is the linear one below a
    threshold amplitude and several times larger above it (targeted energy transfer);
(d) with kind none nothing changes: the packed plant and the disk's trajectory bit for bit;
plus the parameter checks and the static rest under gravity with the absorber's weight.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector
from rotor_controller.offline.absorber_loop import dissipation, harmonic_amplitude, simulate_absorber
from rotor_controller.offline.closed_loop import rk4_pd
from rotor_sim.analysis import absorber_linear as al
from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.physics.absorber_force import absorber_force, den_hartog, den_hartog_fixed_points, den_hartog_peak
from rotor_sim.physics.absorber_integrator import loaded_plant
from rotor_sim.physics.plant import P_YS, pack_plant

#: a rotor without the terms a linear model leaves out (cubic shaft, asymmetry, unbalance)
LINEAR_ROTOR = dict(cubic_stiffness_n_per_m3=0.0, stiffness_asymmetry_n_per_m=0.0,
                    cubic_stiffness_asymmetry_n_per_m3=0.0, eccentricity_m=0.0)
MU = 0.05


def undamped_primary() -> TwinParams:
    """Coils off, no gravity, no damping: the disk is the linear SDOF primary (k, m) of Den Hartog."""
    return TwinParams().replace(rotor=dict(LINEAR_ROTOR, gravity_m_s2=0.0, damping_ns_per_m=0.0),
                                controller=dict(mode="off"))


def steady_run(p, omega, force_n=0.01):
    """Simulate from rest until the slowest mode has decayed by e^-14, plus 20 forcing periods, forced through
    the unbalance at the spin speed ω: F = m e ω² = ``force_n``, (F cos ωt, F sin ωt) on the disk (the x and
    y axes of these linear rotors are uncoupled, so x sees F cos ωt and y F sin ωt = Re(−i F e^{iωt}))."""
    sigma = min(-al.eigenvalues(p, a).real.max() for a in (0, 1))
    q = p.replace(rotor=dict(spin_speed_rad_s=omega, eccentricity_m=force_n / (p.rotor.mass_kg * omega * omega)))
    return simulate_absorber(q, duration_s=14.0 / sigma + 40 * math.pi / omega, record_every=2)


# -- parameters -------------------------------------------------------------------------------
@pytest.mark.parametrize("change, field", [
    (dict(kind="tmd", mass_kg=0.0), "absorber.mass_kg"),
    (dict(kind="tmd", stiffness_n_per_m=0.0), "absorber.stiffness_n_per_m"),
    (dict(kind="tmd", cubic_stiffness_n_per_m3=1e9), "absorber.cubic_stiffness_n_per_m3"),
    (dict(kind="nes"), "absorber.cubic_stiffness_n_per_m3"),
    (dict(kind="nes", cubic_stiffness_n_per_m3=1e12), "absorber.stiffness_n_per_m"),
    (dict(kind="damper"), "absorber.kind"),
])
def test_absorber_parameters_are_checked(change, field):
    with pytest.raises(ParameterError, match=f"^{field}:"):
        TwinParams().replace(absorber=change)
    TwinParams().replace(absorber=dict(kind="none", mass_kg=0.0, stiffness_n_per_m=0.0))  # none: unchecked


# -- (d) kind none ----------------------------------------------------------------------------
def test_kind_none_leaves_the_plant_unchanged():
    default = TwinParams()
    assert default.absorber.kind == "none"
    other = default.replace(absorber=dict(mass_kg=7.0, damping_ns_per_m=1.0, cubic_stiffness_n_per_m3=5.0))
    for q in (default, other):
        assert np.array_equal(pack_plant(q), pack_plant(default))
        assert np.array_equal(loaded_plant(q), pack_plant(default))
    # the 8-state loop with kind none: the disk's trajectory is the 4-state kernel's, bit for bit
    s4 = np.array([1e-4, -5e-5, 0.0, 0.02])
    n, h = 4000, default.numerics.step_s
    run = simulate_absorber(other, state0=s4, duration_s=n * h, record_every=n)
    rk4_pd(s4, law_vector(default), 0.0, default.rotor.spin_speed_rad_s, 0.0, h, n, pack_plant(default))
    assert np.array_equal(run.state[-1, :4], s4)


def test_absorber_weight_keeps_the_rest_static():
    """Gravity on m_a: the shaft sags under m + m_a, so the rest (0, ..., 0) stays put."""
    for change in (dict(kind="tmd"), dict(kind="nes", stiffness_n_per_m=0.0, cubic_stiffness_n_per_m3=1e12)):
        p = TwinParams().replace(rotor=dict(eccentricity_m=0.0, stiffness_asymmetry_n_per_m=0.0,
                                            cubic_stiffness_asymmetry_n_per_m3=0.0), absorber=change)
        run = simulate_absorber(p, duration_s=0.05, record_every=100)
        assert np.max(np.abs(run.state[:, [0, 1, 4, 5]])) < 1e-15
        assert pack_plant(p)[P_YS] > loaded_plant(p)[P_YS]  # the loaded sag is deeper
        # without the absorber's weight on the shaft the disk would sink by about m_a g / k_total
        q = p.replace(absorber=dict(kind="none"))
        assert loaded_plant(q)[P_YS] - loaded_plant(p)[P_YS] > 0.9 * p.absorber.mass_kg * 9.81 / (
            p.rotor.stiffness_n_per_m + 3 * p.rotor.cubic_stiffness_n_per_m3 * loaded_plant(p)[P_YS] ** 2)


def test_coupling_force_is_equal_and_opposite_spring_and_damper():
    fx, fy = absorber_force(1e-4, 0.0, 0.0, 0.0, 3e-4, -1e-4, 0.5, 0.0, 2.0, 1e3, 1e12)
    d2 = (2e-4) ** 2 + (1e-4) ** 2
    assert fx == pytest.approx(2.0 * 0.5 + (1e3 + 1e12 * d2) * 2e-4, rel=1e-14)
    assert fy == pytest.approx((1e3 + 1e12 * d2) * -1e-4, rel=1e-14)


# -- (a) the 4-DOF linear model -----------------------------------------------------------------
def pd_rotor_with_tmd() -> TwinParams:
    """The PD loop (k_d lowered to ζ ≈ 0.04) with a TMD at 0.4 of Den Hartog's damping: two clear peaks."""
    p = TwinParams().replace(rotor=LINEAR_ROTOR, controller=dict(kd_as_per_m=0.3))
    k, m = al.primary_stiffness(p), p.rotor.mass_kg
    ka, ca = den_hartog(MU, k, m)
    return p.replace(absorber=dict(kind="tmd", mass_kg=MU * m, stiffness_n_per_m=ka, damping_ns_per_m=0.4 * ca))


def test_tmd_modes_match_the_two_dof_closed_form():
    p = pd_rotor_with_tmd()
    m, k = p.rotor.mass_kg, al.primary_stiffness(p)
    ma, ka = p.absorber.mass_kg, p.absorber.stiffness_n_per_m
    # m ma w^4 - (m ka + ma (k + ka)) w^2 + k ka = 0
    b = m * ka + ma * (k + ka)
    disc = math.sqrt(b * b - 4 * m * ma * k * ka)
    expect = np.sqrt([(b - disc) / (2 * m * ma), (b + disc) / (2 * m * ma)])
    assert np.allclose(al.natural_frequencies(p), expect, rtol=1e-12)
    assert al.eigenvalues(p).shape == (4,) and np.all(al.eigenvalues(p).real < 0)
    assert al.natural_frequencies(TwinParams()).shape == (1,)  # kind none: the disk alone


def test_linear_frf_matches_simulation():
    p = pd_rotor_with_tmd()
    w1, w2 = al.natural_frequencies(p)
    grid = np.linspace(0.7 * w1, 1.3 * w2, 4001)
    mag = np.abs(al.frf(p, grid))
    lo, hi = grid < math.sqrt(w1 * w2), grid > math.sqrt(w1 * w2)
    peaks = [grid[lo][mag[lo].argmax()], grid[hi][mag[hi].argmax()]]
    assert mag.max() > 2.0 * np.abs(al.frf(p, math.sqrt(w1 * w2)))  # two distinct peaks
    worst = 0.0
    for w in [0.5 * w1, peaks[0], math.sqrt(w1 * w2), peaks[1], 1.5 * w2]:
        X = harmonic_amplitude(steady_run(p, w), w, column=0)
        H = al.frf(p, w) * 0.01
        worst = max(worst, abs(X - H) / abs(H))
    # the y axis (its own stiffness at the sag; forced by F sin ωt), and the absorber's response
    w = peaks[1]
    run = steady_run(p, w)
    Hy = al.frf(p, w, axis=1) * -0.01j
    worst = max(worst, abs(harmonic_amplitude(run, w, column=1) - Hy) / abs(Hy))
    Ha = al.absorber_frf(p, w, axis=1) * -0.01j
    worst = max(worst, abs(harmonic_amplitude(run, w, column=5) - Ha) / abs(Ha))
    assert worst < 0.005, f"linear FRF vs simulation: worst relative error {worst:.2e}"


# -- (b) Den Hartog --------------------------------------------------------------------------
def test_den_hartog_tuning_flattens_the_peak():
    base = undamped_primary()
    m, k = base.rotor.mass_kg, al.primary_stiffness(base)
    assert k == base.rotor.stiffness_n_per_m and al.primary_damping(base) == 0.0
    ka, ca = den_hartog(MU, k, m)
    wp = math.sqrt(k / m)
    assert math.sqrt(ka / (MU * m)) / wp == pytest.approx(1 / (1 + MU), rel=1e-14)
    assert ca / (2 * MU * m * math.sqrt(ka / (MU * m))) == pytest.approx(
        math.sqrt(3 * MU / (8 * (1 + MU) ** 3)), rel=1e-14)
    p = base.replace(absorber=dict(kind="tmd", mass_kg=MU * m, stiffness_n_per_m=ka, damping_ns_per_m=ca))
    peak = den_hartog_peak(MU)
    # the fixed points P, Q: the same height √(1 + 2/μ) for every damping (closed form, to rounding)
    gpq = np.array(den_hartog_fixed_points(MU)) * wp
    for c in (0.0, 0.3 * ca, ca, 3 * ca, 1e4 * ca):
        h = np.abs(al.frf(p.replace(absorber=dict(damping_ns_per_m=c)), gpq)) * k
        assert h == pytest.approx([peak, peak], rel=1e-9)
    # off the tuning f = 1/(1 + μ) they part (the tuning is what makes them equal)
    off = np.abs(al.frf(p.replace(absorber=dict(stiffness_n_per_m=1.1 * ka)), gpq)) * k
    assert abs(off[0] - off[1]) > 0.1 * peak
    # the peak over frequency: never below P, Q; Den Hartog's damping is the average of the two that make
    # P or Q the maximum, so the curve's top lies a little above them (measured 0.67 % at μ = 0.05)
    grid = np.linspace(0.7, 1.3, 60001) * wp
    mag = np.abs(al.frf(p, grid)) * k
    assert peak <= mag.max() <= 1.01 * peak
    # the undamped primary alone would be unbounded at wp; one simulated point at the top of the curve
    w = grid[mag.argmax()]
    X = harmonic_amplitude(steady_run(p, w, force_n=1.0), w)
    assert abs(X) * k == pytest.approx(mag.max(), rel=0.005)
    assert abs(X) * k == pytest.approx(peak, rel=0.01)


# -- (c) NES ---------------------------------------------------------------------------------
def test_nes_targeted_energy_transfer():
    """Free decay from a disk displacement x0 (absorber beside it, spring relaxed): the share of the initial
    energy ½ k x0² that the NES's damper dissipates.  Below the threshold (k_a3 x0² ≪ m_a ω², here
    m_a ω² / k_a3 = (1.3e-4 m)²) the sink is a loose mass on a damper and its share is the linear model's
    (3.8 %; measured 3.9 % at 0.01 mm); above it the 1:1 resonance capture pumps the energy into the sink
    (measured 36 % at 0.1 mm, 9 times the share below; the share peaks near 0.07 mm at 46 % and falls again
    as the sink detunes at larger amplitude, 12 % at 0.3 mm)."""
    base = TwinParams().replace(rotor=dict(LINEAR_ROTOR, gravity_m_s2=0.0), controller=dict(mode="off"))
    p = base.replace(absorber=dict(kind="nes", mass_kg=0.15, damping_ns_per_m=2.0, stiffness_n_per_m=0.0,
                                   cubic_stiffness_n_per_m3=1e12))
    k = base.rotor.stiffness_n_per_m
    shares = {}
    for x0 in (1e-5, 1e-4):
        run = simulate_absorber(p, state0=[x0, 0.0, 0.0, 0.0], duration_s=1.0)
        e_sink, e_disk = dissipation(run, p)
        e0 = 0.5 * k * x0**2
        assert (e_sink + e_disk) / e0 == pytest.approx(1.0, abs=2e-3)  # the decay is complete, energy balances
        shares[x0] = e_sink / e0
    lin_sink, lin_disk = al.dissipation_shares(p, [1.0, 1.0, 0.0, 0.0])
    linear_share = lin_sink / (0.5 * k)
    assert lin_sink + lin_disk == pytest.approx(0.5 * k, rel=1e-9)
    assert shares[1e-5] == pytest.approx(linear_share, rel=0.05)
    assert shares[1e-4] > 5.0 * shares[1e-5]


def test_the_unbalance_response_at_the_disk_s_mode_falls_with_a_tuned_tmd():
    """``linear.unbalance_response`` carries the absorber: at the rotor's natural frequency the bare disk
    (ζ ≈ 0.05) whirls at 1/(2ζ) ≈ 10 static deflections (m e Ω²/k = e); a Den Hartog TMD of mass ratio
    0.05 bounds the response everywhere by √(1 + 2/μ_a) ≈ 6.4 of them (its flattened peak, at the two
    fixed points either side), so the ratio must be below 0.64 (measured 0.36); an absorber left out
    would give 1."""
    from rotor_sim.analysis.linear import frequencies, unbalance_response
    from rotor_sim.model.presets import preset

    bare, tmd = preset("off_chaos"), preset("off_chaos_tmd")
    w_p = frequencies(bare)["closed_loop_x_rad_s"]  # coils off: the shaft's mode at the sag
    a_bare, _ = unbalance_response(bare, w_p)
    a_tmd, _ = unbalance_response(tmd, w_p)
    mu = tmd.absorber.mass_kg / tmd.rotor.mass_kg
    assert a_tmd / a_bare < math.sqrt(1 + 2 / mu) / (a_bare / bare.rotor.eccentricity_m), (a_tmd, a_bare)
