"""Hostile and faulty stamps and values on the recorded topics (pure, no DDS): the recorder keeps
every message in the bag, sets aside (counts, never indexes) a stamp it cannot index, keeps the
clean samples complete and its memory bounded; the monitor's summary refuses a displacement that
is not physical (docs/RECORDING.md, "Stamps that cannot be indexed")."""

from __future__ import annotations

import json
import math
import random

import pytest
from mcap.reader import make_reader
from rotor_monitor.live.live_classifier import LiveClassifier
from rotor_monitor.live.loop_summary import LoopSummary
from rotor_monitor.record.bag_recovery import bag_metadata, read_messages
from rotor_monitor.record.bag_writer import BagWriter
from rotor_monitor.record.sample_sequence import CONFIRM, MAX_INDEX, YOUNG_RUN, SampleSequence
from rotor_monitor.record.topic_recorder import TWIN_TOPICS, TopicRecorder, twin_bag_writer
from rotor_sim.model.params import TwinParams, to_ros_yaml
from rotor_sim.ros.publisher_watch import GraphView
from rotor_sim.ros.topics import CLOCK, COIL_CURRENTS, DIAGNOSTICS, DISPLACEMENT, PER_SAMPLE_TOPICS
from support.bag_fixtures import read_with_rosbags
from support.twin_bags import T0, T, cdr, sample_msgs

N = 300  # clean samples per topic
SAMPLES_SHORT = 201  # a 0.2 s lockstep run at 1 kHz
C0 = TwinParams().amb.air_gap_m


def recorder(path) -> TopicRecorder:
    p = TwinParams()
    rec = TopicRecorder(twin_bag_writer(path, p, to_ros_yaml(p), source="test"), T)
    for topic, typ in TWIN_TOPICS.items():
        rec.add_topic(topic, typ)
    return rec


def stamped(topic: str, k: int, sec: int | None = None, nanosec: int | None = None, **point) -> bytes:
    """Sample k's message on ``topic`` with its stamp (or /clock's clock) overwritten."""
    msg = sample_msgs(k)[topic]
    st = msg.clock if topic == CLOCK else msg.header.stamp
    if sec is not None:
        st.sec = sec
    if nanosec is not None:
        st.nanosec = nanosec
    for name, value in point.items():
        setattr(msg.point, name, value)
    return cdr(msg)


def run(tmp_path, attack, topics=(DISPLACEMENT, COIL_CURRENTS)) -> tuple[dict, dict]:
    """N clean samples on every topic; after each clean sample k, ``attack(k)`` gives the hostile
    messages ([bytes]) sent on each of ``topics``.  Returns the recording summary and the number
    of messages sent per topic."""
    rec = recorder(tmp_path / "bag")
    sent: dict[str, int] = {}
    t = T0
    for k in range(N):
        for topic, msg in sample_msgs(k).items():
            if topic == DIAGNOSTICS and k % 100:
                continue
            t += 1000
            rec.on_message(topic, cdr(msg), t)
            sent[topic] = sent.get(topic, 0) + 1
            if topic in topics:
                for data in attack(k, topic):
                    t += 1000
                    rec.on_message(topic, data, t)
                    sent[topic] += 1
    rec.close()
    return rec.summary(), sent


def check_bag(tmp_path, sent: dict) -> dict:
    """The bag is readable by the project's reader and by rosbags, and holds every message sent."""
    bag = tmp_path / "bag"
    mine: dict[str, int] = {}
    for m in read_messages(bag):
        assert 0 <= m.publish_time_ns < 1 << 64 and m.log_time_ns >= T0
        mine[m.topic] = mine.get(m.topic, 0) + 1
    assert mine == sent
    msgs, types, counts = read_with_rosbags(bag)
    assert types == TWIN_TOPICS and counts == sent
    assert {t: len(v) for t, v in msgs.items()} == sent
    return json.loads(bag_metadata(bag)["custom_data"]["rotor_twin.recording"])


