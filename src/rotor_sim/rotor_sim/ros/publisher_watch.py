"""Who publishes the topics a node reads?  Pure (no rclpy): used through ``TwinNode.watch_publishers``.

The input gates (:mod:`.input_gate`) check what a message says, not who sent it: a second
publisher's well-formed answers pass them.  :class:`PublisherWatch` follows the publishers of a
node's watched topics on the ROS graph (the node polls ``get_publishers_info_by_topic`` and hands
:meth:`PublisherWatch.poll` each endpoint's node name, namespace and GID) and reports the changes:
a publisher whose node is not one of the topic's expected publishers (the topic table's
``publishers``, plus what a node option accepts, e.g. the simulator's ``expected_controllers``)
*appeared* or *left*, and whether one is present now.

A node name matches an expected name when they are equal, or, for an expected name that holds a
``/``, when the node's full name (namespace and name) is.  An endpoint whose node the graph does
not know yet (rmw's ``_NODE_NAME_UNKNOWN_``: DDS discovered the writer before the node's
description arrived, a normal moment at start-up) is *pending*, not foreign, for ``unknown_grace_s``;
still unknown after that, it is foreign (a DDS writer outside any ROS node).

Each watched topic has one writer: a second publisher whose node has an expected name too (the
simulator or your controller started twice, a second twin on the domain, a replay beside a live run)
is foreign as well (``duplicate``): the expected publisher seen first is the writer, the others are
reported, and while they are on, ``input_policy: strict`` refuses the topic's messages as it does
for any foreign one (a message cannot be told from its twin's).  A writer killed without a goodbye
(SIGKILL, a crash) stays on the graph until its DDS lease runs out (≈ 20 s measured here with Fast
DDS): so a new expected writer that appears while the topic is quiet (no message for :data:`QUIET_S`,
as the node tells :meth:`PublisherWatch.heard`; a topic the node watches but never reads is judged by
the ones it hears), or after the topic's messages resumed from such a silence (or began) since the
poll before (the newcomer's own first messages come before a poll sees it), is a restart, and the
older ones are presumed dead; one still listed :data:`LINGER_S` later was alive after all, and is a
duplicate.  A restart within :data:`QUIET_S` of the old writer's last message is taken for a second
writer until the old one's lease ends.

What this cannot see: a foreign node that takes an expected node's name while the real one is
not on the graph; a publisher that comes
and goes between two polls; anything below the graph (docs/DEPLOYMENT.md, "What the twin detects,
and what needs SROS2").  rclpy's message info carries sequence numbers but not the publisher's
GID, so a message cannot be attributed to a publisher: a node can only refuse every message while
a foreign publisher is present (``input_policy: strict``; between two polls a node compares the
publisher count, :meth:`rotor_sim.ros.twin_node.TwinNode.foreign_input`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name of a node not yet (or never) described on the graph
#: a new expected writer that comes after this long without a message on its topic is a restart (s)
QUIET_S = 1.0
#: an older writer presumed dead at a restart that is still on the graph this long after is alive (s):
#: above the DDS lease of a killed writer (Fast DDS's default 20 s)
LINGER_S = 30.0


def gid_hex(gid: Iterable[int]) -> str:
    """A GID as ``ros2 topic info --verbose`` prints it (bytes in hex, dot-separated)."""
    return ".".join(f"{int(b) & 0xFF:02x}" for b in gid)


def full_name(node: str, namespace: str) -> str:
    ns = (namespace or "/").rstrip("/")
    return f"{ns}/{node}"


def names(text: str) -> tuple[str, ...]:
    """The node names of a comma-separated option (``"rotor_controller, fault_relay"``)."""
    return tuple(n.strip() for n in str(text).split(",") if n.strip())


@dataclass
class Foreign:
    """A publisher of ``topic`` that is not expected there; wall times from the caller's clock."""

    topic: str
    node: str
    namespace: str
    gid: str
    first_seen: float
    last_seen: float
    present: bool = True
    #: a second publisher whose node has an expected name (the topic's one writer is another)
    duplicate: bool = False

    @property
    def full_name(self) -> str:
        return full_name(self.node, self.namespace)

    def describe(self) -> str:
        second = ", a second publisher of an expected name" if self.duplicate else ""
        return f"{self.full_name} (GID {self.gid}) on {self.topic}{second}"

    def as_dict(self) -> dict:
        return {"topic": self.topic, "node": self.full_name, "gid": self.gid, "first_seen": self.first_seen,
                "last_seen": self.last_seen, "present": self.present, "duplicate": self.duplicate}


