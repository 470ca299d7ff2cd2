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

What this cannot see: a foreign node that takes an expected node's name; a publisher that comes
and goes between two polls; anything below the graph (docs/DEPLOYMENT.md, "What the twin detects,
and what needs SROS2").  rclpy's message info carries sequence numbers but not the publisher's
GID, so a message cannot be attributed to a publisher: a node can only refuse every message while
a foreign publisher is present (``input_policy: strict``; between two polls a node compares the
publisher count, :meth:`rotor_sim.ros.twin_node.TwinNode.foreign_input`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name of a node not yet (or never) described on the graph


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

    @property
    def full_name(self) -> str:
        return full_name(self.node, self.namespace)

    def describe(self) -> str:
        return f"{self.full_name} (GID {self.gid}) on {self.topic}"

    def as_dict(self) -> dict:
        return {"topic": self.topic, "node": self.full_name, "gid": self.gid, "first_seen": self.first_seen,
                "last_seen": self.last_seen, "present": self.present}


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
class _Topic:
    expected: frozenset[str]
    present: dict[str, Foreign] = field(default_factory=dict)  # gid -> foreign publisher now
    pending: dict[str, float] = field(default_factory=dict)  # gid -> first seen with an unknown node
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

    def is_expected(self, topic: str, node: str, namespace: str) -> bool:
        exp = self.topics[topic].expected
        return node in exp or full_name(node, namespace) in exp

    def poll(self, topic: str, publishers: Iterable[tuple[str, str, str]], now: float) -> list[Change]:
        """The publishers of ``topic`` now, as ``(node name, namespace, GID hex)``: what changed."""
        t = self.topics[topic]
        changes: list[Change] = []
        current: set[str] = set()
        t.expected_count = 0
        publishers = list(publishers)
        t.count = len(publishers)
        for node, namespace, gid in publishers:
            if node == UNKNOWN_NODE:
                since = t.pending.setdefault(gid, now)
                if now - since < self.unknown_grace_s and gid not in t.present:
                    continue  # not described yet: pending
            else:
                t.pending.pop(gid, None)
                if self.is_expected(topic, node, namespace):
                    t.expected_count += 1
                    if gid in t.present:  # its node is now described, and expected: it was never foreign
                        changes.append(Change("left", self._gone(t, gid, now)))
                    continue
            current.add(gid)
            known = t.present.get(gid)
            if known is None:
                f = Foreign(topic, node, namespace, gid, now, now)
                t.present[gid] = f
                self.seen.append(f)
                changes.append(Change("appeared", f))
            else:
                known.last_seen = now
                if known.node == UNKNOWN_NODE and node != UNKNOWN_NODE:
                    known.node, known.namespace = node, namespace  # described at last
        for gid in [g for g in t.present if g not in current]:
            changes.append(Change("left", self._gone(t, gid, now)))
        seen_now = {gid for _, _, gid in publishers}
        for gid in [g for g in t.pending if g not in seen_now]:
            del t.pending[gid]
        self.polled = True
        return changes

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
