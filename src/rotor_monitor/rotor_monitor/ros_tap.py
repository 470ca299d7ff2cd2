"""The monitor's raw subscriptions (feeding :mod:`.topic_recorder` and :mod:`.rerun_stream`).

Each tapped topic gets one subscription that takes the serialized message (``raw=True``: no
decoding for recording); the bytes go to the recorder with the receive time, to the raw
handlers (the Rerun stream reads its few fields from the bytes, :mod:`.cdr_fields`), and are
decoded once for the node's own callbacks.  The node subscribes through
:meth:`Tap.create_subscription`: a topic that is tapped anyway is not subscribed twice (a
subscription costs ~20-40 µs of CPU per message in rclpy, more than recording it).  A topic
whose type is not known in advance is subscribed once a publisher shows up on the graph (as
``ros2 bag record`` does).  The channel of a topic is created at its first message, with the
QoS its publishers offer.
"""

from __future__ import annotations

import functools
import math
import os
import struct
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rotor_sim.ros.publisher_watch import full_name, gid_hex
from rotor_sim.ros.topics import ABSORBER, COIL_CURRENTS, CONTACT, INJECTION, msg_class, qos_profile

from rotor_monitor.live.live_frf import LiveFrf, model_sensitivity, plan_option
from rotor_monitor.record import cdr_fields
from rotor_monitor.record.bag_writer import default_qos, qos_dict
from rotor_monitor.record.topic_recorder import TWIN_TOPICS, TopicRecorder, sample_index


class Tap:
    """Raw subscriptions on ``topics`` (recorded when ``recorder`` is given) and on the topics of
    ``raw_handlers`` (``{topic: [callable(bytes)]}``, subscribed even when not recorded)."""

    def __init__(self, node: Node, topics: Iterable[str], recorder: TopicRecorder | None, qos_depth: int,
                 raw_handlers: dict[str, list[Callable]] | None = None, poll_s: float = 0.1,
                 history: str = "keep_last"):
        self.node = node
        self.recorder = recorder
        self.depth = qos_depth
        self.history = history
        #: {topic: messages not decoded for the node's callbacks: recorded with a stamp that cannot be indexed}
        self.undecoded: dict[str, int] = {}
        self.handlers: dict[str, list[Callable]] = {}
        self.raw_handlers = {t: list(h) for t, h in (raw_handlers or {}).items()}
        self.recorded = list(dict.fromkeys(topics)) if recorder is not None else []
        self.types: dict[str, str] = {}
        self.classes: dict[str, type] = {}
        self.subs = {}
        self.started: set[str] = set()
        self.pending = [t for t in dict.fromkeys([*self.recorded, *self.raw_handlers]) if not self._try_subscribe(t)]
        self.timer = node.create_timer(poll_s, self.tick)

    def create_subscription(self, msg_type, topic: str, callback: Callable, qos):
        """Deliver ``topic`` to ``callback`` (decoded): through the tap when it is tapped, else through
        a subscription of its own (as ``Node.create_subscription``)."""
        if topic in self.subs and self.classes[topic] is msg_type:
            self.handlers.setdefault(topic, []).append(callback)
            return self.subs[topic]

        def heard_then(msg, topic=topic):  # the tap's own callback says so for the tapped topics
            self.node.heard(topic)
            callback(msg)

        return self.node.create_subscription(msg_type, topic, heard_then, qos)

    def _try_subscribe(self, topic: str) -> bool:
        type_name = TWIN_TOPICS.get(topic)
        if type_name is None:
            found = dict(self.node.get_topic_names_and_types()).get(topic)
            if not found:
                return False
            type_name = found[0]
        qos = qos_profile(self.depth, self.history)
        cls = msg_class(type_name)
        self.types[topic], self.classes[topic] = type_name, cls
        self.subs[topic] = self.node.create_subscription(cls, topic, functools.partial(self._on, topic), qos,
                                                         raw=True)
        return True

    def _offered(self, topic: str) -> tuple[list[dict], list[dict]]:
        """The QoS profiles and the publishers (node, GID, foreign to the node's publisher watch) offering ``topic``."""
        infos = self.node.get_publishers_info_by_topic(topic)
        watch = getattr(self.node, "publisher_watch", None)
        pubs = [{"node": full_name(i.node_name, i.node_namespace), "gid": gid_hex(i.endpoint_gid),
                 "foreign": bool(watch is not None and topic in watch.topics
                                 and watch.is_foreign(topic, i.node_name, i.node_namespace,
                                                      gid_hex(i.endpoint_gid)))} for i in infos]
        return [qos_dict(i.qos_profile) for i in infos] or [default_qos(self.depth)], pubs

    def _on(self, topic: str, data: bytes) -> None:
        recv_ns = time.time_ns()
        self.node.heard(topic)
        rec = self.recorder
        indexable = True
        if rec is not None and topic in self.types and topic in self.recorded:
            try:
                if topic not in self.started:
                    self.started.add(topic)
                    rec.add_topic(topic, self.types[topic], *self._offered(topic))
                indexable = rec.on_message(topic, data, recv_ns)
            except OSError as exc:  # e.g. the disk is full: stop recording, keep monitoring
                self.node.get_logger().error(f"recording stopped: {exc}")
                self.recorded = []
        if not indexable:  # kept in the bag; a callback would refuse it too: not decoded (a flood costs less)
            self.undecoded[topic] = self.undecoded.get(topic, 0) + 1
            return
        for h in self.raw_handlers.get(topic, ()):
            h(data)
        hs = self.handlers.get(topic)
        if hs:
            msg = deserialize_message(data, self.classes[topic])
            for h in hs:
                h(msg)

    def tick(self) -> None:
        """Subscribe to topics that appeared; let the writer close a chunk that is due."""
        if self.pending:
            self.pending = [t for t in self.pending if not self._try_subscribe(t)]
        if self.recorder is not None:
            self.recorder.tick()

    def close(self) -> None:
        """Register the topics that never had a message (so the bag lists every requested topic)."""
        if self.recorder is None:
            return
        for topic in self.recorded:
            if topic in self.types and topic not in self.started:
                self.started.add(topic)
                self.recorder.add_topic(topic, self.types[topic], [default_qos(self.depth)])


