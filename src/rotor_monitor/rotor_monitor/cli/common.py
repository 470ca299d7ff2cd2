"""What the commands share: where the parameter set comes from, JSON output, bad-input checks,
and turning a command module (``add_args`` / ``run``) into a parser and an exit code.

A command is a module with a docstring (its description: the first line is the one-line help
of ``rotor-twin --help``), ``add_args(parser)`` and ``run(args) -> int``, optionally ``EPILOG``.
Bad input raises one of :data:`INPUT_ERRORS`; :func:`invoke` prints it as one line on stderr
and returns exit code 2.  This module imports no rclpy (``rotor-monitor`` runs without ROS).
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import sys
import textwrap
from pathlib import Path
from types import ModuleType

from rotor_sim.model.params import ParameterError, TwinParams, load_params
from rotor_sim.model.presets import PRESETS, preset

from rotor_monitor.motion.series import SeriesError
from rotor_monitor.record.bag_recovery import BagReadError

#: What a command raises on bad input (a flag, a file, a bag): one line, exit code 2.
INPUT_ERRORS = (ParameterError, SeriesError, BagReadError)


# -- the parameter set ------------------------------------------------------------------------
def add_param_args(parser: argparse.ArgumentParser) -> None:
    """``--preset NAME`` or ``--config FILE``."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--preset", default=None, choices=list(PRESETS), metavar="NAME",
                   help="named preset (default: 'default'): " + "; ".join(
                       f"{name}: {text.split(':')[0].split(' (')[0]}" for name, (text, *_rest) in PRESETS.items()))
    g.add_argument("--config", metavar="FILE", default=None,
                   help="ROS 2 parameters YAML file (e.g. ros_ws/config/default.yaml); "
                        "fields it omits come from the default preset")


def params_from_args(args: argparse.Namespace) -> tuple[TwinParams, str]:
    """The validated set and a label saying where it came from."""
    if args.config:
        return load_params(args.config), args.config
    name = args.preset or "default"
    return preset(name), f"preset {name}"


def run_label(args: argparse.Namespace) -> str:
    """The name of the set in file names: the preset, or the stem of the --config file."""
    return Path(args.config).stem if args.config else (args.preset or "default")


# -- output and checks ------------------------------------------------------------------------
def json_safe(obj):
    """Replace NaN and ±inf (not JSON) by None, recursively."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def require_positive(flag: str, value: float | None, what: str = "a positive number") -> None:
    """Refuse ``value`` unless it is finite and > 0 (None: not given, fine)."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{flag}: expected {what}, got {value!r}")


def require_range(flag: str, value: float | None, lo: float, hi: float) -> None:
    """Refuse ``value`` unless lo <= value <= hi (None: not given, fine)."""
    if value is not None and not (lo <= value <= hi):
        raise ParameterError(f"{flag}: accepted {lo:g} to {hi:g}, got {value}")


def check_revolutions(args: argparse.Namespace, counts=("transient", "dense")) -> None:
    """The revolution counts of a sweep command: each of ``counts`` >= 0, ``--record`` >= 20 (a Lyapunov
    record), ``--steps-per-rev`` >= 16."""
    for name in counts:
        if getattr(args, name) < 0:
            raise ParameterError(f"--{name}: expected >= 0, got {getattr(args, name)}")
    if args.record < 20:
        raise ParameterError(f"--record: expected at least 20 revolutions, got {args.record}")
    if args.steps_per_rev < 16:
        raise ParameterError(f"--steps-per-rev: expected at least 16, got {args.steps_per_rev}")


def out_dir(path: str | Path, flag: str = "--out") -> Path:
    """The ``--out DIR`` of a command that writes several files: created now, before the work,
    and refused (one line, exit code 2) when it is a file or cannot be created."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{flag} {out}: is a file; expected a directory (the command writes several files)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"{flag} {out}: cannot create the directory ({exc.strerror})") from None
    return out


def out_file(path: str | Path, flag: str = "--out") -> Path:
    """The ``--out FILE`` of a command that writes one file: its folder created now, before the
    work; refused (one line, exit code 2) when it is a directory or its folder cannot be created."""
    out = Path(path)
    if out.is_dir():
        raise ParameterError(f"{flag} {out}: is a directory; expected the name of the one file to write")
    out_dir(out.parent, flag)
    return out


# -- commands -----------------------------------------------------------------------------------
def summary_line(command: ModuleType) -> str:
    """The first line of a command module's docstring (its help in the command list)."""
    return inspect.cleandoc(command.__doc__ or "").splitlines()[0].rstrip(".")


def add_command(sub, name: str, command: ModuleType) -> argparse.ArgumentParser:
    """A subparser for ``command``: described by its docstring, its arguments from ``add_args``."""
    epilog = getattr(command, "EPILOG", None)
    parser = sub.add_parser(name, help=summary_line(command), description=inspect.cleandoc(command.__doc__ or ""),
                            epilog=textwrap.fill(epilog, 100) if epilog else None,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    command.add_args(parser)
    parser.set_defaults(command_run=command.run)
    return parser


def invoke(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    """Parse ``argv`` and run the chosen command; bad input is one line on stderr and exit code 2."""
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, argparse printed it)
        return int(exc.code or 0)
    try:
        return args.command_run(args)
    except INPUT_ERRORS as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader (e.g. `| head`) went away: not an error of ours
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (no flush error at exit)
        return 0


def with_ext(stem: Path, suffix: str) -> Path:
    """``stem`` + ``suffix`` (``.png``, ``-components.md``): unlike ``with_suffix``, a stem holding
    a dot (a swept ``motor.field_current_a``) keeps it."""
    return stem.with_name(stem.name + suffix)
