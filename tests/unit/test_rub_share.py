"""The classifier's rub share is measured from the stator's centre (MODEL.md §5.2): a circular whirl of
radius a about the bearing centre, inside a stator of radius c0 offset by d, is in contact where
a² + d² − 2 a d cos θ > c0², a share 1 − arccos((a² + d² − c0²) / (2 a d)) / π of the turn."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_monitor.live.live_classifier import LiveClassifier
from rotor_monitor.motion.classifier import classify_series
from rotor_monitor.motion.series import SeriesError, make_series
from rotor_sim.model.params import TwinParams

C0, A, D = 5e-4, 0.9 * 5e-4, 0.2 * 5e-4
OMEGA, DT = 410.0, 1e-3  # 15.3 samples a turn, not commensurate: the samples cover the turn evenly


def whirl(n_rev: float = 200.0):
    t = np.arange(int(n_rev * 2 * math.pi / OMEGA / DT)) * DT
    phase = OMEGA * t
    return t, A * np.cos(phase), A * np.sin(phase), phase


def test_an_offset_stator_is_touched_on_the_closed_form_share_of_the_turn():
    t, x, y, phase = whirl()
    want = 1.0 - math.acos((A * A + D * D - C0 * C0) / (2 * A * D)) / math.pi  # 0.395
    centred = classify_series(make_series(t, x, y, phase=phase, air_gap_m=C0))
    offset = classify_series(make_series(t, x, y, phase=phase, air_gap_m=C0, stator_m=complex(0.0, -D)))
    assert centred.rub_fraction == 0.0  # r = 0.9 c0 never reaches a centred stator
    # 1/(samples) of resolution per turn, averaged over 200 turns: well inside 0.01
    assert offset.rub_fraction == pytest.approx(want, abs=0.01)
    assert 0.3 < want < 0.5


def test_the_live_classifier_takes_the_rig_s_stator_centre():
    p = TwinParams().replace(amb={"air_gap_m": C0}, stator={"offset_x_m": D, "offset_y_m": 0.0})
    live = LiveClassifier.for_rig(p, window_rev=32.0, hop_rev=8.0)
    t, x, y, phase = whirl(40.0)
    res = None
    for k in range(len(t)):
        live.add(t[k], x[k], y[k], -OMEGA * y[k], OMEGA * x[k], phase[k])
        if live.due():
            res, _, _ = live.classify() if res is None else (res, None, None)
    assert res is not None
    want = 1.0 - math.acos((A * A + D * D - C0 * C0) / (2 * A * D)) / math.pi
    assert res.evidence.rub_fraction == pytest.approx(want, abs=0.02)  # one 32-turn window


def test_a_stator_centre_that_is_not_finite_is_refused_by_name():
    t, x, y, phase = whirl(10.0)
    with pytest.raises(SeriesError, match="stator_m"):
        make_series(t, x, y, phase=phase, air_gap_m=C0, stator_m=complex(math.nan, 0.0))
