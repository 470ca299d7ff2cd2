"""Message helpers shared by the nodes: stamps, the coil-current message, diagnostics."""

from __future__ import annotations

import json
import math
import struct

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rotor_sim.ros.input_gate import Refused
from rotor_sim.ros.topics import CLOCK, COIL_CURRENTS, CONTACT, DISPLACEMENT, SHAFT, VELOCITY

#: Names of the four poles in /amb/coil_currents (JointState.name), in the law's order.
POLE_NAMES = ("pole_1_pos_x", "pole_2_pos_y", "pole_3_neg_x", "pole_4_neg_y")
STATE_FRAME = "amb_stator"  # displacement is measured from the bearing/stator centre


def stamp_from_ns(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def ns_from_stamp(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_is_time(stamp) -> bool:
    """``nanosec`` below a second: else (sec - 1, nanosec + 1e9) would read as the stamp (sec, nanosec)."""
    return 0 <= int(stamp.nanosec) < 1_000_000_000


def state_msgs(stamp, x: float, y: float, vx: float, vy: float, phase: float, omega: float,
               fx: float = 0.0, fy: float = 0.0) -> dict:
    """The simulator's messages of one sample, by topic: /clock, displacement (m), velocity (m/s),
    shaft phase (rad) and speed (rad/s), contact force (N); all stamped ``stamp``."""
    d = PointStamped()
    d.header.stamp, d.header.frame_id = stamp, STATE_FRAME
    d.point.x, d.point.y = float(x), float(y)
    v = Vector3Stamped()
    v.header = d.header
    v.vector.x, v.vector.y = float(vx), float(vy)
    s = JointState(name=["shaft"], position=[float(phase)], velocity=[float(omega)])
    s.header = d.header
    c = WrenchStamped()
    c.header = d.header
    c.wrench.force.x, c.wrench.force.y = float(fx), float(fy)
    return {CLOCK: Clock(clock=stamp), DISPLACEMENT: d, VELOCITY: v, SHAFT: s, CONTACT: c}


class SampleCdr:
    """The simulator's messages of a sample, serialized: what :func:`state_msgs` builds and
    ``serialize_message`` turns into CDR, made once as templates and patched in place each period
    (stamp and values at their byte offsets), so a period costs a few ``struct.pack_into`` and one copy
    per message instead of building five messages and converting them from Python on every publish
    (``Publisher.publish`` takes the bytes as they are)."""

    _SENTINELS = (1.0000000000000000e-300, 2.0e-300, 3.0e-300, 4.0e-300, 5.0e-300, 6.0e-300, 7.0e-300, 8.0e-300)

    def __init__(self):
        from rclpy.serialization import serialize_message

        marked = state_msgs(Time(sec=0x7A5A5A5A, nanosec=0x3B5A5A5A), *self._SENTINELS)
        self._buf = {t: self._exact(serialize_message(m), m) for t, m in marked.items()}
        self._stamp = {t: self._find(b, struct.pack("<iI", 0x7A5A5A5A, 0x3B5A5A5A)) for t, b in self._buf.items()}
        # where each of x, y, vx, vy, phase, omega, fx, fy sits: (topic, byte offset)
        where = (DISPLACEMENT, DISPLACEMENT, VELOCITY, VELOCITY, SHAFT, SHAFT, CONTACT, CONTACT)
        self._values = [(t, self._find(self._buf[t], struct.pack("<d", v))) for t, v in zip(where, self._SENTINELS)]
        if any(b[1] != 1 for b in self._buf.values()):  # the offsets above are little-endian CDR
            raise RuntimeError("SampleCdr: expected CDR_LE serialization")
        self.fill(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @staticmethod
    def _exact(data: bytes, msg) -> bytearray:
        """``data`` without the trailing alignment bytes ``serialize_message`` may leave after the last
        field (a JointState's empty ``effort``): a strict reader (rosbags) refuses a size that is not the
        message's, and DDS sends the published bytes as they are."""
        from rclpy.serialization import deserialize_message

        n = len(data)
        while n > 0:
            try:
                if deserialize_message(data[: n - 1], type(msg)) != msg:
                    break
            except Exception:  # too short: the message needs byte n - 1
                break
            n -= 1
        return bytearray(data[:n])

    @staticmethod
    def _find(buf: bytearray, pattern: bytes) -> int:
        at = buf.find(pattern)
        if at < 0 or buf.find(pattern, at + 1) >= 0:
            raise RuntimeError("SampleCdr: a template field is not where it is expected")
        return at

    def fill(self, k_ns: int, x: float, y: float, vx: float, vy: float, phase: float, omega: float,
             fx: float, fy: float) -> dict[str, bytes]:
        """The serialized messages of the sample stamped ``k_ns`` (ns), by topic, in :func:`state_msgs`' order."""
        sec, nsec = divmod(int(k_ns), 1_000_000_000)
        for t, at in self._stamp.items():
            struct.pack_into("<iI", self._buf[t], at, sec, nsec)
        for (t, at), v in zip(self._values, (x, y, vx, vy, phase, omega, fx, fy)):
            struct.pack_into("<d", self._buf[t], at, v)
        return {t: bytes(b) for t, b in self._buf.items()}


def absorber_msg(stamp, dx: float, dy: float) -> Vector3Stamped:
    """The absorber's displacement relative to the disc, x_a − x and y_a − y (m), in the stator frame's axes."""
    v = Vector3Stamped()
    v.header.stamp, v.header.frame_id = stamp, STATE_FRAME
    v.vector.x, v.vector.y = float(dx), float(dy)
    return v


def currents_msg(stamp, currents) -> JointState:
    """Pole currents (A) as a JointState: one named entry per pole, the current in ``effort``."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = STATE_FRAME
    msg.name = list(POLE_NAMES)
    msg.effort = [float(c) for c in currents]
    return msg


#: the /amb/injection entries: the test current e and the control current after it u = (I₋ − I₊)/2, per axis
INJECTION_NAMES = ("injection_x", "injection_y", "control_x", "control_y")


def injection_msg(stamp, e, u) -> JointState:
    """The test current (A) held over a period and the control currents after the injection point (A), in
    ``effort``, named by :data:`INJECTION_NAMES`."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = STATE_FRAME
    msg.name = list(INJECTION_NAMES)
    msg.effort = [float(e[0]), float(e[1]), float(u[0]), float(u[1])]
    return msg


def currents_from_msg(msg: JointState) -> list[float]:
    """The four currents of a /amb/coil_currents message, or :class:`~rotor_sim.ros.input_gate.Refused`
    (a ValueError) saying what is wrong, with its reason code (``length``, ``non_finite``, ``names``)."""
    eff = list(msg.effort)
    if len(eff) != 4:
        raise Refused("length", f"{COIL_CURRENTS}: expected 4 currents in effort (poles {', '.join(POLE_NAMES)}), "
                         f"got {len(eff)}")
    if not all(math.isfinite(c) for c in eff):
        raise Refused("non_finite", f"{COIL_CURRENTS}: currents must be finite, got {eff}")
    if msg.name and list(msg.name) != list(POLE_NAMES):
        raise Refused("names", f"{COIL_CURRENTS}: names must be {list(POLE_NAMES)} (or empty), got {list(msg.name)}")
    return eff


LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR,
          "STALE": DiagnosticStatus.STALE}


def _text(v) -> str:
    if isinstance(v, float):
        return f"{v:.9g}"
    if isinstance(v, dict):  # e.g. refused {reason: count}
        return json.dumps(v, sort_keys=True)
    return str(v)


def diagnostic(stamp, name: str, hardware_id: str, level: str, message: str, values: dict) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    st = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    arr.status = [st]
    return arr
