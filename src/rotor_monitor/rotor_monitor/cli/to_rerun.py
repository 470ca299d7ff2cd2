"""Convert a recorded bag into a Rerun recording (.rrd).

Write the Rerun recording of a bag: the same RerunStream the monitor streams with, fed from
the bag, so the entities, the sim_time timeline (header stamps) and the layout are those of a
live run.  What the monitor concludes is computed again with the monitor's own code: the
displacement goes through the same checks and sample index (:class:`SampleSequence`: resends,
restarts), the parts of each sample are joined by stamp (:class:`StampJoin`) and fed to the
:class:`LiveClassifier` with the monitor's window and hop, so the class timeline, the Poincaré
map and the spectra are those the monitor drew live (the bag holds the messages in the order the
monitor received them).  The air gap and the section phase are those of the run's parameter set
stored in the bag (rotor_twin.params in its custom_data).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.ros.stamp_join import StampJoin
from rotor_sim.ros.topics import (
    ABSORBER,
    COIL_CURRENTS,
    CONTACT,
    DISPLACEMENT,
    MOTION,
    POINCARE,
    SHAFT,
    TOPICS,
    VELOCITY,
    msg_class,
)

from rotor_monitor.cli.common import out_file, require_positive
from rotor_monitor.live.live_classifier import LiveClassifier
from rotor_monitor.live.loop_summary import refusal
from rotor_monitor.record.bag_reader import bag_params
from rotor_monitor.record.bag_recovery import read_messages
from rotor_monitor.record.topic_recorder import SampleSequence, sample_index

#: the topics drawn or classified, and their types
DRAWN = {name: TOPICS[name].type for name in (DISPLACEMENT, VELOCITY, SHAFT, COIL_CURRENTS, CONTACT, ABSORBER)}


def add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory")
    parser.add_argument("--out", metavar="FILE", default=None, help="the .rrd to write (default BAG.rrd)")
    parser.add_argument("--window-rev", type=float, default=None, metavar="REV",
                        help="classification window in shaft revolutions (default: the monitor's window_rev)")
    parser.add_argument("--hop-rev", type=float, default=None, metavar="REV",
                        help="revolutions between two classifications (default: the monitor's hop_rev)")
    parser.add_argument("--no-classify", action="store_true", help="draw the samples only (no class timeline, "
                        "Poincaré map or spectra)")
    parser.add_argument("--force", action="store_true", help="write over an existing .rrd (refused otherwise)")


def run(args: argparse.Namespace) -> int:
    bag_path = Path(args.bag)
    target = Path(args.out) if args.out else bag_path.with_suffix(".rrd") if bag_path.is_file() else \
        bag_path.parent / (bag_path.name + ".rrd")
    target = out_file(target)  # a directory is refused, --force or not; the folder is created
    if target.exists() and not args.force:
        raise ParameterError(f"--out {target}: exists; choose another --out, or --force to write over it")
    require_positive("--window-rev", args.window_rev, "a positive number of revolutions")
    require_positive("--hop-rev", args.hop_rev, "a positive number of revolutions")
    report: dict = {}
    rows = convert(bag_path, target, window_rev=args.window_rev, hop_rev=args.hop_rev, classify=not args.no_classify,
                   report=report)
    refused = f"; {report['refused']} messages not drawn, as the monitor refuses them" if report["refused"] else ""
    print(f"rotor-twin to-rerun: wrote {target} ({rows.get('/displacement/x', 0)} samples, "
          f"{rows.get('/currents', 0)} current rows, {rows.get('/rub/events', 0)} rub events, "
          f"{rows.get(MOTION, 0)} classified windows, {rows.get(POINCARE, 0)} Poincaré points{refused})")
    return 0


class MonitorReplay:
    """The monitor node's way from the samples to the Rerun stream and its live classifier, without
    ROS (``monitor_node.MonitorNode``: ``on_displacement``, ``on_velocity``, ``on_shaft``, ``join``)."""

    def __init__(self, stream, params: TwinParams, window_rev: float, hop_rev: float, classify: bool = True,
                 join_max: int = 5000):
        self.stream = stream
        self.c0 = params.amb.air_gap_m
        self.period_ns = int(round(1e9 / params.controller.rate_hz))
        self.params, self.window = params, (window_rev, hop_rev)
        self.classify = classify
        self.join_max = join_max
        self.stamps = SampleSequence(self.period_ns)
        self.refused = 0  # messages the monitor would not draw (as Outputs.rerun_refused) or classify
        self.restart()

    def restart(self) -> None:
        """A new simulator run: a fresh window and no half-joined samples (``restart_windows``)."""
        self.live = LiveClassifier.for_rig(self.params, *self.window)
        self.joiner = StampJoin(("displacement", "velocity", "shaft"), self.join_max)

    def _ok(self, ns: int | None, values) -> bool:
        """A stamp on the control grid and finite values (the monitor refuses the rest)."""
        good = ns is not None and sample_index(ns, self.period_ns)[1] is None and all(map(math.isfinite, values))
        self.refused += not good
        return good

    def feed(self, topic: str, msg) -> None:
        st = msg.header.stamp
        ns = st.sec * 1_000_000_000 + st.nanosec if 0 <= st.nanosec < 1_000_000_000 else None
        if topic == DISPLACEMENT:
            self.displacement(ns, msg.point.x, msg.point.y)
        elif topic == VELOCITY:
            if self._ok(ns, (msg.vector.x, msg.vector.y)):
                self.join("velocity", ns, (msg.vector.x, msg.vector.y))
        elif topic == SHAFT:
            if len(msg.position) == 1 and self._ok(ns, msg.position):
                self.join("shaft", ns, (msg.position[0],))
        elif topic == COIL_CURRENTS:
            if len(msg.effort) == 4 and self._ok(ns, msg.effort):
                self.stream.currents(ns, msg.effort)
        elif topic == ABSORBER:
            if self._ok(ns, (msg.vector.x, msg.vector.y)):
                self.stream.absorber(ns, msg.vector.x, msg.vector.y)
        elif self._ok(ns, (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z)):
            self.stream.contact(ns, msg.wrench.force.x, msg.wrench.force.y)

    def displacement(self, ns: int | None, x: float, y: float) -> None:
        if refusal(x, y, self.c0) is not None or ns is None:
            self.refused += 1
            return
        v = self.stamps.add(ns, (ns, x, y))
        if v.new_run:
            self.restart()
        for _, duplicate, (t, px, py) in v.released:
            if not duplicate:  # a resend is the same sample again
                self.stream.displacement(t, px, py)
                self.join("displacement", t, (px, py))

    def join(self, part: str, ns: int, values) -> None:
        if not self.classify:
            return
        d = self.joiner.add(part, ns, values)
        if d is None:
            return
        self.live.add(ns * 1e-9, *d["displacement"], *d["velocity"], d["shaft"][0])
        if self.live.due():
            res, pt, pz = self.live.classify()
            self.stream.conclusion(res, pt, pz, self.live.buf)


def _monitor_defaults() -> tuple[float, float, int]:
    """The monitor's window_rev, hop_rev and join bound (its module imports rclpy: loaded when converting)."""
    from rotor_monitor import monitor_node

    opts = {o.name: o.default for o in monitor_node.OPTIONS}
    return float(opts["window_rev"]), float(opts["hop_rev"]), monitor_node.JOIN_MAX