def assert_clean(summary: dict) -> None:
    """Every clean sample indexed, one run, nothing missing, the bitmap of N samples."""
    indexed = [t for t in summary["topics"] if t in PER_SAMPLE_TOPICS]
    assert len(indexed) == 6, indexed
    for topic in indexed:
        e = summary["topics"][topic]
        assert (e["unique_samples"], e["missing"], e["runs"], e["first_k"], e["last_k"]) == (N, 0, 1, 0, N - 1), e
        assert e["index_bytes"] <= 64, e  # N bits, doubled at most


def test_negative_stamp_is_recorded_with_its_receive_time_and_set_aside(tmp_path):
    summary, sent = run(tmp_path, lambda k, topic: [stamped(topic, k, sec=-1)] if k % 50 == 7 else [])
    assert_clean(summary)
    for topic in (DISPLACEMENT, COIL_CURRENTS):
        e = summary["topics"][topic]
        assert e["unindexed"] == {"negative_stamp": 6} and e["publish_time_replaced"] == 6, e
    assert summary["publish_time_replaced"] == 12 and summary["unindexed_total"] == 12
    assert check_bag(tmp_path, sent)["unindexed"] == summary["unindexed"]
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as fh:  # publish time = log time for the replaced ones
        pairs = [(m.log_time, m.publish_time) for _, ch, m in make_reader(fh).iter_messages()
                 if m.publish_time > T0 and ch.topic in (DISPLACEMENT, COIL_CURRENTS)]
    assert len(pairs) == 12 and all(lt == pt for lt, pt in pairs)


def test_stamp_at_the_end_of_int32_seconds_does_not_grow_the_bitmap(tmp_path):
    summary, sent = run(tmp_path, lambda k, topic: [stamped(topic, k, sec=2**31 - 1)] if k % 3 == 0 else [])
    assert_clean(summary)
    assert summary["topics"][DISPLACEMENT]["unindexed"] == {"beyond_index": 100}
    check_bag(tmp_path, sent)


def test_off_grid_and_invalid_nanosec_stamps_are_set_aside(tmp_path):
    def attack(k, topic):
        return [stamped(topic, k, nanosec=k * T % 1_000_000_000 + 7), stamped(topic, k, nanosec=2_000_000_000)]

    summary, sent = run(tmp_path, attack)
    assert_clean(summary)
    e = summary["topics"][DISPLACEMENT]
    assert e["unindexed"] == {"off_grid": N, "unparsable": N} and e["off_grid"] == N
    check_bag(tmp_path, sent)


def test_old_stamps_replayed_thousands_of_times_start_no_run(tmp_path):
    """A spoofer replaying old stamps (and the first samples, the look of a restart) between the
    live samples: no phantom run, no duplicate, nothing missing."""
    rng = random.Random(1)

    def attack(k, topic):
        if k < 20:
            return []
        return [stamped(topic, rng.randrange(k - 1)) for _ in range(10)] + [stamped(topic, 0)] * 5

    summary, sent = run(tmp_path, attack)
    assert_clean(summary)
    e = summary["topics"][DISPLACEMENT]
    assert e["duplicates"] == 0 and e["unindexed_total"] == (N - 20) * 15 > 4000, e
    assert set(e["unindexed"]) <= {"replayed", "unconfirmed_restart", "pending"}
    check_bag(tmp_path, sent)


def test_jump_ahead_adds_no_missing_samples(tmp_path):
    """One stamp far ahead (a minute, or a day: beyond the 10-minute bound) between live samples."""
    def attack(k, topic):
        return [stamped(topic, k + 60_000), stamped(topic, k + 86_400_000)] if k % 10 == 5 else []

    summary, sent = run(tmp_path, attack)
    assert_clean(summary)
    assert summary["topics"][DISPLACEMENT]["unindexed"] == {"unconfirmed_jump": 30, "far_ahead": 30}
    assert summary["missing_total"] == 0 and summary["newest_k"] == N - 1
    check_bag(tmp_path, sent)


