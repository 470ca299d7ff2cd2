"""Write small ROS 2 MCAP bags like the twin's recorder does (mcap_ros2 writer, no rclpy).

The schemas are the ROS 2 interface definitions (comments dropped) in the ``ros2msg``
encoding: the message itself, then each dependency after a ``MSG: pkg/Name`` separator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer
from rotor_sim.ros.topics import DISPLACEMENT, SHAFT, VELOCITY

_SEP = "=" * 80 + "\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_TIME = "int32 sec\nuint32 nanosec\n"


def _schema(body: str, deps: dict[str, str]) -> str:
    return body + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps.items())


POINT_STAMPED = _schema("std_msgs/Header header\nPoint point\n", {
    "std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME,
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n"})
VECTOR3_STAMPED = _schema("std_msgs/Header header\nVector3 vector\n", {
    "std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME,
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n"})
JOINT_STATE = _schema("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                      "float64[] effort\n", {"std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME})


def _header(ns: int) -> dict:
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": "stator"}


def write_twin_bag(path: Path, t, x, y, phase=None, omega=None, vx=None, vy=None, t0_ns: int = 0) -> Path:
    """A bag with /rotor/displacement (and /rotor/shaft, /rotor/velocity when given)."""
    path = Path(path)
    with open(path, "wb") as fh, Writer(fh) as w:
        s_disp = w.register_msgdef("geometry_msgs/msg/PointStamped", POINT_STAMPED)
        s_joint = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        s_vel = w.register_msgdef("geometry_msgs/msg/Vector3Stamped", VECTOR3_STAMPED)
        for k in range(len(t)):
            ns = t0_ns + int(round(float(t[k]) * 1e9))
            hdr = _header(ns)
            w.write_message(DISPLACEMENT, s_disp,
                            {"header": hdr, "point": {"x": float(x[k]), "y": float(y[k]), "z": 0.0}},
                            log_time=ns, publish_time=ns)
            if vx is not None:
                w.write_message(VELOCITY, s_vel,
                                {"header": hdr, "vector": {"x": float(vx[k]), "y": float(vy[k]), "z": 0.0}},
                                log_time=ns, publish_time=ns)
            if phase is not None:
                om = [] if omega is None else [float(np.broadcast_to(omega, np.shape(t))[k])]
                w.write_message(SHAFT, s_joint,
                                {"header": hdr, "name": ["shaft"], "position": [float(phase[k])],
                                 "velocity": om, "effort": []},
                                log_time=ns, publish_time=ns)
    return path


def read_with_rosbags(path: Path):
    """Read a bag with the independent ``rosbags`` reader, the message types parsed from the
    bag's own schemas (not a built-in type store): ``{topic: [(log_time, msg)]}``,
    ``{topic: type}``, ``{topic: message count in metadata}``."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    msgs, types = {}, {}
    with Reader(path) as r:
        for c in r.connections:
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            types[c.topic] = c.msgtype
        counts = {t: info.msgcount for t, info in r.topics.items()}
        for c, t, raw in r.messages():
            msgs.setdefault(c.topic, []).append((t, store.deserialize_cdr(raw, c.msgtype)))
    return msgs, types, counts
