"""The qualitative claims of the paper (MODEL.md §3), each on a documented preset
(src/rotor_sim/rotor_sim/model/presets.py, docs/PHENOMENA.md), judged by the reference labels of
:mod:`rotor_monitor.sweeps.reference_labels` under the continuous PD law (the paper's loop).

Revolution counts are modest here (300–600 recorded per point, against 1,000 in the docs run)
so that the file runs in about a minute on two shared cores; every label asserted was also
checked with the long runs of docs/PHENOMENA.md.  Each assertion can fail: a regime preset
that drifts out of its window, a controller that lets the rotor touch, a sweep without
hysteresis would all turn these red.

The presets share one rub rig, in groups on the default rig: δ = −0.1, μ = 0.1, λ1 = 0.15,
f = 0.16, μ_r = 0.1 (α = 0.05, λ3 = 0.01, β = 25).  Without control it rubs for
Ω̄ ≈ 0.94–2.1 on the way up and 0.94–1.19 on the way down.
"""

from __future__ import annotations

import numpy as np
import pytest
from rotor_monitor.sweeps.bifurcation import point_at, sweep
from rotor_monitor.sweeps.reference_labels import reference_labels
from rotor_monitor.sweeps.scaling import to_si
from rotor_sim.model.groups import groups
from rotor_sim.model.presets import preset

#: revolutions per point in the sweeps of this file (docs run: 200 / 1000 / 50)
FAST = dict(n_transient=200, n_record=300, n_dense=30, n_keep=100)


def peak_rho(res, branch: int = 0) -> np.ndarray:
    """Largest r/c0 of each point, checked at every RK4 step over the dense revolutions."""
    return np.array([lab.rho_max for lab in res.labels[branch]])


# -- claim 1: amplitudes grow monotonically with f and the asymmetry -----------------------------
F_VALUES = [0.04, 0.08, 0.12, 0.16, 0.2]
L1_VALUES = [0.0, 0.05, 0.1, 0.15, 0.2]


@pytest.mark.parametrize("name, at, param, values", [
    ("off_quasi", {"Omega": 0.85}, "f", F_VALUES), ("off_quasi", {"Omega": 1.5}, "f", F_VALUES),
    ("pd_tuned", {}, "f", F_VALUES), ("pd_tuned", {"Omega": 1.5}, "f", F_VALUES),
    ("off_quasi", {"Omega": 1.5}, "lambda1", L1_VALUES), ("off_quasi", {"Omega": 2.0}, "lambda1", L1_VALUES),
    ("pd_tuned", {}, "lambda1", L1_VALUES), ("pd_tuned", {"Omega": 1.5}, "lambda1", L1_VALUES)])
def test_amplitude_grows_with_eccentricity_and_asymmetry(name, at, param, values):
    """Without rub the peak radius rises strictly (>= 0.5 % per step) with f at every speed
    tried, and with λ1 at and above the critical speed: the rub rig coils-off below its rub
    range (Ω̄ = 0.85) and on its no-rub branch above it (Ω̄ = 1.5, 2.0, started from rest);
    the tuned PD at resonance (Ω̄ = 1.0) and above (1.5)."""
    res = sweep(param, values, preset(name), "up", fixed=at, **FAST)
    peak = peak_rho(res)
    assert np.all(peak < 1.0), f"{name}: {param} sweep should stay clear of the stator: {peak}"
    assert np.all(np.diff(peak) > 0.005 * peak[:-1]), f"{name} {at}: r/c0 not rising with {param}: {peak}"


def test_asymmetry_lowers_the_amplitude_below_the_critical_speed():
    """Where claim 1 does not hold in this model (docs/PHENOMENA.md §3, claim 1): below the critical
    speed (coils off, Ω̄ = 0.85) the peak radius *falls* with λ1.  MODEL.md puts the unbalance
    on the stiff principal axis (k + Δk along the phase-0 direction of both the e Ω² forcing and
    the 2Ω terms), so the asymmetry stiffens the unbalance direction: |F/(k + Δk − mΩ²)| falls
    with Δk below the critical speed and rises above it.  A change of that convention shows here."""
    res = sweep("lambda1", [0.0, 0.05, 0.1, 0.15], preset("off_quasi"), "up", fixed={"Omega": 0.85}, **FAST)
    peak = peak_rho(res)
    assert np.all(np.diff(peak) < -0.01 * peak[:-1]), peak


