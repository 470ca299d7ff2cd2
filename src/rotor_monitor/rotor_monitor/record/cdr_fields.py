"""A few fields read straight from CDR bytes, without decoding the message.

Decoding a message into Python objects costs tens of microseconds; the Rerun stream needs two
numbers of /rotor/contact and four of /amb/coil_currents per sample.  These readers follow the
CDR rules ROS 2 uses (XCDR1, as Fast DDS writes it): a 4-byte encapsulation header (byte 1 odd:
little endian), then the fields, each primitive aligned to its size relative to the start of
the body; strings are a uint32 length (with the terminating NUL) and the bytes; sequences a
uint32 count and the elements.  ``tests/unit/test_cdr_fields.py`` checks them against rclpy.
"""

from __future__ import annotations

import struct

_BODY = 4  # the encapsulation header


def _align(pos: int, n: int) -> int:
    return (pos + n - 1) // n * n


def _endian(data: bytes) -> str:
    return "<" if data[1] & 1 else ">"


def _skip_string(data: bytes, pos: int, e: str) -> int:
    pos = _align(pos, 4)
    (n,) = struct.unpack_from(e + "I", data, _BODY + pos)
    return pos + 4 + n


def after_header(data: bytes) -> int:
    """Body offset just after a leading ``std_msgs/Header`` (stamp, frame_id)."""
    return _skip_string(data, 8, _endian(data))


def stamp_ns(data: bytes) -> int:
    """The leading ``builtin_interfaces/Time`` (a Header's stamp, or /clock's clock), in ns."""
    sec, nsec = struct.unpack_from(_endian(data) + "iI", data, _BODY)
    return sec * 1_000_000_000 + nsec


def _doubles_after_header(data: bytes, n: int) -> tuple:
    pos = _align(after_header(data), 8)
    return struct.unpack_from(f"{_endian(data)}{n}d", data, _BODY + pos)


def point(data: bytes) -> tuple[float, float, float]:
    """``geometry_msgs/PointStamped``: x, y, z."""
    return _doubles_after_header(data, 3)


def vector(data: bytes) -> tuple[float, float, float]:
    """``geometry_msgs/Vector3Stamped``: x, y, z."""
    return _doubles_after_header(data, 3)


def wrench_force(data: bytes) -> tuple[float, float, float]:
    """``geometry_msgs/WrenchStamped``: the force's x, y, z."""
    return _doubles_after_header(data, 3)


def joint_effort(data: bytes) -> tuple[float, ...]:
    """``sensor_msgs/JointState``: the ``effort`` array (after name[], position[], velocity[])."""
    e = _endian(data)
    pos = _align(after_header(data), 4)
    (n,) = struct.unpack_from(e + "I", data, _BODY + pos)
    pos += 4
    for _ in range(n):
        pos = _skip_string(data, pos, e)
    for _ in range(2):  # position[], velocity[]
        pos = _align(pos, 4)
        (n,) = struct.unpack_from(e + "I", data, _BODY + pos)
        pos = _align(pos + 4, 8) + 8 * n if n else pos + 4
    pos = _align(pos, 4)
    (n,) = struct.unpack_from(e + "I", data, _BODY + pos)
    if n == 0:
        return ()
    pos = _align(pos + 4, 8)
    return struct.unpack_from(f"{e}{n}d", data, _BODY + pos)
