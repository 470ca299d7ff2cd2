"""The command line around recording (no DDS): ``rotor-twin run`` refuses to write over an earlier
run's bag or .rrd before anything starts; ``to-rerun`` converts a bag; ``replay`` and ``to-rerun``
refuse a truncated bag with the recovery hint; the monitor's options reach the nodes."""

from __future__ import annotations

import math
import os
import sys

import pytest
from rotor_monitor.cli import main as twin_cli
from rotor_monitor.cli import run as cli_run
from rotor_monitor.live.loop_summary import MAX_RHO
from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.ros.topics import CLOCK, DISPLACEMENT, SHAFT
from support import rrd_tools
from support.twin_bags import T, sample_msgs, write_bag


def test_run_refuses_an_existing_bag_before_starting(tmp_path, capsys):
    out = tmp_path / "run"
    write_bag(out / "bag", 3)
    assert twin_cli.main(["run", "--duration", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "already holds a bag" in err and "choose another --out" in err
    assert not (out / "params.yaml").exists() and not (out / "logs").exists()  # nothing started


def test_run_refuses_an_existing_rrd(tmp_path):
    (tmp_path / "twin.rrd").write_bytes(b"")
    with pytest.raises(ParameterError, match="twin.rrd exists"):
        cli_run.check_outputs_free(tmp_path, record=True, rerun="save")
    cli_run.check_outputs_free(tmp_path, record=True, rerun="off")  # not written: fine


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_run_refuses_an_unwritable_out(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    with pytest.raises(ParameterError, match="cannot write"):
        cli_run.prepare_out_dir(ro / "x")


def test_monitor_options_of_a_run(tmp_path):
    opts = cli_run.node_options(tmp_path, 1.0, True, 1.0, 0.0)
    mon = opts["rotor_monitor"]
    assert mon["record_dir"] == str(tmp_path / "bag") and mon["rerun"] == "save"
    assert mon["rerun_file"] == str(tmp_path / "twin.rrd") and mon["nice"] == 0  # lockstep: the loop yields
    assert cli_run._niced("rotor_sim", True, True) == ["nice", "-n", "10"]
    assert not cli_run._niced("rotor_sim", False, True) and not cli_run._niced("rotor_monitor", True, True)
    assert cli_run.node_options(tmp_path, 1.0, False, 1.0, 0.0)["rotor_monitor"]["nice"] == 10
    off = cli_run.node_options(tmp_path, 1.0, True, 1.0, 0.0, record=False, rerun="off")["rotor_monitor"]
    assert "record_dir" not in off and off["rerun"] == "off" and off["rerun_file"] == ""


def test_the_monitor_records_every_twin_topic_by_default():
    from rotor_monitor.monitor_node import OPTIONS
    from rotor_monitor.record.topic_recorder import RECORDED_TOPICS

    default = {o.name: o.default for o in OPTIONS}["record_topics"]
    assert default.split(",") == list(RECORDED_TOPICS)


def test_to_rerun_converts_a_bag(tmp_path, capsys):
    write_bag(tmp_path / "bag", 400)
    assert twin_cli.main(["to-rerun", str(tmp_path / "bag"), "--out", str(tmp_path / "b.rrd")]) == 0
    out = capsys.readouterr().out
    assert rrd_tools.verify(tmp_path / "b.rrd").returncode == 0
    rows = rrd_tools.rows(tmp_path / "b.rrd")
    # the fixture's orbit grows with k: what lies beyond 20 air gaps is refused, as the live monitor does
    c0 = TwinParams().amb.air_gap_m
    inside = sum(math.hypot(m.point.x, m.point.y) <= MAX_RHO * c0
                 for m in (sample_msgs(k)[DISPLACEMENT] for k in range(400)))
    assert 0 < inside < 400 and rows[("/displacement/x", "Scalars:scalars")] == inside
    assert f"({inside} samples, 400 current rows" in out and f"{400 - inside} messages not drawn" in out
    # as run: an existing recording is not written over, unless asked
    assert twin_cli.main(["to-rerun", str(tmp_path / "bag"), "--out", str(tmp_path / "b.rrd")]) == 2
    assert "--force" in capsys.readouterr().err
    assert twin_cli.main(["to-rerun", str(tmp_path / "bag"), "--out", str(tmp_path / "b.rrd"), "--force"]) == 0
    assert rows[("/currents", "Scalars:scalars")] == 400


def test_truncated_bag_is_refused_with_the_recovery_hint(tmp_path, capsys):
    write_bag(tmp_path / "bag", 2000, chunk_size=8192)
    f = tmp_path / "bag" / "bag_0.mcap"
    os.truncate(f, f.stat().st_size - 40_000)
    for argv in (["replay", str(tmp_path / "bag"), "--wait", "0"], ["to-rerun", str(tmp_path / "bag")]):
        assert twin_cli.main(argv) == 2
        err = capsys.readouterr().err
        assert "truncated" in err and "complete chunks" in err and f"rotor-twin bag recover {tmp_path / 'bag'}" in err
    assert not (tmp_path / "bag.rrd").exists()


def test_replay_checks_its_arguments(tmp_path, capsys):
    write_bag(tmp_path / "bag", 5)
    assert twin_cli.main(["replay", str(tmp_path / "bag"), "--rate", "0"]) == 2
    assert twin_cli.main(["replay", str(tmp_path / "bag"), "--topics", "/nope"]) == 2
    assert "not in the bag" in capsys.readouterr().err
    assert twin_cli.main(["replay", str(tmp_path / "missing")]) == 2


@pytest.mark.ros
def test_monitor_node_refuses_an_existing_bag(ros):
    from rotor_sim.model.params import TwinParams
    from support.ros_harness import MONITOR

    write_bag(ros.tmp / "bag", 3)
    params = ros.nodes.params(TwinParams(), {MONITOR: {"record_dir": str(ros.tmp / "bag")}})
    ros.nodes.start(MONITOR, params)
    assert ros.nodes.wait(MONITOR, timeout=60) == 2
    log = ros.nodes.log(MONITOR)
    assert "parameter error: record_dir:" in log and "never overwritten" in log


@pytest.mark.ros
def test_replay_selected_topics_with_a_made_up_clock(ros):
    """--topics: only those are published; without /clock in the selection none is made up, but a bag
    that has no /clock at all gets one from the header stamps."""
    from rotor_monitor.cli.replay import replay
    from rotor_monitor.record.bag_writer import BagWriter

    write_bag(ros.tmp / "bag", 50)
    out = replay(ros.tmp / "bag", rate=20.0, topics=[DISPLACEMENT, SHAFT], wait_s=0.0,
                 domain_id=ros.domain_id, quiet=True)
    assert out["published"] == {DISPLACEMENT: 50, SHAFT: 50} and out["loops"] == 1
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    from support.twin_bags import T0, T, cdr, sample_msgs

    with BagWriter(ros.tmp / "noclock") as w:  # a bag without /clock
        w.add_topic(DISPLACEMENT, "geometry_msgs/msg/PointStamped")
        for k in range(30):
            w.write(DISPLACEMENT, cdr(sample_msgs(k)[DISPLACEMENT]), T0 + k * T, k * T)
    rec = ros.recorder({CLOCK: Clock, DISPLACEMENT: PointStamped})
    out = replay(ros.tmp / "noclock", rate=5.0, wait_s=20.0, domain_id=ros.domain_id, quiet=True)
    assert out["published"] == {DISPLACEMENT: 30}
    assert rec.wait_for(lambda r: len(r.get(CLOCK)) == 30 and len(r.get(DISPLACEMENT)) == 30, 10)
    assert [c.clock.sec * 10**9 + c.clock.nanosec for c in rec.get(CLOCK)] == [k * T for k in range(30)]


@pytest.mark.ros
def test_replay_loop_starts_the_bag_over_until_interrupted(ros):
    """--loop: pass after pass, each with the bag's own stamps from sample 0 (the simulation time
    starts over, as `ros2 bag play --loop` does); SIGINT ends it cleanly with the passes counted."""
    import signal
    import subprocess

    from geometry_msgs.msg import PointStamped
    from rotor_sim.ros.messages import ns_from_stamp

    write_bag(ros.tmp / "bag", 40)  # 40 samples, 2 ms apart in log time: 80 ms a pass
    rec = ros.recorder({DISPLACEMENT: PointStamped})
    proc = subprocess.Popen([sys.executable, "-m", "rotor_monitor.cli.main", "replay", str(ros.tmp / "bag"), "--loop",
                             "--topics", DISPLACEMENT, "--wait", "30", "--domain-id", str(ros.domain_id)],
                            env=ros.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert rec.wait_for(lambda r: len(r.get(DISPLACEMENT)) >= 3 * 40, 60)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    passes = int(out.split(" pass")[0].rsplit(", ", 1)[1])
    assert passes >= 3, out
    k = [ns_from_stamp(m.header.stamp) // T for m in rec.get(DISPLACEMENT)]
    assert k[:120] == [*range(40)] * 3  # every pass is the whole bag, in order, from sample 0
