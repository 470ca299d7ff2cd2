"""Benchmark of the closed loop over DDS (issue 3): three node processes on this machine.

First the floor the OS gives any Python process here (timer wake-up lateness, a cross-process
pipe round trip) and a bare rclpy ping/echo at 1 kHz, the baseline.  Then real time at 1 kHz:
round trip (displacement stamp published → currents received by the simulator) p50/p99/max,
missed periods (ticks run more than a period late), tick jitter p99 (how late a tick ran
after its due time), late answers (ticks that had to hold an
older answer: the only timing fault that changes the physics), skipped periods, watchdog
firings, achieved tick rate; then the highest control rate that still holds (missed < 1 %);
lockstep throughput in control periods per second.

    .venv/bin/python bench/bench_loop.py [--duration 10] [--rates 1000 2000 4000] [--quick]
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


def run(out: Path, duration: float, lockstep: bool, rate: float, domain: int, record: bool = False) -> dict:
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
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", RERUN_ANALYTICS="0")
    subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=duration * 20 + 120)
    summary = json.loads((out / "run" / "summary.json").read_text())
    stats = json.loads((out / "run" / "sim_stats.json").read_text())
    return summary, stats


def real_time(duration: float, rate: float, domain: int, record: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as d:
        summary, st = run(Path(d), duration, False, rate, domain, record)
    lat = np.array(st.get("latencies_s") or [np.nan]) * 1e3
    ticks = st["ticks"]
    return {"rate_hz": rate, "ticks": ticks, "wall_s": st.get("wall_s", np.nan),
            "rt_p50_ms": float(np.nanpercentile(lat, 50)), "rt_p99_ms": float(np.nanpercentile(lat, 99)),
            "rt_max_ms": float(np.nanmax(lat)), "missed_pct": 100.0 * st["missed_periods"] / max(ticks, 1),
            "rho_max": st["rho_max"], "unbounded": st["unbounded"],
            "late_pct": 100.0 * st.get("late_answers", 0) / max(ticks, 1),
            "skipped_pct": 100.0 * st.get("skipped_periods", 0) / max(ticks, 1),
            "failsafe": st.get("failsafe_engaged", 0), "jitter_p99_ms": 1e3 * st.get("tick_lateness_p99_s", np.nan),
            "rate_hz_achieved": st.get("ticks_run", 0) / st.get("wall_s", np.nan)}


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


def echo_baseline(seconds: float, rate: float, domain: int) -> dict:
    """The bare rclpy round trip (bench/rclpy_echo.py) at ``rate``, measured in this run."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    here = Path(__file__).with_name("rclpy_echo.py")
    echo = subprocess.Popen([sys.executable, str(here), "echo", "--seconds", str(seconds)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        res = subprocess.run([sys.executable, str(here), "ping", "--rate", str(rate), "--seconds", str(seconds)],
                             env=env, capture_output=True, text=True, timeout=seconds + 60)
    finally:
        echo.terminate()
        echo.wait(timeout=10)
    d = json.loads(res.stdout.strip().splitlines()[-1])
    lat = np.array(d["latencies_s"][int(rate * 0.5):] or [np.nan]) * 1e3
    return {"rate_hz": d["rate_hz"], "p50_ms": float(np.nanpercentile(lat, 50)),
            "p99_ms": float(np.nanpercentile(lat, 99)), "max_ms": float(np.nanmax(lat))}


def lockstep(duration: float, domain: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        summary, st = run(Path(d), duration, True, 1000.0, domain)
    return {"periods": st["ticks"], "wall_s": st["loop_wall_s"], "periods_per_s": st["ticks"] / st["loop_wall_s"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 2000.0, 4000.0],
                    help="control rates to try in Hz (default 1000 2000 4000)")
    ap.add_argument("--quick", action="store_true", help="2 s runs, 1 kHz and 2 kHz only")
    a = ap.parse_args(argv)
    if a.quick:
        a.duration, a.rates = 2.0, [1000.0, 2000.0]
    domain = 150 + os.getpid() % 50
    print(f"# closed loop over DDS, 3 processes, {os.cpu_count()} cores; {a.duration:g} s simulated per run")
    k = kernel_floor()
    print(f"OS floor: sleep(0.9 ms) wakes late by p50 {k['sleep_over_p50_ms']:.3f} / "
          f"p99 {k['sleep_over_p99_ms']:.3f} ms; "
          f"pipe round trip to another process p50 {k['pipe_rt_p50_ms']:.3f} / p99 {k['pipe_rt_p99_ms']:.3f} ms")
    base = echo_baseline(min(a.duration, 5.0), 1000.0, domain)
    print(f"baseline, bare rclpy echo at 1 kHz (bench/rclpy_echo.py): timer {base['rate_hz']:.0f} Hz, "
          f"rt p50 {base['p50_ms']:.3f} ms, p99 {base['p99_ms']:.3f} ms, max {base['max_ms']:.3f} ms")
    print(f"{'rate Hz':>8} {'ticks':>7} {'rt p50 ms':>10} {'rt p99 ms':>10} {'rt max ms':>10} {'missed %':>9} "
          f"{'jit p99':>8} {'late %':>7} {'skip %':>7} {'wd':>3} {'ticks/s':>8} {'rho max':>8}")
    held = None
    for rate in a.rates:
        r = real_time(a.duration, rate, domain)
        print(f"{r['rate_hz']:8.0f} {r['ticks']:7d} {r['rt_p50_ms']:10.3f} {r['rt_p99_ms']:10.3f} "
              f"{r['rt_max_ms']:10.3f} {r['missed_pct']:9.3f} {r['jitter_p99_ms']:8.3f} {r['late_pct']:7.2f} "
              f"{r['skipped_pct']:7.2f} "
              f"{r['failsafe']:3d} {r['rate_hz_achieved']:8.1f} {r['rho_max']:8.3f}")
        if rate == 1000.0:
            print(f"{'':8} twin / bare echo at 1 kHz: p50 x{r['rt_p50_ms'] / base['p50_ms']:.2f}, "
                  f"p99 x{r['rt_p99_ms'] / base['p99_ms']:.2f}")
        if r["missed_pct"] < 1.0 and not r["unbounded"]:
            held = rate
    print(f"highest rate held (missed < 1 %): {held:g} Hz" if held else "no rate held (missed < 1 %)")
    r = real_time(a.duration, 1000.0, domain, record=True)
    print(f"1 kHz with recording (bag + rerun .rrd): rt p50 {r['rt_p50_ms']:.3f} ms, p99 {r['rt_p99_ms']:.3f} ms, "
          f"missed {r['missed_pct']:.3f} %, late answers {r['late_pct']:.2f} %, rho max {r['rho_max']:.3f}")
    ls = lockstep(a.duration, domain)
    print(f"lockstep: {ls['periods']} periods in {ls['wall_s']:.2f} s wall (first to last answer) = "
          f"{ls['periods_per_s']:.0f} periods/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
