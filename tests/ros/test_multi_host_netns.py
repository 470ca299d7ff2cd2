"""The loop closes across hosts: simulator, controller and monitor each in a network namespace
of its own, joined by veth links to one bridge (tests/support/netns.py), with DDS over those links only.

Each node sees only its loopback and its ``eth0`` on 10.213.0.0/24.  The namespaces still share
the machine's /dev/shm, and Fast DDS's shared-memory transport does carry a topic between them
with every cable out (FASTDDS_BUILTIN_TRANSPORTS=SHM does, on this stack), so Fast DDS is held to
UDPv4 (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``).  It discovers its peers by multicast on the subnet
(``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``) or, with the bridge dropping all multicast, from a
list of unicast addresses (``LOCALHOST`` and ``ROS_STATIC_PEERS``): the two set-ups
docs/DEPLOYMENT.md gives for real machines.

The ``pd`` preset runs 2,000 control periods (2 s of simulated time) in lockstep; the monitor
records the bag.  That the traffic really is on the links is shown by pulling a cable in the
middle of the multicast run: with the controller's link down the loop stops (no coil current
reaches the bag; the simulator only resends its pending sample, which the monitor still hears on
its own link); plugged in again, DDS repairs the gap and the loop goes on.  Lockstep makes the
orbit independent of timing, so the recorded samples are the offline sampled-data reference bit
for bit, pause or not, and r/c0 stays below 1 throughout.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import sys
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector, pole_currents
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.record.bag_recovery import scan_mcap
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import CLOCK, COIL_CURRENTS, CONTACT, DISPLACEMENT, SHAFT, VELOCITY
from support import netns
from support.bag_fixtures import read_with_rosbags
from support.ros_harness import CONTROLLER, MONITOR, SIM, Nodes, fresh_domain_id, ros_env

pytestmark = pytest.mark.ros
N = 2000
HOSTS = ["sim", "controller", "monitor"]
NODE_OF = {"sim": SIM, "controller": CONTROLLER, "monitor": MONITOR}  # host -> the node it runs
DISP, CURRENTS = DISPLACEMENT, COIL_CURRENTS
SIM_TOPICS = [CLOCK, DISP, VELOCITY, SHAFT, CONTACT]

#: run in the simulator's namespace: exit 0 once its graph shows the controller and the monitor
#: subscribed to every topic the simulator publishes, and the controller publishing its answers
GRAPH_PROBE = """
import sys, time, rclpy
from rotor_sim.ros.topics import COIL_CURRENTS
need = {t: int(n) for t, n in (a.split('=') for a in sys.argv[1:])}
rclpy.init()
node = rclpy.create_node('netns_graph_probe')
deadline = time.monotonic() + 40
while time.monotonic() < deadline:
    subs = {t: node.count_subscribers(t) for t in need if t != COIL_CURRENTS}
    subs[COIL_CURRENTS] = node.count_publishers(COIL_CURRENTS)
    if all(subs[t] >= n for t, n in need.items()):
        sys.exit(0)
    rclpy.spin_once(node, timeout_sec=0.1)
print('graph incomplete:', subs, flush=True)
sys.exit(1)
"""


#: ``pub`` publishes on /netns_probe until killed; ``sub`` exits 0 at its first message, 1 after argv[2] s
PUBSUB = """
import sys, time, rclpy
from geometry_msgs.msg import PointStamped
rclpy.init()
node = rclpy.create_node('netns_' + sys.argv[1])
got = []
if sys.argv[1] == 'pub':
    pub = node.create_publisher(PointStamped, '/netns_probe', 10)
    while True:
        pub.publish(PointStamped())
        rclpy.spin_once(node, timeout_sec=0.05)
