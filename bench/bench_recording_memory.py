#!/usr/bin/env python3
"""Memory of a long recording: the .rrd sink per batch length, and the bag recorder (issue 6).

Run from the repository root with the project's venv::

    .venv/bin/python bench/bench_recording_memory.py              # 30 min of data per case, ≈ 9 min
    .venv/bin/python bench/bench_recording_memory.py --minutes 5  # quick look

A Rerun .rrd file sink keeps an index entry of every chunk it wrote, for the footer it writes
at close (``rerun rrd verify`` requires the footer), so a recording's resident memory grows
with the number of chunks until the file is closed.  Each case feeds
:class:`rotor_monitor.viz.rerun_stream.RerunStream` the twin's 1 kHz stream (displacement, the
four coil currents, the contact force) as fast as it goes, in its own process (RSS is per
process), and reads the RSS after each minute of data, once the sink has written everything
(``flush``).  Growth = the RSS after the last minute against the RSS after the second (the
first minute holds the SDK's start-up allocations).

Cases: the baseline is the stream as it was before (0.25 s batches and the two air-gap lines
sent with every batch); then 0.25 s batches with the air-gap lines every 5 s (what the live
sinks do), the ``save`` default (2 s batches), and, as the floor, the baseline with no footer
(``write_footer=False``: no index is kept, but ``rerun rrd verify`` rejects the file).

Last case, the bag: :class:`rotor_monitor.record.topic_recorder.TopicRecorder` writing a
:class:`~rotor_monitor.record.bag_writer.BagWriter` (zstd), fed the six per-period topics with a chunk
closed every 0.43 s of data (the node closes one every 0.5 s of wall time, ≈ 0.43 s of data in
lockstep).  Its Python allocations are traced too (``tracemalloc``): the MCAP writer keeps an
index entry per chunk for the summary, the recorder a bit per sample and topic.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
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
BAG_CASE = "bag recorder, a chunk every 0.43 s of data"
BAG_CHUNK_SAMPLES = 430


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def child(batch_s: float, reference_every_s: float, footer: bool, minutes: int, path: str) -> dict:
    """Feed ``minutes`` of data; RSS after each minute, chunks sent, wall time."""
    import rerun as rr
    from rotor_monitor.viz import rerun_stream

    rec = rr.RecordingStream(rerun_stream.APP_ID)
    rec.save(path, default_blueprint=rerun_stream.blueprint(), write_footer=footer)
    # max_wait_s: batches by data only; reference_every_s 0: a point pair with every batch, as before
    stream = rerun_stream.RerunStream(rec, 5e-4, batch_s=batch_s, max_wait_s=1e9, reference_every_s=reference_every_s)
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
    return {"rss_mib": rss, "after_close_mib": rss_mib(), "chunks_sent": stream.chunks,
            "wall_s": wall, "file_mib": os.path.getsize(path) / 2**20}


def bag_child(minutes: int, path: str) -> dict:
    """Feed ``minutes`` of the six per-period topics to the recorder; RSS and traced memory after each minute."""
    import gc
    import struct
    import tracemalloc

    from rotor_monitor.record.topic_recorder import PER_SAMPLE_TOPICS, TWIN_TOPICS, TopicRecorder, twin_bag_writer
    from rotor_sim.model.params import TwinParams, to_ros_yaml

    tracemalloc.start()
    p = TwinParams()
    writer = twin_bag_writer(path, p, to_ros_yaml(p))
    rec = TopicRecorder(writer, 1_000_000)
    topics = [t for t in TWIN_TOPICS if t in PER_SAMPLE_TOPICS]
    for t in topics:
        rec.add_topic(t, TWIN_TOPICS[t])
    body = bytes(48)  # the size of a twin message after its stamp; the content does not matter here
    rss, traced, t0 = [], [], time.perf_counter()
    for m in range(minutes):
        for k in range(m * 60_000, (m + 1) * 60_000):
            data = b"\x00\x01\x00\x00" + struct.pack("<iI", k // 1000, (k % 1000) * 1_000_000) + body  # CDR_LE
            for t in topics:
                rec.on_message(t, data, 1_700_000_000_000_000_000 + k * 1_000_000)
            if k % BAG_CHUNK_SAMPLES == 0:
                writer.flush()
        gc.collect()
        rss.append(rss_mib())
        traced.append(tracemalloc.get_traced_memory()[0] / 2**20)
    wall = time.perf_counter() - t0
    rec.close()
    return {"rss_mib": rss, "traced_mib": traced, "after_close_mib": rss_mib(), "chunks_sent": writer.chunks_flushed,
            "wall_s": wall, "file_mib": sum(f.stat().st_size for f in Path(path).glob("*.mcap")) / 2**20}


def run_case(name: str, minutes: int, tmp: Path) -> dict:
    here = str(Path(__file__).parent)
    if name == BAG_CASE:
        path = tmp / "bag"
        call = f"b.bag_child({minutes}, {str(path)!r})"
    else:
        batch_s, ref_s, footer = CASES[name]
        path = tmp / f"case{list(CASES).index(name)}.rrd"
        call = f"b.child({batch_s}, {ref_s}, {footer}, {minutes}, {str(path)!r})"
    code = (f"import json, sys; sys.path.insert(0, {here!r}); import bench_recording_memory as b; "
            f"print(json.dumps({call}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    rss = res["rss_mib"]
    res["growth"] = rss[-1] / rss[min(1, len(rss) - 1)] - 1.0
    res["growth_mib"] = rss[-1] - rss[min(1, len(rss) - 1)]
    if path.is_dir():
        shutil.rmtree(path)
    else:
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
    with tempfile.TemporaryDirectory(prefix="bench_recording_memory_") as tmp:
        names = [*CASES, BAG_CASE]
        for i, name in enumerate(names, 1):
            print(f"[{i}/{len(names)}] {name}: {a.minutes} min of data ...", flush=True)
            results[name] = run_case(name, a.minutes, Path(tmp))
    base = results[next(iter(CASES))]["growth_mib"]
    print(f"\n{'case':<50} {'RSS min 2 -> end':>18} {'growth':>8} {'vs baseline':>11} {'chunks':>7} "
          f"{'after close':>11}")
    for name, r in results.items():
        if name == BAG_CASE:
            continue
        rss = r["rss_mib"]
        ratio = r["growth_mib"] / base if base > 0 else float("nan")
        print(f"{name:<50} {rss[1]:7.1f} -> {rss[-1]:6.1f} MiB {r['growth'] * 100:+7.1f} % {ratio:10.2f}x "
              f"{r['chunks_sent']:7d} {r['after_close_mib']:8.1f} MiB")
    r = results[BAG_CASE]
    rss, tr = r["rss_mib"], r["traced_mib"]
    print(f"\n{BAG_CASE}: RSS {rss[1]:.1f} -> {rss[-1]:.1f} MiB ({r['growth'] * 100:+.1f} %), Python allocations "
          f"{tr[1]:.2f} -> {tr[-1]:.2f} MiB, {r['chunks_sent']} chunks, {r['file_mib']:.0f} MiB of bag")
    print(f"\n{a.minutes} min of data per case; 'vs baseline': growth in MiB relative to the baseline's; "
          "'after close': RSS once the file is finished.")
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
