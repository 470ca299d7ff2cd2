"""SIGKILL the recording monitor mid-run: its bag directory is still recognised (metadata.yaml was
written at open), reading it says clearly that it is truncated and what can be recovered, and the
documented recovery step rewrites a bag that the independent reader reads, holding every sample
up to the last closed chunk, which is at most ``record_flush_s`` (0.5 s) before the kill: so all
but (much less than) the last second."""

from __future__ import annotations

import signal
import sys
import time

import pytest
import rrd_tools
import yaml
from geometry_msgs.msg import PointStamped
from ros_harness import MODULES, write_params
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rotor_monitor.bag_recovery import BagReadError, main, read_messages, scan_mcap
from rotor_monitor.topic_recorder import RECORDED_TOPICS
from rotor_sim.presets import preset
from rotor_sim.ros_convert import ns_from_stamp

pytestmark = pytest.mark.ros


def test_sigkill_leaves_a_recoverable_bag(ros):
    p = preset("default")
    T = round(1e9 / p.controller.rate_hz)
    bag = ros.tmp / "bag"
    params = write_params(ros.tmp / "params.yaml", p, {
        "rotor_sim": {"lockstep": True, "duration_s": 120.0, "wait_subscribers": 2},  # controller, monitor
        "rotor_monitor": {"record_dir": str(bag), "rerun": "off", "record_flush_s": 0.5}})
    rec = ros.recorder({"/rotor/displacement": PointStamped})
    ros.procs.node("monitor", "monitor", params)
    niced = ["nice", "-n", "10", sys.executable, "-m"]  # the lockstep loop: the monitor gets the CPU first
    ros.procs.start("controller", [*niced, MODULES["controller"], "--ros-args", "--params-file", str(params)])
    assert rec.wait_for(lambda r: r.node.count_subscribers("/rotor/displacement") >= 3
                        and r.node.count_subscribers("/rotor/contact") >= 1, 30), ros.procs.log("monitor")
    ros.procs.start("sim", [*niced, MODULES["sim"], "--ros-args", "--params-file", str(params)])
    assert rec.wait_for(lambda r: len(r.get("/rotor/displacement")) > 1500, 60), ros.procs.log("sim")
    # what the bag must hold: every sample that reached this process more than 1 s before the kill
    k_safe = max(ns_from_stamp(m.header.stamp) for m in rec.get("/rotor/displacement")) // T
    time.sleep(1.0)
    ros.procs.kill("monitor", signal.SIGKILL)
    k_kill = max(ns_from_stamp(m.header.stamp) for m in rec.get("/rotor/displacement")) // T
    ros.procs.stop_all()

    # the directory is a bag tools recognise: metadata.yaml from the open, the MCAP file
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    rep = scan_mcap(bag / "bag_0.mcap")
    assert not rep.complete and "truncated" in rep.error
    with pytest.raises(BagReadError) as err:
        next(read_messages(bag))
    assert "truncated" in str(err.value) and f"{rep.messages} messages" in str(err.value)
    assert "python -m rotor_monitor.bag_recovery" in str(err.value)

    # the documented recovery step
    assert main([str(bag)]) == 0
    fixed = ros.tmp / "bag_recovered"
    store = get_typestore(Stores.ROS2_JAZZY)
    ks = {}
    with Reader(fixed) as r:
        assert {c.topic: c.msgtype for c in r.connections} == {t: RECORDED_TOPICS[t] for t in rep.per_topic}
        for c, _, raw in r.messages():
            m = store.deserialize_cdr(raw, c.msgtype)
            st = m.clock if c.topic == "/clock" else m.header.stamp
            ks.setdefault(c.topic, []).append((st.sec * 1_000_000_000 + st.nanosec) // T)
    disp = ks["/rotor/displacement"]
    assert disp == list(range(len(disp))), "samples 0..K, none missing"
    assert disp[-1] >= k_safe, f"lost more than the last second: kept up to {disp[-1]}, needed {k_safe}"
    assert disp[-1] <= k_kill
    for topic in ("/clock", "/rotor/velocity", "/rotor/shaft", "/rotor/contact"):
        assert ks[topic][: k_safe + 1] == list(range(k_safe + 1)), topic
    assert sum(len(v) for v in ks.values()) == rep.messages


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_sigint_finish_the_bag(ros, sig):
    """No simulator needed: the monitor records its own /diagnostics (1 Hz)."""
    bag = ros.tmp / "bag"
    params = write_params(ros.tmp / "params.yaml", preset("default"), {
        "rotor_monitor": {"record_dir": str(bag), "rerun": "save", "summary_period_s": 0.2}})
    ros.procs.node("monitor", "monitor", params)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (bag / "bag_0.mcap").exists():
        time.sleep(0.1)
    time.sleep(2.0)
    ros.procs.kill("monitor", sig)
    assert ros.procs.procs["monitor"].returncode == 0, ros.procs.log("monitor")
    rep = scan_mcap(bag / "bag_0.mcap")
    assert rep.complete and rep.per_topic.get("/diagnostics", 0) >= 3
    with Reader(bag) as r:
        assert r.topics["/diagnostics"].msgcount == rep.per_topic["/diagnostics"]
        assert set(r.topics) == set(RECORDED_TOPICS)  # every requested topic is listed, even with no message
    assert "recording" in ros.procs.log("monitor")
    assert rrd_tools.verify(ros.tmp / "twin.rrd").returncode == 0  # the .rrd is finished too
