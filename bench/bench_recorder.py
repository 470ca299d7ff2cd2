#!/usr/bin/env python3
"""Recording benchmarks of issue 5: what recording the twin to a bag, and streaming it to Rerun, cost.

Run from the repository root with the project's venv::

    .venv/bin/python bench/bench_recorder.py           # A + B + C, ~2 min on 2 cores
    .venv/bin/python bench/bench_recorder.py --quick   # A + B on 10 s of data, ~15 s
    .venv/bin/python bench/bench_recorder.py --no-dds  # skip C

A. Recorder path (pure, no DDS): :class:`rotor_monitor.record.topic_recorder.TopicRecorder` writing a
   :class:`~rotor_monitor.record.bag_writer.BagWriter` (zstd chunks of 1 MiB, closed every 0.5 s) fed
   the twin's full topic set at 1 kHz (/clock, displacement, velocity, shaft, contact, coil
   currents per period, /diagnostics at 1 Hz), serialized from a closed-loop run of
   ``simulate_sampled`` (default preset).  Sustained messages/s (best of ``--repeat``), CPU
   share at the twin's message rate, bag MB per minute, for zstd, lz4 and no compression.
B. Rerun logging (pure): :class:`rotor_monitor.viz.rerun_stream.RerunStream` saving an .rrd, fed the
   same samples; CPU seconds (process time: includes the SDK's encoder threads) per second of
   data, and the same for one ``rr.log`` per message (what batching saves), .rrd MB/min.
C. End to end over DDS: a 10 s bag at exactly 1 kHz replayed at rate 1 (``rotor-twin replay``)
   into a ``monitor_node`` process with recording off / on / on + Rerun save; CPU of the monitor
   process during the replay (utime + stime from /proc) as a share of one core.  And the floor:
   a bare rclpy node (events executor) with the same seven raw subscriptions and empty
   callbacks, i.e. what receiving the messages in Python costs before anything is done with them.

Speed is measured here, never in the tests.  The machine is shared: timings are the best of
``--repeat`` runs (load only ever adds time), CPU times are per process and so less sensitive.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("TELEMETRY_ENABLED", "false")

ROOT = Path(__file__).resolve().parents[1]
TARGET_FACTOR = 20.0  # sustained rate / the twin's message rate
TARGET_CPU = 0.10  # share of one core at the twin's rate


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="seconds of 1 kHz data for A and B (default 60)")
    ap.add_argument("--repeat", type=int, default=3, help="timed repeats of A (best is reported)")
    ap.add_argument("--quick", action="store_true", help="10 s of data, one repeat, no DDS part")
    ap.add_argument("--no-dds", action="store_true", help="skip part C")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    if a.quick:
        a.seconds, a.repeat, a.no_dds = 10.0, 1, True
    return a


def twin_stream(seconds: float):
    """``(frames, samples)``: the serialized messages of ``seconds`` of the twin at 1 kHz, in publishing
    order, as ``(topic, bytes, recv_ns)``, and the samples ``(t_ns, x, y, currents, fx, fy)``."""
    from rclpy.serialization import serialize_message
    from rotor_controller.offline.closed_loop import simulate_sampled
    from rotor_sim.model.presets import preset
    from rotor_sim.ros.messages import currents_msg, diagnostic, stamp_from_ns, state_msgs

    p = preset("default")
    n = int(seconds * p.controller.rate_hz)
    traj = simulate_sampled(p, n_periods=n)
    T = round(1e9 / p.controller.rate_hz)
    t_wall0 = time.time_ns()
    frames, samples = [], []
    for k in range(n + 1):
        st = stamp_from_ns(k * T)
        x, y, vx, vy = (float(v) for v in traj.state[k])
        cur = traj.currents[k] if k < n else traj.currents[k - 1]
        recv = t_wall0 + k * T
        msgs = [*state_msgs(st, x, y, vx, vy, traj.phase[k], traj.omega[k]).items(),
                (COIL_CURRENTS, currents_msg(st, cur))]
        if k % 1000 == 0:
            msgs.append((DIAGNOSTICS, diagnostic(st, "rotor_sim: simulator", "rotor_sim", "OK", "running",
                                                    {"sim_time_s": k * 1e-3, "rho": 0.5, "ticks": k})))
        for i, (topic, m) in enumerate(msgs):
            frames.append((topic, serialize_message(m), recv + i * 1000))
        samples.append((k * T, x, y, [float(c) for c in cur], 0.0, 0.0))
    return frames, samples, p


# -- A ----------------------------------------------------------------------------------------
def bench_recorder(frames, seconds: float, repeat: int, tmp: Path, p) -> dict:
    from rotor_monitor.record.topic_recorder import TWIN_TOPICS, TopicRecorder, twin_bag_writer
    from rotor_sim.model.params import to_ros_yaml

    out = {}
    rate = len(frames) / seconds  # the twin's message rate
    for comp in ("zstd", "lz4", "none"):
        best = None
        for r in range(repeat if comp == "zstd" else 1):
            path = tmp / f"bag_{comp}_{r}"
            rec = TopicRecorder(twin_bag_writer(path, p, to_ros_yaml(p), compression=comp), 1_000_000)
            for t, ty in TWIN_TOPICS.items():
                rec.add_topic(t, ty)
            t0 = time.perf_counter()
            c0 = time.process_time()
            for topic, data, recv in frames:
                rec.on_message(topic, data, recv)
            rec.close()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            size = sum(f.stat().st_size for f in path.iterdir())
            if best is None or wall < best["wall_s"]:
                best = {"wall_s": wall, "cpu_s": cpu, "bytes": size}
            shutil.rmtree(path)
        msg_s = len(frames) / best["wall_s"]
        out[comp] = {"messages": len(frames), "messages_per_s": msg_s, "us_per_message": 1e6 / msg_s,
                     "factor_over_twin_rate": msg_s / rate, "cpu_share_at_twin_rate": rate / msg_s,
                     "bag_mb_per_min": best["bytes"] / 1e6 * 60.0 / seconds,
                     "payload_mb_per_min": sum(len(d) for _, d, _ in frames) / 1e6 * 60.0 / seconds}
    out["twin_messages_per_s"] = rate
    return out


# -- B ----------------------------------------------------------------------------------------
def bench_rerun(samples, seconds: float, tmp: Path, p) -> dict:
    import rerun as rr
    from rotor_monitor.viz.rerun_stream import open_stream

    path = tmp / "bench.rrd"
    c0, t0 = time.process_time(), time.perf_counter()
    s = open_stream("save", p.amb.air_gap_m, path=path)
    for t, x, y, cur, fx, fy in samples:
        s.displacement(t, x, y)
        s.currents(t, cur)
        s.contact(t, fx, fy)
    s.close()
    batched = {"cpu_s_per_s_of_data": (time.process_time() - c0) / seconds,
               "wall_s_per_s_of_data": (time.perf_counter() - t0) / seconds,
               "rrd_mb_per_min": path.stat().st_size / 1e6 * 60.0 / seconds}
    # the naive way, one rr.log per message, on the first 5 s only
    n = min(len(samples), 5000)
    rec = rr.RecordingStream("rotor_twin_naive")
    rec.save(str(tmp / "naive.rrd"))
    c0 = time.process_time()
    for t, x, y, cur, fx, fy in samples[:n]:
        rec.set_time("sim_time", duration=t * 1e-9)
        rec.log("/displacement/x", rr.Scalars(x * 1e3))
        rec.log("/displacement/y", rr.Scalars(y * 1e3))
        rec.log("/rho/value", rr.Scalars((x * x + y * y) ** 0.5 / p.amb.air_gap_m))
        rec.log("/orbit/rotor", rr.Points2D([[x * 1e3, y * 1e3]]))
        rec.log("/currents", rr.Scalars(cur))
        rec.log("/rub/force", rr.Scalars((fx * fx + fy * fy) ** 0.5))
    rec.flush()
    rec.disconnect()
    naive = {"cpu_s_per_s_of_data": (time.process_time() - c0) / (n / 1000.0)}
    return {"batched": batched, "naive_log_per_message": naive,
            "batching_saves_factor": naive["cpu_s_per_s_of_data"] / batched["cpu_s_per_s_of_data"]}


# -- C ----------------------------------------------------------------------------------------
def _cpu_s(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


FLOOR_FLAG = "--_floor"


def floor_node(domain: int, seconds: float) -> int:
    """Child process: seven raw subscriptions with empty callbacks; prints its CPU share as JSON."""
    import functools

    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rotor_monitor.record.topic_recorder import TWIN_TOPICS
    from rotor_sim.ros.topics import msg_class

    rclpy.init(domain_id=domain)
    node = rclpy.create_node("bench_floor")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    got = [0]

    def cb(_topic, _data):
        got[0] += 1

    for t, ty in TWIN_TOPICS.items():
        node.create_subscription(msg_class(ty), t, functools.partial(cb, t), qos, raw=True)
    ex = EventsExecutor()
    ex.add_node(node)
    deadline, start = time.monotonic() + 60.0, None
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        if got[0] and start is None:
            start = (time.monotonic(), time.process_time(), got[0])
            deadline = start[0] + seconds
    wall, cpu = time.monotonic() - start[0], time.process_time() - start[1]
    print(json.dumps({"cpu_share": cpu / wall, "received": got[0] - start[2] + 1}))
    return 0


def bench_dds(frames, tmp: Path, p, seconds: float = 10.0) -> dict:
    sys.path.insert(0, str(ROOT / "tests"))
    from rotor_monitor.launch.params_file import NODES, write_params_file
    from rotor_monitor.launch.supervisor import NodeProcess, Supervisor, node_argv
    from rotor_monitor.record.bag_writer import BagWriter
    from rotor_monitor.record.topic_recorder import TWIN_TOPICS
    from support.ros_harness import MONITOR, fresh_domain_id, ros_env

    n = int(seconds * 1000) * 6
    bag = tmp / "source"
    with BagWriter(bag) as w:  # log times exactly 1 kHz apart: replay at rate 1 is the twin's real rate
        for t, ty in TWIN_TOPICS.items():
            w.add_topic(t, ty)
        for topic, data, recv in [f for f in frames if f[0] != DIAGNOSTICS][:n]:
            w.write(topic, data, recv, recv)
    out = {}
    for name, opts in (("baseline (no recording, rerun off)", {"rerun": "off"}),
                       ("recording", {"rerun": "off", "record_dir": "REC"}),
                       ("recording + rerun save", {"rerun": "save", "record_dir": "REC"})):
        run = Path(tempfile.mkdtemp(dir=tmp))
        opts = {k: (str(run / "bag") if v == "REC" else v) for k, v in opts.items()}
        opts["summary_file"] = str(run / "monitor.json")
        params = write_params_file(run / "params.yaml", p, {MONITOR: opts})
        domain = fresh_domain_id()
        env = ros_env(domain)
        sup = Supervisor(env, grace_s=30.0)  # the monitor as rotor-twin run starts and stops it
        mon = NodeProcess(MONITOR, node_argv(NODES[MONITOR], [params]), run / "monitor.log")
        sup.start(mon)
        try:
            time.sleep(3.0)  # start-up (imports) is not what is measured
            c0 = _cpu_s(mon.pid)
            t0 = time.monotonic()
            res = subprocess.run([sys.executable, "-m", "rotor_monitor.cli.main", "replay", str(bag), "--wait", "20",
                                  "--domain-id", str(domain)], env=env, capture_output=True, text=True, timeout=300)
            wall = time.monotonic() - t0
            cpu = _cpu_s(mon.pid) - c0
            time.sleep(1.0)
        finally:
            sup.stop_all()
        summary = json.loads((run / "monitor.json").read_text()) if (run / "monitor.json").exists() else {}
        rec = summary.get("recording", {})
        out[name] = {"cpu_share": cpu / wall, "replay_wall_s": wall, "replay_ok": res.returncode == 0,
                     "received": rec.get("received"), "missing": rec.get("missing_total")}
    domain = fresh_domain_id()
    env = ros_env(domain)
    child = subprocess.Popen([sys.executable, __file__, FLOOR_FLAG, str(domain), str(seconds - 0.5)], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        time.sleep(3.0)
        subprocess.run([sys.executable, "-m", "rotor_monitor.cli.main", "replay", str(bag), "--wait", "20",
                        "--domain-id", str(domain)], env=env, capture_output=True, text=True, timeout=300)
        floor = json.loads(child.communicate(timeout=90)[0].strip().splitlines()[-1])
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait(timeout=10)
    out["rclpy floor: 7 raw subscriptions, empty callbacks"] = {
        "cpu_share": floor["cpu_share"], "received": floor["received"], "missing": None}
    base = out["baseline (no recording, rerun off)"]["cpu_share"]
    for v in out.values():
        v["over_baseline"] = v["cpu_share"] - base
    return out


def main(argv=None) -> int:
    a = parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    try:
        t = time.perf_counter()
        frames, samples, p = twin_stream(a.seconds)
        print(f"stream: {len(frames)} messages, {a.seconds:g} s of the twin at 1 kHz "
              f"(prepared in {time.perf_counter() - t:.1f} s)")
        res = {"seconds": a.seconds}
        A = res["A_recorder"] = bench_recorder(frames, a.seconds, a.repeat, tmp, p)
        rate = A["twin_messages_per_s"]
        print(f"\nA. recorder path (TopicRecorder + BagWriter), the twin sends {rate:.0f} messages/s")
        print(f"   {'compression':12s} {'msg/s':>10s} {'us/msg':>7s} {'x twin':>7s} {'CPU at 1 kHz':>12s} "
              f"{'bag MB/min':>10s}")
        for comp in ("zstd", "lz4", "none"):
            r = A[comp]
            print(f"   {comp:12s} {r['messages_per_s']:10.0f} {r['us_per_message']:7.2f} "
                  f"{r['factor_over_twin_rate']:7.1f} {100 * r['cpu_share_at_twin_rate']:11.1f}% "
                  f"{r['bag_mb_per_min']:10.2f}")
        print(f"   serialized payload {A['zstd']['payload_mb_per_min']:.2f} MB/min; targets: >= {TARGET_FACTOR:g}x the "
              f"twin's rate, < {100 * TARGET_CPU:g} % of a core")
        B = res["B_rerun"] = bench_rerun(samples, a.seconds, tmp, p)
        print("\nB. rerun logging (RerunStream, save to .rrd)")
        print(f"   batched (send_columns): {100 * B['batched']['cpu_s_per_s_of_data']:.1f} % of a core per s of data, "
              f".rrd {B['batched']['rrd_mb_per_min']:.2f} MB/min")
        print(f"   one rr.log per message: {100 * B['naive_log_per_message']['cpu_s_per_s_of_data']:.1f} % "
              f"(batching saves {B['batching_saves_factor']:.0f}x)")
        if not a.no_dds:
            C = res["C_dds"] = bench_dds(frames, tmp, p)
            print("\nC. monitor_node over DDS, a 1 kHz bag replayed at rate 1 (CPU of the monitor process)")
            for name, r in C.items():
                print(f"   {name:50s} {100 * r['cpu_share']:5.1f} % of a core ({100 * r['over_baseline']:+5.1f} %), "
                      f"received {r['received']}, missing {r['missing']}")
        ok = A["zstd"]["factor_over_twin_rate"] >= TARGET_FACTOR and A["zstd"]["cpu_share_at_twin_rate"] < TARGET_CPU
        print(f"\ntargets (A, zstd): {'met' if ok else 'NOT met'}")
        if a.json:
            Path(a.json).write_text(json.dumps(res, indent=2))
        return 0 if ok else 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == FLOOR_FLAG:
        sys.exit(floor_node(int(sys.argv[2]), float(sys.argv[3])))
    sys.exit(main())
