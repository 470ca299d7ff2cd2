"""The simulator's loop statistics: /diagnostics summarise the newest answers (cheap once a second, in
the loop's own thread), the run's stats file the whole run."""

from __future__ import annotations

import pytest
from rotor_sim.engine.sim_stats import KEEP, RECENT, SimStats


def test_the_diagnostics_summary_is_of_the_newest_answers_and_the_stats_file_of_all():
    st = SimStats()
    n = 3 * RECENT
    for k in range(n):  # an early slow stretch (10 ms), then steady answers after 0.5 ms
        st.sent(k, float(k))
        st.answered(k, k + (0.010 if k < n - RECENT else 0.0005))
        st.tick_at(float(k), 1, 0.002 if k < n - RECENT else 0.0001)
    whole, recent = st.summary(), st.summary(recent=True)
    assert whole["answers"] == recent["answers"] == n  # the counts are the run's either way
    assert whole["latency_p50_s"] == pytest.approx(0.010) and whole["latency_max_s"] == pytest.approx(0.010)
    assert recent["latency_p50_s"] == pytest.approx(0.0005) and recent["latency_max_s"] == pytest.approx(0.0005)
    assert whole["tick_lateness_p99_s"] == pytest.approx(0.002)
    assert recent["tick_lateness_p99_s"] == pytest.approx(0.0001)
    assert RECENT < KEEP