@dataclass(frozen=True)
class Change:
    """``kind`` is ``"appeared"`` or ``"left"``."""

    kind: str
    publisher: Foreign

    def describe(self) -> str:
        verb = "foreign publisher" if self.kind == "appeared" else "foreign publisher left:"
        return f"{verb} {self.publisher.describe()}"


@dataclass(frozen=True)
class GraphView:
    """Who publishes one topic now (:meth:`rotor_sim.ros.twin_node.TwinNode.topic_view`): an expected
    node, a foreign one, a writer the graph does not describe yet (or more writers than it lists)."""

    expected: bool
    foreign: bool
    pending: bool


@dataclass
class _Pulse:
    """When messages of a topic (or of every topic the node hears) arrive."""

    heard: float | None = None  # the newest message's arrival, as the node said (heard)
    resumed: float | None = None  # the first message after a silence of QUIET_S (or the first of all)

    def quiet(self, now: float, quiet_s: float) -> bool:
        return self.heard is None or now - self.heard >= quiet_s

    def beat(self, now: float, quiet_s: float) -> None:
        if self.quiet(now, quiet_s):
            self.resumed = now
        self.heard = now


@dataclass
class _Topic:
    expected: frozenset[str]
    present: dict[str, Foreign] = field(default_factory=dict)  # gid -> foreign publisher now
    pending: dict[str, float] = field(default_factory=dict)  # gid -> first seen with an unknown node
    since: dict[str, float] = field(default_factory=dict)  # gid -> first seen, of the expected publishers now
    replaced: dict[str, float] = field(default_factory=dict)  # gid -> presumed dead at a restart, at
    listed: dict[str, bool] = field(default_factory=dict)  # gid -> did it come as a restart would (any kind)
    pulse: _Pulse = field(default_factory=_Pulse)  # its messages' arrivals
    last_poll: float | None = None  # the time of the previous poll
    expected_count: int = 0
    count: int = 0  # publishers of the topic the last poll found, of any kind


