"""Kill the simulator with SIGKILL: the controller and the monitor report the stale input on
/diagnostics; restart it: both report the recovery and the loop runs again from sample 0.

The loop runs in lockstep, so both simulator runs are the same deterministic run from rest.
That makes "the loop runs again" exact: the controller's answers to the second run equal, sample
for sample, its answers to the first (no half-paired sample of the old run leaks into the new
one).  The monitor restarts its classifier window when simulated time goes back (the old window
would otherwise ignore every sample until t passes the first run's end), and its recorder keeps
recording: the bag holds both runs.
"""

from __future__ import annotations

import json
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rotor_monitor.record.bag_recovery import bag_metadata
from rotor_monitor.record.sample_sequence import CONFIRM
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, DISPLACEMENT, MOTION, VELOCITY
from sensor_msgs.msg import JointState
from support.bag_fixtures import read_with_rosbags
from support.ros_harness import CONTROLLER, MONITOR, SIM

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
STALE_AFTER_S = 1.0  # the default: twice lockstep_resend_s, the pause of an unanswered first sample
N_RUN = 2000  # samples per simulator run (2 s simulated; 32-rev classifier windows of 1.34 s at 150 rad/s)
# Reporting bound: stale_after_s, plus the 0.1 s checking timer, plus delivery.  A node process
# on this shared 2-core machine can be descheduled for a while: in CI both nodes' reports once came
# 2.2 and 3.3 s after the kill, together, on a loaded moment (the watch is a timer of the node's own
# executor, which waits for the machine).  3 s of slack keeps the bound a statement about the watch
# (a report that waited for some later event, the restart or the 10 s of waiting below, fails it).
REPORT_BOUND_S = STALE_AFTER_S + 3.0


def inputs(rec, hw: str, level: int):
    """(arrival index, status) of the ``<node>: input`` statuses of ``hw`` at ``level``."""
    return [(i, s) for i, a in enumerate(rec.get(DIAGNOSTICS)) for s in a.status
            if s.hardware_id == hw and s.name == f"{hw}: input" and s.level == level]


def runs(msgs):
    """The answers split where the stamps go back (the new run): two dicts stamp -> currents."""
    out, newest = [{}], -1
    for m in msgs:
        ns = ns_from_stamp(m.header.stamp)
        if ns < newest:
            out.append({})
        newest = ns  # within a run the stamps only go up (a resend repeats one)
        out[-1].setdefault(ns, tuple(m.effort))
    return out


