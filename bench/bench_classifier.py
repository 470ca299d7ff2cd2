"""Cost of the motion classifier: latency per window and CPU per second of 1 kHz data.

    .venv/bin/python bench/bench_classifier.py [--seconds 30] [--repeats 20]

Three signals of the default rig (Ω = 410 rad/s, 1 kHz, 15.3 samples per revolution): the
twin's preset ``pd`` (periodic, no rub) and ``off`` (quasi-periodic with rub), both from
``simulate_sampled``, and a chaotic forced Duffing series (tests/support/synthetic_orbits.py).

* latency: :func:`classify_window` on one default window (128 revolutions ≈ 1,960 samples),
  sections and slopes computed inside, as a monitor would on a fresh buffer; median and 95th
  percentile over the repeats (wall clock, one thread);
* streaming CPU: a live monitor classifies one window per hop (32 revolutions = 0.49 s of
  data), so its share of a core is latency / hop duration;
* batch CPU: :func:`classify_series` over the whole record (sections once, then every
  window), CPU seconds per second of data.

Target: < 10 % of one core per second of 1 kHz data.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from rotor_monitor.motion.classifier import HOP_REV, WINDOW_REV, classify_series, classify_window  # noqa: E402
from rotor_monitor.motion.series import make_series  # noqa: E402


def twin_series(name: str, seconds: float):
    from rotor_controller.offline.closed_loop import simulate_sampled
    from rotor_sim.model.presets import preset
    tr = simulate_sampled(preset(name), n_periods=int(seconds * 1000))
    return make_series(tr.t, tr.x, tr.y, tr.state[:, 2], tr.state[:, 3], tr.phase, air_gap_m=tr.air_gap_m)


def duffing_series(seconds: float):
    from support import synthetic_orbits as so
    n_rev = seconds * 410.0 / (2 * math.pi)
    data, _ = so.duffing(np.random.default_rng(0), n_rev=n_rev)
    return make_series(**data, air_gap_m=None)


def window_of(series, omega=410.0):
    n = int(round(WINDOW_REV * 2 * math.pi / omega * 1000))
    i0 = len(series) - n
    return series.slice(i0, len(series))


def measure(label, series, repeats):
    win = window_of(series)
    classify_window(win)  # warm-up (imports, caches)
    wall = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        w = classify_window(win)
        wall.append(time.perf_counter() - t0)
    wall = np.array(wall) * 1e3
    hop_s = HOP_REV * 2 * math.pi / 410.0
    span = series.t[-1] - series.t[0]
    c0 = time.process_time()
    v = classify_series(series)
    cpu = time.process_time() - c0
    print(f"| {label} | {w.cls} | {len(win)} | {np.median(wall):.1f} | {np.percentile(wall, 95):.1f} | "
          f"{100 * np.median(wall) / 1e3 / hop_s:.1f} % | {len(v.windows)} | {100 * cpu / span:.2f} % | {v.cls} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="length of each record, s (default 30)")
    ap.add_argument("--repeats", type=int, default=20, help="timed repeats per window (default 20)")
    args = ap.parse_args(argv)
    print(f"# rotor-monitor classifier cost: {args.seconds:g} s records at 1 kHz, window {WINDOW_REV} rev, "
          f"hop {HOP_REV} rev ({HOP_REV * 2 * math.pi / 410.0:.2f} s)")
    print("| signal | window class | samples/window | latency median ms | p95 ms | streaming CPU (latency/hop) "
          "| windows | batch CPU per s of data | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    measure("twin `pd`", twin_series("pd", args.seconds), args.repeats)
    measure("twin `off` (rub)", twin_series("off", args.seconds), args.repeats)
    measure("Duffing (chaotic)", duffing_series(args.seconds), args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
