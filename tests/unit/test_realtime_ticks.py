"""The real-time tick rule (:mod:`rotor_sim.engine.realtime_ticks`), offline: which answer a tick
applies, when it waits, when it gives up and holds."""

from __future__ import annotations

import numpy as np
from rotor_sim.engine.realtime_ticks import AnswerBook, RealTimeTicks

T = 1e-3
BIAS = np.full(4, 2.0)


def ticks(delay=1, wait=2.0):
    t = RealTimeTicks(T, 1.0, delay, wait, BIAS)
    t.wall0 = 10.0
    return t


def cur(k):
    return np.full(4, float(k))


def test_the_delay_line_of_lockstep_and_bias_before_any_answer():
    t = ticks(delay=2)
    assert np.array_equal(t.currents_for(0, 10.001, True), BIAS)
    assert np.array_equal(t.currents_for(1, 10.002, True), BIAS)
    t.sent(0, 10.0)
    t.sent(1, 10.001)  # an answer is kept only for a sample published (AnswerBook's invariant)
    t.book.put(0, cur(0))
    t.book.put(1, cur(1))
    assert np.array_equal(t.currents_for(2, 10.003, True), cur(0))  # tick k applies the answer to k - d
    assert np.array_equal(t.currents_for(3, 10.004, True), cur(1))
    assert t.late_answers == 0


def test_a_due_tick_waits_for_its_answer_then_holds_and_counts_it_late():
    t = ticks(delay=1, wait=2.0)
    t.book.put(4, cur(4))
    t.sent(5, 10.0055)  # sample 5 went out on time (tick 4 was due at 10.005)
    due6 = t.due_time(6)  # tick 6 needs the answer to sample 5
    assert t.currents_for(6, due6, True) is None  # not there: wait
    assert t.currents_for(6, due6 + 1.9 * T, True) is None
    held = t.currents_for(6, due6 + 2.1 * T, True)  # waited 2 periods: hold the newest, counted
    assert np.array_equal(held, cur(4)) and t.late_answers == 1 and t.late_ticks == [6]


def test_the_wait_runs_from_the_publication_when_the_sample_went_out_after_the_due_time():
    t = ticks(delay=1, wait=1.0)
    late_send = t.due_time(6) + 5 * T  # catching up: sample 5 went out 5 periods after tick 6 was due
    t.sent(5, late_send)
    t.book.put(4, cur(4))
    assert t.currents_for(6, late_send + 0.5 * T, True) is None  # answer-paced catch-up
    assert t.currents_for(6, late_send + 1.1 * T, True) is not None


def test_no_wait_for_an_answer_that_will_not_come_or_after_the_watchdog():
    t = ticks(delay=1, wait=5.0)
    t.sent(5, 10.005)
    t.sent(6, 10.006)
    t.book.put(4, cur(4))
    t.book.put(6, cur(6))  # the controller answered sample 6: sample 5 was skipped (1-deep queue)
    assert np.array_equal(t.currents_for(6, t.due_time(6), True), cur(4))
    u = ticks(delay=1, wait=5.0)
    u.book.put(3, cur(3))
    assert np.array_equal(u.currents_for(6, u.due_time(6), may_wait=False), cur(3))
    assert t.late_answers == 1 and u.late_answers == 1


def test_due_count_and_backlog_drop():
    t = ticks()
    assert t.due(10.0 + 3.5 * T) == 3
    t.drop_backlog(30)
    assert t.due(10.0 + 31.5 * T) == 2  # 29 periods of wall time skipped


def test_the_book_forgets_old_answers_but_keeps_the_newest():
    b = AnswerBook(keep=8)
    for k in range(100):
        b.put(k, cur(k))
    assert b.newest == 99 and b.get(99) is not None and b.get(10) is None
    assert b.at_or_before(200) is None  # more than `keep` samples back: not searched
    assert np.array_equal(b.at_or_before(101), cur(99))
    assert b.at_or_before(-1) is None


def test_an_overdue_sample_is_resent_once_per_timeout_and_keeps_its_first_send_time():
    from rotor_sim.engine.sim_stats import SimStats

    st = SimStats()
    st.sent(7, 0.0)
    assert not st.overdue(7, 0.4, 0.5) and st.overdue(7, 0.6, 0.5)
    st.sent(7, 0.6)  # resent: the next resend is due 0.5 s later, not at once
    assert not st.overdue(7, 0.62, 0.5) and st.overdue(7, 1.11, 0.5)
    st.answered(7, 1.2)
    assert list(st.latencies) == [1.2]  # latency from the first publication


def test_an_answer_to_a_sample_not_published_is_not_kept():
    """One answer stamped far ahead must not move ``newest``: ticks would stop waiting and the
    pruning would forget the real answers (the book's invariant, also the simulator's gate)."""
    t = ticks(delay=1, wait=5.0)
    for k in range(100):
        t.sent(k, 10.0 + k * T)
        assert t.book.put(k, cur(k))
    assert not t.book.put(10**9, np.full(4, 1e30))  # far future: refused, nothing kept
    assert not t.book.put(-5, cur(0))
    assert t.book.newest == 99 and t.book.get(10**9) is None
    assert all(t.book.get(k) is not None for k in range(100 - t.book.keep, 100))  # nothing pruned
    t.sent(100, 10.1)
    assert t.currents_for(101, t.due_time(101), True) is None  # still waits for the real answer 100
    assert t.book.put(100, cur(100))
    assert np.array_equal(t.currents_for(101, t.due_time(101), True), cur(100)) and t.late_answers == 0
