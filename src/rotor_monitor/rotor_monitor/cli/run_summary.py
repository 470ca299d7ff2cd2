"""What ``rotor-twin run`` reports when the nodes have stopped: the summary (summary.json and the
lines printed), from the simulator's and the monitor's statistics files, and the repair of the bag
of a monitor that did not finish (docs/RECORDING.md, "Crashes and recovery")."""

from __future__ import annotations

import json
import os
from pathlib import Path

from rotor_sim.ros.topics import PER_SAMPLE_TOPICS, TOPICS

__all__ = ["BAG_DIR", "SIMULATOR_TOPICS", "collect", "foreign_publishers", "print_summary", "recording_faults",
           "repair_recording"]

BAG_DIR = "bag"
#: what the simulator publishes once per sample: a recorded run holds each to its last sample
SIMULATOR_TOPICS = tuple(sorted(t for t in PER_SAMPLE_TOPICS if TOPICS[t].publishers == ("rotor_sim",)))


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def repair_recording(out: Path, monitor, record: bool) -> dict | None:
    """A monitor that did not finish (killed, crashed) leaves its bag's last split without a footer and
    unlisted: repair the bag in place (docs/RECORDING.md, "Crashes and recovery"); what was done, or None."""
    bag = out / BAG_DIR
    if not record or (monitor.returncode == 0 and (out / "monitor_summary.json").exists()) or not bag.is_dir():
        return None
    from rotor_monitor.record.bag_recovery import BagReadError
    from rotor_monitor.record.bag_repair import repair_bag

    try:
        rep = repair_bag(bag)
    except (BagReadError, OSError) as exc:
        return {"ok": False, "text": f"the bag could not be repaired: {exc}"}
    return {"ok": True, "text": rep.describe(), "rewritten": [p.name for p in rep.rewritten],
            "kept_aside": [p.name for p in rep.aside], "messages": rep.messages, "per_topic": rep.per_topic}


def recording_faults(out: Path, sim: dict, mon: dict, record: bool,
                     repaired: dict | None = None) -> list[tuple[bool, str]]:
    """What is wrong with the recording: the monitor never finished it, or it lacks the run's end."""
    if not record:
        return []
    if not mon:
        if repaired and repaired["ok"]:
            return [(True, f"the monitor did not finish (no summary); {repaired['text']}")]
        return [(True, f"the monitor did not finish (no summary): the bag may be unfinished"
                       f"{'; ' + repaired['text'] if repaired else ''}; "
                       f"rotor-twin bag recover {out / BAG_DIR} --in-place")]
    topics = (mon.get("recording") or {}).get("topics") or {}
    published = int(sim.get("ticks", 0)) - (1 if sim.get("unbounded") else 0)  # the unbounded state is not sent
    out = []
    for topic in SIMULATOR_TOPICS:  # the answers' last one may be in flight at the stop
        last = topics.get(topic, {}).get("last_k")
        out.append((bool(sim) and published > 0 and (last is None or last < published),
                    f"the bag's {topic} ends at sample {last}, the simulator published up to {published}"))
    return out


#: a node that takes longer than this after SIGINT is named in the printed summary
SLOW_STOP_S = 10.0


def collect(out: Path, nodes: dict, wall: float, interrupted: list, lockstep: bool, duration_s: float,
            record: bool = True, repaired: dict | None = None) -> dict:
    sim = _read_json(out / "sim_stats.json")
    sim.pop("latencies_s", None)
    mon = _read_json(out / "monitor_summary.json")
    codes = {n: (node.returncode if node.returncode is not None else "killed") for n, node in nodes.items()}
    failed = [n for n, node in nodes.items() if node.returncode not in (0, None) and not node.stopped_by_us]
    sim_ok = nodes["rotor_sim"].returncode == 0 and not nodes["rotor_sim"].stopped_by_us
    foreign = foreign_publishers(sim, mon)
    refused_foreign = int((sim.get("refused") or {}).get("foreign_publisher", 0))
    strict = sim.get("input_policy") == "strict"
    why = [reason for bad, reason in (
        *recording_faults(out, sim, mon, record, repaired),
        (not sim_ok, "the simulator did not finish its run"), (bool(failed), f"node(s) failed: {', '.join(failed)}"),
        (bool(interrupted), "interrupted"), (bool(sim.get("unbounded")), "the motion went unbounded"),
        (bool(sim.get("stopped_because")), f"the simulator stopped: {sim.get('stopped_because')}"),
        (refused_foreign > 0, f"the simulator refused {refused_foreign} answers for a foreign publisher"),
        (strict and bool(foreign), "foreign publisher(s) on the twin's topics (input_policy strict): "
         + "; ".join(f"{f['node']} (GID {f['gid']}) on {f['topic']}" + (" (duplicate)" if f.get("duplicate") else "")
                     for f in foreign)))
        if bad]
    warnings = []
    if mon.get("conflicting_samples"):
        warnings.append(f"the monitor received {mon['conflicting_samples']} samples again with other values (a "
                        "second publisher): its figures may hold that publisher's samples; the simulator's are its own")
    return {"ok": not why, "not_ok_because": why, "warnings": warnings, "mode": "lockstep" if lockstep else "real time",
            "duration_s": duration_s, "wall_s": wall, "exit_codes": codes, "failed_nodes": failed,
            "interrupted": bool(interrupted), "stopping": stopping(nodes), "foreign_publishers": foreign,
            "simulator": sim, "monitor": mon,
            "bag_repaired": repaired, "grade": mon.get("grade"),
            "out_dir": str(out)}