def test_restart_is_still_a_new_run_and_a_gap_is_still_missing(tmp_path):
    """The evidence of a restart (time back to 0, then samples in order) and of a real loss (a gap,
    then the stream goes on from there) is still taken."""
    rec = recorder(tmp_path / "bag")
    t = T0
    for k in [*range(N), *range(N), *range(N + 100, N + 120)]:  # run 1; run 2; 100 samples lost
        t += 1000
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, k), t)
    rec.close()
    e = rec.summary()["topics"][DISPLACEMENT]
    assert (e["runs"], e["unique_samples"], e["missing"], e["duplicates"], e["unindexed"]) == (2, 2 * N + 20, 100, 0,
                                                                                              {})
    assert "2 runs of the simulator" in rec.drop_report()


def test_a_forged_sample_before_the_first_starts_no_second_run():
    """The attack of tests/ros/test_hostile_publisher.py: a message stamped one period ahead came
    before the simulator's sample 0.  Sample 0 then fills in front of the young run: one run, none missing."""
    s = SampleSequence(T)
    assert s.add(T, "forged").released == [(1, False, "forged")]
    assert s.add(0, 0).released == [(0, False, 0)]
    for k in range(1, 50):
        s.add(k * T, k)
    assert (s.runs, s.first_k, s.last_k, s.missing, s.unique) == (1, 0, 49, 0, 50)
    ahead = SampleSequence(T)  # forged stamps 20 ahead confirmed a jump first: the real ones still fill in front
    for k in range(20, 20 + CONFIRM + 12):
        ahead.add(k * T)
    assert all(ahead.add(k * T).released == [(k, False, None)] for k in range(20))
    assert (ahead.runs, ahead.first_k, ahead.missing) == (1, 0, 0)
    old = SampleSequence(T)  # a run past its first YOUNG_RUN samples: an earlier sample is a restart again
    for k in range(5, 5 + YOUNG_RUN + 1):
        old.add(k * T)
    assert old.add(0).held


def test_while_a_foreign_publisher_is_there_no_restart_or_jump_is_taken():
    """Forged stamps in order (old ones near 0, or far ahead) would confirm a phantom run or jump
    while the loop pauses; with a foreign publisher on the topic they are set aside instead."""
    s = SampleSequence(T)
    for k in range(100):
        s.add(k * T)
    s.suspect = True
    assert all(s.add(k * T).refused == "restart_while_foreign" for k in range(CONFIRM + 2))
    assert all(s.add(k * T).refused == "jump_while_foreign" for k in range(5000, 5000 + CONFIRM + 2))
    assert s.add(100 * T).released == [(100, False, None)]  # the run goes on
    assert (s.runs, s.missing, s.last_k) == (1, 0, 100)
    s.suspect = False
    assert s.add(0).held  # gone: a restart may be taken again


def test_a_new_run_releases_its_held_samples_once_confirmed():
    s = SampleSequence(T)
    for k in range(100):
        assert s.add(k * T, k).released == [(k, False, k)]
    assert s.add(99 * T).released == [(99, True, None)]  # a resend
    held = [s.add(k * T, ("run 2", k)) for k in range(CONFIRM - 1)]
    assert all(v.held and not v.released for v in held) and s.runs == 1
    s.add((CONFIRM - 2) * T, "resent")  # the candidate's newest again: a resend while it waits
    v = s.add((CONFIRM - 1) * T, ("run 2", CONFIRM - 1))
    assert v.new_run and s.runs == 2 and [p for _, _, p in v.released] == [("run 2", k) for k in range(CONFIRM)]
    assert s.duplicates == 2 and s.unindexed == {}


def test_bitmap_stays_bounded_under_random_garbage():
    rng = random.Random(7)
    s = SampleSequence(T)
    for k in range(2000):
        s.add(k * T)
        for _ in range(5):
            s.add(rng.choice([-rng.randrange(1 << 62), rng.randrange(1 << 62), MAX_INDEX * T,
                              rng.randrange(k + 1) * T + 1, rng.randrange(max(1, k - 20)) * T]))
    assert (s.unique, s.missing, s.runs, s.last_k) == (2000, 0, 1, 1999)
    assert len(s.bits) <= 512 and sum(s.unindexed_counts().values()) + s.duplicates == 10000


