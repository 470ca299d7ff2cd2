"""The monitor records a lockstep run: the bag, read back with the independent ``rosbags`` reader,
holds every topic with its type, the samples 0..N the simulator published exactly once each, with
the values the nodes published (the offline sampled-data reference, as in test_twin_lockstep,
and the PD law of each sample bit for bit); the .rrd passes ``rerun rrd verify`` with one row per
sample; a replay of the bag into a fresh monitor reproduces the recorded counts and the live
classification, window for window.

Two things of DDS shape the run.  Reliable topics deliver in order: a sample lost on the way
(the monitor's receive queue overflowing while the 2 shared cores are busy) holds back every
later one until the writer repairs it, at its next heartbeat; a simulator that exits first
(at its ``duration_s``) never repairs it, and the tail after the gap is lost.  So the simulator
here runs on past sample N and is stopped once the monitor's bag holds 0..N on every topic
(the lockstep loop runs at nice 10: the monitor, which it does not wait for, gets the CPU
first).  And /amb/coil_currents is published by the controller with a history of only 100
samples: a monitor more than 0.1 s behind loses answers there, and counts them as missing; the
answers are checked against the PD law (exactly) and their count against what it reported.
One lockstep run (module fixture) serves every test here.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector, pole_currents
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.cli.to_rerun import convert
from rotor_monitor.record.bag_recovery import bag_metadata, scan_mcap
from rotor_monitor.record.topic_recorder import RECORDED_TOPICS
from rotor_sim.model.params import to_ros_yaml
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import POLE_NAMES, ns_from_stamp
from rotor_sim.ros.topics import CLOCK, COIL_CURRENTS, CONTACT, DIAGNOSTICS, DISPLACEMENT, SHAFT, VELOCITY
from support import rrd_tools
from support.bag_fixtures import read_with_rosbags
from support.ros_harness import CONTROLLER, MONITOR, SIM, Nodes, Recorder, fresh_domain_id, ros_env

pytestmark = pytest.mark.ros
N = 2000
#: short classification windows, so that the 2 s run gets a dozen verdicts to compare after a replay
CLASSIFY = {"window_rev": 32.0, "hop_rev": 8.0}
#: the simulator's periodic topics
SIM_TOPICS = frozenset({DISPLACEMENT, VELOCITY, CLOCK, SHAFT, CONTACT})
CURRENTS = COIL_CURRENTS


def stamp_of(msg) -> int:
    return ns_from_stamp(msg.clock if hasattr(msg, "clock") else msg.header.stamp)


def values(topic: str, m) -> tuple:
    """The payload of a sample, from an rclpy message or a rosbags one (same field names)."""
    if topic == CLOCK:
        return (stamp_of(m),)
    if topic == DISPLACEMENT:
        return (m.point.x, m.point.y, m.point.z, m.header.frame_id)
    if topic == VELOCITY:
        return (m.vector.x, m.vector.y, m.vector.z)
    if topic == CONTACT:
        f = m.wrench.force
        return (f.x, f.y, f.z)
    return (tuple(m.name), tuple(m.position), tuple(m.velocity), tuple(m.effort))


def start_niced(procs: Nodes, node: str, params: Path) -> None:
    """A loop node at nice 10 (lockstep results do not depend on timing)."""
    procs.start(node, params, prefix=["nice", "-n", "10"])


def wait_subscribed(rec: Recorder, counts: dict[str, int], timeout: float = 30.0) -> bool:
    return rec.wait_for(lambda r: all(r.node.count_subscribers(t) >= n for t, n in counts.items()), timeout)


def on_disk(bag: Path, topics, n: int) -> bool:
    """The (still open) bag holds at least ``n`` messages of each topic in its closed chunks."""
    rep = scan_mcap(bag / "bag_0.mcap")
    return all(rep.per_topic.get(t, 0) >= n for t in topics)


def prefix(msgs, topic: str, T: int) -> list[int]:
    """The sample numbers k of the messages of ``topic``, in the bag's order."""
    return [stamp_of(m) // T for _, m in msgs[topic]]


read_bag = read_with_rosbags


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bag_twin")
    domain = fresh_domain_id()
    procs = Nodes(ros_env(domain), tmp)
    rec = None
    try:
        p = preset("default")
        params = procs.params(p, {
            # histories that hold the whole run: lockstep does not wait for the monitor, which may lag
            # behind on a loaded machine (what it does then is the subject of docs/RECORDING.md)
            SIM: {"lockstep": True, "duration_s": 20 * N * p.control_period_s, "wait_subscribers": 2,
                          "qos_depth": 4 * N},
            MONITOR: {"record_dir": str(tmp / "bag"), "rerun": "save", "rerun_file": str(tmp / "twin.rrd"),
                              "summary_file": str(tmp / "monitor.json"), "qos_depth": 4 * N, **CLASSIFY}})
        rec = Recorder(domain, {})  # for its view of the graph only
        procs.start(MONITOR, params)
        start_niced(procs, CONTROLLER, params)
        # the monitor subscribed to everything before the simulator starts (the simulator itself
        # waits for 2 readers of /rotor/displacement and /rotor/velocity: controller and monitor)
        assert wait_subscribed(rec, {**{t: 1 for t in SIM_TOPICS}, DISPLACEMENT: 2, VELOCITY: 2,
                                     CURRENTS: 1}), procs.log(MONITOR)
        start_niced(procs, SIM, params)
        # the bag on disk (chunks are closed every record_flush_s) holds 0..N on every topic: stop the loop
        assert rec.wait_for(lambda r: on_disk(tmp / "bag", [*SIM_TOPICS, CURRENTS], N + 1), 120, poll=0.5), \
            scan_mcap(tmp / "bag" / "bag_0.mcap").describe()
        for name in (SIM, CONTROLLER):
            procs.kill(name, signal.SIGINT)
        time.sleep(1.0)
        code = procs.kill(MONITOR, signal.SIGINT)  # a clean stop: the bag is finished with its summary
        yield SimpleNamespace(tmp=tmp, p=p, bag=tmp / "bag", rrd=tmp / "twin.rrd", procs=procs,
                              code=code, log=procs.log(MONITOR),
                              summary=json.loads((tmp / "monitor.json").read_text()))
    finally:
        procs.stop_all()
        if rec is not None:
            rec.close()
        assert procs.all_gone()


def test_every_topic_with_its_type_and_every_sample_once(run):
    assert run.code == 0, run.log
    msgs, types, counts = read_bag(run.bag)
    assert types == RECORDED_TOPICS
    T = round(1e9 / run.p.controller.rate_hz)
    for topic in SIM_TOPICS:
        ks = prefix(msgs, topic, T)
        assert ks == list(range(len(ks))) and len(ks) > N, f"{topic}: samples 0..N and on, once each, in order"
        assert counts[topic] == len(ks)  # metadata.yaml agrees
    answers = prefix(msgs, CURRENTS, T)
    assert answers == sorted(set(answers)) and answers[-1] >= N
    rec = run.summary["recording"]
    assert counts[CURRENTS] == answers[-1] + 1 - rec["missing"][CURRENTS]
    assert counts[DIAGNOSTICS] == len(msgs[DIAGNOSTICS]) >= 2
    assert scan_mcap(run.bag / "bag_0.mcap").complete


def test_values_are_what_the_nodes_published(run):
    msgs, _, _ = read_bag(run.bag)
    # the orbit is the offline sampled-data reference (as in test_twin_lockstep), samples 0..N
    disp = [values(DISPLACEMENT, m)[:2] for _, m in msgs[DISPLACEMENT][: N + 1]]
    vel = [values(VELOCITY, m)[:2] for _, m in msgs[VELOCITY][: N + 1]]
    got = np.hstack([np.array(disp), np.array(vel)])
    ref_traj = simulate_sampled(run.p, n_periods=N)
    ref = ref_traj.state
    err = np.abs(got - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert np.all(err <= 1e-12), err
    # this preset does not rub (peak r/c0 0.5): every contact force is an exact zero
    assert np.hypot(ref[:, 0], ref[:, 1]).max() < run.p.amb.air_gap_m
    assert all(values(CONTACT, m) == (0.0, 0.0, 0.0) for _, m in msgs[CONTACT][: N + 1])
    shaft = np.array([(m.position[0], m.velocity[0]) for _, m in msgs[SHAFT][: N + 1]])
    assert np.allclose(shaft[:, 0], ref_traj.phase, rtol=1e-12, atol=1e-9)
    assert np.all(shaft[:, 1] == ref_traj.omega)
    # the controller's answers: the PD law of the sample they answer, bit for bit
    G = law_vector(run.p)
    T = round(1e9 / run.p.controller.rate_hz)
    for _, m in msgs[CURRENTS]:
        k = stamp_of(m) // T
        if k <= N:
            assert tuple(m.effort) == tuple(pole_currents(got[k], G)), k
        assert tuple(m.name) == POLE_NAMES
    # receive times are increasing wall-clock times, publish times the header stamps
    log_times = [t for t, _ in msgs[DISPLACEMENT]]
    assert log_times == sorted(log_times) and log_times[0] > 1.6e18


def test_the_run_parameters_are_in_the_bag(run):
    custom = bag_metadata(run.bag)["custom_data"]
    assert json.loads(custom["rotor_twin.params"]) == run.p.to_dict()
    records = {m.name: m.metadata for m in scan_mcap(run.bag / "bag_0.mcap").metadata}
    assert records["rotor_twin_params"]["params.yaml"] == to_ros_yaml(run.p)
    recording = json.loads(custom["rotor_twin.recording"])
    assert recording["missing"] == run.summary["recording"]["missing"]  # the counts the monitor reported
    assert all(recording["missing"][t] == 0 for t in SIM_TOPICS)


def test_monitor_reports_counts_and_no_drops(run):
    rec = run.summary["recording"]
    _, _, counts = read_bag(run.bag)
    assert {t: rec["missing"][t] for t in SIM_TOPICS} == {t: 0 for t in SIM_TOPICS}
    for topic in [*SIM_TOPICS, CURRENTS]:
        e = rec["topics"][topic]
        assert e["received"] == counts[topic] and e["duplicates"] == 0 and e["first_k"] == 0
        assert e["received"] + e["missing"] == e["last_k"] + 1
    assert "recording" in run.log and "missing samples:" in run.log


def test_rrd_verifies_with_a_row_per_sample(run):
    res = rrd_tools.verify(run.rrd)
    assert res.returncode == 0, res.stdout + res.stderr
    entities = rrd_tools.stats_entities(run.rrd)
    assert {"/displacement/x", "/displacement/y", "/displacement/air_gap", "/rho/value", "/rho/air_gap",
            "/orbit/stator", "/orbit/path", "/orbit/rotor", "/currents", "/rub/force"} <= entities
    rows = rrd_tools.rows(run.rrd)
    got = {t: e["received"] for t, e in run.summary["recording"]["topics"].items()}  # the run's length
    assert got[DISPLACEMENT] > N
    for entity, comp, topic in [("/displacement/x", "Scalars:scalars", DISPLACEMENT),
                                ("/displacement/y", "Scalars:scalars", DISPLACEMENT),
                                ("/rho/value", "Scalars:scalars", DISPLACEMENT),
                                ("/orbit/rotor", "Points2D:positions", DISPLACEMENT),
                                ("/rub/force", "Scalars:scalars", CONTACT),
                                ("/currents", "Scalars:scalars", CURRENTS)]:
        assert rows[(entity, comp)] == got[topic], entity
    assert rows[("/orbit/stator", "LineStrips2D:strips")] == 1
    assert run.summary["recording"]["rerun_rows"]["/displacement/x"] == got[DISPLACEMENT]


def test_to_rerun_gives_the_live_rows(run, tmp_path):
    out = tmp_path / "converted.rrd"
    sent = convert(run.bag, out)
    assert rrd_tools.verify(out).returncode == 0
    live, offline = rrd_tools.rows(run.rrd), rrd_tools.rows(out)
    for key in [("/displacement/x", "Scalars:scalars"), ("/rub/force", "Scalars:scalars"),
                ("/orbit/rotor", "Points2D:positions"), ("/currents", "Scalars:scalars")]:
        assert offline[key] == live[key], key
    assert sent["/displacement/x"] == live[("/displacement/x", "Scalars:scalars")] > N


def test_replay_into_a_fresh_monitor_reproduces_the_counts(run, tmp_path):
    domain = fresh_domain_id()
    env = ros_env(domain)
    procs = Nodes(env, tmp_path)
    try:
        params = procs.params(run.p, {
            MONITOR: {"record_dir": str(tmp_path / "replayed"), "rerun": "off", "qos_depth": 4 * N,
                              "summary_file": str(tmp_path / "monitor.json"), **CLASSIFY}})
        procs.start(MONITOR, params)
        res = subprocess.run([sys.executable, "-m", "rotor_monitor.cli.main", "replay", str(run.bag), "--rate", "1",
                              "--wait", "60", "--domain-id", str(domain)], env=env, capture_output=True, text=True,
                             timeout=180)
        assert res.returncode == 0, res.stdout + res.stderr
        assert procs.kill(MONITOR, signal.SIGINT) == 0, procs.log(MONITOR)
    finally:
        procs.stop_all()
    assert procs.all_gone()
    _, _, original = read_bag(run.bag)
    msgs, types, replayed = read_bag(tmp_path / "replayed")
    assert types == RECORDED_TOPICS
    for topic in [*SIM_TOPICS, CURRENTS]:
        assert replayed[topic] == original[topic], topic
    assert replayed[DIAGNOSTICS] >= original[DIAGNOSTICS]  # the bag's and the new monitor's own
    fresh = json.loads((tmp_path / "monitor.json").read_text())
    summary = fresh["recording"]
    assert summary["missing"] == run.summary["recording"]["missing"]  # the same holes (/amb/coil_currents), no more
    # the same classification as the live run: every window's verdict, its changes and its confidence
    live, replayed_cls = run.summary["classification"], fresh["classification"]
    assert sum(live["window_counts"].values()) >= 8, live  # not vacuous: a dozen windows in 2 s at 410 rad/s
    assert replayed_cls == live
    assert f"{original[DISPLACEMENT]}" in res.stdout  # the replay's own count per topic
