#!/usr/bin/env python3
"""Memory of a long .rrd recording: how the batch length decides the growth (issue 6).

Run from the repository root with the project's venv::

    .venv/bin/python bench/bench_rerun_memory.py              # 30 min of data per case, ≈ 2 min
    .venv/bin/python bench/bench_rerun_memory.py --minutes 5  # quick look

A Rerun .rrd file sink keeps an index entry of every chunk it wrote, for the footer it writes
at close (``rerun rrd verify`` requires the footer), so a recording's resident memory grows
with the number of chunks until the file is closed.  Each case feeds
:class:`rotor_monitor.rerun_stream.RerunStream` the twin's 1 kHz stream (displacement, the
four coil currents, the contact force) as fast as it goes, in its own process (RSS is per
process), and reads the RSS after each minute of data, once the sink has written everything
(``flush``).  Growth = the RSS after the last minute against the RSS after the second (the
first minute holds the SDK's start-up allocations).

Cases: the baseline is the stream as it was before (0.25 s batches and the two air-gap lines
sent with every batch); then 0.25 s batches with the air-gap lines every 5 s (what the live
sinks do), the ``save`` default (2 s batches), and, as the floor, the baseline with no footer
(``write_footer=False``: no index is kept, but ``rerun rrd verify`` rejects the file).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("TELEMETRY_ENABLED", "false")

CASES = {  # name: (batch_s, air-gap lines every ... s (0 = every batch), footer)
    "baseline: 0.25 s batches, air gap every batch": (0.25, 0.0, True),
    "0.25 s batches, air gap every 5 s (live sinks)": (0.25, 5.0, True),
    "2 s batches, air gap every 5 s (save default)": (2.0, 5.0, True),
    "floor: baseline without the footer index": (0.25, 0.0, False),
}


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def child(batch_s: float, reference_every_s: float, footer: bool, minutes: int, path: str) -> dict:
    """Feed ``minutes`` of data; RSS after each minute, chunks sent, wall time."""
    import rerun as rr

    from rotor_monitor import rerun_stream

    rerun_stream.REFERENCE_EVERY_S = reference_every_s  # 0: a point pair with every batch, as before
    rec = rr.RecordingStream(rerun_stream.APP_ID)
    rec.save(path, default_blueprint=rerun_stream.blueprint(), write_footer=footer)
    stream = rerun_stream.RerunStream(rec, 5e-4, batch_s=batch_s, max_wait_s=1e9)  # batches by data only
    rss, t0 = [], time.perf_counter()
    for m in range(minutes):
        for k in range(m * 60_000, (m + 1) * 60_000):
            t = k * 1_000_000
            stream.displacement(t, 2e-4 * math.cos(0.41 * k), 2e-4 * math.sin(0.41 * k))
            stream.currents(t, (1.2, 1.3, 1.2, 1.3))
            stream.contact(t, 0.0, 0.0)
        stream.flush()
        rec.flush(timeout_sec=60.0)
        rss.append(rss_mib())
    wall = time.perf_counter() - t0
    stream.close()
    return {"rss_mib": rss, "after_close_mib": rss_mib(), "chunks_sent": stream.batches * 7 + 2 * stream.references,
            "wall_s": wall, "file_mib": os.path.getsize(path) / 2**20}


def run_case(name: str, minutes: int, tmp: Path) -> dict:
    batch_s, ref_s, footer = CASES[name]
    path = tmp / f"case{list(CASES).index(name)}.rrd"
    code = (f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import bench_rerun_memory as b; "
            f"print(json.dumps(b.child({batch_s}, {ref_s}, {footer}, {minutes}, {str(path)!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    rss = res["rss_mib"]
    res["growth"] = rss[-1] / rss[min(1, len(rss) - 1)] - 1.0
    res["growth_mib"] = rss[-1] - rss[min(1, len(rss) - 1)]
    path.unlink(missing_ok=True)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=int, default=30, help="minutes of 1 kHz data per case (default 30)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    a = ap.parse_args(argv)
    if a.minutes < 3:
        ap.error("--minutes: at least 3 (growth is measured from the second minute)")
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench_rerun_memory_") as tmp:
        for i, name in enumerate(CASES, 1):
            print(f"[{i}/{len(CASES)}] {name}: {a.minutes} min of data ...", flush=True)
            results[name] = run_case(name, a.minutes, Path(tmp))
    base = results[next(iter(CASES))]["growth_mib"]
    print(f"\n{'case':<50} {'RSS min 2 -> end':>18} {'growth':>8} {'vs baseline':>11} {'chunks':>7} "
          f"{'after close':>11}")
    for name, r in results.items():
        rss = r["rss_mib"]
        ratio = r["growth_mib"] / base if base > 0 else float("nan")
        print(f"{name:<50} {rss[1]:7.1f} -> {rss[-1]:6.1f} MiB {r['growth'] * 100:+7.1f} % {ratio:10.2f}x "
              f"{r['chunks_sent']:7d} {r['after_close_mib']:8.1f} MiB")
    print(f"\n{a.minutes} min of data per case; 'vs baseline': growth in MiB relative to the baseline's; "
          "'after close': RSS once the file is finished.")
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