def rerun_file_for(opt: dict) -> str:
    """The .rrd of ``save`` mode: ``rerun_file``, else ``twin.rrd`` next to the bag, else none."""
    if opt["rerun_file"]:
        return opt["rerun_file"]
    if opt["record_dir"]:
        return str(Path(opt["record_dir"]).resolve().parent / "twin.rrd")
    return ""


class Outputs:
    """The monitor's recording (bag) and Rerun stream, set up from its options."""

    def __init__(self, node: Node, opt: dict, params, period_ns: int, grade=None):
        self.period_ns = period_ns
        self.grade = grade  # a live.run_grade.GradeTracker: the currents and the contact force, raw
        self.rerun_refused = 0  # raw messages not drawn (unparsable, off the grid, non-finite)
        self.log = node.get_logger()
        if opt.get("nice"):
            renice(opt["nice"])
        self.recorder = None
        self.rerun = None
        self.frf = None  # a commissioning run's sensitivity, measured live (injection_plan)
        try:
            commissioning = plan_option(opt["injection_plan"])
        except ValueError as exc:
            from rotor_sim.model.params import ParameterError

            raise ParameterError(f"injection_plan: {exc}") from None
        if opt["record_dir"]:
            from rotor_sim.model.params import ParameterError, to_ros_yaml

            from rotor_monitor.record.topic_recorder import twin_bag_writer

            try:
                writer = twin_bag_writer(opt["record_dir"], params, to_ros_yaml(params),
                                         source="rotor_monitor parameters", compression=opt["record_compression"],
                                         chunk_size=opt["record_chunk_bytes"], flush_interval_s=opt["record_flush_s"],
                                         max_duration_s=opt["record_max_duration_s"],
                                         max_bytes=round(opt["record_max_size_mb"] * 1e6))
            except OSError as exc:
                raise ParameterError(f"record_dir: {exc}") from None
            self.recorder = TopicRecorder(writer, period_ns)
        mode = opt["rerun"]
        path = rerun_file_for(opt)
        if mode != "off" and not (mode == "save" and not path):
            from rotor_monitor.viz.rerun_stream import open_stream

            try:
                self.rerun = open_stream(mode, params.amb.air_gap_m, path=path, url=opt["rerun_url"],
                                         port=opt["rerun_port"], batch_s=opt["rerun_batch_s"],
                                         commissioning=commissioning is not None,
                                         absorber=params.absorber.kind != "none")
            except (RuntimeError, ValueError, OSError) as exc:
                self.log.error(f"rerun {mode}: {exc}; not streaming to rerun")
        raw = {}
        if self.rerun is not None or self.grade is not None:
            raw = {COIL_CURRENTS: [self._currents], CONTACT: [self._contact]}
        if self.rerun is not None and params.absorber.kind != "none":
            raw[ABSORBER] = [self._absorber]
        if self.rerun is not None and commissioning is not None:
            self.frf = LiveFrf(commissioning[0])
            self.rerun.commissioning(self.frf, commissioning[1], model_sensitivity(params, self.frf))
            raw[INJECTION] = [self._injection]
        topics = [t.strip() for t in opt["record_topics"].split(",") if t.strip()]
        self.tap = Tap(node, topics, self.recorder, opt["qos_depth"], raw, poll_s=min(0.1, opt["record_flush_s"] / 2),
                       history=opt["input_history"])
        self.create_subscription = self.tap.create_subscription

    def displacement(self, msg) -> None:
        if self.rerun is not None:
            st = msg.header.stamp
            self.rerun.displacement(st.sec * 1_000_000_000 + st.nanosec, msg.point.x, msg.point.y)

    def conclusions(self, res, points_t, points_z, samples) -> None:
        """What the live classifier concluded on a window (its verdict or None, its new Poincaré points,
        its samples for the spectrum), to Rerun (:mod:`rotor_monitor.viz.conclusions`)."""
        if self.rerun is not None:
            self.rerun.conclusion(res, points_t, points_z, samples)

    def _currents(self, data: bytes) -> None:
        ns, values = self._parsed(data, cdr_fields.joint_effort)
        if ns is not None and len(values) == 4:
            if self.rerun is not None:
                self.rerun.currents(ns, values)
            if self.grade is not None:
                self.grade.currents(ns * 1e-9, values)

    def _injection(self, data: bytes) -> None:
        ns, values = self._parsed(data, cdr_fields.joint_effort)
        if ns is not None and len(values) == 4:
            a = self.frf.plan.axis
            changed = self.frf.add(ns // self.period_ns, values[a], values[2 + a])
            if changed:
                self.rerun.frf_update(ns, changed)

    def _absorber(self, data: bytes) -> None:
        ns, values = self._parsed(data, cdr_fields.vector)
        if ns is not None:
            self.rerun.absorber(ns, values[0], values[1])

    def _contact(self, data: bytes) -> None:
        ns, values = self._parsed(data, cdr_fields.wrench_force)
        if ns is not None:
            if self.rerun is not None:
                self.rerun.contact(ns, values[0], values[1])
            if self.grade is not None:
                self.grade.contact(ns * 1e-9, math.hypot(values[0], values[1]))

    def _parsed(self, data: bytes, read_values) -> tuple[int | None, list]:
        """The stamp and values of a raw message for Rerun, or (None, []) for one it cannot draw (a
        short message, a stamp off the control grid, a non-finite value): a callback never raises."""
        try:
            ns, values = cdr_fields.stamp_ns(data), list(read_values(data))
        except (ValueError, IndexError, struct.error):
            ns, values = None, []
        if ns is None or sample_index(ns, self.period_ns)[1] or not all(math.isfinite(v) for v in values):
            self.rerun_refused += 1
            return None, []
        return ns, values

    def close(self) -> dict:
        """Finish the bag and the .rrd; the recording summary (counts, drops)."""
        out = {}
        if self.recorder is not None:
            try:
                self.tap.close()
                self.recorder.close()
            except OSError as exc:
                _info(self.log, f"recording: the bag could not be finished: {exc}")
            out = self.recorder.summary()
            out["undecoded"] = dict(self.tap.undecoded)
            _info(self.log, f"recording {out.get('bag')}: {self.recorder.drop_report()}")
        if self.rerun is not None:
            self.rerun.close()
            out["rerun_rows"] = dict(self.rerun.rows)
            out["rerun_refused"] = self.rerun_refused
        return out


def renice(increment: int) -> None:
    """Raise the nice value of every thread of this process (Linux applies nice per thread, and the
    DDS threads, which do much of the receiving, exist before the node does)."""
    base = os.getpriority(os.PRIO_PROCESS, 0)
    tids = [int(t) for t in os.listdir("/proc/self/task")] if os.path.isdir("/proc/self/task") else [0]
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, min(19, base + increment))
        except OSError:
            pass


def _info(logger, text: str) -> None:
    """Log at exit: after a SIGINT/SIGTERM the context (and /rosout) is already shut down."""
    import rclpy

    if rclpy.ok():
        logger.info(text)
    else:
        print(f"[rotor_monitor] {text}", file=sys.stderr, flush=True)
