"""The motion classifier against ground truth (issue 4): synthetic orbits of known class,
sampled like the twin, and the twin's own output on presets ``pd`` and ``off``.

The synthetic set (tests/support/synthetic_orbits.py), 142 series of 256 revolutions each at 1 kHz,
at a seeded random spin speed between 250 and 700 rad/s (9 to 25 samples per revolution):

* periodic-n, n = 1..12, shaft phase known: 4 variants each (noise-free / 1 % noise, with /
  without velocities): 48;
* quasi-periodic, shaft phase known: 2-frequency at 8 irrational and 8 seeded random ratios,
  3-frequency at 4 pairs, each noise-free and with 1 % noise: 40;
* chaotic, shaft phase known: Ikeda- and Hénon-map driven whirl and Ueda's forced Duffing
  oscillator, 4 each, noise-free and 1 %: 24;
* no known forcing period (no phase, no omega; period n counted in periods of the dominant
  line): periodic n in {1, 2, 3, 4, 5, 7, 10, 12} (16), quasi-periodic at 3 ratios (6),
  Lorenz and the Duffing oscillator (8), noise-free and 1 %: 30.

A case is correct when the whole-series class matches and, for periodic orbits, so does n.
Required: at least 98 % correct over the whole set.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import defaultdict
from functools import lru_cache

import numpy as np
import pytest
from rotor_monitor.motion.classifier import CLASSES, classify, classify_series
from rotor_monitor.motion.poincare import find_period, stroboscopic
from rotor_monitor.motion.series import SeriesError, make_series
from rotor_monitor.motion.spectrum import analyse
from rotor_monitor.motion.zero_one import zero_one_test
from support import synthetic_orbits as so


@lru_cache(maxsize=1)
def synthetic_cases():
    """(group, name, data, truth) for the whole set, from one seed."""
    rng = np.random.default_rng(20240604)
    out = []

    def add(group, name, gen):
        data, truth = gen
        out.append((group, name, data, truth))

    def omega():
        return float(rng.uniform(250, 700))

    for n in range(1, 13):
        for noise, vel in [(0.0, True), (0.0, False), (0.01, True), (0.01, False)]:
            om = omega()
            add("periodic", f"periodic-{n} noise={noise} vel={vel} omega={om:.0f}",
                so.periodic(n, rng, noise, vel, omega=om))
    ratios = list(so.IRRATIONAL) + list(rng.uniform(0.05, 0.95, 8))
    for i, r in enumerate(ratios):
        for noise in (0.0, 0.01):
            om = omega()
            add("quasi-periodic 2", f"qp2 r={r:.5f} noise={noise} omega={om:.0f}",
                so.quasi_periodic([r], rng, noise, bool(i % 2), omega=om))
    for a, b in [(0, 1), (2, 4), (3, 5), (6, 7)]:
        for noise in (0.0, 0.01):
            r = [so.IRRATIONAL[a], so.IRRATIONAL[b]]
            om = omega()
            add("quasi-periodic 3", f"qp3 r={r[0]:.4f},{r[1]:.4f} noise={noise} omega={om:.0f}",
                so.quasi_periodic(r, rng, noise, bool(a % 2), omega=om))
    for gen in (so.ikeda, so.henon, so.duffing):
        for rep in range(4):
            for noise in (0.0, 0.01):
                om = omega()
                add("chaotic", f"{gen.__name__}#{rep} noise={noise} vel={bool(rep % 2)} omega={om:.0f}",
                    gen(rng, noise, bool(rep % 2), omega=om))
    for n in (1, 2, 3, 4, 5, 7, 10, 12):
        for noise in (0.0, 0.01):
            om = omega()
            add("unforced periodic", f"unforced periodic-{n} noise={noise} omega={om:.0f}",
                so.periodic(n, rng, noise, bool(n % 2), forced=False, omega=om))
    for r in so.IRRATIONAL[:3]:
        for noise in (0.0, 0.01):
            om = omega()
            add("unforced quasi-periodic", f"unforced qp2 r={r:.4f} noise={noise} omega={om:.0f}",
                so.quasi_periodic([r], rng, noise, forced=False, omega=om))
    for rep in range(2):
        for noise in (0.0, 0.01):
            om = omega()
            add("unforced chaotic", f"lorenz#{rep} noise={noise}", so.lorenz(rng, noise, bool(rep), omega=om))
            add("unforced chaotic", f"unforced duffing#{rep} noise={noise} omega={om:.0f}",
                so.duffing(rng, noise, bool(rep), forced=False, omega=om))
    return out


@lru_cache(maxsize=1)
def synthetic_results():
    return [(g, name, truth, classify(**data)) for g, name, data, truth in synthetic_cases()]


def test_synthetic_ground_truth_at_least_98_percent():
    results = synthetic_results()
    by_group = defaultdict(lambda: [0, 0])
    wrong = []
    for group, name, truth, v in results:
        ok = (v.cls, v.period) == truth
        by_group[group][0] += ok
        by_group[group][1] += 1
        if not ok:
            wrong.append(f"{name}: expected {truth}, got ({v.cls}, {v.period}): {v.reason}")
    n_ok = sum(a for a, _ in by_group.values())
    n = len(results)
    table = ", ".join(f"{g} {a}/{b}" for g, (a, b) in by_group.items())
    print(f"\nsynthetic ground truth: {n_ok}/{n} correct ({100 * n_ok / n:.1f} %): {table}")
    assert n == 142
    assert n_ok >= math.ceil(0.98 * n), f"{n_ok}/{n} correct ({table}); wrong:\n" + "\n".join(wrong)


def test_every_verdict_is_one_class_with_valid_confidence_and_json():
    for _, name, _, v in synthetic_results()[::7]:
        assert v.cls in CLASSES, name
        assert (v.period is not None) == (v.cls == "periodic"), name
        assert 0.0 <= v.confidence <= 1.0, name
        doc = v.to_dict()
        json.dumps(doc, allow_nan=False)
        for w in doc["windows"]:
            assert w["class"] in CLASSES and 0.0 <= w["confidence"] <= 1.0
            ev = w["evidence"]
            for key in ("section_points", "cluster_count", "broadband", "zero_one_K", "rub_fraction", "spectrum"):
                assert key in ev, key


def test_window_evidence_of_a_period_5_orbit():
    """Cluster count n, spectrum lines on the Ω/5 grid, tiny broadband, forward 1X line."""
    data, _ = so.periodic(5, np.random.default_rng(5))
    v = classify(**data)
    assert (v.cls, v.period) == ("periodic", 5)
    for w in v.windows:
        ev = w.evidence
        assert ev.cluster_count == 5
        assert ev.broadband < 1e-5
        sp = ev.spectrum
        assert sp.reference == "synchronous"
        strongest = sp.peaks[0]
        assert strongest.label == "1X" and strongest.direction == "forward"
        for p in sp.peaks:
            if p.power_fraction > 1e-4:
                assert abs(p.ratio * 5 - round(p.ratio * 5)) < 0.02, p


# -- the twin's own output ----------------------------------------------------------------
def _twin(preset_name: str, law: str, n_periods: int = 4000):
    from rotor_controller.offline.closed_loop import simulate_continuous, simulate_sampled
    from rotor_sim.model.presets import preset
    sim = simulate_sampled if law == "sampled" else simulate_continuous
    tr = sim(preset(preset_name), n_periods=n_periods)
    return classify(tr.t, tr.x, tr.y, vx=tr.state[:, 2], vy=tr.state[:, 3], phase=tr.phase,
                    air_gap_m=tr.air_gap_m), tr


@pytest.mark.parametrize("law", ["sampled", "continuous"])
def test_twin_pd_is_period_1_without_rub(law):
    """Preset pd: the controlled rotor settles on the unbalance orbit (MODEL.md §3 claims 3, 5)."""
    v, tr = _twin("pd", law)
    assert (v.cls, v.period) == ("periodic", 1), v.reason
    assert v.rub_fraction == 0.0
    assert all(w.cls == "periodic" and w.period == 1 for w in v.windows[1:])
    assert v.windows[-1].evidence.cluster_count == 1
    # positions only (a CSV without velocities) give the same verdict
    v2 = classify(tr.t, tr.x, tr.y, phase=tr.phase, air_gap_m=tr.air_gap_m)
    assert (v2.cls, v2.period) == ("periodic", 1)


@pytest.mark.parametrize("law", ["sampled", "continuous"])
def test_twin_off_rubs_and_is_not_periodic(law):
    """Preset off (coils de-energised, Ω̄ = 1.2): intermittent rub, about a quarter of the
    samples beyond the air gap, on a quasi-periodic torus (docs/NUMERICS.md §3 found a
    quasi-periodic section and a largest Lyapunov exponent ≈ 0 at this point)."""
    v, _ = _twin("off", law)
    assert 0.1 < v.rub_fraction < 0.5
    assert v.cls == "quasi-periodic", v.reason
    for w in v.windows:
        assert w.cls != "periodic"
        assert w.evidence.rub_fraction > 0.1
        assert w.evidence.cluster_count > 20


def test_twin_without_shaft_phase_still_periodic():
    """The same pd run judged without the phase (no known forcing period): the dominant line
    is the 1X whirl, so the orbit is period-1 relative to it."""
    _, tr = _twin("pd", "sampled")
    v = classify(tr.t, tr.x, tr.y)
    assert (v.cls, v.period) == ("periodic", 1), v.reason
    assert not v.forced


# -- transient, unbounded, edge cases ----------------------------------------------------------
OM = 410.0
T_REV = 2 * np.pi / OM
T = np.arange(int(400 * T_REV * 1000)) / 1000.0


def _whirl(z, **kw):
    return classify(T[:len(z)], 1e-4 * z.real, 1e-4 * z.imag, phase=OM * T[:len(z)], **kw)


def test_run_up_is_skipped_as_transient():
    rot = np.exp(1j * OM * T)
    v = _whirl((1 - np.exp(-T / (20 * T_REV))) * rot + 0.3 * np.conj(rot))
    assert (v.cls, v.period) == ("periodic", 1)
    assert v.windows[0].cls == "transient"
    assert v.skipped_transient >= 1


def test_slow_decay_is_transient():
    v = _whirl(np.exp(-T / (300 * T_REV)) * np.exp(1j * OM * T))
    assert v.cls == "transient" and v.period is None


@pytest.mark.parametrize("growth", ["exponential", "linear"])
def test_growth_is_unbounded(growth):
    env = np.exp(T / (60 * T_REV)) if growth == "exponential" else T / (10 * T_REV)
    v = _whirl(env * np.exp(1j * OM * T))
    assert v.cls == "unbounded" and v.period is None


def test_beyond_twice_the_air_gap_is_unbounded_and_rub_is_measured():
    rot = np.exp(1j * OM * T)
    v = _whirl(5 * rot, air_gap_m=4e-4)
    assert (v.cls, v.period, v.rub_fraction) == ("periodic", 1, 1.0)
    assert _whirl(50 * rot, air_gap_m=4e-4).cls == "unbounded"


def test_motionless_rotor_is_period_1():
    v = _whirl(np.zeros(len(T), complex))
    assert (v.cls, v.period) == ("periodic", 1)


def test_too_short_and_bad_windows_are_refused():
    z = np.exp(1j * OM * T)
    with pytest.raises(SeriesError, match="revolutions"):
        _whirl(z[: int(20 * T_REV * 1000)])
    s = make_series(T, z.real, z.imag, phase=OM * T)
    with pytest.raises(SeriesError, match="window"):
        classify_series(s, window_rev=8)
    with pytest.raises(SeriesError, match="hop"):
        classify_series(s, hop_rev=0)


def test_window_and_hop_set_the_number_of_windows():
    data, _ = so.periodic(2, np.random.default_rng(1), n_rev=256)
    assert len(classify(**data, window_rev=128, hop_rev=32).windows) == 5
    assert len(classify(**data, window_rev=64, hop_rev=64).windows) == 4
    assert len(classify(**data, window_rev=512).windows) == 1


# -- the building blocks ------------------------------------------------------------------------
def test_zero_one_test_separates_chaos_from_regular_motion():
    x = np.empty(2000)
    x[0] = 0.3
    for k in range(1, len(x)):
        x[k] = 4.0 * x[k - 1] * (1 - x[k - 1])  # logistic map, fully chaotic
    j = np.arange(2000)
    qp = np.cos(2 * np.pi * j * (np.sqrt(5) - 1) / 2) + 0.5 * np.sin(2 * np.pi * j * np.sqrt(2))
    assert zero_one_test(x).K > 0.9
    assert zero_one_test(x[:128]).K > 0.7
    assert abs(zero_one_test(qp).K) < 0.1
    assert abs(zero_one_test(qp[:128]).K) < 0.3
    assert math.isnan(zero_one_test(x[:10]).K)


@pytest.mark.parametrize("with_velocity", [True, False])
def test_stroboscopic_points_match_the_exact_orbit(with_velocity):
    """An orbit known in closed form, sampled at 1 kHz (15.3 samples per revolution): the
    cubic interpolation puts each section point within 1e-3 of the orbit size."""
    om, phase0 = OM, 0.7
    t = np.arange(3000) / 1000.0
    terms = [(1.0, 1.0), (-1.0, 0.3), (0.5, 0.4), (2.0, 0.1)]
    z = sum(a * np.exp(1j * r * om * t) for r, a in terms)
    v = sum(1j * r * om * a * np.exp(1j * r * om * t) for r, a in terms)
    vx, vy = (v.real, v.imag) if with_velocity else (None, None)
    s = make_series(t, z.real, z.imag, vx, vy, phase=om * t)
    sec = stroboscopic(s, phase0)
    exact = sum(a * np.exp(1j * r * om * sec.t) for r, a in terms)
    assert np.max(np.abs(np.angle(np.exp(1j * (om * sec.t - phase0))))) < 1e-9
    tol = 2e-4 if with_velocity else 1e-3
    err = np.max(np.abs(sec.z - exact))
    print(f"\nsection point error, velocity={with_velocity}: {err:.2e} of the 1X radius")
    assert err < tol
    assert find_period(sec.z, 1.0, 12, 0.05).period == 2


def test_spectrum_separates_forward_and_backward_whirl():
    t = np.arange(4096) / 1000.0
    f = OM / (2 * np.pi)
    z = np.exp(1j * OM * t) + 0.3 * np.exp(-1j * OM * t) + 0.2 * np.exp(0.5j * OM * t)
    sp = analyse(z, 1e-3, f)
    labels = {p.label: p for p in sp.peaks}
    assert labels["1X"].direction == "forward" and labels["-1X"].direction == "backward"
    assert labels["1/2X"].kind == "sub-harmonic"
    assert abs(labels["1X"].freq_hz - f) < 0.05 * sp.resolution_hz * 10
    assert labels["-1X"].power_fraction == pytest.approx(0.09 / 1.13, rel=0.02)
    assert sp.broadband < 1e-8
    noise = np.random.default_rng(0).normal(size=4096) + 1j * np.random.default_rng(1).normal(size=4096)
    assert analyse(noise, 1e-3).broadband > 0.9


def test_incommensurate_lines_give_two_bases():
    t = np.arange(4096) / 1000.0
    r = (np.sqrt(5) - 1) / 2
    z = np.exp(1j * OM * t) + 0.5 * np.exp(1j * r * OM * t)
    sp = analyse(z, 1e-3, OM / (2 * np.pi))
    assert len(sp.bases_hz) == 2 and len(sp.incommensurate_pairs) == 1


PURE = ["rotor_monitor.motion.series", "rotor_monitor.motion.poincare", "rotor_monitor.motion.spectrum",
        "rotor_monitor.motion.zero_one", "rotor_monitor.motion.classifier", "rotor_monitor.motion.series_files",
        "rotor_monitor.record.bag_reader", "rotor_monitor.cli.classify"]


def test_classifier_does_not_import_rclpy():
    probe = ("import importlib, json, sys\n"
             f"for name in {PURE!r}:\n    importlib.import_module(name)\n"
             "import rotor_monitor.record.bag_reader as b, mcap_ros2.reader\n"
             "print(json.dumps(sorted(m for m in sys.modules if m == 'rclpy' or m.startswith(('rclpy.', 'rosidl')))))")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", probe], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_a_run_up_s_growing_envelope_is_transient_not_unbounded():
    """The unbalance response of a run-up, r ∝ Ω², grows 4x over a window while the speed doubles:
    the forcing's growth, a transient; the same growth at constant speed stays unbounded."""
    from rotor_monitor.motion.classifier import classify_window
    from rotor_monitor.motion.series import make_series

    t = np.linspace(0.0, 1.0, 4001)
    omega = 2 * np.pi * (40.0 + 40.0 * t)  # 40 -> 80 Hz
    phase = 2 * np.pi * (40.0 * t + 20.0 * t**2)
    r = 1e-5 * (omega / omega[0]) ** 2
    ramp = classify_window(make_series(t, r * np.cos(phase), r * np.sin(phase), phase=phase, air_gap_m=5e-4))
    assert ramp.cls == "transient" and "spin speed changed" in ramp.reason, ramp.reason
    steady = 2 * np.pi * 60.0 * t
    grow = 1e-5 * np.exp(np.log(4.0) * t)
    fixed = classify_window(make_series(t, grow * np.cos(steady), grow * np.sin(steady), phase=steady, air_gap_m=5e-4))
    assert fixed.cls == "unbounded", fixed.reason
