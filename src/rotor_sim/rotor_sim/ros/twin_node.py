"""The base of the twin's nodes (``sim_node``, ``controller_node``, ``monitor_node``, ``fault_relay``).

A :class:`TwinNode` declares the twin parameters (``self.params``) and the node's options
(``self.opt``, from its class's ``OPTIONS``), installs the set-parameters callback (a change
of a twin parameter outside ``LIVE`` or of an option that is not ``live`` is refused by name;
the rest goes to :meth:`TwinNode.apply_changes`) and the timer of
:meth:`TwinNode.publish_diagnostics`.  :func:`~rotor_sim.ros.node_main.run_node` spins a node
until :attr:`TwinNode.finished` is done and calls :meth:`TwinNode.on_exit` on the way out.
:meth:`TwinNode.watch_publishers` follows who publishes the topics a node reads
(:mod:`.publisher_watch`) and reports a foreign publisher on /diagnostics;
:meth:`TwinNode.foreign_input` tells whether one message may come from one.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any, ClassVar

from rclpy.node import Node
from rclpy.task import Future

from rotor_sim.model.params import TwinParams
from rotor_sim.ros.messages import diagnostic, stamp_from_ns
from rotor_sim.ros.parameters import (
    Option,
    declare_options,
    declare_twin_params,
    on_set_validator,
    refuse_unknown,
)
from rotor_sim.ros.publisher_watch import Change, GraphView, PublisherWatch, gid_hex

#: a publisher count that differs from the last poll's polls the graph afresh, at most this often (s)
FRESH_POLL_S = 0.05


class TwinNode(Node):
    #: the node's options (ROS parameters besides the twin set); docs/PARAMETERS.md lists them
    OPTIONS: ClassVar[tuple[Option, ...]] = ()
    #: the twin parameters this node accepts a change of while it runs
    LIVE: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, node_name: str):
        super().__init__(node_name)
        self.params: TwinParams = declare_twin_params(self)
        self.opt: dict[str, Any] = declare_options(self, self.OPTIONS)
        refuse_unknown(self, self.OPTIONS)
        #: done when the node has finished its work (run_node then stops spinning); never by default
        self.finished: Future = Future()
        on_set_validator(self, self.OPTIONS, lambda: self.params, self.LIVE, self.apply_changes)
        self.diagnostics_timer = self.create_timer(self.diagnostics_period_s(), self.publish_diagnostics)

    def sim_time_ns(self) -> int:
        """The simulated time this node is at (ns): the stamp of the newest sample of the run it took.
        Every stamp a twin node writes is simulated time (one clock domain: docs/TOPICS.md, "Time")."""
        return 0

    def sim_stamp(self):
        """:meth:`sim_time_ns` as a header stamp (for /diagnostics)."""
        return stamp_from_ns(max(int(self.sim_time_ns()), 0))

    def diagnostics_period_s(self) -> float:
        """Wall time between two :meth:`publish_diagnostics` (``self.opt`` is set when it is asked)."""
        return 1.0

    def apply_changes(self, candidate: TwinParams, opts: dict[str, Any]) -> str | None:
        """Apply a change of live parameters (already checked one by one), or return why not."""
        self.params = candidate
        self.opt.update(opts)
        return None

    def publish_diagnostics(self) -> None:
        """The node's status on /diagnostics, from the timer (every :meth:`diagnostics_period_s`)."""

    def watch_publishers(self, expected: Mapping[str, Iterable[str]], pub_diag, period_s: float = 0.5,
                         on_change: Callable[[list[Change]], None] | None = None,
                         extra_values: Callable[[], dict] = dict) -> PublisherWatch:
        """Poll the publishers of ``expected``'s topics ({topic: accepted node names}; this node is
        accepted on every topic) every ``period_s`` wall seconds.  A foreign publisher appearing is
        logged and published at once as an ERROR ``<node>: publishers`` naming its node and GID,
        repeated once a second while one is present; OK once when the last one left.
        ``on_change(changes)`` is called after a poll that changed something."""
        me = self.get_name()
        self.publisher_watch = PublisherWatch({t: (*names, me) for t, names in expected.items()})
        self._fresh_polled = 0.0  # monotonic time of the last poll asked for by foreign_input
        self._watch_diag, self._watch_extra, self._watch_on_change = pub_diag, extra_values, on_change
        self._watch_said = 0.0  # monotonic time of the last status
        self.create_timer(period_s, self.poll_publishers)
        return self.publisher_watch

    def poll_publishers(self) -> list[Change]:
        """One poll of the graph (also called when a decision needs a fresh view); returns the changes."""
        w, now = self.publisher_watch, time.time()
        changes = []
        for topic in w.topics:
            infos = self.get_publishers_info_by_topic(topic)
            changes += w.poll(topic, [(i.node_name, i.node_namespace, gid_hex(i.endpoint_gid)) for i in infos], now)
        for c in changes:  # rclpy refuses two severities from one call site: one call each
            if c.kind == "appeared":
                self.get_logger().error(c.describe())
            else:
                self.get_logger().warning(c.describe())
        if changes:
            if self._watch_on_change is not None:
                self._watch_on_change(changes)
            self.publish_publishers(changes)
        elif w.foreign_present() and time.monotonic() - self._watch_said >= 1.0:
            self.publish_publishers()
        return changes

    def heard(self, topic: str) -> None:
        """A message of a watched ``topic`` arrived (the watch tells a restart from a second writer by it)."""
        w = getattr(self, "publisher_watch", None)
        if w is not None:
            w.heard(topic, time.time())

    def foreign_input(self, topic: str) -> tuple[str, str] | None:
        """Why a message just received on ``topic`` may come from a foreign publisher, as
        ``(reason, text)``, or None: ``foreign_publisher`` (one is on the graph) or
        ``pending_publisher`` (one the graph does not describe yet: a new writer's first messages,
        an attacker's or, for a moment at the start, the expected one's).

        The graph is polled every half second; between two polls a new writer would go unseen,
        so each call also counts the topic's publishers (``count_publishers``, a graph-cache query): a count
        that differs from the last poll's polls afresh (at most every :data:`FRESH_POLL_S`), and a
        publisher more than the poll could describe, or one whose node is not described yet
        (pending), is a reason by itself.  rclpy's message info
        would number each writer's messages, but this rclpy's EventsExecutor fails on callbacks
        that take it (SystemError), so a message is not attributed to its writer."""
        w = self.publisher_watch
        n = self.count_publishers(topic)
        if n != w.publisher_count(topic):
            now = time.monotonic()
            if now - self._fresh_polled >= FRESH_POLL_S:
                self._fresh_polled = now
                self.poll_publishers()
            if n > w.publisher_count(topic):
                return "pending_publisher", (f"{topic} has {n} publishers, the graph described "
                                             f"{w.publisher_count(topic)}: one not known yet")
        if w.foreign_present(topic):
            return "foreign_publisher", ("a foreign publisher is on the graph: "
                                         + "; ".join(f.describe() for f in w.present() if f.topic == topic))
        if w.pending(topic):  # a writer whose node is not described yet: an attacker's first messages come so
            return "pending_publisher", f"{topic}: a publisher whose node the graph does not describe yet"
        return None

    def topic_view(self, topic: str) -> GraphView:
        """Who is on ``topic`` now, as fresh as :meth:`foreign_input` makes it: for a decision no
        message can be attributed for (a recorder taking a run's first samples, a jump, a restart).
        A message that came while the graph lists nobody is a writer not described yet (pending)."""
        why = self.foreign_input(topic)
        w = self.publisher_watch
        expected, foreign = w.expected_present(topic), w.foreign_present(topic)
        pending = (why is not None and why[0] == "pending_publisher") or w.pending(topic) or not (expected or foreign)
        return GraphView(expected, foreign, pending)

    def publish_publishers(self, changes: list[Change] = ()) -> None:
        """The ``<node>: publishers`` status: ERROR while a foreign publisher is present, else OK."""
        w, me = self.publisher_watch, self.get_name()
        self._watch_said = time.monotonic()
        present = w.present()
        if present:
            level = "ERROR"
            text = "foreign publisher(s): " + "; ".join(f.describe() for f in present)
        else:
            level = "OK"
            text = "no foreign publisher (" + "; ".join(c.describe() for c in changes) + ")" if changes else \
                "no foreign publisher"
        values = {"foreign": json.dumps([f.as_dict() for f in present]), "foreign_count": len(present),
                  "foreign_seen": len(w.seen),
                  "watched": ",".join(sorted(w.topics)), **self._watch_extra()}
        self._watch_diag.publish(diagnostic(self.sim_stamp(), f"{me}: publishers", me, level, text,
                                            values))

    def draining(self) -> bool:
        """Asked to stop, may the node go on taking messages a little (run_node asks every slice)?"""
        return False

    def on_exit(self) -> None:
        """Called once by run_node before the node is destroyed (finish files, wait for acks)."""
