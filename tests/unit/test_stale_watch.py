"""StaleWatch and SampleClock (pure): waiting is not stale, each transition is reported once,
a repeated stamp is not a clock jump but an older one is."""

from __future__ import annotations

import math

import pytest
from rotor_sim.ros.stale_watch import FRESH, STALE, WAITING, SampleClock, StaleWatch


def test_waiting_is_not_stale():
    w = StaleWatch(0.5)
    assert w.state == WAITING and w.age(100.0) is None
    assert [w.check(t) for t in (1.0, 10.0, 1000.0)] == [None, None, None]
    assert w.state == WAITING and w.stale_count == 0


def test_stale_and_recovered_once_each():
    w = StaleWatch(0.5)
    assert w.seen(0.0) is None and w.state == FRESH
    assert w.check(0.4) is None  # within the bound
    assert w.seen(0.45) is None
    assert w.check(0.9) is None  # 0.45 s old: still fresh
    assert w.check(0.96) == "stale" and w.state == STALE
    assert [w.check(t) for t in (1.0, 2.0, 5.0)] == [None, None, None]  # no repeat
    assert w.age(5.0) == pytest.approx(4.55)
    assert w.seen(5.0) == "recovered" and w.state == FRESH
    assert w.seen(5.01) is None
    assert w.check(6.0) == "stale" and w.stale_count == 2


def test_refuses_a_bad_bound():
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="stale_after_s"):
            StaleWatch(bad)


def test_sample_clock_sees_time_going_back():
    c = SampleClock()
    assert [c.update(s) for s in (0, 1, 2, 2, 5)] == [False] * 5  # a resend repeats a stamp
    assert c.update(0) is True and c.newest_ns == 0 and c.jumps == 1  # a new run starts at 0
    assert c.update(1) is False and c.newest_ns == 1
