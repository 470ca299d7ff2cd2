"""Convert a recorded bag into a Rerun recording (.rrd).

Write the Rerun recording of a bag: the same RerunStream the monitor streams with, fed from
the bag, so the entities, the sim_time timeline (header stamps) and the layout are those of a
live run.  The air gap is the one of the run's parameter set stored in the bag
(rotor_twin.params in its custom_data).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rotor_sim.model.params import ParameterError, TwinParams, from_dict
from rotor_sim.ros.topics import COIL_CURRENTS, CONTACT, DISPLACEMENT, TOPICS, msg_class

from rotor_monitor.record.bag_recovery import bag_metadata, read_messages

#: the topics drawn, and their types
DRAWN = {name: TOPICS[name].type for name in (DISPLACEMENT, COIL_CURRENTS, CONTACT)}


def add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag directory")
    parser.add_argument("--out", metavar="FILE", default=None, help="the .rrd to write (default BAG.rrd)")


def run(args: argparse.Namespace) -> int:
    bag_path = Path(args.bag)
    target = Path(args.out) if args.out else bag_path.with_suffix(".rrd") if bag_path.is_file() else \
        bag_path.parent / (bag_path.name + ".rrd")
    rows = convert(bag_path, target)
    print(f"rotor-twin to-rerun: wrote {target} ({rows.get('/displacement/x', 0)} samples, "
          f"{rows.get('/currents', 0)} current rows, {rows.get('/rub/events', 0)} rub events)")
    return 0


def bag_params(bag: str | Path) -> TwinParams:
    """The parameter set recorded with the bag, or the defaults when it carries none."""
    custom = bag_metadata(bag).get("custom_data") or {}
    text = custom.get("rotor_twin.params")
    if not text:
        return TwinParams()
    try:
        return from_dict(json.loads(text))
    except (ValueError, ParameterError):
        return TwinParams()


def convert(bag: str | Path, out: str | Path, batch_s: float = 0.0) -> dict:
    """Write ``out`` (.rrd) from ``bag`` (``batch_s`` as in :func:`.rerun_stream.open_stream`); rows per entity."""
    from rclpy.serialization import deserialize_message

    from rotor_monitor.viz.rerun_stream import open_stream

    bag = Path(bag)
    classes = {t: msg_class(ty) for t, ty in DRAWN.items()}
    params = bag_params(bag)
    messages = read_messages(bag, DRAWN)
    first = next(messages, None)  # a damaged bag raises here, before the .rrd is created
    stream = open_stream("save", params.amb.air_gap_m, path=out, batch_s=batch_s)
    try:
        for m in ([first] if first else []):
            _feed(stream, m, deserialize_message(m.data, classes[m.topic]))
        for m in messages:
            _feed(stream, m, deserialize_message(m.data, classes[m.topic]))
    finally:
        stream.close()
    return dict(stream.rows)


def _feed(stream, m, msg) -> None:
    st = msg.header.stamp
    t = st.sec * 1_000_000_000 + st.nanosec
    if m.topic == DISPLACEMENT:
        stream.displacement(t, msg.point.x, msg.point.y)
    elif m.topic == COIL_CURRENTS:
        stream.currents(t, msg.effort)
    else:
        stream.contact(t, msg.wrench.force.x, msg.wrench.force.y)