def test_bag_writer_never_raises_on_a_publish_time_mcap_cannot_hold(tmp_path):
    with BagWriter(tmp_path / "bag") as w:
        w.add_topic(DISPLACEMENT, TWIN_TOPICS[DISPLACEMENT])
        data = cdr(sample_msgs(1)[DISPLACEMENT])
        for pt in (-1, -(1 << 63), 1 << 64, 5):
            w.write(DISPLACEMENT, data, T0, pt)
        with pytest.raises(ValueError, match="log_time_ns"):
            w.write(DISPLACEMENT, data, -1, 5)  # the receive time is the recorder's own, not content
    assert w.replaced == {DISPLACEMENT: 3}
    assert [m.publish_time_ns for m in read_messages(tmp_path / "bag")] == [T0, T0, T0, 5]


def test_displacement_of_1e30_is_recorded_but_refused_by_the_summary(tmp_path):
    summary, sent = run(tmp_path, lambda k, topic: [stamped(topic, k, x=1e30)] if k % 10 == 0 else [],
                        topics=(DISPLACEMENT,))
    assert_clean(summary)
    assert summary["topics"][DISPLACEMENT]["duplicates"] == 30  # its stamp is fine: the recorder keeps it
    check_bag(tmp_path, sent)
    s = LoopSummary(C0)
    for k in range(100):
        s.add(k * 1e-3, 0.5 * C0, 0.0)
        s.add(k * 1e-3, 1e30, 0.0)
        s.add(k * 1e-3, 21 * C0, 0.0)
        s.add(k * 1e-3, math.nan, 0.0)
    t = s.totals()
    assert t["peak_rho"] == pytest.approx(0.5) and not t["rub"] and t["samples"] == 100
    assert t["refused_samples"] == {"beyond_air_gaps": 200, "non_finite": 100} and t["non_finite_samples"] == 100
    lc = LiveClassifier(C0)
    lc.add(0.0, 1e30, 0.0, 0.0, 0.0, 0.0)
    lc.add(0.0, 0.0, 0.0, math.inf, 0.0, 0.0)
    assert not lc.buf and lc.refused == {"beyond_air_gaps": 1, "non_finite": 1}


