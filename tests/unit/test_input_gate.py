"""The input gates (:mod:`rotor_sim.ros.input_gate`): every reason triggers on the attack it names,
a refused message changes no state, and no real sample or answer of any preset is ever refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector, pole_currents
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_sim.engine.realtime_ticks import RealTimeTicks
from rotor_sim.model.params import TwinParams
from rotor_sim.model.presets import PRESETS, preset
from rotor_sim.ros.input_gate import (
    BENIGN,
    REASONS,
    CurrentsGate,
    Refused,
    SampleGate,
    displacement_bound_m,
    velocity_bound_m_s,
)
from rotor_sim.ros.messages import POLE_NAMES, currents_from_msg
from rotor_sim.ros.topics import period_ns
from rotor_sim.sim_options import OPTIONS as SIM_OPTIONS
from sensor_msgs.msg import JointState

T_NS = 1_000_000
LIMIT = next(o.default for o in SIM_OPTIONS if o.name == "current_limit_a")
GOOD = [1.0, 1.2, 1.5, 1.3]


def currents_gate(published=100):
    g = CurrentsGate(T_NS, LIMIT)
    for k in range(published + 1):
        g.published(k)
    return g


def sample_gate(p=None):
    return SampleGate.for_params(p or TwinParams(), T_NS)


def msg(effort, names=POLE_NAMES):
    return JointState(name=list(names), effort=[float(c) for c in effort])


@pytest.mark.parametrize(("reason", "m"), [
    ("length", msg([1.0, 1.0, 1.0], POLE_NAMES[:3])),
    ("non_finite", msg([math.nan, 1.0, 1.0, 1.0])),
    ("non_finite", msg([math.inf, 1.0, 1.0, 1.0])),
    ("names", msg(GOOD, ["a", "b", "c", "d"])),
])
def test_the_form_of_a_currents_message_is_refused_with_its_reason(reason, m):
    with pytest.raises(Refused) as exc:
        currents_from_msg(m)
    assert exc.value.reason == reason and isinstance(exc.value, ValueError)
    assert currents_from_msg(msg(GOOD)) == GOOD and currents_from_msg(msg(GOOD, [])) == GOOD


def test_each_attack_on_the_coil_currents_is_refused_with_its_reason():
    g = currents_gate(published=100)
    assert g.check(50 * T_NS, [1e30, 1.0, 1.0, 1.0]) == "current_range"  # finite, absurd
    assert g.check(50 * T_NS, [LIMIT * 1.01, 1.0, 1.0, 1.0]) == "current_range"
    assert g.check(50 * T_NS, [-LIMIT * 1.01, 1.0, 1.0, 1.0]) == "current_range"
    assert g.check(50 * T_NS, [math.nan] * 4) == "non_finite"
    assert g.check(-T_NS, GOOD) == "negative_stamp"
    assert g.check(50 * T_NS + 1, GOOD) == "off_grid"
    assert g.check(101 * T_NS, GOOD) == "ahead"  # a sample not published yet
    assert g.check(10**9 * T_NS, GOOD) == "ahead"  # far in the future
    assert g.check(90 * T_NS, GOOD, current_k=100, max_age_periods=3) == "too_old"
    assert g.refused == {"current_range": 3, "non_finite": 1, "negative_stamp": 1, "off_grid": 1,
                         "ahead": 2, "too_old": 1}
    assert g.dropped() == 8 and "too_old" in BENIGN  # the loop's own lateness is not a wrong message
    assert set(g.refused) <= set(REASONS)


def test_good_answers_pass_and_an_old_duplicate_in_lockstep_is_not_counted():
    g = currents_gate(published=100)
    assert g.check(100 * T_NS, GOOD) is None
    assert g.check(100 * T_NS, [-15.8, 19.1, 0.0, LIMIT]) is None  # the unclamped law of a clean runaway
    assert g.check(99 * T_NS, GOOD) is None  # lockstep: a duplicate after a resend (no age rule)
    assert g.check(97 * T_NS, GOOD, current_k=100, max_age_periods=3) is None
    assert g.refused == {}
    with pytest.raises(ValueError):
        CurrentsGate(T_NS, 0.0)


def test_before_the_first_sample_every_answer_is_ahead():
    g = CurrentsGate(T_NS, LIMIT)
    assert g.check(0, GOOD) == "ahead"
    g.published(0)
    assert g.check(0, GOOD) is None


def test_a_far_future_answer_neither_moves_the_book_nor_prunes_the_real_answers():
    """The observed attack: one answer stamped far ahead made ``newest`` jump, ticks stopped
    waiting and the real answers were pruned.  Gate and book refuse it, each by itself."""
    period = 1e-3
    ticks = RealTimeTicks(period, 1.0, 1, 20.0, np.full(4, 1.25))
    ticks.wall0 = 0.0
    gate = CurrentsGate(T_NS, LIMIT)
    for k in range(200):
        ticks.sent(k, k * period)
        gate.published(k)
        if gate.check(k * T_NS, GOOD) is None:
            assert ticks.book.put(k, np.full(4, float(k) / 1000))
    assert gate.check(10**12 * T_NS, GOOD) == "ahead"
    assert not ticks.book.put(10**12, np.full(4, 1.0))  # the book's own invariant, without the gate
    assert ticks.book.newest == 199
    ticks.sent(200, 0.2)
    assert ticks.currents_for(201, ticks.due_time(201), True) is None  # still waits for the real answer
    assert np.array_equal(ticks.currents_for(200, ticks.due_time(200), True), np.full(4, 0.199))
    assert ticks.late_answers == 0 and ticks.superseded == 0


def test_each_attack_on_the_samples_is_refused_with_its_reason():
    p = TwinParams()
    g = sample_gate(p)
    c0 = p.amb.air_gap_m
    assert g.displacement(0, math.nan, 0.0) == "non_finite"
    assert g.displacement(0, 25 * c0, 0.0) == "displacement_range"
    assert g.displacement(-T_NS, 0.0, 0.0) == "negative_stamp"
    assert g.displacement(T_NS // 2, 0.0, 0.0) == "off_grid"
    assert g.newest_displacement_ns is None  # a refused sample changes nothing
    assert g.displacement(10 * T_NS, 0.1 * c0, 0.0) is None
    assert g.velocity(10 * T_NS, math.inf, 0.0) == "non_finite"
    assert g.velocity(10 * T_NS, 1e3, 0.0) == "velocity_range"
    assert g.velocity(10 * T_NS - 3, 0.0, 0.0) == "off_grid"
    assert g.velocity(12 * T_NS, 0.01, 0.0) == "ahead"  # a forged future velocity
    assert g.velocity(11 * T_NS, 0.01, 0.0) is None  # one period: the topics may cross
    assert g.velocity(10 * T_NS, 0.01, 0.0) is None
    assert g.refused == {"non_finite": 2, "displacement_range": 1, "negative_stamp": 1, "off_grid": 2,
                         "velocity_range": 1, "ahead": 1}
    assert g.displacement(0, 0.0, 0.0) is None  # a restarted simulator: time goes back
    assert g.velocity(2 * T_NS, 0.0, 0.0) == "ahead" and g.velocity(T_NS, 0.0, 0.0) is None


def test_before_any_displacement_a_velocity_ahead_of_sample_one_is_refused():
    g = sample_gate()
    assert g.velocity(5 * T_NS, 0.0, 0.0) == "ahead"
    assert g.velocity(0, 0.0, 0.0) is None and g.velocity(T_NS, 0.0, 0.0) is None


def test_the_bounds_from_the_parameters():
    p = TwinParams()
    assert displacement_bound_m(p) == pytest.approx(20 * p.amb.air_gap_m)
    assert 30.0 < velocity_bound_m_s(p) < 45.0  # 38 m/s on the default rig (see its docstring)


def published(p, seconds, state0=None):
    """The samples the twin publishes, in lockstep: the loop of simulate_sampled, up to the first
    state that is not finite or beyond unbounded_rho (10 c0), where the simulator stops."""
    tr = simulate_sampled(p, state0=state0, n_periods=int(seconds * p.controller.rate_hz))
    s = tr.state
    rho = np.hypot(s[:, 0], s[:, 1]) / p.amb.air_gap_m
    ok = np.isfinite(s).all(axis=1) & (rho <= 10.0)
    n = len(s) if ok.all() else int(np.argmin(ok))
    return s[:n]


CASES = [(name, None) for name in PRESETS] + [
    ("default", [0.9 * 5e-4, 0.0, 0.0, 0.2]),  # a knock: started near the stator, moving
    ("off", [0.0, -0.95 * 5e-4, 0.3, 0.0]),
]


@pytest.mark.parametrize(("name", "state0"), CASES, ids=[f"{n}{'' if s is None else '-knock'}" for n, s in CASES])
def test_no_real_sample_or_answer_of_any_preset_is_refused(name, state0):
    p = preset(name)
    states = published(p, 3.0, state0)
    assert len(states) > 40  # the runaways of the pd_weak presets too, up to the unbounded stop
    t_ns = period_ns(p.controller.rate_hz)
    samples = SampleGate.for_params(p, t_ns)
    answers = CurrentsGate(t_ns, LIMIT)
    G = law_vector(p)
    for k, (x, y, vx, vy) in enumerate(states):
        stamp = k * t_ns
        answers.published(k)  # the simulator publishes /clock, displacement, velocity, ... in this order
        assert samples.displacement(stamp, x, y) is None, (k, samples.detail)
        assert samples.velocity(stamp, vx, vy) is None, (k, samples.detail)
        cur = pole_currents((x, y, vx, vy), G)
        assert answers.check(stamp, list(cur), k, 3) is None, (k, answers.detail)
    assert samples.refused == {} and answers.refused == {}
    biggest = max(np.abs(pole_currents(tuple(s), G)).max() for s in states)
    assert biggest < 0.25 * LIMIT  # pd_weak_quasi's runaway: 19 A
    speed = np.hypot(states[:, 2], states[:, 3]).max()
    assert speed < 0.6 * samples.max_velocity_m_s  # margin (pd_weak_quasi's runaway is the fastest)


def test_refusals_are_reported_by_reason():
    from rotor_sim.engine.sim_stats import SimStats
    from rotor_sim.ros.messages import diagnostic, stamp_from_ns

    g = currents_gate(published=10)
    stats = SimStats(g.refused)
    g.check(11 * T_NS, GOOD)
    g.check(2 * T_NS, GOOD, current_k=10, max_age_periods=3)
    out = stats.summary()
    assert out["refused"] == {"ahead": 1, "too_old": 1}
    assert out["dropped_messages"] == 1 and out["stale_answers"] == 1 and out["answers"] == 0
    arr = diagnostic(stamp_from_ns(0), "rotor_sim: simulator", "rotor_sim", "WARN", "running", out)
    assert {kv.key: kv.value for kv in arr.status[0].values}["refused"] == '{"ahead": 1, "too_old": 1}'
