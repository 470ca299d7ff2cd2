"""What the monitor does with every serialized message it records.

:class:`TopicRecorder` writes each message to a :class:`~.bag_writer.BagWriter` with its receive
time as log time and its header stamp as publish time, counts what arrived per topic and
finds drops: the simulator stamps sample k with k·T on every state topic, so a k that never
arrived on a topic is a message lost (or, on /amb/coil_currents, a sample the controller did
not answer); a k that arrived twice is a lockstep resend.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Mapping
from pathlib import Path

from rotor_sim.ros.topics import MONITOR_TOPICS, PER_SAMPLE_TOPICS, TWIN_TOPICS

from rotor_monitor.record import msg_defs
from rotor_monitor.record.bag_writer import BagWriter

__all__ = ["MONITOR_TOPICS", "PER_SAMPLE_TOPICS", "RECORDED_TOPICS", "TWIN_TOPICS", "SampleSequence", "TopicRecorder",
           "stamp_ns", "twin_bag_writer"]

#: The topics the monitor records by default, with their types: the closed loop's (TWIN_TOPICS)
#: and its own (MONITOR_TOPICS), from the topic table (docs/TOPICS.md).
RECORDED_TOPICS = {**TWIN_TOPICS, **MONITOR_TOPICS}


def stamp_ns(data: bytes) -> int:
    """The leading ``builtin_interfaces/Time`` of a CDR message (a Header's stamp, or /clock)."""
    if len(data) < 12:
        raise ValueError("message shorter than a CDR header and a stamp")
    fmt = "<iI" if data[1] & 1 else ">iI"  # encapsulation: CDR_LE (0x0001) or CDR_BE (0x0000)
    sec, nsec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nsec


class SampleSequence:
    """Which samples k (stamps k·T) arrived on one topic; a bit per sample.

    A sample that arrived before and is older than the newest one starts a new run: a restarted
    simulator counts again from k = 0 (a lockstep resend is the newest sample again, a
    duplicate).  Missing samples are counted per run and summed."""

    def __init__(self, period_ns: int):
        self.period_ns = period_ns
        self.bits = bytearray()
        self.unique = 0
        self.duplicates = 0
        self.off_grid = 0
        self.first_k: int | None = None  # of the current run
        self.last_k: int | None = None
        self.runs = 1
        self._earlier_unique = 0
        self._earlier_missing = 0

    def add(self, stamp: int) -> None:
        k, rem = divmod(stamp, self.period_ns)
        if rem or k < 0:
            self.off_grid += 1
            return
        byte, bit = divmod(k, 8)
        if byte < len(self.bits) and self.bits[byte] >> bit & 1:
            if k == self.last_k:
                self.duplicates += 1
                return
            self._new_run()
        if byte >= len(self.bits):
            self.bits.extend(bytes(max(byte + 1 - len(self.bits), len(self.bits))))
        self.bits[byte] |= 1 << bit
        self.unique += 1
        self.first_k = k if self.first_k is None else min(self.first_k, k)
        self.last_k = k if self.last_k is None else max(self.last_k, k)

    def _new_run(self) -> None:
        self._earlier_unique += self.unique
        self._earlier_missing += self.missing_in_run
        self.runs += 1
        self.bits = bytearray()
        self.unique = 0
        self.first_k = self.last_k = None

    @property
    def missing_in_run(self) -> int:
        """Samples 0..last_k of the current run that never arrived (a late start counts: the sim starts at 0)."""
        return 0 if self.last_k is None else self.last_k + 1 - self.unique

    @property
    def missing(self) -> int:
        """Missing samples over all runs."""
        return self._earlier_missing + self.missing_in_run

    def summary(self) -> dict:
        return {"unique_samples": self._earlier_unique + self.unique, "first_k": self.first_k,
                "last_k": self.last_k, "missing": self.missing, "duplicates": self.duplicates,
                "off_grid": self.off_grid, "runs": self.runs}


class TopicRecorder:
    """Counts, and (when ``writer`` is given) records, serialized messages per topic."""

    def __init__(self, writer: BagWriter | None, period_ns: int, periodic: Iterable[str] = PER_SAMPLE_TOPICS):
        self.writer = writer
        self.period_ns = period_ns
        self.periodic = frozenset(periodic)
        self.types: dict[str, str] = {}
        self.stamped: dict[str, bool] = {}
        self.received: dict[str, int] = {}
        self.bytes: dict[str, int] = {}
        self.sequences: dict[str, SampleSequence] = {}
        self.bad = 0

    def add_topic(self, topic: str, msg_type: str, qos_profiles: list[dict] | None = None) -> None:
        if topic in self.types:
            return
        self.types[topic] = msg_type
        self.stamped[topic] = msg_defs.first_field_is_stamp(msg_type)
        self.received[topic] = 0
        self.bytes[topic] = 0
        if topic in self.periodic and self.stamped[topic]:
            self.sequences[topic] = SampleSequence(self.period_ns)
        if self.writer is not None:
            self.writer.add_topic(topic, msg_type, qos_profiles)

    def on_message(self, topic: str, data: bytes, recv_ns: int) -> None:
        """One serialized message received at ``recv_ns`` (wall clock, ns since the epoch)."""
        self.received[topic] += 1
        self.bytes[topic] += len(data)
        stamp = None
        if self.stamped[topic]:
            try:
                stamp = stamp_ns(data)
            except ValueError:
                self.bad += 1
        seq = self.sequences.get(topic)
        if seq is not None and stamp is not None:
            seq.add(stamp)
        if self.writer is not None:
            self.writer.write(topic, data, recv_ns, stamp if stamp is not None else recv_ns)

    def tick(self) -> None:
        """Call periodically: closes a chunk when the flush interval passed."""
        if self.writer is not None:
            self.writer.maybe_flush()

    def summary(self) -> dict:
        topics = {}
        lasts = [s.last_k for s in self.sequences.values() if s.last_k is not None]
        newest = max(lasts) if lasts else None
        for t in self.types:
            entry = {"type": self.types[t], "received": self.received[t], "bytes": self.bytes[t]}
            if t in self.sequences:
                seq = self.sequences[t]
                entry.update(seq.summary())
                # samples after this topic's last one that other topics have: lost at the end, or simply
                # not arrived yet when the recording stopped (1 is normal for /amb/coil_currents)
                entry["behind_newest"] = None if seq.last_k is None or newest is None else newest - seq.last_k
            topics[t] = entry
        drops = {t: s.missing for t, s in self.sequences.items()}
        out = {"topics": topics, "received": sum(self.received.values()), "missing": drops,
               "missing_total": sum(drops.values()), "newest_k": newest, "unparsable_stamps": self.bad}
        if self.writer is not None:
            out["bag"] = str(self.writer.path)
            out["chunks"] = self.writer.chunks_flushed
        return out

    def drop_report(self) -> str:
        s = self.summary()
        parts = [f"{t} {n}" for t, n in s["missing"].items() if n]
        dup = sum(q.duplicates for q in self.sequences.values())
        runs = max((q.runs for q in self.sequences.values()), default=1)
        behind = [f"{t} {e['behind_newest']}" for t, e in s["topics"].items() if (e.get("behind_newest") or 0) > 1]
        return (f"received {s['received']} messages on {len(self.types)} topics; missing samples: "
                f"{', '.join(parts) if parts else 'none'}; duplicates {dup}"
                + (f"; {runs} runs of the simulator (it restarted)" if runs > 1 else "")
                + (f"; ending short of sample {s['newest_k']}: {', '.join(behind)}" if behind else ""))

    def close(self, extra: Mapping[str, str] | None = None) -> None:
        if self.writer is not None and not self.writer.closed:
            custom = {"rotor_twin.recording": json.dumps(self.summary(), separators=(",", ":"))}
            custom.update(extra or {})
            self.writer.close(custom)


def twin_bag_writer(path: str | Path, params, params_yaml: str, source: str = "", **kw) -> BagWriter:
    """A bag writer that carries the twin's parameter set: metadata record ``rotor_twin_params``
    (``params.yaml`` = the ROS 2 parameters file, ``params.json``) and custom_data ``rotor_twin.params``."""
    flat = json.dumps(params.to_dict(), separators=(",", ":"))
    return BagWriter(path, custom_data={"rotor_twin.params": flat, "rotor_twin.source": source},
                     metadata_records={"rotor_twin_params": {"params.yaml": params_yaml, "params.json": flat,
                                                             "source": source}}, **kw)
