"""Passive absorbers (MODEL.md §5.3) in the batch sweeps, the map and the offline 8-state loop.

(a) without an absorber nothing changes: the router gives the 4-state labels bit for bit, and a sweep is the
    4-state pipeline (transient, Benettin record, dense check, continuation) bit for bit;
(b) with a TMD a point is labelled on its eight states: on a linear rotor at the resonance speed the peak
    r/c0 is the 4-DOF closed form (|H(Ω)| m e Ω²) with and without the TMD, and λ is the slowest decay rate of
    the 8-state linear system, not the disk's own;
(c) the 8-state loop (the twin's one 8-state kernel) splits its steps at the stator crossings: with the
    absorber off it is the 4-state kernel bit for bit through a rub, with a tiny absorber it differs by
    O(m_a/m), and on a conservative rubbing rotor it keeps the energy to RK4's order where plain steps lose
    it at every crossing;
(d) the SI axes (``amb.air_gap_m``, ``absorber.*``) of a sweep and a map, the presets, and the dense paths
    (orbit, waterfall, the window classes, the continuous run-up) on the eight states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_controller.offline.absorber_loop import batch_poincare_absorber, simulate_absorber
from rotor_controller.offline.closed_loop import AbsorberTrajectory, batch_poincare, poincare_phases, rk4_pd
from rotor_monitor.cli.main import main
from rotor_monitor.sweeps import absorber_labels as abl
from rotor_monitor.sweeps import reference_labels as rl
from rotor_monitor.sweeps.bifurcation import group_name, point_at, sweep
from rotor_monitor.sweeps.dense_orbit import dense_orbit
from rotor_monitor.sweeps.orbit_data import settle
from rotor_monitor.sweeps.regime_map import axis_values, compute_batch, make_spec
from rotor_monitor.sweeps.scaling import state_scale
from rotor_monitor.sweeps.waterfall_sources import sweep_waterfall
from rotor_monitor.sweeps.window_classes import window_class
from rotor_sim.analysis import absorber_linear as al
from rotor_sim.model.groups import natural_frequency
from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.model.presets import NES_ON_RUB_RIG, TMD_ON_RUB_RIG, preset
from rotor_sim.physics.absorber_force import absorber_vector, den_hartog
from rotor_sim.physics.absorber_integrator import loaded_plant, make_rk4_absorber
from rotor_sim.physics.plant import pack_plant

CHEAP = dict(n_transient=30, n_record=60, n_dense=5)


def same(a, b) -> bool:
    """Arrays, labels and nested lists equal bit for bit (NaN equal to NaN)."""
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


# -- (a) no absorber: the 4-state path, bit for bit -----------------------------------------------------
def test_without_an_absorber_the_labels_and_the_sweep_are_the_four_state_pipeline_bit_for_bit():
    pts = [preset("off_chaos"), preset("pd_tuned")]
    new = abl.reference_labels(pts, **CHEAP)
    old = rl.reference_labels(pts, **CHEAP)
    assert same([lab.to_dict() for lab in new[0]], [lab.to_dict() for lab in old[0]])
    assert same(new[1], old[1]) and same(new[2], old[2]) and new[1].shape[-1] == 4
    # a clearance sweep (up) against the 4-state pipeline written out: transient, record, dense check, continued
    values = np.array([3e-4, 4.5e-4, 6e-4])
    res = sweep("amb.air_gap_m", values, preset("off_chaos"), "up", n_transient=20, n_record=40, n_dense=5,
                n_transient_first=30, max_record=80)
    z = np.zeros(4)
    for k, v in enumerate(values):
        q = point_at(preset("off_chaos"), "amb.air_gap_m", v)
        s = (z * state_scale(q))[None]
        _, s = batch_poincare([q], 30 if k == 0 else 20, 400, s, poincare_phases([q]))
        labs, sec, fin = rl.label_points([q], s, 40, 400, 80)
        labs = rl.dense_check([q], labs, fin, 5, 400)
        assert same(labs[0].to_dict(), res.labels[0][k].to_dict()), k
        assert same(sec[0, -40:] / state_scale(q), res.section[0, k])
        z = fin[0] / state_scale(q)
        assert same(z, res.final[0, k])
    assert res.final.shape[-1] == 4


def test_a_batch_mixing_absorber_and_plain_points_is_refused_and_the_four_state_labeller_refuses_an_absorber():
    plain, tmd = preset("off_chaos"), preset("off_chaos_tmd")
    assert abl.state_width([plain]) == 4 and abl.state_width([tmd, tmd]) == 8
    with pytest.raises(ValueError, match="mixes points with and without an absorber"):
        abl.state_width([plain, tmd])
    with pytest.raises(ValueError, match="absorber_labels"):
        rl.label_points([tmd], np.zeros((1, 4)), n_record=20)


# -- (b) with a TMD: labels of the eight states ----------------------------------------------------------
def linear_rotor_at_resonance(tmd: bool) -> TwinParams:
    """Coils off, no cubic stiffness nor asymmetry (the 4-DOF model is then exact), e = 20 µm, spinning at the
    rotor's mode ω_p (the shaft at the sag of m + m_a); with ``tmd`` Den Hartog's TMD of mass ratio 0.05."""
    base = TwinParams().replace(rotor=dict(cubic_stiffness_n_per_m3=0.0, stiffness_asymmetry_n_per_m=0.0,
                                           cubic_stiffness_asymmetry_n_per_m3=0.0, eccentricity_m=2e-5),
                                controller=dict(mode="off"))
    m = base.rotor.mass_kg
    k = al.primary_stiffness(base.replace(absorber=dict(kind="tmd")))
    ka, ca = den_hartog(0.05, k, m)
    p = base.replace(absorber=dict(kind="tmd", mass_kg=0.05 * m, stiffness_n_per_m=ka, damping_ns_per_m=ca))
    return (p if tmd else base).replace(rotor=dict(spin_speed_rad_s=math.sqrt(k / m)))


def test_a_tmd_point_is_labelled_on_its_eight_states():
    """Measured: r/c0 0.8037 without and 0.1736 with the TMD (the closed form to 3e-9, RK4's error), a factor
    4.6; λ = −0.0653/τ against the 8-state system's slowest decay −0.0656/τ (1.0 % over 200 revolutions, 0.5 %
    over 400: the finite-record bias of Benettin's estimate, ∝ 1/T), where the disk alone decays at −0.0249/τ."""
    peaks, lams = {}, {}
    for tmd in (False, True):
        p = linear_rotor_at_resonance(tmd)
        w, m = p.rotor.spin_speed_rad_s, p.rotor.mass_kg
        closed = abs(al.frf(p, w)) * m * p.rotor.eccentricity_m * w * w / p.amb.air_gap_m
        (lab,), sec, fin = abl.reference_labels([p], n_transient=300, n_record=200, n_dense=5)
        assert sec.shape == (1, 200, 8 if tmd else 4) and fin.shape == (1, 8 if tmd else 4)
        assert lab.name == "periodic-1" and not lab.rub
        # the dense check samples the circular whirl at every step: its peak is the closed form (RK4: ~1e-9)
        assert lab.rho_max == pytest.approx(closed, rel=1e-6)
        slowest = max(al.eigenvalues(p, axis).real.max() for axis in (0, 1)) / natural_frequency(p)
        assert lab.lyapunov == pytest.approx(slowest, rel=0.02)
        peaks[tmd], lams[tmd] = lab.rho_max, lab.lyapunov
    assert peaks[True] < 0.25 * peaks[False]  # measured 0.216
    assert lams[True] < 2.0 * lams[False]  # the TMD's modes decay faster than the disk alone (−0.0653 vs −0.0249)


# -- (c) the 8-state loop through rub ---------------------------------------------------------------------
def rubbing_start(p: TwinParams) -> np.ndarray:
    c0 = p.amb.air_gap_m
    return np.array([0.9 * c0, 0.0, 0.0, 0.3 * c0 * natural_frequency(p)])


def test_the_eight_state_loop_is_the_four_state_kernel_through_a_rub_with_the_absorber_off_or_tiny():
    p = preset("off_chaos")
    c0, h, n = p.amb.air_gap_m, p.numerics.step_s, 4000
    s4 = rubbing_start(p)
    run = simulate_absorber(p, state0=s4, duration_s=n * h, record_every=1)
    rho = np.hypot(run.state[:, 0], run.state[:, 1]) / c0
    assert np.sum(np.diff(rho > 1.0) != 0) >= 20  # measured 28 crossings in 0.2 s
    ref = s4.copy()
    rk4_pd(ref, law_vector(p), 0.0, p.rotor.spin_speed_rad_s, 0.0, h, n, pack_plant(p))
    end = simulate_absorber(p, state0=s4, duration_s=n * h, record_every=n).state[-1]  # one call, as rk4_pd's
    assert np.array_equal(end[:4], ref)  # kind none: every crossing split alike, bit for bit
    # a TMD of mass ratio μ_a: the disk differs by O(μ_a) (its force m_a ẍ_a on the disk, and its weight);
    # measured 21 μ_a c0 at μ_a = 1e-6 and 1e-9, i.e. linear in μ_a through the same 28 crossings
    diff = {}
    for mu in (1e-6, 1e-9):
        ma = mu * p.rotor.mass_kg
        q = p.replace(absorber=dict(kind="tmd", mass_kg=ma, stiffness_n_per_m=ma * 420.0**2,
                                    damping_ns_per_m=2 * 0.05 * ma * 420.0))
        end = simulate_absorber(q, state0=s4, duration_s=n * h, record_every=n).state[-1]
        diff[mu] = np.abs(end[:2] - ref[:2]).max() / c0
        assert diff[mu] < 100 * mu
    assert diff[1e-6] / diff[1e-9] == pytest.approx(1e3, rel=0.01)


def test_split_steps_keep_the_energy_of_a_conservative_rubbing_rotor():
    """No damping, friction, gravity, asymmetry nor unbalance, coils off, an undamped TMD: the energy
    (kinetic, shaft, rub spring, absorber spring) is conserved.  Measured over 0.1 s and 37 crossings: split
    steps lose 1.8e-6 of it at h = 50 µs and 5.7e-8 at h/2 (RK4's smooth error, a factor 31 for a halved
    step), plain steps 1.1e-3 (600 times more: the kink of the rub force inside a step)."""
    p = TwinParams().replace(rotor=dict(damping_ns_per_m=0.0, gravity_m_s2=0.0, stiffness_asymmetry_n_per_m=0.0,
                                        cubic_stiffness_asymmetry_n_per_m3=0.0, eccentricity_m=0.0),
                             contact=dict(friction=0.0), controller=dict(mode="off"),
                             absorber=dict(kind="tmd", damping_ns_per_m=0.0))
    r, a, c0, kr = p.rotor, p.absorber, p.amb.air_gap_m, p.contact.stiffness_n_per_m

    def energy(S):
        x, y, vx, vy, xa, ya, vxa, vya = np.atleast_2d(S).T
        r2 = x * x + y * y
        pen = np.maximum(np.sqrt(r2) - c0, 0.0)
        return (0.5 * r.mass_kg * (vx * vx + vy * vy) + 0.5 * a.mass_kg * (vxa * vxa + vya * vya)
                + 0.5 * r.stiffness_n_per_m * r2 + 0.25 * r.cubic_stiffness_n_per_m3 * r2 * r2 + 0.5 * kr * pen * pen
                + 0.5 * a.stiffness_n_per_m * ((xa - x) ** 2 + (ya - y) ** 2))

    w = math.sqrt(r.stiffness_n_per_m / r.mass_kg)
    s0 = np.array([1.2 * c0, 0.0, 0.0, 0.6 * c0 * w] * 2)
    e0 = energy(s0)[0]
    drift = {}
    for h in (p.numerics.step_s, 0.5 * p.numerics.step_s):
        run = simulate_absorber(p, state0=s0, duration_s=0.1, step_s=h, record_every=1)
        assert np.sum(np.diff(np.hypot(run.state[:, 0], run.state[:, 1]) > c0) != 0) >= 30
        drift[h] = np.max(np.abs(energy(run.state) - e0)) / e0
    h = p.numerics.step_s
    plain_rk4 = make_rk4_absorber(pd_currents, contact_events=False)  # the same steps, not split
    s, sa = s0[:4].copy(), s0[4:].copy()
    plain_rk4(s, sa, law_vector(p), 0.0, r.spin_speed_rad_s, 0.0, h, int(round(0.1 / h)), loaded_plant(p),
              absorber_vector(p))
    plain = abs(energy(np.concatenate([s, sa]))[0] - e0) / e0
    assert drift[h] < 1e-5
    assert drift[h] / drift[0.5 * h] > 16.0  # at least RK4's 4th order through the crossings
    assert plain > 100.0 * drift[h]


# -- (d) axes, presets, refusals --------------------------------------------------------------------------
def test_the_clearance_and_the_absorber_are_sweep_and_map_axes():
    base = preset("off_chaos_tmd")
    for name in ("amb.air_gap_m", "absorber.stiffness_n_per_m", "absorber.cubic_stiffness_n_per_m3",
                 "absorber.mass_kg", "absorber.damping_ns_per_m"):
        assert group_name(name) == name
    q = point_at(base, "absorber.stiffness_n_per_m", 3e4, {"amb.air_gap_m": 3e-4})
    assert q.absorber.stiffness_n_per_m == 3e4 and q.amb.air_gap_m == 3e-4 and q.rotor == base.rotor
    res = sweep("absorber.stiffness_n_per_m", [2.2e4, 3.2e4], base, "both", n_transient=10, n_record=20,
                n_dense=2, n_transient_first=10, max_record=20)
    assert res.final.shape == (2, 2, 8) and res.section.shape[-1] == 4
    assert np.isfinite(res.final).all() and all(lab.kind != "unbounded" for row in res.labels for lab in row)
    spec = make_spec(base, axis_values("--x", "amb.air_gap_m", 2e-4, 6e-4, 2),
                     axis_values("--y", "absorber.stiffness_n_per_m", 2e4, 3e4, 1), n_transient=10, n_record=20,
                     n_dense=2)
    recs = compute_batch(spec, [0, 1])["points"]
    assert recs[0]["rho_max"] > 1.0 > recs[1]["rho_max"]  # the smaller clearance rubs, the larger not
    with pytest.raises(ParameterError, match="absorber.stiffness_n_per_m: must be > 0"):
        make_spec(base, axis_values("--x", "amb.air_gap_m", 2e-4, 6e-4, 2),
                  axis_values("--y", "absorber.stiffness_n_per_m", 0.0, 3e4, 2))


def test_the_absorber_presets_are_their_stated_tunings_and_are_listed(capsys):
    p = preset("off_chaos_tmd")
    m, k = p.rotor.mass_kg, al.primary_stiffness(p)
    ka, ca = den_hartog(p.absorber.mass_kg / m, k, m)
    assert TMD_ON_RUB_RIG["stiffness_n_per_m"] == pytest.approx(ka, rel=1e-3)  # Den Hartog to 3 digits
    assert TMD_ON_RUB_RIG["damping_ns_per_m"] == pytest.approx(ca, rel=1e-3)
    q = preset("off_chaos_nes")
    a = 0.5 * q.amb.air_gap_m  # (3/4) k_a3 a² = m_a ω_p²: resonant with the rotor's mode at c0/2
    assert 0.75 * NES_ON_RUB_RIG["cubic_stiffness_n_per_m3"] * a * a == pytest.approx(
        q.absorber.mass_kg * al.primary_stiffness(q) / m, rel=0.01)
    for name in ("off_chaos_tmd", "off_chaos_nes"):  # off_chaos with an absorber, nothing else changed
        r, o = preset(name), preset("off_chaos")
        assert (r.rotor, r.amb, r.contact, r.controller) == (o.rotor, o.amb, o.contact, o.controller)
    assert main(["params", "--help"]) == 0
    out = capsys.readouterr().out
    assert "off_chaos_tmd" in out and "off_chaos_nes" in out


def test_the_absorber_presets_show_what_they_say():
    """off_chaos_tmd: a periodic-1 orbit off the stator (r/c0 0.75); off_chaos_nes: a rubbing torus."""
    labs, _, _ = abl.reference_labels([preset("off_chaos_tmd"), preset("off_chaos_nes")], n_dense=50)
    tmd, nes = labs
    assert tmd.name == "periodic-1" and not tmd.rub and tmd.rho_max == pytest.approx(0.748, abs=0.002)
    assert nes.name == "quasi-periodic" and nes.rub and nes.contact_fraction > 0.3


def test_the_dense_paths_carry_the_absorber(tmp_path, capsys):
    """orbit, waterfall and the window classes step the eight states: the dense record of the tuned point is
    its reference label's orbit (periodic-1, no rub, peak r/c0 0.748), not the chaotic rub of the disk alone."""
    p = preset("off_chaos_tmd")
    s0 = settle(p, None, 500)
    assert s0.shape == (8,)
    _, st = dense_orbit(p, s0, 20)
    assert st.shape == (2000, 8)
    # its section samples are the batch kernel's Poincaré points (one 8-state kernel; the phase of a step is
    # summed in another order, so to rounding, far below the orbit's 0.75 c0)
    sec, _ = batch_poincare_absorber([p], 20, 400, s0[None], p.numerics.poincare_phase_rad)
    np.testing.assert_allclose(st[99::100] / np.tile(state_scale(p), 2), sec[0] / np.tile(state_scale(p), 2),
                               rtol=0, atol=1e-9)
    rho = np.hypot(st[:, 0], st[:, 1]) / p.amb.air_gap_m
    assert rho.max() == pytest.approx(0.748, abs=0.003) and rho.max() < 1.0
    assert abl.reference_label(p, s0, n_transient=0, n_record=200, n_dense=20).name == "periodic-1"
    assert window_class(p, s0) == "periodic-1"
    assert window_class(preset("off_chaos"), settle(preset("off_chaos"), None, 500)) == "chaotic"
    wf = sweep_waterfall("amb.air_gap_m", [5e-4], p, n_transient=200, n_record=60, n_rev=16)
    assert wf.classes == ["periodic-1"]
    assert wf.freq[np.nanargmax(wf.amplitude_m[0])] == pytest.approx(1.0)  # the 1X whirl of a periodic-1 orbit
    assert main(["orbit", "--preset", "off_chaos_tmd", "--transient", "100", "--revs", "20", "--record", "50",
                 "--out", str(tmp_path / "o.png")]) == 0
    assert (tmp_path / "o.png").stat().st_size > 0 and "reference label" in capsys.readouterr().out


def test_the_continuous_run_up_carries_the_absorber():
    """simulate --law continuous --run-up steps the eight states on the simulator's ramped shaft."""
    from rotor_monitor.cli import simulate

    p = preset("off_chaos_tmd")
    n = 400
    tr = simulate.trajectory(p, n, "continuous", 0.1)
    ref = simulate.trajectory(p, n, "sampled", 0.1)
    assert isinstance(tr, AbsorberTrajectory) and tr.absorber.shape == (n + 1, 4)
    assert np.array_equal(tr.omega, ref.omega) and np.array_equal(tr.absorber[0], tr.state[0])
    rel = np.hypot(*(tr.absorber[:, :2] - tr.state[:, :2]).T)
    assert np.all(np.isfinite(rel)) and rel.max() > 0.0  # the absorber swings on the disk
