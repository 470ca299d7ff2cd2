"""docs/RECORDING.md counts the topics the monitor records as the code does (the topic table)."""

from __future__ import annotations

import re
from pathlib import Path

from rotor_monitor.record.topic_recorder import MONITOR_TOPICS, RECORDED_TOPICS, TWIN_TOPICS

DOC = Path(__file__).resolve().parents[2] / "docs" / "RECORDING.md"


def test_the_record_topics_row_counts_what_the_monitor_records():
    row = next(line for line in DOC.read_text().splitlines() if line.startswith("| `record_topics` |"))
    m = re.search(r"the (\d+) recorded topics: the twin's (\d+) and the monitor's (\d+)", row)
    assert m, row
    assert tuple(map(int, m.groups())) == (len(RECORDED_TOPICS), len(TWIN_TOPICS), len(MONITOR_TOPICS))
    assert all(f"`{t}`" in row for t in MONITOR_TOPICS)
