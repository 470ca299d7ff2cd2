"""The stamp joiner the controller and the monitor pair a sample's topics with (pure, no rclpy)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from rotor_sim.ros.stamp_join import StampJoin


def test_it_imports_no_rclpy():
    code = "import sys, rotor_sim.ros.stamp_join; sys.exit('rclpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("order", [("displacement", "velocity"), ("velocity", "displacement")])
def test_a_sample_is_joined_in_either_arrival_order(order):
    j = StampJoin(("displacement", "velocity"), 10)
    values = {"displacement": (1.0, 2.0), "velocity": (3.0, 4.0)}
    assert j.add(order[0], 5_000_000, values[order[0]]) is None
    assert j.add(order[1], 5_000_000, values[order[1]]) == values
    assert len(j) == 0  # handed out once, then forgotten


def test_interleaved_samples_are_each_joined_with_their_own_partner():
    j = StampJoin(("displacement", "velocity", "shaft"), 100)
    out = []
    for k in range(-2, 20):  # displacement runs two samples ahead, the shaft arrives last
        for part, kk in (("displacement", k + 2), ("velocity", k + 1), ("shaft", k)):
            if 0 <= kk < 20:
                got = j.add(part, kk, (part, kk))
                if got is not None:
                    out.append(got)
    assert out == [{"displacement": ("displacement", k), "velocity": ("velocity", k), "shaft": ("shaft", k)}
                   for k in range(20)]
    assert len(j) == 0


def test_a_resent_sample_is_joined_again_and_a_repeat_while_it_waits_is_ignored():
    """The first part wins: a resend has its values, and a second publisher's copy, sent after it saw
    the simulator's, comes later (tests/ros/test_hostile_publisher.py, duplicate_samples)."""
    j = StampJoin(("displacement", "velocity"), 10)
    assert j.add("displacement", 7, "d") is None
    assert j.add("velocity", 7, "v") == {"displacement": "d", "velocity": "v"}
    assert j.add("displacement", 7, "d2") is None  # the resend
    assert j.add("displacement", 7, "forged") is None  # another copy before its velocity
    assert j.add("velocity", 7, "v2") == {"displacement": "d2", "velocity": "v2"}


def test_memory_is_bounded_and_the_oldest_half_joined_sample_goes_first():
    j = StampJoin(("displacement", "velocity"), 5)
    for k in range(1000):  # the velocities never come
        assert j.add("displacement", k, k) is None
        assert len(j) <= 5
    assert list(j.pending) == [995, 996, 997, 998, 999]
    assert j.evicted == 995
    assert j.add("velocity", 990, "v") is None  # its displacement was dropped: waits again, bounded
    assert j.add("velocity", 999, "v") == {"displacement": 999, "velocity": "v"}


def test_clear_forgets_the_old_run():
    j = StampJoin(("displacement", "velocity"), 10)
    j.add("velocity", 0, "old run")
    j.add("displacement", 1, "old run")
    j.clear()  # a restarted simulator: sample 0 again
    assert len(j) == 0
    assert j.add("displacement", 0, "new") is None  # not paired with the old run's velocity
    assert j.add("velocity", 0, "new v") == {"displacement": "new", "velocity": "new v"}


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        StampJoin(("a", "a"), 10)
    with pytest.raises(ValueError):
        StampJoin(("a", "b"), 0)
    with pytest.raises(KeyError):
        StampJoin(("a", "b"), 10).add("c", 0, None)
