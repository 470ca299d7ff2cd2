"""Read the twin's orbit from a ROS 2 MCAP bag with mcap_ros2.

Topics (docs/TOPICS.md):

* ``/rotor/displacement`` geometry_msgs/msg/PointStamped: ``point.x``, ``point.y`` (m), required;
* ``/rotor/shaft`` sensor_msgs/msg/JointState: ``position[0]`` shaft phase (rad, unwrapped),
  ``velocity[0]`` spin speed (rad/s), optional (without it the forcing period is unknown);
* ``/rotor/velocity`` geometry_msgs/msg/Vector3Stamped: ``vector.x``, ``vector.y`` (m/s),
  optional (used for the Hermite interpolation of the sections).

The time of a sample is its header stamp (the simulator stamps all topics of one sample
alike), measured from the first displacement stamp in integer nanoseconds so that wall-clock
stamps keep their resolution.  Shaft and velocity samples are matched to the displacement by
stamp; when some are missing, the phase (velocity) is interpolated linearly in time.

A bag directory (rosbag2 layout: ``metadata.yaml`` and ``NAME_0.mcap``, ``NAME_1.mcap``, ...)
is accepted: its ``.mcap`` files are read in the order of their split index.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
from rotor_sim.ros.topics import DISPLACEMENT, SHAFT, TOPICS, VELOCITY

from rotor_monitor.motion.series import SeriesError


def mcap_files(path: Path) -> list[Path]:
    """The .mcap files of a bag: the file itself, or those of a rosbag2 directory."""
    if path.is_dir():
        files = sorted(path.glob("*.mcap"), key=lambda p: [int(s) if s.isdigit() else s
                                                          for s in re.split(r"(\d+)", p.name)])
        if not files:
            hint = " (it has a metadata.yaml)" if (path / "metadata.yaml").exists() else ""
            raise SeriesError(f"{path}: bag directory{hint} without any .mcap file")
        return files
    return [path]


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _read_one(path: Path, out: dict[str, list]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # the module warns on import
        from mcap_ros2.reader import read_ros2_messages
    try:
        for m in read_ros2_messages(str(path), topics=[DISPLACEMENT, SHAFT, VELOCITY]):
            topic, msg = m.channel.topic, m.ros_msg
            if topic == DISPLACEMENT:
                out["disp"].append((_stamp_ns(msg), float(msg.point.x), float(msg.point.y)))
            elif topic == SHAFT:
                if len(msg.position) < 1:
                    raise SeriesError(f"{path}: {SHAFT} message without position[0] (the shaft phase)")
                om = float(msg.velocity[0]) if len(msg.velocity) else np.nan
                out["shaft"].append((_stamp_ns(msg), float(msg.position[0]), om))
            else:
                out["vel"].append((_stamp_ns(msg), float(msg.vector.x), float(msg.vector.y)))
    except SeriesError:
        raise
    except (PermissionError, FileNotFoundError, IsADirectoryError) as exc:
        raise SeriesError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except Exception as exc:  # mcap raises many types (and OSError on bad seeks) on corrupt data
        raise SeriesError(f"{path}: not a readable MCAP bag, truncated or corrupt "
                          f"({type(exc).__name__}: {exc})") from None


def _match(t_ns: np.ndarray, rows: list, name: str, path: Path, unwrap: bool = False):
    """Two value columns of ``rows`` at the displacement stamps (exact match or linear)."""
    if not rows:
        return None
    arr = np.array(rows, dtype=np.float64)
    s_ns = np.array([r[0] for r in rows], dtype=np.int64)
    order = np.argsort(s_ns, kind="stable")
    s_ns, arr = s_ns[order], arr[order]
    if len(s_ns) < 2:
        raise SeriesError(f"{path}: {name}: a single message cannot be matched to the displacement samples")
    if unwrap:
        arr[:, 1] = np.unwrap(arr[:, 1])
    t0 = t_ns[0]
    ts, tq = (s_ns - t0) * 1e-9, (t_ns - t0) * 1e-9
    if np.any(np.diff(ts) <= 0):
        raise SeriesError(f"{path}: {name}: repeated header stamps")
    a = np.interp(tq, ts, arr[:, 1])
    b = np.interp(tq, ts, arr[:, 2])
    return a, b


def read_bag(path) -> dict[str, np.ndarray]:
    """Arrays for :func:`rotor_monitor.motion.series.make_series` from an MCAP bag (file or directory).

    Returns a dict with t, x, y and, when their topics are present, phase and omega, vx and vy.

    Raises
    ------
    SeriesError
        naming the file: unreadable, truncated, or without displacement messages.
    """
    path = Path(path)
    if not path.exists():
        raise SeriesError(f"{path}: no such file or directory")
    out: dict[str, list] = {"disp": [], "shaft": [], "vel": []}
    for f in mcap_files(path):
        _read_one(f, out)
    if not out["disp"]:
        raise SeriesError(f"{path}: no {DISPLACEMENT} messages ({TOPICS[DISPLACEMENT].type}) in the bag")
    t_ns = np.array([r[0] for r in out["disp"]], dtype=np.int64)
    disp = np.array(out["disp"], dtype=np.float64)
    data = {"t": (t_ns - t_ns[0]) * 1e-9, "x": disp[:, 1], "y": disp[:, 2]}
    if np.any(np.diff(t_ns) <= 0):
        return data  # make_series reports the non-monotonic time with its sample index
    shaft = _match(t_ns, out["shaft"], SHAFT, path, unwrap=True)
    if shaft is not None:
        data["phase"] = shaft[0]
        if np.all(np.isfinite(shaft[1])):
            data["omega"] = shaft[1]
    vel = _match(t_ns, out["vel"], VELOCITY, path)
    if vel is not None:
        data["vx"], data["vy"] = vel
    return data