class PublisherWatch:
    """The publishers of ``expected``'s topics ({topic: accepted node names}) against those names."""

    def __init__(self, expected: Mapping[str, Iterable[str]], unknown_grace_s: float = 5.0):
        if not expected:
            raise ValueError("expected: no topic to watch")
        self.topics = {t: _Topic(frozenset(n for n in names_ if n)) for t, names_ in expected.items()}
        self.unknown_grace_s = float(unknown_grace_s)
        self.seen: list[Foreign] = []  # every foreign publisher ever seen, in order of appearance
        self.polled = False
        self.quiet_s, self.linger_s = QUIET_S, LINGER_S
        #: every watched topic the node hears, as one: the evidence for a topic it watches but never reads
        self.pulse = _Pulse()

    def heard(self, topic: str, now: float) -> None:
        """A message of ``topic`` arrived at ``now`` (the caller's clock, as :meth:`poll`'s)."""
        t = self.topics.get(topic)
        if t is not None:
            t.pulse.beat(now, self.quiet_s)
            self.pulse.beat(now, self.quiet_s)

    def _restart_like(self, t: _Topic, now: float) -> bool:
        """Would a writer first listed now be a restart: the topic quiet, or resumed since the previous poll?
        A topic the node never heard (it watches it, but does not read it) is judged by the node's pulse, the
        topics it does hear: in a restart of the loop's other end they go quiet too."""
        u = t.pulse if t.pulse.heard is not None else self.pulse
        if u.quiet(now, self.quiet_s):
            return True
        return u.resumed is not None and t.last_poll is not None and u.resumed >= t.last_poll

    def is_expected(self, topic: str, node: str, namespace: str) -> bool:
        exp = self.topics[topic].expected
        return node in exp or full_name(node, namespace) in exp

    def is_foreign(self, topic: str, node: str, namespace: str, gid: str) -> bool:
        """Is this publisher of ``topic`` foreign: not of an expected name, or a duplicate at the last poll?"""
        return not self.is_expected(topic, node, namespace) or gid in self.topics[topic].present

    def poll(self, topic: str, publishers: Iterable[tuple[str, str, str]], now: float) -> list[Change]:
        """The publishers of ``topic`` now, as ``(node name, namespace, GID hex)``: what changed."""
        t = self.topics[topic]
        changes: list[Change] = []
        current: set[str] = set()
        publishers = list(publishers)
        t.count = len(publishers)
        seen_now = {gid for _, _, gid in publishers}
        t.listed = {g: v for g, v in t.listed.items() if g in seen_now}
        for _, _, gid in publishers:
            if gid not in t.listed:
                t.listed[gid] = self._restart_like(t, now)
        t.last_poll = now
        foreign, expected = [], []
        for node, namespace, gid in publishers:
            if node == UNKNOWN_NODE:
                since = t.pending.setdefault(gid, now)
                if now - since < self.unknown_grace_s and gid not in t.present:
                    continue  # not described yet: pending
            else:
                t.pending.pop(gid, None)
                if self.is_expected(topic, node, namespace):
                    expected.append((node, namespace, gid))
                    continue  # an entry in present (it was pending, or a duplicate) leaves below
            foreign.append((node, namespace, gid, False))
        t.expected_count = len(expected)
        duplicates = self._duplicates(t, [g for _, _, g in expected], now)
        foreign += [(node, namespace, gid, True) for node, namespace, gid in expected if gid in duplicates]
        for node, namespace, gid, duplicate in foreign:
            current.add(gid)
            known = t.present.get(gid)
            if known is None:
                f = Foreign(topic, node, namespace, gid, now, now, duplicate=duplicate)
                t.present[gid] = f
                self.seen.append(f)
                changes.append(Change("appeared", f))
            else:
                known.last_seen = now
                if known.node == UNKNOWN_NODE and node != UNKNOWN_NODE:
                    known.node, known.namespace = node, namespace  # described at last
                    known.duplicate = duplicate
        for gid in [g for g in t.present if g not in current]:
            changes.append(Change("left", self._gone(t, gid, now)))
        for gid in [g for g in t.pending if g not in seen_now]:
            del t.pending[gid]
        self.polled = True
        return changes

    def _duplicates(self, t: _Topic, gids: list[str], now: float) -> set[str]:
        """The expected publishers listed now (``gids``) that are not the topic's one writer."""
        new = [g for g in gids if g not in t.since]
        t.since = {g: t.since.get(g, now) for g in gids}
        t.replaced = {g: at for g, at in t.replaced.items() if g in t.since}
        if len(gids) < 2:
            return set()
        if any(t.listed.get(g, True) for g in new):  # a restart: the older ones are presumed dead
            for g in gids:
                if g not in new:
                    t.replaced.setdefault(g, now)
        live = [g for g in gids if g not in t.replaced] or gids
        writer = min(live, key=lambda g: (t.since[g], g))  # seen first
        return {g for g in gids if g != writer and now - t.replaced.get(g, -math.inf) >= self.linger_s}

    @staticmethod
    def _gone(t: _Topic, gid: str, now: float) -> Foreign:
        f = t.present.pop(gid)
        f.present, f.last_seen = False, now
        return f

    def foreign_present(self, topic: str | None = None) -> bool:
        """Is a foreign publisher on ``topic`` (any watched topic when None) as of the last poll?"""
        ts = [self.topics[topic]] if topic is not None else self.topics.values()
        return any(t.present for t in ts)

    def pending(self, topic: str) -> bool:
        """Does ``topic`` have a publisher whose node is not described yet?"""
        return bool(self.topics[topic].pending)

    def expected_present(self, topic: str) -> bool:
        """Did the last poll find an expected publisher on ``topic``?"""
        return self.topics[topic].expected_count > 0

    def publisher_count(self, topic: str) -> int:
        """How many publishers of ``topic`` (expected, foreign or pending) the last poll found."""
        return self.topics[topic].count

    def trusted(self, topic: str) -> bool:
        """Only expected publishers on ``topic``, at least one, none pending (as of the last poll)."""
        t = self.topics[topic]
        return t.expected_count > 0 and not t.present and not t.pending

    def present(self) -> list[Foreign]:
        return [f for t in self.topics.values() for f in t.present.values()]

    def summary(self) -> list[dict]:
        """Every foreign publisher seen: topic, node (full name), GID, first and last seen, present."""
        return [f.as_dict() for f in self.seen]
