"""Benchmark of the closed loop over DDS (issue 3): three node processes on this machine.

First the floor the OS gives any Python process here (timer wake-up lateness, a cross-process
pipe round trip) and a bare rclpy ping/echo at 1 kHz, the baseline.  Then real time at 1 kHz:
round trip (displacement stamp published → currents received by the simulator) p50/p99/max,
missed periods (ticks run more than a period late), tick jitter p99 (how late a tick ran
after its due time), late answers (ticks that had to hold an
older answer: the only timing fault that changes the physics), skipped periods, watchdog
firings, achieved tick rate; then the highest control rate that still holds (missed < 1 %);
lockstep throughput in control periods per second.

    .venv/bin/python bench/bench_loop.py [--duration 10] [--rates 1000 2000 4000] [--quick] [--json FILE]

CPU of each node (% of one core) is sampled from its process over the middle of the loop; the
recorded runs are what ``rotor-twin run`` does by default; ``--rt`` is measured too (``--no-rt`` skips it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from rotor_sim.model.presets import preset

NODES = ("rotor_sim", "rotor_controller", "rotor_monitor")


def _node_cpu(parent) -> dict[str, float]:
    """CPU seconds (user + system) so far of each node process under ``parent`` (psutil)."""
    out = {}
    for c in parent.children(recursive=True):
        try:
            cmd = " ".join(c.cmdline())
            name = next((n for n in NODES if f"{n}." in cmd), None)
            if name is not None:
                t = c.cpu_times()
                out[name] = t.user + t.system
        except Exception:  # gone meanwhile
            pass
    return out


def run(out: Path, duration: float, lockstep: bool, rate: float, domain: int, record: bool = False,
        rt: bool = False) -> tuple[dict, dict, dict]:
    """One ``rotor-twin run`` of the pd preset at ``rate``; its summary, the simulator's stats, and the CPU
    share (% of one core) of each node over the middle of the loop (simulated time 20 % to 90 %: no
    start-up, no stop), sampled from the processes every 0.2 s."""
    import time

    import psutil

    p = preset("pd")
    step = p.numerics.step_s
    n = max(1, round((1.0 / rate) / step))
    cfg = out / "params.yaml"
    from rotor_sim.model.params import to_ros_yaml

    q = p.replace(controller={"rate_hz": rate}, numerics={"step_s": (1.0 / rate) / n})
    cfg.write_text(to_ros_yaml(q))
    cmd = [sys.executable, "-m", "rotor_monitor.cli.main", "run", "--config", str(cfg), "--duration", str(duration),
           "--out", str(out / "run"), "--run-up", "0", "--domain-id", str(domain)]
    if lockstep:
        cmd.append("--lockstep")
    if not record:
        cmd += ["--no-record", "--rerun", "off"]
    if rt:
        cmd.append("--rt")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", RERUN_ANALYTICS="0")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parent = psutil.Process(proc.pid)
    progress = out / "run" / ".progress.json"
    samples = []  # (wall, simulated time, cpu per node)
    deadline = time.monotonic() + duration * 20 + 120
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
        try:
            sim_t = json.loads(progress.read_text()).get("sim_time_s", 0.0)
        except (OSError, ValueError):
            sim_t = 0.0
        samples.append((time.monotonic(), sim_t, _node_cpu(parent)))
    proc.wait(timeout=120)
    mid = [s for s in samples if 0.2 * duration <= s[1] <= 0.9 * duration and len(s[2]) == len(NODES)]
    cpu = {}
    if len(mid) >= 2:
        (w0, _, c0), (w1, _, c1) = mid[0], mid[-1]
        cpu = {n: 100.0 * (c1[n] - c0[n]) / (w1 - w0) for n in c0 if n in c1}
    summary = json.loads((out / "run" / "summary.json").read_text())
    stats = json.loads((out / "run" / "sim_stats.json").read_text())
    return summary, stats, cpu


def real_time(duration: float, rate: float, domain: int, record: bool = False, rt: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as d:
        summary, st, cpu = run(Path(d), duration, False, rate, domain, record, rt)
    lat = np.array(st.get("latencies_s") or [np.nan]) * 1e3
    ticks = st["ticks"]
    return {"rate_hz": rate, "ticks": ticks, "wall_s": st.get("wall_s", np.nan),
            "rt_p50_ms": float(np.nanpercentile(lat, 50)), "rt_p99_ms": float(np.nanpercentile(lat, 99)),
            "rt_max_ms": float(np.nanmax(lat)), "missed_pct": 100.0 * st["missed_periods"] / max(ticks, 1),
            "rho_max": st["rho_max"], "unbounded": st["unbounded"],
            "late_pct": 100.0 * st.get("late_answers", 0) / max(ticks, 1),
            "skipped_pct": 100.0 * st.get("skipped_periods", 0) / max(ticks, 1),
            # issue 16's late ticks: ticks run more than a period after their due time (a later one was already
            # due), of the ticks run; the periods dropped to catch up are not ticks (skipped_pct)
            "late_tick_pct": 100.0 * (st["missed_periods"] - st.get("skipped_periods", 0))
            / max(st.get("ticks_run", ticks), 1),
            "failsafe": st.get("failsafe_engaged", 0), "jitter_p99_ms": 1e3 * st.get("tick_lateness_p99_s", np.nan),
            "rate_hz_achieved": st.get("ticks_run", 0) / st.get("wall_s", np.nan), "cpu_pct": cpu,
            "rt": summary.get("rt")}


def kernel_floor(n: int = 2000, period_s: float = 1e-3) -> dict:
    """What the OS alone gives a Python process here: the overshoot of a sleep of 0.9 period
    (how late a timer wakes) and a pipe round trip to a second process (a cross-process wake-up),
    each p50/p99 in ms.  No Python loop at 1 kHz can do better than these."""
    import time

    over = []
    for _ in range(n):
        t = time.perf_counter()
        time.sleep(0.9 * period_s)
        over.append(time.perf_counter() - t - 0.9 * period_s)
    r1, w1 = os.pipe()
    r2, w2 = os.pipe()
    pid = os.fork()
    if pid == 0:  # echo child
        try:
            while os.read(r1, 1) == b"x":
                os.write(w2, b"x")
        finally:
            os._exit(0)
    rt = []
    for _ in range(n):
        t = time.perf_counter()
        os.write(w1, b"x")
        os.read(r2, 1)
        rt.append(time.perf_counter() - t)
        time.sleep(0.8 * period_s)
    os.write(w1, b"q")
    os.waitpid(pid, 0)
    o, r = np.array(over) * 1e3, np.array(rt) * 1e3
    return {"sleep_over_p50_ms": float(np.percentile(o, 50)), "sleep_over_p99_ms": float(np.percentile(o, 99)),
            "pipe_rt_p50_ms": float(np.percentile(r, 50)), "pipe_rt_p99_ms": float(np.percentile(r, 99))}


def _echo(args: list[str], seconds: float, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    here = Path(__file__).with_name("rclpy_echo.py")
    echo = subprocess.Popen([sys.executable, str(here), "echo", "--seconds", str(seconds)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        res = subprocess.run([sys.executable, str(here), "ping", "--seconds", str(seconds), *args],
                             env=env, capture_output=True, text=True, timeout=seconds + 60)
    finally:
        echo.terminate()
        echo.wait(timeout=10)
    return json.loads(res.stdout.strip().splitlines()[-1])


def echo_baseline(seconds: float, rate: float, domain: int) -> dict:
    """The bare rclpy round trip (bench/rclpy_echo.py) at ``rate``, measured in this run."""
    d = _echo(["--rate", str(rate)], seconds, domain)
    lat = np.array(d["latencies_s"][int(rate * 0.5):] or [np.nan]) * 1e3
    return {"rate_hz": d["rate_hz"], "p50_ms": float(np.nanpercentile(lat, 50)),
            "p99_ms": float(np.nanpercentile(lat, 99)), "max_ms": float(np.nanmax(lat))}


def echo_lockstep(seconds: float, domain: int) -> float:
    """The lockstep floor: round trips per second of the bare echo pair, one message at a time."""
    return float(_echo(["--lockstep"], seconds, domain)["round_trips_per_s"])


def lockstep(duration: float, domain: int, record: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as d:
        summary, st, cpu = run(Path(d), duration, True, 1000.0, domain, record)
    return {"periods": st["ticks"], "wall_s": st["loop_wall_s"], "periods_per_s": st["ticks"] / st["loop_wall_s"],
            "cpu_pct": cpu}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 2000.0, 4000.0],
                    help="control rates to try in Hz (default 1000 2000 4000)")
    ap.add_argument("--quick", action="store_true", help="2 s runs, 1 kHz and 2 kHz only")
    ap.add_argument("--json", metavar="FILE", help="write the figures of this run as JSON (the keys of issue 16)")
    ap.add_argument("--no-rt", action="store_true", help="skip the run with --rt (cores pinned, SCHED_FIFO)")
    a = ap.parse_args(argv)
    if a.quick:
        a.duration, a.rates = 2.0, [1000.0, 2000.0]
    from rotor_monitor.testing import fresh_domain_id

    domain = fresh_domain_id()
    load0 = os.getloadavg()[0]
    print(f"# closed loop over DDS, 3 processes, {os.cpu_count()} cores; {a.duration:g} s simulated per run; "
          f"load {load0:.2f}")
    k = kernel_floor()
    print(f"OS floor: sleep(0.9 ms) wakes late by p50 {k['sleep_over_p50_ms']:.3f} / "
          f"p99 {k['sleep_over_p99_ms']:.3f} ms; "
          f"pipe round trip to another process p50 {k['pipe_rt_p50_ms']:.3f} / p99 {k['pipe_rt_p99_ms']:.3f} ms")
    base = echo_baseline(min(a.duration, 5.0), 1000.0, domain)
    print(f"floor, bare rclpy echo at 1 kHz (bench/rclpy_echo.py): timer {base['rate_hz']:.0f} Hz, "
          f"rt p50 {base['p50_ms']:.3f} ms, p99 {base['p99_ms']:.3f} ms, max {base['max_ms']:.3f} ms")
    floor_ls = echo_lockstep(min(a.duration, 5.0), domain)
    print(f"floor, bare rclpy echo one message at a time: {floor_ls:.0f} round trips/s")
    print(f"{'rate Hz':>8} {'ticks':>7} {'rt p50 ms':>10} {'rt p99 ms':>10} {'rt max ms':>10} {'missed %':>9} "
          f"{'jit p99':>8} {'late %':>7} {'skip %':>7} {'wd':>3} {'ticks/s':>8} {'rho max':>8}")
    held, twin = None, None
    for rate in a.rates:
        r = real_time(a.duration, rate, domain)
        print(f"{r['rate_hz']:8.0f} {r['ticks']:7d} {r['rt_p50_ms']:10.3f} {r['rt_p99_ms']:10.3f} "
              f"{r['rt_max_ms']:10.3f} {r['missed_pct']:9.3f} {r['jitter_p99_ms']:8.3f} {r['late_pct']:7.2f} "
              f"{r['skipped_pct']:7.2f} "
              f"{r['failsafe']:3d} {r['rate_hz_achieved']:8.1f} {r['rho_max']:8.3f}")
        if rate == 1000.0:
            twin = r
            print(f"{'':8} twin / bare echo at 1 kHz: p50 x{r['rt_p50_ms'] / base['p50_ms']:.2f}, "
                  f"p99 x{r['rt_p99_ms'] / base['p99_ms']:.2f}; CPU % of a core {_cpu(r)}")
        if r["missed_pct"] < 1.0 and not r["unbounded"]:
            held = max(held or 0.0, rate)
    print(f"highest rate held (ticks more than a period late < 1 %): {held:g} Hz" if held else "no rate held")
    rec = real_time(a.duration, 1000.0, domain, record=True)
    print(f"1 kHz with recording (bag + rerun .rrd): rt p50 {rec['rt_p50_ms']:.3f} ms, p99 {rec['rt_p99_ms']:.3f} ms, "
          f"late ticks {rec['late_tick_pct']:.3f} %, late answers {rec['late_pct']:.2f} %; CPU % of a core {_cpu(rec)}")
    rtr = None
    if not a.no_rt:
        rtr = real_time(a.duration, 1000.0, domain, record=True, rt=True)
        print(f"1 kHz with recording and --rt ({rtr['rt']}): rt p50 {rtr['rt_p50_ms']:.3f} ms, p99 "
              f"{rtr['rt_p99_ms']:.3f} ms, late ticks {rtr['late_tick_pct']:.3f} %; CPU % {_cpu(rtr)}")
    ls = lockstep(a.duration, domain, record=True)
    print(f"lockstep with recording: {ls['periods']} periods in {ls['wall_s']:.2f} s wall (first to last answer) = "
          f"{ls['periods_per_s']:.0f} periods/s ({ls['periods_per_s'] / floor_ls:.2f} of the echo's one-at-a-time "
          f"rate)")
    load1 = os.getloadavg()[0]
    print(f"load at the end {load1:.2f}")
    if a.json:
        doc = {"floor_rt_p50_ms": base["p50_ms"], "floor_rt_p99_ms": base["p99_ms"],
               "twin_rt_p50_ms": twin and twin["rt_p50_ms"], "twin_rt_p99_ms": twin and twin["rt_p99_ms"],
               "twin_late_tick_pct": twin and twin["late_tick_pct"],
               "rec_rt_p50_ms": rec["rt_p50_ms"], "rec_rt_p99_ms": rec["rt_p99_ms"],
               "rec_late_tick_pct": rec["late_tick_pct"],
               **{f"{n.split('_')[1]}_cpu_pct": rec["cpu_pct"].get(n) for n in NODES},
               "lockstep_periods_per_s": ls["periods_per_s"], "floor_lockstep_periods_per_s": floor_ls,
               "max_rate_hz": held, "load_start": load0, "load_end": load1, "duration_s": a.duration}
        if rtr is not None:
            doc.update(rt_rec_rt_p50_ms=rtr["rt_p50_ms"], rt_rec_rt_p99_ms=rtr["rt_p99_ms"],
                       rt_rec_late_tick_pct=rtr["late_tick_pct"], rt_applied=rtr["rt"])
        Path(a.json).write_text(json.dumps(doc, indent=2))
    return 0


def _cpu(r: dict) -> str:
    return ", ".join(f"{n.split('_')[1]} {v:.0f}" for n, v in r["cpu_pct"].items()) or "not measured"


if __name__ == "__main__":
    sys.exit(main())