def test_stale_reported_and_recovered_after_sim_restart(ros):
    p = preset("pd").replace(rotor={"spin_speed_rad_s": 150.0})
    bag = ros.tmp / "bag"
    params = ros.nodes.params(p, {
        # 3 subscribers: the controller, the monitor and this test's recorder (so it misses no sample)
        SIM: {"lockstep": True, "wait_subscribers": 3},
        CONTROLLER: {"stale_after_s": STALE_AFTER_S},
        MONITOR: {"stale_after_s": STALE_AFTER_S, "record_dir": str(bag), "rerun": "off",
                          "summary_file": str(ros.tmp / "summary.json"),
                          "window_rev": 32.0, "hop_rev": 8.0, "summary_period_s": 0.2}})
    # The timed reports on /diagnostics get a recorder of their own (its own DDS participant and
    # executor thread).  Taken by one recorder with the 1 kHz sample streams, they queued behind
    # the backlog of those streams on a loaded machine: a stale report the controller stamped
    # 1.13 s after the kill was taken 2.23 s after it, another 1.8 s after its stamp.
    diag = ros.recorder({DIAGNOSTICS: DiagnosticArray})
    rec = ros.recorder({COIL_CURRENTS: JointState, DISPLACEMENT: PointStamped, VELOCITY: Vector3Stamped,
                        MOTION: DiagnosticArray})
    ros.nodes.start(CONTROLLER, params)
    ros.nodes.start(MONITOR, params)
    # started before the simulator, for longer than stale_after_s: waiting, not stale
    assert diag.wait_for(lambda r: any(s.hardware_id == MONITOR for a in r.get(DIAGNOSTICS)
                                      for s in a.status), 30), ros.nodes.log(MONITOR)
    time.sleep(1.5 * STALE_AFTER_S)
    # the recorder has discovered the controller's answers before the first sample is answered
    assert rec.wait_for(lambda r: r.node.count_publishers(COIL_CURRENTS) >= 1, 20)
    ros.nodes.start(SIM, params)
    assert rec.wait_for(lambda r: len(r.get(COIL_CURRENTS)) >= N_RUN + 10, 40, poll=0.5), ros.nodes.log(SIM)
    for hw in (CONTROLLER, MONITOR):
        assert not inputs(diag, hw, DiagnosticStatus.ERROR), f"{hw} reported stale before the simulator ran"
    assert rec.wait_for(lambda r: len(r.get(MOTION)) >= 2, 20), "the monitor classified nothing"

    # -- kill: both report stale input, naming the topic, within the bound ----------------
    n_diag = len(diag.get(DIAGNOSTICS))
    t_kill = time.monotonic()
    ros.nodes.kill(SIM)
    delays, stamped = {}, {}  # received here, s after the kill / the report's stamp (simulated time, s)
    for hw in (CONTROLLER, MONITOR):
        assert diag.wait_for(lambda r, hw=hw: any(i >= n_diag for i, _ in inputs(r, hw, DiagnosticStatus.ERROR)),
                             10), f"{hw}: no stale ERROR on {DIAGNOSTICS}:\n" + ros.nodes.log(hw)
        i, status = inputs(diag, hw, DiagnosticStatus.ERROR)[0]
        received_at, msg = diag.get_timed(DIAGNOSTICS)[i]
        delays[hw] = round(received_at - t_kill, 3)
        stamped[hw] = round(ns_from_stamp(msg.header.stamp) * 1e-9, 3)
        assert "stale" in status.message and DISPLACEMENT in status.message, status.message
    assert max(delays.values()) <= REPORT_BOUND_S, f"received {delays} s after the kill, stamped {stamped} s (sim time)"
    assert rec.drained(COIL_CURRENTS) and rec.drained(MOTION)
    motion_run1 = len(rec.get(MOTION))
    time.sleep(1.2)  # over a second of silence: each node logs the change once and repeats the status at 1 Hz
    for node in (CONTROLLER, MONITOR):
        assert ros.nodes.log(node).count("stale input") == 1, ros.nodes.log(node)

    # -- restart: both recover, the loop runs again from sample 0 --------------------------
    n_diag = len(diag.get(DIAGNOSTICS))
    ros.nodes.start(SIM, params, name="sim2")
    for hw in (CONTROLLER, MONITOR):
        assert diag.wait_for(lambda r, hw=hw: any(i >= n_diag for i, _ in inputs(r, hw, DiagnosticStatus.OK)), 40), \
            f"{hw}: no recovery on {DIAGNOSTICS}"
        ok = [s for i, s in inputs(diag, hw, DiagnosticStatus.OK) if i >= n_diag][0]
        assert "recovered" in ok.message
    end_ns = (N_RUN - 1) * 1_000_000
    assert rec.wait_for(lambda r: len(rs := runs(r.get(COIL_CURRENTS))) == 2 and max(rs[1]) >= end_ns,
                        40, poll=0.5), ros.nodes.log("sim2")
    both = runs(rec.get(COIL_CURRENTS))
    assert len(both) == 2, f"{len(both)} runs in the answers"
    run1, run2 = both
    assert min(run2) == 0, "the restarted simulator starts at sample 0"
    # The comparison is on the answers this test's recorder has in both runs.  When the loaded
    # machine lets the recorder fall more than the controller's 1000-deep history behind, it loses
    # some (reliable keep-last); the loop itself lost none (lockstep: the simulator reached N_RUN).
    common = sorted(set(run1) & set(run2))
    assert len(common) >= N_RUN // 2, (len(run1), min(run1), max(run1), len(run2), max(run2))
    diff = [k for k in common if run1[k] != run2[k]]
    assert not diff, f"{len(diff)} answers of the new run differ from the first run's, first at {diff[0]} ns"
    # the monitor's live classifier works on the new run: the dead simulator sends nothing, so every
    # classification after the first run's is the new run's (its first window may end later than the first
    # run's last one: in CI its first samples were held, and it ended at 2.2 s against 2.013 s)
    assert rec.wait_for(lambda r: len(r.get(MOTION)) > motion_run1, 20), \
        "no classification of the new run" + ros.nodes.log(MONITOR)
    for node, text in ((CONTROLLER, "pending samples dropped"), (MONITOR, "classifier window restarted")):
        assert text in ros.nodes.log(node), ros.nodes.log(node)

    # -- the recording went on through both runs ------------------------------------------
    # stop once the monitor itself (its summary's newest stamp) has the new run up to N_RUN: on a
    # loaded machine it can lag behind this test's recorder by seconds
    def monitor_has_run2(r):
        seen = [float(v.value) for a in r.get(DIAGNOSTICS)[n_diag:] for st in a.status
                if st.name == "rotor_monitor: motion" for v in st.values if v.key == "last_sample_s"]
        return bool(seen) and seen[-1] >= end_ns * 1e-9

    assert diag.wait_for(monitor_has_run2, 60, poll=0.2), "the monitor did not get the new run's samples"
    ros.nodes.kill("sim2", signal.SIGINT)  # the simulator first: it waits for its readers' acks
    assert rec.drained(DISPLACEMENT)
    ros.nodes.stop_all()
    msgs, _, counts = read_with_rosbags(bag)
    stamps = [ns_from_stamp(m.header.stamp) for _, m in msgs[DISPLACEMENT]]
    assert stamps.count(0) >= 2, "the bag does not hold the second run's start"
    back = [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]]
    # the first run up to where the monitor had got when the simulator was killed (what was still in
    # flight to it died with the simulator's writer: a few hundred samples on a loaded machine)
    assert len(back) == 1 and stamps[back[0] - 1] >= N_RUN // 2 * 1_000_000, back
    assert len(stamps) - back[0] >= N_RUN, "the bag stops short in the second run"
    log_times = [t for t, _ in msgs[DISPLACEMENT]]
    assert log_times == sorted(log_times)  # log time (receive time) keeps going forward
    # the monitor's counts: two runs, the second run's samples not taken for duplicates of the first's
    counted = json.loads(bag_metadata(bag)["custom_data"]["rotor_twin.recording"])["topics"][DISPLACEMENT]
    assert counted["runs"] == 2 and counted["received"] == len(stamps), counted
    # the dead simulator's last samples, still in flight, can arrive between the new one's first: the
    # recorder then sets those first few aside (a restart is confirmed by samples in order, so that
    # replayed old stamps never start a phantom run; docs/RECORDING.md), counted by reason, never lost
    aside = sum(n for r, n in counted.get("unindexed", {}).items() if r.startswith("unconfirmed_"))
    assert aside <= 4 * CONFIRM, counted.get("unindexed")
    assert counted["unique_samples"] + aside == len(set(stamps[:back[0]])) + len(set(stamps[back[0]:])), counted
    assert counted["unique_samples"] + counted["duplicates"] + aside == len(stamps), counted
    # the run summary: both runs, their simulated times added (the samples are the bag's, in its order)
    summary = json.loads((ros.tmp / "summary.json").read_text())
    run_times_s = (stamps[back[0] - 1] - stamps[0] + stamps[-1] - stamps[back[0]]) * 1e-9
    assert summary["simulator_runs"] == 2 and summary["sim_time_s"] == pytest.approx(run_times_s, abs=1e-9), summary
    print(f"stale reported after {delays} s; {len(common)} answers of the two runs compared")