node.create_subscription(PointStamped, '/netns_probe', got.append, 10)
deadline = time.monotonic() + float(sys.argv[2])
while not got and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
sys.exit(0 if got else 1)
"""


@pytest.fixture
def lan():
    why = netns.unavailable()
    if why:
        pytest.skip(f"no network namespaces: {why}")
    lan = netns.Lan(HOSTS)
    try:
        yield lan
    finally:
        lan.close()
    assert not set(lan.namespaces()) & netns.Lan.existing(), "a namespace outlived its test"


def lan_env(domain: int, discovery: str, lan: netns.Lan) -> dict[str, str]:
    env = ros_env(domain)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"  # no shared memory: only the network carries DDS
    if discovery == "subnet":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # multicast discovery on the hosts' subnet
        env.pop("ROS_STATIC_PEERS", None)
    else:  # no multicast: unicast discovery of the listed addresses only (e.g. across routed networks)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_STATIC_PEERS"] = ";".join(lan.addr.values())
    return env


def node_on(procs: Nodes, lan: netns.Lan, host: str, params: Path) -> None:
    """The node in its host's namespace; the loop's two nodes at nice 10, so that the monitor, which
    the lockstep loop does not wait for, gets the CPU first (as in test_bag_twin)."""
    nice = [] if host == "monitor" else ["nice", "-n", "10"]
    procs.start(NODE_OF[host], params, name=host, prefix=lan.exec_argv(host, nice))


@functools.cache
def reference(name: str):
    """The offline sampled-data orbit of preset ``name``, samples 0..N (computed once)."""
    return simulate_sampled(preset(name), n_periods=N).state


#: computes the reference (its JIT compilation takes seconds) while the test waits for the nodes
_background = ThreadPoolExecutor(max_workers=1)


def bag_counts(bag: Path) -> dict[str, int]:
    """Messages per topic in the closed chunks of the (still open) bag."""
    try:
        return dict(scan_mcap(bag / "bag_0.mcap").per_topic)
    except (FileNotFoundError, OSError):
        return {}


def settled(bag: Path, quiet_s: float = 1.0) -> bool:
    """No answer reached the bag within ``quiet_s`` (the monitor has caught up with a stalled loop)."""
    a = bag_counts(bag).get(CURRENTS, 0)
    time.sleep(quiet_s)
    return bag_counts(bag).get(CURRENTS, 0) == a


def wait_until(predicate, timeout: float, poll: float = 0.25) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return predicate()


def net_ns(pid: int) -> str:
    return os.readlink(f"/proc/{pid}/ns/net")


@pytest.mark.parametrize("discovery", ["subnet", "static_peers"])
def test_loop_closes_across_three_hosts(lan, tmp_path, discovery):
    ref_future = _background.submit(reference, "pd")
    p = preset("pd")
    T = round(1e9 / p.controller.rate_hz)
    bag = tmp_path / "bag"
    procs = Nodes(lan_env(fresh_domain_id(), discovery, lan), tmp_path)
    params = procs.params(p, {
        # the simulator runs on past N and is stopped once the bag holds 0..N (test_bag_twin: a
        # writer that exits first never repairs a sample lost on the way); histories hold the run
        SIM: {"lockstep": True, "duration_s": 20 * N * p.control_period_s, "wait_subscribers": 2,
                      "qos_depth": 4 * N, "stats_file": str(tmp_path / "sim.json")},
        MONITOR: {"record_dir": str(bag), "record_compression": "none", "rerun": "off", "classify": False,
                          "qos_depth": 4 * N,
                          "summary_file": str(tmp_path / "monitor.json")}})
    if discovery == "static_peers":
        lan.set_multicast(False)  # the bridge drops all multicast: the listed addresses are the only way
    pause = None
    try:
        node_on(procs, lan, "monitor", params)
        node_on(procs, lan, "controller", params)
        need = {**{t: 1 for t in SIM_TOPICS}, DISP: 2, VELOCITY: 2, CURRENTS: 1}
        procs.start_argv("probe", lan.exec_argv("sim", [sys.executable, "-c", GRAPH_PROBE,
                                                   *(f"{t}={n}" for t, n in need.items())]))
        assert procs.wait("probe", timeout=60) == 0, procs.logs("probe", "monitor")
        node_on(procs, lan, "sim", params)
        # three processes, three network stacks, none of them the test's own
        # (``ip netns exec`` enters the namespace, then execs the node: same process id)
        ours = net_ns(os.getpid())
        assert wait_until(lambda: ours not in {net_ns(procs[h].pid) for h in HOSTS}, 10, poll=0.05)
        stacks = {h: net_ns(procs[h].pid) for h in HOSTS}
        assert len(set(stacks.values())) == 3, stacks

        if discovery == "subnet":
            # pull the controller's cable a quarter of the way in: the loop stops
            assert wait_until(lambda: bag_counts(bag).get(CURRENTS, 0) >= N // 4, 60), bag_counts(bag)
            lan.set_link("controller", False)
            # the monitor catches up with the stalled loop (it may be behind; record_flush_s 0.5)
            assert wait_until(lambda: settled(bag), 30, poll=0.0), bag_counts(bag)
            before = bag_counts(bag)
            time.sleep(2.0)
            during = bag_counts(bag)
            lan.set_link("controller", True)
            pause = (before, during)

        # the bag on disk holds samples 0..N of every topic: stop the loop, then the monitor
        assert wait_until(lambda: all(bag_counts(bag).get(t, 0) > N for t in [*SIM_TOPICS, CURRENTS]), 90), \
            bag_counts(bag)
        for name in ("sim", "controller"):
            procs.kill(name, signal.SIGINT)
        time.sleep(1.0)
        procs.kill("monitor", signal.SIGINT)
        codes = {h: procs[h].returncode for h in HOSTS}
    finally:
        procs.stop_all()
    assert procs.all_gone(), "a node process outlived its test"
    assert codes["monitor"] == 0, procs.log("monitor")

    if pause is not None:
        before, during = pause
        assert during[CURRENTS] == before[CURRENTS], f"answers crossed a pulled cable: {before} -> {during}"
        # the simulator, stalled on its pending sample, resends it (once it is lockstep_resend_s
        # overdue) to both readers; the monitor, on its own link, still records the copies
        assert during[DISP] > before[DISP], (before, during)

    # the simulator's statistics: never near the stator
    stats = json.loads((tmp_path / "sim.json").read_text())
    assert stats["ticks"] > N and not stats["unbounded"] and stats["rub_periods"] == 0
    assert stats["rho_max"] < 1.0, stats["rho_max"]

    msgs, types, counts = read_with_rosbags(bag)
    assert types[DISP] == "geometry_msgs/msg/PointStamped" and types[CURRENTS] == "sensor_msgs/msg/JointState"
    for topic in SIM_TOPICS:
        ks = [ns_from_stamp(m.clock if topic == CLOCK else m.header.stamp) // T for _, m in msgs[topic]]
        unique = sorted(set(ks))
        assert unique == list(range(len(unique))) and len(unique) > N, f"{topic}: samples 0..N and on, each"
        assert ks == sorted(ks), f"{topic}: in order"
        copied = sorted(k for k, n in Counter(ks).items() if n > 1)
        # resent copies: none, but for the sample the loop stalled on while the cable was out (and
        # maybe the next few, answered late while the controller worked off the repaired backlog)
        assert not copied or (pause and copied[-1] - copied[0] < 10), f"{topic}: copies of samples {copied[:10]}"
        assert counts[topic] == len(ks)  # metadata.yaml agrees
    answers = [ns_from_stamp(m.header.stamp) // T for _, m in msgs[CURRENTS]]
    assert answers == sorted(answers) and answers[-1] >= N
    summary = json.loads((tmp_path / "monitor.json").read_text())["recording"]
    assert summary["missing"][DISP] == 0
    assert len(set(answers)) == answers[-1] + 1 - summary["missing"][CURRENTS]
    assert counts[CURRENTS] == len(answers)

    # the orbit is the offline sampled-data reference, bit for bit, and stays off the stator
    first = {}
    for topic in (DISP, VELOCITY):
        for _, m in msgs[topic]:
            k = ns_from_stamp(m.header.stamp) // T
            v = m.point if topic == DISP else m.vector
            first.setdefault((topic, k), (v.x, v.y))
    got = np.array([first[(DISP, k)] + first[(VELOCITY, k)] for k in range(N + 1)])
    ref = ref_future.result(timeout=120)
    err = np.abs(got - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert np.all(err <= 1e-12), err
    rho = np.hypot(got[:, 0], got[:, 1]) / p.amb.air_gap_m
    assert rho.max() < 1.0 and rho.max() > 0.05, rho.max()
    assert all((m.wrench.force.x, m.wrench.force.y) == (0.0, 0.0) for _, m in msgs[CONTACT])
    # the answers that crossed the links are the PD law of the sample they answer
    G = law_vector(p)
    for _, m in msgs[CURRENTS]:
        k = ns_from_stamp(m.header.stamp) // T
        if k <= N:
            assert tuple(m.effort) == tuple(pole_currents(got[k], G)), k


def test_shared_memory_would_bypass_the_links_udp_does_not(lan, tmp_path):
    """Why the twin's test forces UDPv4, and that Fast DDS honours the setting: with every cable
    out, a topic still crosses from one namespace to another over the shared-memory transport
    (/dev/shm is one for all), and does not over UDPv4."""
    for host in HOSTS:
        lan.set_link(host, False)
    runs = {}
    try:
        for transport in ("SHM", "UDPv4"):
            env = lan_env(fresh_domain_id(), "subnet", lan)
            env["FASTDDS_BUILTIN_TRANSPORTS"] = transport
            procs = Nodes(env, tmp_path)
            runs[transport] = procs
            procs.start_argv(f"pub_{transport}", lan.exec_argv("sim", [sys.executable, "-c", PUBSUB, "pub"]))
            procs.start_argv(f"sub_{transport}",
                             lan.exec_argv("controller", [sys.executable, "-c", PUBSUB, "sub", "8"]))
        received = {t: procs.wait(f"sub_{t}", timeout=60) == 0 for t, procs in runs.items()}
    finally:
        for procs in runs.values():
            procs.stop_all()
    assert all(procs.all_gone() for procs in runs.values())
    assert received == {"SHM": True, "UDPv4": False}, received
