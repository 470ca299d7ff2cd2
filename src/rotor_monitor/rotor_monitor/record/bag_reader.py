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

A twin bag carries its parameter set (:func:`bag_params`): the air gap (for the rub fraction)
and the control period come from it.  What a recorded run holds besides its samples is left
out, as the monitor's recorder sets it aside: a stamp off the control grid or negative, a
resend (the same stamp again: the first message is kept), an old stamp replayed.  A bag with
more than one run of the simulator (time back to near 0) gives its longest run.  A truncated
bag is refused with what is readable and the command that repairs it.

A bag directory (rosbag2 layout: ``metadata.yaml`` and ``NAME_0.mcap``, ``NAME_1.mcap``, ...)
is accepted: its ``.mcap`` files are read in the order of their split index.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
from rotor_sim.model.params import ParameterError, TwinParams, from_dict
from rotor_sim.ros.topics import DISPLACEMENT, SHAFT, TOPICS, VELOCITY, period_ns

from rotor_monitor.motion.series import SeriesError
from rotor_monitor.record.bag_recovery import BagReadError, bag_metadata, require_complete
from rotor_monitor.record.sample_sequence import RESTART_NEAR_ZERO, sample_index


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


def bag_params(bag: str | Path) -> TwinParams | None:
    """The parameter set recorded with a bag directory (its metadata's ``rotor_twin.params``), or None."""
    custom = bag_metadata(bag).get("custom_data") or {}
    text = custom.get("rotor_twin.params")
    if not text:
        return None
    try:
        return from_dict(json.loads(text))
    except (ValueError, ParameterError):
        return None


def longest_run(rows: list, period_ns: int | None) -> list:
    """The rows ``(stamp, a, b)`` of the longest run, one per stamp, in order of time: rows in arrival
    order; a stamp off the grid (with ``period_ns``) is left out, a repeat of a stamp keeps the first,
    time back to near 0 starts a new run, any other step back is a replay, left out."""
    near_zero = None if period_ns is None else RESTART_NEAR_ZERO * period_ns
    runs: list[list] = [[]]
    seen: set[int] = set()
    for r in rows:
        s = r[0]
        if period_ns is not None and sample_index(s, period_ns)[1] is not None:
            continue
        cur = runs[-1]
        if s in seen:
            continue
        if cur and s < cur[-1][0]:
            if near_zero is None or s > near_zero:
                continue
            runs.append([])
            seen = set()
        runs[-1].append(r)
        seen.add(s)
    return max(runs, key=len)


def _first_per_stamp(rows: list, stamps: set[int]) -> list:
    out, seen = [], set()
    for r in rows:
        if r[0] in stamps and r[0] not in seen:
            seen.add(r[0])
            out.append(r)
    return out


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
    files = mcap_files(path)
    try:
        require_complete(path)
    except BagReadError as exc:
        raise SeriesError(str(exc)) from None
    out: dict[str, list] = {"disp": [], "shaft": [], "vel": []}
    for f in files:
        _read_one(f, out)
    if not out["disp"]:
        raise SeriesError(f"{path}: no {DISPLACEMENT} messages ({TOPICS[DISPLACEMENT].type}) in the bag")
    params = bag_params(path) if path.is_dir() else None
    run = longest_run(out["disp"], period_ns(params.controller.rate_hz) if params else None)
    stamps = {r[0] for r in run}
    out["shaft"], out["vel"] = _first_per_stamp(out["shaft"], stamps), _first_per_stamp(out["vel"], stamps)
    for part in ("shaft", "vel"):  # a cut bag: the samples beyond the last phase or velocity cannot be matched
        if len(out[part]) >= 2:
            lo, hi = min(r[0] for r in out[part]), max(r[0] for r in out[part])
            run = [r for r in run if lo <= r[0] <= hi]
    t_ns = np.array([r[0] for r in run], dtype=np.int64)
    disp = np.array(run, dtype=np.float64)
    data = {"t": (t_ns - t_ns[0]) * 1e-9, "x": disp[:, 1], "y": disp[:, 2]}
    if params is not None:
        data["air_gap_m"] = params.amb.air_gap_m
        data["stator_m"] = complex(params.stator.offset_x_m, params.stator.offset_y_m)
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