def test_monitor_callbacks_refuse_without_raising_and_count_one_run_per_restart():
    """The monitor node's displacement/velocity/shaft callbacks on a stand-in node (no DDS): hostile
    stamps and values change nothing but their counts; a restart is one new run."""
    from types import MethodType, SimpleNamespace

    from rotor_monitor.live.growth_watch import GrowthWatch
    from rotor_monitor.live.run_grade import GradeTracker
    from rotor_monitor.monitor_node import MonitorNode
    from rotor_sim.ros.topics import SHAFT, VELOCITY

    logs = []
    node = SimpleNamespace(summary=LoopSummary(C0), period_ns=T, stamps=SampleSequence(T), growth=GrowthWatch(),
                           params=TwinParams(), opt={"classify": False}, input=SimpleNamespace(sample=lambda: None),
                           outputs=SimpleNamespace(displacement=lambda msg: None), publish_growth=lambda stamp: None,
                           get_logger=lambda: SimpleNamespace(info=logs.append, error=logs.append), first_values={},
                           spin=[], grade=GradeTracker(C0, 5.0))
    for name in ("join", "take_displacement", "took", "refused", "restart_windows", "on_displacement", "on_velocity",
                 "on_shaft", "check_again"):
        setattr(node, name, MethodType(getattr(MonitorNode, name), node))

    def send(k, **kw):
        msgs = sample_msgs(k)
        for topic, cb in ((DISPLACEMENT, node.on_displacement), (VELOCITY, node.on_velocity),
                          (SHAFT, node.on_shaft)):
            m = msgs[topic]
            for attr, value in kw.items():
                setattr(m.header.stamp, attr, value)
            if topic == DISPLACEMENT:  # inside the air gap (sample_msgs' positions grow with k)
                m.point.x, m.point.y = 0.5 * C0 * math.cos(k), 0.5 * C0 * math.sin(k)
            cb(m)

    for _run in range(2):
        for k in range(N):
            send(k)
            send(k, sec=-1)
            send(k, sec=2**31 - 1)
            send(k, nanosec=k * T % 1_000_000_000 + 3)
            if k > 20:
                send(k // 2)  # an old stamp replayed
            m = sample_msgs(k)[DISPLACEMENT]
            m.point.x = 1e30
            node.on_displacement(m)
    t = node.summary.totals()
    assert t["simulator_runs"] == 2 and t["samples"] == 2 * N and t["peak_rho"] == pytest.approx(0.5)
    assert t["conflicting_samples"] == 0  # a replayed old stamp has its first values: no conflict
    assert t["sim_time_s"] == pytest.approx(2 * (N - 1) * T * 1e-9)
    assert t["refused_samples"]["beyond_air_gaps"] == 2 * N
    assert t["refused_samples"]["velocity_negative_stamp"] == 2 * N
    u = node.stamps.unindexed_counts()
    assert u["negative_stamp"] == u["beyond_index"] == u["off_grid"] == 2 * N and node.stamps.runs == 2
    assert len(logs) == 1 and "a new simulator run" in logs[0]
    m = sample_msgs(N - 1)[DISPLACEMENT]  # the newest sample again, with other values: a second publisher
    m.point.x, m.point.y = 0.9 * C0, 0.0
    node.on_displacement(m)
    assert node.summary.totals()["conflicting_samples"] == 1 and "second publisher" in logs[-1]


def test_short_of_names_the_topics_whose_last_samples_have_not_come(tmp_path):
    """The monitor's drain waits for these (while their publisher is there): a forged stamp ahead
    of the run does not make a topic look complete."""
    rec = recorder(tmp_path / "bag")
    assert set(rec.short_of(0)) == set(PER_SAMPLE_TOPICS)  # nothing yet
    for k in range(N):
        for topic, msg in sample_msgs(k).items():
            if topic != COIL_CURRENTS or k < N - 20:  # the controller's last 20 answers still on their way
                rec.on_message(topic, cdr(msg), T0 + k)
    rec.on_message(COIL_CURRENTS, stamped(COIL_CURRENTS, 0, sec=2**31 - 1), T0 + N)  # forged, far ahead
    assert rec.short_of(N - 1) == [COIL_CURRENTS]
    assert rec.short_of(N - 21) == []
    rec.close()


def test_a_foreign_publisher_seen_before_the_first_message_makes_the_sequence_suspect(tmp_path):
    """The controller holds its answers until the readers match, so the first message on the answers'
    topic may be an attacker's, stamped far ahead; the graph named the attacker before that message
    opened the topic: its samples in order must not confirm a jump (CI: 998,864 'missing' samples)."""
    p = TwinParams()
    rec = TopicRecorder(twin_bag_writer(tmp_path / "bag", p, to_ros_yaml(p), source="test"), T)
    rec.foreign(COIL_CURRENTS, {"gid": "01.02", "node": "/attacker"}, present_now=True)
    rec.add_topic(COIL_CURRENTS, TWIN_TOPICS[COIL_CURRENTS])
    far = 1_000_000
    for k in range(CONFIRM * 2):
        rec.on_message(COIL_CURRENTS, stamped(COIL_CURRENTS, k + far), T0 + k)
    for k in range(N):
        rec.on_message(COIL_CURRENTS, stamped(COIL_CURRENTS, k), T0 + 100 + k)
    rec.close()
    e = rec.summary()["topics"][COIL_CURRENTS]
    assert (e["first_k"], e["last_k"], e["missing"], e["runs"]) == (0, N - 1, 0, 1), e


VIEWS = {"expected": GraphView(True, False, False), "pending": GraphView(False, False, True),
         "foreign": GraphView(True, True, False), "foreign_alone": GraphView(False, True, False),
         "foreign_pending": GraphView(False, True, True), "expected_pending": GraphView(True, False, True)}


class Graph:
    """A node's view of one topic's publishers (``TwinNode.topic_view``), changed by the test."""

    def __init__(self, state: str):
        self.state, self.asked = state, 0

    def __call__(self, topic: str | None = None) -> GraphView:
        self.asked += 1
        return VIEWS[self.state]


def test_a_stream_in_order_before_the_simulator_is_not_its_run(tmp_path):
    """An attacker on the topic before the simulator starts sends samples in order from some k (CI:
    its own displacements fed back, k = 919, 920, ...); taken as the run, the simulator's sample 0
    later looked like a restart while a foreign publisher was on: its whole run was set aside.  The
    attacker's node not described yet when its first samples came (pending), they are held; once it
    is described as foreign they are refused, and the simulator's run is indexed from 0."""
    graph = Graph("pending")
    rec = recorder(tmp_path / "bag")
    rec.set_trust(graph)
    for k in range(919, 919 + 3 * CONFIRM):  # held while the graph does not say whose they are
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, k), T0 + k)
    assert rec.summary()["topics"][DISPLACEMENT]["unindexed"] == {"pending": 3 * CONFIRM}
    graph.state = "foreign_alone"  # described: the attacker's, and nobody else is on the topic
    for k in range(919 + 3 * CONFIRM, 919 + 4 * CONFIRM):
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, k), T0 + k)
    graph.state = "foreign_pending"  # the simulator appears, not described yet
    for k in range(3):
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, k), T0 + 1000 + k)
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, 1000 + k), T0 + 1000 + k)  # the attacker's, on
    graph.state = "foreign"  # described: expected, beside the attacker
    for k in range(3, N):
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, k), T0 + 1000 + k)
        rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, 1000 + k), T0 + 1000 + k)
    rec.close()
    e = rec.summary()["topics"][DISPLACEMENT]
    assert (e["first_k"], e["last_k"], e["missing"], e["runs"]) == (0, N - 1, 0, 1), e
    # the attacker's: before the simulator, beside it while its start was held (only a start at 0 can be the run
    # beside a foreign writer), and after (a jump while foreign)
    assert e["unindexed"] == {"start_while_foreign": 4 * CONFIRM + 3, "jump_while_foreign": N - 3}, e["unindexed"]


