"""AnswerDelay (pure, the core of fault_relay): answer k carries the currents of answer k − d,
bias before there is one; with the simulator's own delay line this is the offline sampled PD
with delay d + delay_periods, exactly; drops are seeded and counted; a clock jump back forgets."""

from __future__ import annotations

import numpy as np
import pytest
from rotor_controller.faults.answer_delay import AnswerDelay
from rotor_controller.law.pd_law import law_vector, pole_currents
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_sim.engine.delay_line import DelayLine
from rotor_sim.engine.sim_engine import SimEngine
from rotor_sim.model.presets import preset


def cur(k):
    return [float(k)] * 4


@pytest.mark.parametrize("d", [0, 1, 3])
def test_answer_k_carries_the_currents_of_k_minus_d(d):
    a = AnswerDelay(d, 0.0, 0, 1.25)
    out = [a.relay(k, cur(k))[0] for k in range(10)]
    assert out == [1.25] * d + [float(k) for k in range(10 - d)]
    assert a.bias_answers == d and a.forwarded == 10 and a.dropped == 0


def test_gaps_hold_the_newest_older_answer_and_resends_replace():
    a = AnswerDelay(2, 0.0, 0, 0.0)
    for k in (0, 1, 3, 3, 6):
        last = a.relay(k, cur(k + 0.5 if k == 3 else k))
    assert last[0] == 3.5  # sample 4 had no answer: the newest answer <= 4 is the resent one for 3


def test_drops_are_seeded_and_counted():
    def run(seed):
        a = AnswerDelay(0, 0.1, seed, 0.0)
        return [a.relay(k, cur(k)) is None for k in range(5000)], a
    d1, a1 = run(7)
    d2, _ = run(7)
    d3, _ = run(8)
    assert d1 == d2 and d1 != d3
    assert a1.dropped == sum(d1) and a1.forwarded == 5000 - a1.dropped
    runs = "".join("x" if d else "." for d in d1).split(".")
    assert a1.max_run == max(len(r) for r in runs) == a1.counts()["max_consecutive_drops"] >= 2
    assert abs(a1.dropped / 5000 - 0.1) < 4 * np.sqrt(0.1 * 0.9 / 5000)  # binomial, 4 sigma


def test_clock_back_starts_a_new_run():
    a = AnswerDelay(2, 0.0, 0, 9.0)
    for k in range(5):
        a.relay(k, cur(k))
    assert a.relay(0, cur(100))[0] == 9.0 and a.new_runs == 1  # the old run's answers are gone


def test_refuses_bad_settings():
    with pytest.raises(ValueError, match="delay_periods"):
        AnswerDelay(-1, 0.0, 0, 0.0)
    with pytest.raises(ValueError, match="drop_rate"):
        AnswerDelay(0, 1.5, 0, 0.0)


@pytest.mark.parametrize("d_relay,d_sim", [(2, 1), (4, 1), (3, 0)])
def test_relay_plus_simulator_delay_is_the_library_loop_with_the_sum(d_relay, d_sim):
    """The lockstep twin's loop without ROS: engine, relay core, the simulator's delay line."""
    p = preset("pd").replace(rotor={"spin_speed_rad_s": 150.0}, controller={"delay_periods": d_sim})
    G = law_vector(p)
    eng = SimEngine(p)
    line = DelayLine(d_sim, eng.bias_currents)
    relay = AnswerDelay(d_relay, 0.0, 0, float(G[0]))
    n = 400
    got = [eng.state.copy()]
    for k in range(n):
        eng.tick(line.push(relay.relay(k, pole_currents(tuple(eng.state), G))))
        got.append(eng.state.copy())
    ref = simulate_sampled(p, n_periods=n, delay=d_relay + d_sim).state
    assert np.array_equal(np.array(got), ref)
