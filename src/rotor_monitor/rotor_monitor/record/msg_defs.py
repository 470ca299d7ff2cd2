"""ROS 2 message definitions for bag schemas, from the installed interface files.

A rosbag2 (Jazzy) MCAP file carries, per message type, a ``ros2msg`` schema: the type's
``.msg`` text followed by the text of every type it depends on, each dependency once,
introduced by a line of 80 ``=`` and ``MSG: pkg/Type``; dependencies are taken in sorted
order, depth first.  The type description hash (``RIHS01_...``) is read from the ``.json``
type description installed next to the ``.msg`` file.  The files are looked up in the
``share/`` directories of ``AMENT_PREFIX_PATH`` and of the Python environment (the PyPI
wheels install them under ``<venv>/share``), so no ROS 2 installation is needed.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path

PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                        "int32", "uint32", "int64", "uint64", "string", "wstring"})
SEPARATOR = "=" * 80


class DefinitionNotFound(LookupError):
    """No installed interface file for a message type."""


def split_type(type_name: str) -> tuple[str, str]:
    """``"geometry_msgs/msg/PointStamped"`` or ``"geometry_msgs/PointStamped"`` -> (package, name)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise DefinitionNotFound(f"{type_name!r}: expected 'package/msg/Type' or 'package/Type'")


def share_dirs() -> list[Path]:
    """Candidate ``share/`` directories, most specific first."""
    out: list[Path] = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(Path(prefix) / "share")
    for prefix in (sys.prefix, sys.base_prefix, "/opt/ros/jazzy"):
        out.append(Path(prefix) / "share")
    seen, uniq = set(), []
    for d in out:
        if d not in seen and d.is_dir():
            seen.add(d)
            uniq.append(d)
    return uniq


@functools.cache
def interface_file(package: str, name: str, ext: str = ".msg") -> Path:
    for share in share_dirs():
        path = share / package / "msg" / f"{name}{ext}"
        if path.is_file():
            return path
    raise DefinitionNotFound(f"{package}/msg/{name}{ext} not found under {[str(d) for d in share_dirs()]}")


def dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text as ``pkg/Type``, sorted, without repeats."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ = line.split()[0].split("[", 1)[0].split("<=", 1)[0]
        if typ in PRIMITIVES or "=" in typ:
            continue
        deps.add(typ if "/" in typ else f"{package}/{typ}")
    return sorted(deps)


@functools.cache
def full_definition(type_name: str) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``type_name`` (with all dependencies)."""
    seen: set[str] = set()

    def expand(pkg: str, name: str, depth: int) -> str:
        if depth > 50:
            raise DefinitionNotFound(f"{type_name}: dependency depth exceeds 50")
        text = interface_file(pkg, name).read_text()
        out = text
        for dep in dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dname = split_type(dep)
            out += f"\n{SEPARATOR}\nMSG: {dep}\n" + expand(dpkg, dname, depth + 1)
        return out

    pkg, name = split_type(type_name)
    return expand(pkg, name, 0)


@functools.cache
def type_hash(type_name: str) -> str:
    """``RIHS01_<sha256>`` of the type, or "" when no type description is installed."""
    pkg, name = split_type(type_name)
    try:
        doc = json.loads(interface_file(pkg, name, ".json").read_text())
    except (DefinitionNotFound, OSError, ValueError):
        return ""
    want = f"{pkg}/msg/{name}"
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == want:
            return str(entry.get("hash_string", ""))
    return ""


def first_field_is_stamp(type_name: str) -> bool:
    """True when the type starts with a ``std_msgs/Header`` or ``builtin_interfaces/Time``: its first
    eight CDR bytes after the encapsulation header are then ``sec:int32, nanosec:uint32``."""
    pkg, name = split_type(type_name)
    try:
        text = interface_file(pkg, name).read_text()
    except DefinitionNotFound:
        return False
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        first = line.split()
        if len(first) >= 2 and "=" in first[1]:
            continue  # a constant is not a field
        typ = first[0] if "/" in first[0] else f"{pkg}/{first[0]}"
        return typ in ("std_msgs/Header", "builtin_interfaces/Time")
    return False