def test_a_jump_or_restart_is_confirmed_only_if_no_foreign_publisher_came_meanwhile():
    """The graph is polled twice a second: the fresh view at confirmation refuses what an attacker
    that came between two polls sent in order; with only the expected writer, or one the graph
    does not describe yet (a restarted simulator's first moments), the run is taken."""
    for state, taken in (("expected", True), ("pending", True), ("foreign", False)):
        graph = Graph("expected")
        s = SampleSequence(T)
        s.trust = graph
        for k in range(100):
            s.add(k * T)
        assert graph.asked == 1  # at the run's first sample only
        held = [s.add(k * T) for k in range(CONFIRM - 1)]  # a restart, held
        assert all(v.held for v in held)
        graph.state = state
        v = s.add((CONFIRM - 1) * T)
        assert (v.new_run, s.runs) == ((True, 2) if taken else (False, 1)), state
        if not taken:
            assert v.refused == "restart_while_foreign" and s.unindexed["restart_while_foreign"] == CONFIRM
        assert graph.asked == 3  # and at the hold and at the confirmation, not for every sample


def test_the_simulator_not_described_yet_loses_none_of_its_first_samples():
    """The usual start: the simulator's writer matched before its node's description came."""
    graph = Graph("pending")
    s = SampleSequence(T)
    s.trust = graph
    assert all(s.add(k * T, k).held for k in range(5))
    graph.state = "expected"
    v = s.add(5 * T, 5)
    assert v.released == [(k, False, k) for k in range(6)] and (s.first_k, s.last_k, s.missing) == (0, 5, 0)