def convert(bag: str | Path, out: str | Path, batch_s: float = 0.0, window_rev: float | None = None,
            hop_rev: float | None = None, classify: bool = True, report: dict | None = None) -> dict:
    """Write ``out`` (.rrd) from ``bag`` (``batch_s`` as in :func:`.rerun_stream.open_stream`; the window and
    hop default to the monitor's); rows per entity (``MOTION``: the windows classified).  ``report``, when
    given, gets ``refused``: the messages not drawn (non-finite, beyond 20 air gaps, a stamp off the grid)."""
    from rclpy.serialization import deserialize_message

    from rotor_monitor.viz.rerun_stream import open_stream

    bag = Path(bag)
    classes = {t: msg_class(ty) for t, ty in DRAWN.items()}
    params = bag_params(bag) or TwinParams()  # the set recorded with the bag, else the defaults
    default_window, default_hop, join_max = _monitor_defaults()
    messages = read_messages(bag, DRAWN)
    first = next(messages, None)  # a damaged bag raises here, before the .rrd is created
    stream = open_stream("save", params.amb.air_gap_m, path=out, batch_s=batch_s,
                         absorber=params.absorber.kind != "none")
    replay = MonitorReplay(stream, params, window_rev or default_window, hop_rev or default_hop, classify, join_max)
    try:
        for m in ([first] if first else []):
            replay.feed(m.topic, deserialize_message(m.data, classes[m.topic]))
        for m in messages:
            replay.feed(m.topic, deserialize_message(m.data, classes[m.topic]))
    finally:
        stream.close()
    if report is not None:
        report["refused"] = replay.refused
    return dict(stream.rows)
