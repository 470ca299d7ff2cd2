"""The classifier on what sensors give (issue 17, item 3; docs/CLASSIFIER.md §6, "Real sensors").

The sensor model (motion/sensor_model.py) and a reduced ground truth: 10 spin speeds of the rub
rig from rest (500 revolutions), labelled by the reference labeller (strict period and
Benettin exponent over 1,000 revolutions), then classified from the end of the labelled record
on sensor records: positions only, white noise of 1, 2 and 5 % of each coordinate's std, a
12-bit ADC over ±c0, runout of 3 % (1X) and 1.5 % (2X) of c0, 60 and 128 revolutions.  The
full table is bench/classifier_sensors.py.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from rotor_controller.offline.closed_loop import batch_poincare
from rotor_monitor.motion.classifier import classify_series
from rotor_monitor.motion.sensor_model import SensorModel, quantise, runout, sense
from rotor_monitor.motion.series import make_series
from rotor_monitor.motion.window_vote import class_name
from rotor_monitor.sweeps.bifurcation import point_at
from rotor_monitor.sweeps.reference_labels import reference_labels
from rotor_monitor.sweeps.window_classes import twin_series
from rotor_sim.model.presets import preset

#: (preset, Ω̄): periodic-1 without and with rub, period-2, -3 and -4, tori, light-rub chaos
POINTS = (
    ("off_quasi", 0.6),
    ("off_quasi", 2.0),
    ("pd_weak_quasi", 0.8),
    ("off_quasi", 0.942),
    ("off_quasi", 0.9375),
    ("pd_weak_quasi", 1.02),
    ("off_quasi", 1.1),
    ("off_quasi", 1.2),
    ("pd_weak_quasi", 1.2),
    ("pd_weak_quasi", 0.97),
)
RUNOUT = SensorModel(runout_1x=0.03, runout_2x=0.015)


@lru_cache(maxsize=1)
def ground_truth():
    pts = [point_at(preset(name), "Omega", om) for name, om in POINTS]
    phase = np.array([q.numerics.poincare_phase_rad for q in pts])
    _, s0 = batch_poincare(pts, 500, 400, np.zeros((len(pts), 4)), phase)
    labels, _, final = reference_labels(pts, s0, n_transient=0, n_record=1000, n_dense=0, max_record=1000)
    return [(p, lab.name, twin_series(p, s, 128)) for p, lab, s in zip(pts, labels, final)]


def sensed_class(p, series, n_rev: int, model: SensorModel, seed: int = 0) -> str:
    s = series.slice(0, n_rev * 20)
    x, y = sense(s.x, s.y, s.phase, p.amb.air_gap_m, model, seed)
    v = classify_series(
        make_series(s.t, x, y, phase=s.phase, air_gap_m=p.amb.air_gap_m),
        phase0=p.numerics.poincare_phase_rad % (2 * math.pi),
    )
    return class_name(v.cls, v.period)


def test_sensor_model_errors_are_what_they_claim():
    rng = np.random.default_rng(3)
    c0 = 5e-4
    phase = np.arange(4000) * (2 * np.pi / 20)  # 20 samples per revolution
    x, y = 0.3 * c0 * np.cos(phase), 0.2 * c0 * np.sin(phase)
    xn, yn = sense(x, y, phase, c0, SensorModel(noise=0.05), rng)
    assert np.std(xn - x) / np.std(x) == pytest.approx(0.05, rel=0.05)
    assert np.std(yn - y) / np.std(y) == pytest.approx(0.05, rel=0.05)
    q = quantise(np.array([0.0, 1e-7, 0.999 * c0, 2 * c0, -2 * c0]), 12, c0)
    step = 2 * c0 / 4096
    assert q[1] == 0.0 and q[2] == pytest.approx(2046 * step) and q[3] == 2047 * step and q[4] == -2048 * step
    # runout is synchronous: the same at every revolution's section phase
    rx, ry = runout(phase[::20], 0.03, 0.015, (0.4, 1.1))
    assert np.ptp(rx) == pytest.approx(0.0, abs=1e-12) and np.ptp(ry) == pytest.approx(0.0, abs=1e-12)
    a, b = sense(x, y, phase, c0, SensorModel(noise=0.02), 7), sense(x, y, phase, c0, SensorModel(noise=0.02), 7)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize(
    "model, n_rev", [(SensorModel(), 60), (SensorModel(bits=12), 60), (RUNOUT, 60), (SensorModel(noise=0.01), 128)]
)
def test_clean_quantised_runout_and_1_percent_keep_the_reference_class(model, n_rev):
    """No loss on clean probe records; the ADC and runout do not change the class; 1 % noise on
    128 revolutions keeps every class, light-rub chaos included (bench: 95.1 %, 98.2 % of the
    points whose structure exceeds the noise).  Required: all 10, or 9 for a lone borderline
    point (the bench's clean 60-revolution records agree on 96.7 %)."""
    rows = [(ref, sensed_class(p, s, n_rev, model)) for p, ref, s in ground_truth()]
    wrong = [r for r in rows if r[0] != r[1]]
    assert len(rows) == len(POINTS) and len(wrong) <= 1, wrong


@pytest.mark.parametrize("noise", [0.01, 0.02, 0.05])
def test_noisy_orbits_keep_their_class_on_60_revolutions(noise):
    """The issue's three claims on 60 revolutions: a noisy periodic-1 stays periodic-1, a noisy
    period-n stays period-n and a torus stays quasi-periodic, wherever the orbit's section
    structure is at least the noise (bench: 94.7–100 % of those points, §6 "Real sensors")."""
    rows = []
    for p, ref, s in ground_truth():
        if ref == "chaotic":
            continue
        got = sensed_class(p, s, 60, SensorModel(noise=noise))
        rows.append((ref, got))
    p1 = [g for r, g in rows if r == "periodic-1"]
    assert p1 and all(g == "periodic-1" for g in p1), rows
    torus = [g for r, g in rows if r == "quasi-periodic"]
    assert len(torus) >= 2 and sum(g == "quasi-periodic" for g in torus) >= len(torus) - 1, rows
    if noise <= 0.02:  # period-2, -3, -4: their structure (1-2 % of the radius) is above 1-2 % noise
        pn = [(r, g) for r, g in rows if r.startswith("periodic") and r != "periodic-1"]
        assert len(pn) >= 2 and sum(r == g for r, g in pn) >= len(pn) - 1, rows