# -- claim 2: jump phenomenon and coexisting orbits, controller off --------------------------------
def test_sweep_up_and_down_differ_jump():
    """preset off_quasi, Ω̄ = 1.0 → 1.3 and back: the up-sweep stays on the rubbing torus
    (r/c0 > 1.1 at Ω̄ = 1.3), the down-sweep starts on the no-rub whirl (r/c0 ≈ 0.5) and jumps
    onto the rubbing branch only below Ω̄ ≈ 1.2."""
    res = sweep("Omega", [1.0, 1.1, 1.2, 1.3], preset("off_quasi"), "both", **FAST)
    up, down = peak_rho(res, res.branch("up")), peak_rho(res, res.branch("down"))
    assert up[-1] > 1.1 and down[-1] < 0.7, (up, down)
    assert res.labels[res.branch("up")][-1].kind == "quasi-periodic"
    assert res.labels[res.branch("down")][-1].name == "periodic-1"
    assert up[0] > 1.0 and down[0] > 1.0, "both branches rub at the bottom of the range"


def test_two_initial_conditions_two_orbits():
    """preset off_quasi at Ω̄ = 1.3: from rest the rotor settles on a period-1 whirl clear of
    the stator; knocked to r = 1.2 c0 it settles on a rubbing quasi-periodic torus."""
    p = point_at(preset("off_quasi"), "Omega", 1.3)
    s0 = np.stack([np.zeros(4), to_si([1.2, 0.0, 0.0, 0.0], p)])
    labels, _, _ = reference_labels([p, p], s0, n_transient=500, n_record=300, n_dense=30)
    rest, knock = labels
    assert rest.name == "periodic-1" and not rest.rub, rest
    assert knock.kind == "quasi-periodic" and knock.rub, knock
    assert knock.rho_max - rest.rho_max > 0.5


# -- claim 3: periodic while there is no rub ---------------------------------------------------------
@pytest.fixture(scope="module")
def off_sweep():
    """preset off_quasi (coils off), Ω̄ = 0.6 … 2.1 in steps of 0.1, up and down."""
    return sweep("Omega", np.round(np.arange(0.6, 2.101, 0.1), 3), preset("off_quasi"), "both", **FAST)


def test_no_rub_points_are_periodic(off_sweep):
    """Every point of the uncontrolled sweep that never touches the stator (r/c0 <= 1 at every
    RK4 step of the dense check) has a strict Poincaré period; the rubbing ones need not."""
    labels = [lab for row in off_sweep.labels for lab in row]
    free = [lab for lab in labels if not lab.rub and lab.kind != "unbounded"]
    assert len(free) >= 12 and len(free) < len(labels), "the sweep must hold both rub and no-rub points"
    bad = [(v, lab.name) for row in off_sweep.labels for v, lab in zip(off_sweep.values, row)
           if lab in free and lab.kind != "periodic"]
    assert not bad, f"no-rub points that are not periodic: {bad}"


# -- claim 4: with rub, period-n (n >= 3), quasi-periodic and chaotic, off and weak PD --------------
REGIMES = {"off_period3": "periodic-3", "off_quasi": "quasi-periodic", "off_chaos": "chaotic",
           "pd_weak_period3": "periodic-3", "pd_weak_quasi": "quasi-periodic", "pd_weak_chaos": "chaotic"}


@pytest.fixture(scope="module")
def regime_labels():
    names = list(REGIMES)
    labels, _, _ = reference_labels([preset(n) for n in names], n_transient=500, n_record=1000, n_dense=50)
    return dict(zip(names, labels))


@pytest.mark.parametrize("name", list(REGIMES))
def test_regime_presets(regime_labels, name):
    """From rest at the bearing centre each regime preset reaches its regime, rubbing."""
    lab = regime_labels[name]
    assert lab.name == REGIMES[name], lab
    assert lab.rub and lab.contact_fraction > 0.02, lab
    if lab.kind == "chaotic":
        assert lab.lyapunov > 0.03, lab  # 3x the chaos threshold: clearly positive
    if lab.kind == "quasi-periodic":
        assert abs(lab.lyapunov) < 2e-3, lab
    if lab.kind == "periodic":
        assert lab.lyapunov < -2e-3 and lab.period_error < 1e-10, lab