def stopping(nodes: dict) -> dict:
    """How each node the run had to stop ended: ``{name: {"s": seconds from its SIGINT to its exit,
    "by": the last signal sent}}`` (``"s"`` None when it outlived the SIGKILL); the nodes that ended
    by themselves are not in it."""
    return {n: {"s": node.stopped_in_s, "by": node.stopped_by} for n, node in nodes.items() if node.stopped_by}


def foreign_publishers(sim: dict, mon: dict) -> list[dict]:
    """The foreign publishers the simulator and the monitor saw (topic, node, GID, first seen, whether a second
    publisher of an expected name, seen by), once each."""
    out: dict[tuple, dict] = {}
    for who, doc in (("rotor_sim", sim), ("rotor_monitor", mon)):
        for f in doc.get("foreign_publishers") or []:
            key = (f.get("topic"), f.get("gid"))
            entry = out.setdefault(key, {k: f.get(k) for k in ("topic", "node", "gid", "first_seen")}
                                   | {"duplicate": bool(f.get("duplicate")), "seen_by": []})
            entry["seen_by"].append(who)
            entry["first_seen"] = min(entry["first_seen"], f.get("first_seen", entry["first_seen"]))
    return list(out.values())


def print_summary(s: dict, out: Path) -> None:
    sim, mon = s["simulator"], s["monitor"]
    print(f"rotor-twin run ({s['mode']}): {sim.get('ticks', 0)} control periods in {s['wall_s']:.1f} s wall")
    if sim:
        print(f"  peak r/c0 {sim.get('rho_max', float('nan')):.4f}   rub periods {sim.get('rub_periods')}   "
              f"unbounded {sim.get('unbounded')}")
        print(f"  round trip p50 {sim.get('latency_p50_s', float('nan')) * 1e3:.3f} ms  p99 "
              f"{sim.get('latency_p99_s', float('nan')) * 1e3:.3f} ms   missed periods {sim.get('missed_periods')}")
    if mon:
        print(f"  monitor: {mon.get('samples')} samples, rub fraction {mon.get('rub_fraction', 0):.4f}")
        cls = mon.get("classification") or {}
        if cls.get("class"):
            print(f"  motion: {cls['class']}, confidence {cls['confidence']:.2f} ({cls['agreeing_windows']} of "
                  f"{cls['voting_windows']} windows after {cls['skipped_transient_windows']} transient); "
                  f"windows {cls['window_counts']}")
    if (s.get("grade") or {}).get("text"):
        print(f"  grade: {s['grade']['text']}")
    rec = mon.get("recording") or {}
    if rec.get("bag"):
        gaps = ", ".join(f"{t} {n}" for t, n in rec.get("missing", {}).items() if n) or "none"
        print(f"  recorded {rec.get('received')} messages to {rec['bag']}; missing samples: {gaps}")
    if s.get("bag_repaired"):
        print(f"  BAG REPAIRED: {s['bag_repaired']['text']}")
    for f in s.get("foreign_publishers", []):
        second = ", a second publisher of an expected name" if f.get("duplicate") else ""
        print(f"  FOREIGN PUBLISHER: {f['node']} (GID {f['gid']}) on {f['topic']}{second}, "
              f"seen by {', '.join(f['seen_by'])}")
    for name in s["failed_nodes"]:
        print(f"  FAILED: {name} (exit {s['exit_codes'][name]}), see {out / 'logs' / (name + '.log')}")
    if s["interrupted"]:
        print("  interrupted: every node was stopped")
    slow = {n: v for n, v in s.get("stopping", {}).items() if v["by"] != "SIGINT" or (v["s"] or 0) > SLOW_STOP_S}
    if slow:
        print("  SLOW TO STOP (after SIGINT): " + "; ".join(
            (f"{n} {v['s']:.1f} s" if v["s"] is not None else f"{n} outlived") + (f" ({v['by']})" if v["by"] != "SIGINT"
                                                                                 else "") for n, v in slow.items())
              + f"; the logs: {out / 'logs'}")
    for w in s.get("warnings", []):
        print(f"  WARNING: {w}")
    if not s["ok"]:
        print(f"  NOT OK: {'; '.join(s['not_ok_because'])}")
    print(f"  output: {out}{os.sep}")
