"""``rotor-twin to-rerun BAG``: convert a recorded bag into a Rerun recording (.rrd).

The same :class:`~.rerun_stream.RerunStream` the monitor streams with, fed from the bag: the
entities, the ``sim_time`` timeline (header stamps) and the layout are those of a live run.
The air gap is the one of the run's parameter set stored in the bag (``rotor_twin.params``).
"""

from __future__ import annotations

import json
from pathlib import Path

from rotor_sim.model.params import ParameterError, TwinParams, from_dict

from rotor_monitor.record.bag_recovery import BagReadError, bag_metadata, read_messages

TOPICS = {"/rotor/displacement": "geometry_msgs/msg/PointStamped", "/amb/coil_currents": "sensor_msgs/msg/JointState",
          "/rotor/contact": "geometry_msgs/msg/WrenchStamped"}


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

    from rotor_monitor.ros_tap import message_class
    from rotor_monitor.viz.rerun_stream import open_stream

    bag = Path(bag)
    classes = {t: message_class(ty) for t, ty in TOPICS.items()}
    params = bag_params(bag)
    messages = read_messages(bag, TOPICS)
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
    if m.topic == "/rotor/displacement":
        stream.displacement(t, msg.point.x, msg.point.y)
    elif m.topic == "/amb/coil_currents":
        stream.currents(t, msg.effort)
    else:
        stream.contact(t, msg.wrench.force.x, msg.wrench.force.y)


def run(bag: str, out: str | None) -> int:
    bag_path = Path(bag)
    target = Path(out) if out else bag_path.with_suffix(".rrd") if bag_path.is_file() else bag_path.parent / (
        bag_path.name + ".rrd")
    try:
        rows = convert(bag_path, target)
    except BagReadError as exc:
        raise ParameterError(str(exc)) from None
    print(f"rotor-twin to-rerun: wrote {target} ({rows.get('/displacement/x', 0)} samples, "
          f"{rows.get('/currents', 0)} current rows, {rows.get('/rub/events', 0)} rub events)")
    return 0
