"""Load an orbit from a file: CSV, NPZ or an MCAP bag.

* CSV: a header line naming the columns, then one sample per line, SI units.  Required
  ``t, x, y``; optional ``phase`` (rad), ``omega`` (rad/s), ``vx, vy`` (m/s).  Other columns
  are ignored; lines starting with ``#`` are comments.
* NPZ: arrays ``t, x, y``; optional ``phase`` (rad per sample), ``omega`` (rad/s, a scalar or
  per sample; used only without ``phase``), ``vx, vy`` and ``air_gap_m`` (scalar).  The
  arrays of :meth:`rotor_sim.engine.trajectory.Trajectory.to_dict` load as they are.
* MCAP: a ROS 2 bag file or a rosbag2 directory, see :mod:`.bag_reader`.

Without phase and omega the forcing period is unknown and the classifier works from the
spectrum and a crossing section.  Every problem raises :class:`~.series.SeriesError` naming
the file and the field.
"""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path

import numpy as np

from rotor_monitor.motion.series import MotionSeries, SeriesError, make_series

REQUIRED = ("t", "x", "y")
OPTIONAL = ("phase", "omega", "vx", "vy")


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a CSV file as float arrays (see the module notes)."""
    try:
        with open(path, newline="") as fh:
            lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    except UnicodeDecodeError:
        raise SeriesError(f"{path}: not a text (CSV) file") from None
    except OSError as exc:
        raise SeriesError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not lines:
        raise SeriesError(f"{path}: empty file (expected a header line 't,x,y[,phase]' and samples)")
    rows = list(csv.reader(lines))
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise SeriesError(f"{path}: missing column(s) {', '.join(missing)} in the header "
                          f"{','.join(rows[0])!r}; expected 't,x,y[,phase]'")
    if len(rows) == 1:
        raise SeriesError(f"{path}: header only, no samples")
    wanted = [c for c in REQUIRED + OPTIONAL if c in header]
    col = {c: header.index(c) for c in wanted}
    data = {c: np.empty(len(rows) - 1) for c in wanted}
    for k, row in enumerate(rows[1:]):
        line = k + 2
        if len(row) < len(header):
            raise SeriesError(f"{path}: line {line} has {len(row)} fields, the header has {len(header)}")
        for c in wanted:
            text = row[col[c]].strip()
            try:
                data[c][k] = float(text)
            except ValueError:
                raise SeriesError(f"{path}: line {line}, column {c}: {text!r} is not a number") from None
    return data


def read_npz(path: Path) -> dict:
    """Arrays of an NPZ archive (no pickles)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            missing = [c for c in REQUIRED if c not in files]
            if missing:
                raise SeriesError(f"{path}: missing array(s) {', '.join(missing)}; "
                                  f"found {', '.join(sorted(files)) or 'none'}")
            data = {}
            for c in REQUIRED + OPTIONAL + ("air_gap_m",):
                if c in files:
                    data[c] = np.asarray(z[c])
    except SeriesError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise SeriesError(f"{path}: not a readable NPZ archive ({type(exc).__name__}: {exc})") from None
    for c, a in data.items():
        if a.dtype.kind not in "fiu":
            raise SeriesError(f"{path}: array {c} holds {a.dtype} values, expected numbers")
    return data


def _kind(path: Path) -> str:
    if path.is_dir():
        return "mcap"
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt"):
        return "csv"
    if suffix == ".npz":
        return "npz"
    if suffix == ".mcap":
        return "mcap"
    with open(path, "rb") as fh:  # unknown suffix: sniff the magic bytes
        head = fh.read(8)
    if head.startswith(b"PK"):
        return "npz"
    if head.startswith(b"\x89MCAP"):
        return "mcap"
    return "csv"


def load_series(path, air_gap_m: float | None = None) -> MotionSeries:
    """Read and validate a file into a :class:`MotionSeries`.

    ``air_gap_m`` overrides a clearance stored in the file (NPZ ``air_gap_m``).
    """
    path = Path(path)
    if not path.exists():
        raise SeriesError(f"{path}: no such file or directory")
    try:
        if path.is_file() and path.stat().st_size == 0:
            raise SeriesError(f"{path}: empty file (0 bytes)")
        kind = _kind(path)
    except OSError as exc:
        raise SeriesError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if kind == "csv":
        data = read_csv(path)
    elif kind == "npz":
        data = read_npz(path)
    else:
        from rotor_monitor.record.bag_reader import read_bag
        data = read_bag(path)
    gap = data.pop("air_gap_m", None)
    stator = complex(data.pop("stator_m", 0j))  # a bag's rig: its stator centre
    if air_gap_m is not None:
        gap = air_gap_m
    elif gap is not None:
        gap = float(np.asarray(gap).reshape(-1)[0]) if np.asarray(gap).size == 1 else None
    omega = data.get("omega")
    if omega is not None and np.asarray(omega).size == 1:
        omega = float(np.asarray(omega).reshape(-1)[0])
    try:
        return make_series(data["t"], data["x"], data["y"], data.get("vx"), data.get("vy"),
                           data.get("phase"), omega, gap, stator_m=stator)
    except SeriesError as exc:
        raise SeriesError(f"{path}: {exc}") from None