def test_beside_a_foreign_publisher_a_start_near_0_waits_for_the_simulator():
    """An attacker alone sends the newest sample it saw, 0 before the run, again and again (CI:
    wrong_shape's /rotor/shaft); the simulator's first samples join them, and may come a few
    milliseconds before its writer is on the graph (CI: samples 0..9 lost once so): held, and
    taken from 0 once the simulator is described."""
    now = [0.0]
    graph = Graph("foreign_alone")
    s = SampleSequence(T, clock=lambda: now[0])
    s.trust = graph
    for _ in range(300):  # 1.5 s of the attacker's sample 0, alone
        now[0] += 0.005
        s.add(0, "attacker")
    assert s.last_k is None
    sim = [s.add(k * T, k) for k in range(10)]  # the simulator's, before its writer is on the graph
    assert all(v.held for v in sim[1:])  # (its 0: one more of the attacker's held 0, beyond the resends counted)
    now[0] += 0.3
    graph.state = "foreign"
    v = s.add(10 * T, 10)
    assert [k for k, _, _ in v.released] == list(range(11)) and (s.first_k, s.last_k, s.missing) == (0, 10, 0)


def test_a_stream_in_order_from_near_0_long_before_the_simulator_is_not_its_run():
    """An attacker alone streaming samples in order from 1 for 2 s is held (the graph cannot say it
    is not the simulator's start), and refused once the simulator is described: its samples went on
    in order long before; the simulator's next samples start the run."""
    now = [0.0]
    graph = Graph("foreign_alone")
    s = SampleSequence(T, clock=lambda: now[0])
    s.trust = graph
    for k in range(1, 401):  # 2 s at 200 per second
        now[0] += 0.005
        assert s.add(k * T, "attacker").held
    graph.state = "foreign"
    v = s.add(3 * T, 3)  # the simulator's (its 0..2 went, out of the attacker's order)
    assert s.unindexed["start_while_foreign"] == 400 and v.released == [(3, False, 3)]
    assert all(s.add(k * T, k).released == [(k, False, k)] for k in range(4, 50))
    assert s.add(401 * T, "attacker").refused == "jump_while_foreign"


def test_a_held_start_is_asked_about_again_without_a_next_sample(tmp_path):
    """A 0.2 s lockstep run can end while the graph still has not described the simulator's writer:
    the recorder's tick asks again, and at the end a start held only for that is taken (CI: a short
    run's 201 samples all 'pending'); beside a foreign publisher it is not."""
    for end_view, taken in (("expected", True), ("pending", True), ("foreign_pending", False)):
        graph = Graph("pending")
        rec = recorder(tmp_path / f"bag-{end_view}")
        rec.set_trust(graph)
        for k in range(SAMPLES_SHORT):
            rec.on_message(DISPLACEMENT, stamped(DISPLACEMENT, k), T0 + k)
        rec.tick()  # still pending: still held
        assert rec.summary()["topics"][DISPLACEMENT]["unindexed"] == {"pending": SAMPLES_SHORT}
        graph.state = end_view
        if end_view == "expected":
            rec.tick()  # described now: taken without another sample
            assert rec.sequences[DISPLACEMENT].last_k == SAMPLES_SHORT - 1
        rec.close()
        e = rec.summary()["topics"][DISPLACEMENT]
        if taken:
            assert (e["first_k"], e["last_k"], e["missing"], e["unindexed"]) == (0, SAMPLES_SHORT - 1, 0, {}), e
        else:
            assert e["last_k"] is None and e["unindexed"] == {"start_while_foreign": SAMPLES_SHORT}, e


def test_a_stream_far_ahead_beside_the_expected_writer_waits_for_the_graph():
    """CI: the controller on the graph, an attacker's answers stamped k = 581, 582, ... came first,
    its node not described yet; confirmed as a jump, they were the run, and the controller's answer
    0 a restart while foreign.  A run's first samples past FREE_GAP now wait for a graph with nobody
    undescribed on it."""
    graph = Graph("expected")
    s = SampleSequence(T)
    s.trust = graph
    graph.state = "expected_pending"  # the controller described, the attacker not yet
    assert all(s.add(k * T).held for k in range(581, 581 + 2 * CONFIRM))
    graph.state = "foreign"
    assert s.add((581 + 2 * CONFIRM) * T).refused == "start_while_foreign"
    assert s.add(0).released == [(0, False, None)]
    assert s.unindexed == {"start_while_foreign": 2 * CONFIRM + 1}
