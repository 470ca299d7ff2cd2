"""The windows' vote (rotor_monitor/motion/window_vote.py): one class, one confidence, one spelling,
the same for ``rotor-monitor classify`` and for the live summary ``rotor-twin run`` prints."""

from __future__ import annotations

import numpy as np
import pytest
from rotor_monitor.live.live_classifier import ClassHistory
from rotor_monitor.motion.classifier import classify_series
from rotor_monitor.motion.series import make_series
from rotor_monitor.motion.window_vote import WindowVote, class_name
from support import synthetic_orbits as so


def vote(*windows):
    v = WindowVote()
    for w in windows:
        v.add(*w)
    return v.result()


def test_the_spelling_of_the_classes():
    assert class_name("periodic", 1) == "periodic-1" and class_name("quasi-periodic") == "quasi-periodic"
    for cls in ("chaotic", "transient", "unbounded"):
        assert class_name(cls) == cls
    with pytest.raises(ValueError):
        class_name("periodic")


def test_two_windows_that_disagree_give_at_most_half():
    r = vote(("periodic", 1, 1.0), ("chaotic", None, 1.0))
    assert (r.name, r.confidence, r.agree, r.voting) == ("chaotic", 0.5, 1, 2)  # a tie: the latest
    r = vote(("periodic", 1, 0.9), ("periodic", 2, 0.9), ("periodic", 2, 0.6))
    assert r.name == "periodic-2" and r.confidence == pytest.approx(2 / 3 * 0.75)  # another period disagrees


def test_leading_transient_windows_are_skipped_and_all_transient_is_transient():
    r = vote(("transient", None, 0.8), ("transient", None, 0.6), ("periodic", 1, 0.9), ("transient", None, 0.5),
             ("periodic", 1, 0.7))
    assert (r.name, r.skipped, r.voting, r.agree) == ("periodic-1", 2, 3, 2)  # a later transient votes
    assert r.confidence == pytest.approx(2 / 3 * 0.8)
    r = vote(("transient", None, 0.8), ("transient", None, 0.6))
    assert (r.name, r.confidence, r.skipped) == ("transient", pytest.approx(0.7), 2)
    assert WindowVote().result() is None


def test_the_live_summary_and_classify_agree_on_the_same_windows():
    data, _ = so.periodic(3, np.random.default_rng(3), noise=0.02, n_rev=600)
    series = make_series(data["t"], data["x"], data["y"], data["vx"], data["vy"], phase=data["phase"])
    verdict = classify_series(series, hop_rev=64)
    assert len(verdict.windows) > 3
    history = ClassHistory()
    for w in verdict.windows:
        history.add(w)
    live = history.summary()
    assert live["class"] == class_name(verdict.cls, verdict.period)
    assert live["confidence"] == pytest.approx(verdict.confidence)
