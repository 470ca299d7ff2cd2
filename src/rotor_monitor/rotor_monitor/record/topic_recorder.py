"""What the monitor does with every serialized message it records.

:class:`TopicRecorder` writes each message to a :class:`~.bag_writer.BagWriter` with its receive
time as log time and, for a per-sample topic, its header stamp as publish time (else the receive
time too), counts what arrived per topic and
finds drops: the simulator stamps sample k with k·T on every state topic, so a k that never
arrived on a topic is a message lost (or, on /amb/coil_currents, a sample the controller did
not answer); the newest k arriving again is a lockstep resend.  A stamp that cannot be indexed
(negative, off the grid, implausibly far ahead, an old one replayed) is written to the bag like
any other message but set aside from the counts (:class:`SampleSequence`, docs/RECORDING.md).
A foreign publisher the monitor's publisher watch reports (:meth:`TopicRecorder.foreign`) is
listed per topic in the summary (``foreign_publishers``: node and GID), with the messages received
on the topic while one was present (``received_while_foreign``): a message carries no sender, so
these are the messages that may be foreign.  The summary goes into the bag (``rotor_twin.recording``).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from rotor_sim.ros.publisher_watch import GraphView
from rotor_sim.ros.topics import MONITOR_TOPICS, PER_SAMPLE_TOPICS, TWIN_TOPICS

from rotor_monitor.record import msg_defs
from rotor_monitor.record.bag_writer import BagWriter
from rotor_monitor.record.sample_sequence import INDEX_REFUSALS, SampleSequence, Verdict, sample_index

__all__ = ["MONITOR_TOPICS", "PER_SAMPLE_TOPICS", "PUBLISHERS_KEY", "RECORDED_TOPICS", "TWIN_TOPICS", "SampleSequence",
           "TopicRecorder", "Verdict", "sample_index", "stamp_ns", "twin_bag_writer"]

#: The topics the monitor records by default, with their types: the closed loop's (TWIN_TOPICS)
#: and its own (MONITOR_TOPICS), from the topic table (docs/TOPICS.md).
RECORDED_TOPICS = {**TWIN_TOPICS, **MONITOR_TOPICS}
#: the channel metadata key of the publishers offering a topic when its channel opened (JSON list)
PUBLISHERS_KEY = "rotor_twin.publishers"


def stamp_ns(data: bytes) -> int:
    """The leading ``builtin_interfaces/Time`` of a CDR message (a Header's stamp, or /clock);
    ValueError when there is none (too short) or it is not a time (``nanosec`` >= 1e9)."""
    if len(data) < 12:
        raise ValueError("message shorter than a CDR header and a stamp")
    fmt = "<iI" if data[1] & 1 else ">iI"  # encapsulation: CDR_LE (0x0001) or CDR_BE (0x0000)
    sec, nsec = struct.unpack_from(fmt, data, 4)
    if nsec >= 1_000_000_000:
        raise ValueError(f"stamp nanosec {nsec} >= 1e9")
    return sec * 1_000_000_000 + nsec


class TopicRecorder:
    """Counts, and (when ``writer`` is given) records, serialized messages per topic."""

    def __init__(self, writer: BagWriter | None, period_ns: int, periodic: Iterable[str] = PER_SAMPLE_TOPICS):
        self.writer = writer
        self.indexed = 0  # samples indexed so far, all topics (a new one: the run's recording goes on)
        self.period_ns = period_ns
        self.periodic = frozenset(periodic)
        self.types: dict[str, str] = {}
        self.stamped: dict[str, bool] = {}
        self.received: dict[str, int] = {}
        self.bytes: dict[str, int] = {}
        self.sequences: dict[str, SampleSequence] = {}
        self.bad = 0
        self.foreign_pubs: dict[str, dict[str, dict]] = {}  # topic -> GID -> publisher (node, gid, first_seen...)
        self.foreign_now: set[str] = set()  # topics with a foreign publisher present
        self.while_foreign: dict[str, int] = {}
        #: (topic) -> who is on it now (``TwinNode.topic_view``), asked by each topic's :class:`SampleSequence`
        self.trust: Callable[[str], GraphView] | None = None

    def foreign(self, topic: str, publisher: Mapping, present_now: bool) -> None:
        """A foreign publisher of ``topic`` appeared or left (``publisher``: at least ``gid``);
        ``present_now``: whether one is on the topic after this change."""
        self.foreign_pubs.setdefault(topic, {})[str(publisher["gid"])] = dict(publisher)
        if present_now:
            self.foreign_now.add(topic)
        else:
            self.foreign_now.discard(topic)
        if topic in self.sequences:
            self.sequences[topic].suspect = present_now

    def set_trust(self, trust: Callable[[str], GraphView]) -> None:
        """Ask ``trust(topic)`` (``TwinNode.topic_view``) before a run's start, a jump or a restart is taken."""
        self.trust = trust
        for topic in self.sequences:
            self._trust_sequence(topic)

    def _trust_sequence(self, topic: str) -> None:
        trust = self.trust
        self.sequences[topic].trust = None if trust is None else (lambda: trust(topic))

    def add_topic(self, topic: str, msg_type: str, qos_profiles: list[dict] | None = None,
                  publishers: list[dict] | None = None) -> None:
        """Register ``topic``; ``publishers`` (node, GID, foreign) offered it when its channel opened: they go
        into the channel's metadata as ``rotor_twin.publishers`` (JSON)."""
        if topic in self.types:
            return
        self.types[topic] = msg_type
        self.stamped[topic] = msg_defs.first_field_is_stamp(msg_type)
        self.received[topic] = 0
        self.bytes[topic] = 0
        if topic in self.periodic and self.stamped[topic]:
            self.sequences[topic] = SampleSequence(self.period_ns)
            # a foreign publisher seen before the topic's first message (its channel opens with it, maybe
            # the attacker's own): no jump or restart is taken on its word from the start
            self.sequences[topic].suspect = topic in self.foreign_now
            self._trust_sequence(topic)
        if self.writer is not None:
            extra = {PUBLISHERS_KEY: json.dumps(publishers, separators=(",", ":"))} if publishers is not None else None
            self.writer.add_topic(topic, msg_type, qos_profiles, extra_metadata=extra)

    def on_message(self, topic: str, data: bytes, recv_ns: int) -> bool:
        """One serialized message received at ``recv_ns`` (wall clock, ns since the epoch).  False when
        its stamp cannot be parsed or indexed (:func:`sample_index`): no sample of the run."""
        self.received[topic] += 1
        self.bytes[topic] += len(data)
        if topic in self.foreign_now:
            self.while_foreign[topic] = self.while_foreign.get(topic, 0) + 1
        stamp = None
        if self.stamped[topic]:
            try:
                stamp = stamp_ns(data)
            except ValueError:
                self.bad += 1
        seq = self.sequences.get(topic)
        indexable = not self.stamped[topic] or stamp is not None
        if seq is not None:
            if stamp is None:
                seq.refuse("unparsable")
            else:
                v = seq.add(stamp)
                indexable = v.refused not in INDEX_REFUSALS
                self._took(v)
        if self.writer is not None:  # every message is kept; a stamp MCAP cannot hold is replaced there
            # publish time: a sample's stamp (simulated time k·T); the rest (/diagnostics, /monitor/*), which
            # several nodes stamp each at its own newest sample, the receive time: each topic stays in order
            publish = stamp if stamp is not None and topic in self.periodic else recv_ns
            self.writer.write(topic, data, recv_ns, publish)
        return indexable

    def short_of(self, last_k: int) -> list[str]:
        """The per-sample topics whose newest indexed sample of the run is before ``last_k``."""
        return [t for t, seq in self.sequences.items() if seq.last_k is None or seq.last_k < last_k]

    def _took(self, v) -> None:
        fresh = [k for k, duplicate, _ in v.released if not duplicate]
        self.indexed += len(fresh)
        if fresh and self.writer is not None:  # only indexed samples move the bag's split clock
            self.writer.note_time(max(fresh) * self.period_ns)

    def recheck(self, final: bool = False) -> None:
        """Each topic's held start asked about again (:meth:`SampleSequence.recheck`)."""
        for seq in self.sequences.values():
            self._took(seq.recheck(final))

    def tick(self) -> None:
        """Call periodically: a held start asked about again; closes a chunk when the flush interval passed."""
        self.recheck()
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
            if self.writer is not None and self.writer.replaced.get(t):
                entry["publish_time_replaced"] = self.writer.replaced[t]
            if t in self.foreign_pubs:
                entry["foreign_publishers"] = list(self.foreign_pubs[t].values())
                entry["received_while_foreign"] = self.while_foreign.get(t, 0)
            topics[t] = entry
        drops = {t: s.missing for t, s in self.sequences.items()}
        aside = {t: e["unindexed"] for t, e in topics.items() if e.get("unindexed")}
        out = {"topics": topics, "received": sum(self.received.values()), "missing": drops,
               "missing_total": sum(drops.values()), "newest_k": newest, "unparsable_stamps": self.bad,
               "unindexed": aside, "unindexed_total": sum(sum(a.values()) for a in aside.values()),
               "foreign_publishers": {t: list(p.values()) for t, p in self.foreign_pubs.items()},
               "foreign_publishers_total": sum(len(p) for p in self.foreign_pubs.values()),
               "received_while_foreign": dict(self.while_foreign)}
        if self.writer is not None:
            out["bag"] = str(self.writer.path)
            out["chunks"] = self.writer.chunks_flushed
            out["files"] = self.writer.summary()["files"]
            out["publish_time_replaced"] = sum(self.writer.replaced.values())
        return out

    def drop_report(self) -> str:
        s = self.summary()
        parts = [f"{t} {n}" for t, n in s["missing"].items() if n]
        dup = sum(q.duplicates for q in self.sequences.values())
        runs = max((q.runs for q in self.sequences.values()), default=1)
        behind = [f"{t} {e['behind_newest']}" for t, e in s["topics"].items() if (e.get("behind_newest") or 0) > 1]
        aside = [f"{t} {sum(a.values())} ({', '.join(f'{r} {n}' for r, n in a.items())})"
                 for t, a in s["unindexed"].items()]
        return (f"received {s['received']} messages on {len(self.types)} topics; missing samples: "
                f"{', '.join(parts) if parts else 'none'}; duplicates {dup}"
                + (f"; {runs} runs of the simulator (it restarted)" if runs > 1 else "")
                + (f"; kept in the bag but not indexed: {', '.join(aside)}" if aside else "")
                + (f"; foreign publishers: {s['foreign_publishers_total']} "
                   f"({', '.join(f'{t} {len(p)}' for t, p in s['foreign_publishers'].items())})"
                   if s["foreign_publishers_total"] else "")
                + (f"; ending short of sample {s['newest_k']}: {', '.join(behind)}" if behind else ""))

    def close(self, extra: Mapping[str, str] | None = None) -> None:
        self.recheck(final=True)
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