def test_regimes_are_spin_speed_dependent():
    """Claim 4 says 'depending on the spin speed': the presets of each controller mode differ
    only in Ω̄."""
    for mode_presets in (("off_period3", "off_quasi", "off_chaos"),
                         ("pd_weak_period3", "pd_weak_quasi", "pd_weak_chaos")):
        ps = [preset(n) for n in mode_presets]
        for q in ps[1:]:
            assert q.replace(rotor={"spin_speed_rad_s": ps[0].rotor.spin_speed_rad_s}) == ps[0]


# -- claim 5: a tuned PD never touches; lower d or higher asymmetry brings rub back -----------------
@pytest.fixture(scope="module")
def rub_sigmas(off_sweep):
    """The σ values of the uncontrolled sweep at which either branch rubs."""
    rubs = np.array([[lab.rub for lab in row] for row in off_sweep.labels]).any(axis=0)
    base = preset("off_quasi")
    sig = np.array([groups(point_at(base, "Omega", om)).sigma for om in off_sweep.values[rubs]])
    assert sig.size >= 5 and sig.max() - sig.min() > 0.8, f"rub range too small: σ = {sig}"
    return sig


def test_tuned_pd_keeps_clear_over_the_rub_range(rub_sigmas):
    """preset pd_tuned (p = 0.5, d = 1.0 on the rub rig), σ = −0.4 … 1.2 (its own resonance,
    at σ = −0.13 undamped, peaks near σ = 0) plus the lowest and highest rubbing σ of the uncontrolled rotor, both
    directions: r/c0 stays below 0.4 everywhere (no rub) and every point is periodic-1 (the
    controlled rotor responds like a linear system)."""
    sig = np.union1d(np.round(np.linspace(-0.4, 1.2, 17), 6), [rub_sigmas.min(), rub_sigmas.max()])
    res = sweep("sigma", sig, preset("pd_tuned"), "both", **FAST)
    peaks = np.concatenate([peak_rho(res, b) for b in range(2)])
    assert peaks.max() < 0.4, peaks
    assert set(res.names().ravel()) == {"periodic-1"}


@pytest.mark.parametrize("change", [{"d": 0.08}, {"p": 1.0, "d": 0.08}, {"lambda1": 0.6}])
def test_lower_d_or_higher_asymmetry_brings_rub_back(change):
    """The same rig and σ = −0.4 … 1.2 with k_d lowered 12x (d = 0.08), with the weak PD of the
    regime presets (p = 1, d = 0.08), or with the asymmetry raised from 0.15 to λ1 = 0.6: the
    rotor touches the stator again."""
    sig = np.round(np.linspace(-0.4, 1.2, 17), 6)
    res = sweep("sigma", sig, preset("pd_tuned"), "up", fixed=change, **FAST)
    peaks = peak_rho(res)
    assert peaks.max() > 1.0 and any(lab.rub for lab in res.labels[0]), (change, peaks)


@pytest.mark.parametrize("gains, sticks", [({}, False), ({"p": 0.0, "d": 0.68}, True)])
def test_enough_p_releases_a_knocked_rotor(gains, sticks):
    """'Enough p': knocked to r = 1.2 c0 at Ω̄ = 1.0, the tuned PD (p = 0.5) returns to its
    no-rub whirl, while p = 0 (the twin's default gains, d = 0.68) stays on the stator at any
    damping: the Maclaurin bearing's net static stiffness (1 − Γ(1−p)) u − (Γ(1−p)(2−p) − α) u³
    vanishes at ρ = 0.73 for p = 0 (at 1.52, beyond the gap, for p = 0.5), so the magnet holds
    the rotor against the stator."""
    p = point_at(preset("pd_tuned"), "Omega", 1.0, gains)
    (lab,), _, _ = reference_labels([p], [to_si([1.2, 0.0, 0.0, 0.0], p)], n_transient=300, n_record=300,
                                    n_dense=30)
    assert lab.rub == sticks, lab
    assert (lab.contact_fraction > 0.5) if sticks else (lab.rho_max < 0.4), lab
