"""ROS 2 parameter glue shared by the three nodes (imports rclpy; not part of the core).

Every field of :class:`~rotor_sim.model.params.TwinParams` is declared as ``section.field`` with
its description, unit and range taken from the one table in :mod:`rotor_sim.model.params`, so the
YAML file the nodes get with ``--params-file`` is the same file :func:`load_params` reads.
Node options are declared with :func:`declare_options` from a small table of their own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_sim.model.params import ParameterError, TwinParams, describe_range, field_specs, from_flat
from rotor_sim.ros.topics import INPUT_HISTORIES


def _descriptor(desc: str, unit: str, accepted: str, lo=None, hi=None, kind=float, read_only=False):
    # dynamic typing: the type is checked by the node's own callback, which names the parameter and
    # what it accepts (rclpy's check says only "Wrong parameter type"), and takes an integer for a
    # double (`ros2 param set /rotor_sim rotor.spin_speed_rad_s 400`)
    d = ParameterDescriptor(description=f"{desc} [{unit}]" if unit else desc,
                            additional_constraints=f"accepted: {accepted}", read_only=read_only,
                            dynamic_typing=True)
    if kind is float and lo is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    elif kind is int and lo is not None and not isinstance(lo, bool):
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


def declare_twin_params(node: Node, defaults: TwinParams | None = None) -> TwinParams:
    """Declare every twin parameter on ``node`` and return the validated set it was given."""
    defaults = defaults or TwinParams()
    flat = defaults.flat()
    for section, f in field_specs():
        name = f"{section}.{f.name}"
        m = f.metadata
        kind = type(flat[name])
        _declare(node, name, flat[name], _descriptor(
            m["description"], m["unit"], describe_range(f), m["lo"], m["hi"], kind), describe_range(f))
    values = {name: node.get_parameter(name).value for name in flat}
    return from_flat(values)


def _declare(node: Node, name: str, default, descriptor, accepted: str) -> None:
    """declare_parameter, turning rclpy's type/range exceptions into a ParameterError."""
    try:
        node.declare_parameter(name, default, descriptor)
    except Exception as exc:  # rclpy raises several exception types here
        raise ParameterError(f"{name}: {exc.__class__.__name__}: {exc}; expected {type(default).__name__}, "
                             f"accepted: {accepted}") from None


@dataclass(frozen=True)
class Option:
    """A node option: name, default, unit, description, (lo, hi) or choices; ``live``: it may be
    changed while the node runs (``ros2 param set``), else a change is refused by name."""

    name: str
    default: Any
    unit: str
    description: str
    lo: Any = None
    hi: Any = None
    choices: tuple | None = None
    live: bool = False

    def accepted(self) -> str:
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        if self.lo is not None:
            return f"[{self.lo}, {self.hi}] {self.unit}".rstrip()
        return "any"

    def check(self, value) -> str | None:
        """None when ``value`` is acceptable, else the reason."""
        want = type(self.default)
        if want is list:  # a fixed-length vector of finite numbers (rclpy gives array.array)
            return self._check_vector(value)
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not want:
            return (f"{self.name}: expected {want.__name__}, got {type(value).__name__} {value!r}; "
                    f"accepted: {self.accepted()}")
        if self.choices and value not in self.choices:
            return f"{self.name}: got {value!r}; accepted: {self.accepted()}"
        if self.lo is not None and not (self.lo <= value <= self.hi):
            return f"{self.name}: {value!r} is out of range; accepted: {self.accepted()}"
        return None

    def _check_vector(self, value) -> str | None:
        n = len(self.default)
        try:
            vec = [float(v) for v in value] if not isinstance(value, (str, bytes, bool)) else None
        except (TypeError, ValueError):
            vec = None
        if vec is None or len(vec) != n or not all(math.isfinite(v) for v in vec):
            return f"{self.name}: expected {n} finite numbers ({self.unit}), got {value!r}"
        if self.lo is not None and not all(self.lo <= v <= self.hi for v in vec):
            return f"{self.name}: {vec!r} is out of range; accepted: each in {self.accepted()}"
        return None


def declare_options(node: Node, options: Iterable[Option]) -> dict[str, Any]:
    """Declare node options, check the values given at start-up, return them by name."""
    out = {}
    for o in options:
        kind = type(o.default)
        _declare(node, o.name, o.default, _descriptor(o.description, o.unit, o.accepted(), o.lo, o.hi, kind),
                 o.accepted())
        value = node.get_parameter(o.name).value
        reason = o.check(value)
        if reason:
            raise ParameterError(reason)
        out[o.name] = [float(v) for v in value] if kind is list else value
    return out


def on_set_validator(node: Node, options: Iterable[Option], current: Callable[[], TwinParams],
                     live_twin: frozenset[str], apply: Callable[[TwinParams, dict[str, Any]], str | None]):
    """Install a set-parameters callback that validates and applies changes, or says why not.

    ``live_twin`` names the twin parameters that may change while running, the options' ``live``
    flags the options that may; a change of any other is refused with one message naming it
    (``NAME: cannot change while running; live: ...``).  ``apply`` gets the candidate set and the
    changed (live) options, and returns a reason to refuse or None.
    """
    by_name = {o.name: o for o in options}
    live = ", ".join([*sorted(live_twin), *(o.name for o in by_name.values() if o.live)]) or "none"

    def fixed(name: str) -> SetParametersResult:
        return _refuse(node, f"{name}: cannot change while running; live: {live}")

    def callback(params: list[Parameter]) -> SetParametersResult:
        twin_changes, opt_changes = {}, {}
        for prm in params:
            if prm.name in by_name:
                option = by_name[prm.name]
                reason = option.check(prm.value)
                if reason:
                    return _refuse(node, reason)
                if not option.live:
                    return fixed(prm.name)
                opt_changes[prm.name] = prm.value
            elif "." in prm.name and prm.name.split(".")[0] in TwinParams().to_dict():
                if prm.name not in live_twin:
                    return fixed(prm.name)
                twin_changes[prm.name] = prm.value
        try:
            candidate = from_flat(twin_changes, base=current()) if twin_changes else current()
        except ParameterError as exc:
            return _refuse(node, str(exc))
        try:
            reason = apply(candidate, opt_changes)
        except Exception as exc:  # a bug or a numeric failure must refuse the change, never kill the node
            names = ", ".join([*twin_changes, *opt_changes]) or "the change"
            reason = f"{names}: refused, it could not be checked ({exc.__class__.__name__}: {exc})"
        if reason:
            return _refuse(node, reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def _refuse(node: Node, reason: str) -> SetParametersResult:
    node.get_logger().warning(f"parameter change refused: {reason}")
    return SetParametersResult(successful=False, reason=reason)


def input_history_option() -> Option:
    """The ``input_history`` option, the same on every node that reads the loop's topics."""
    return Option("input_history", "keep_last", "", "what the node's readers keep of the messages not taken yet: "
                  "keep_last (qos_depth of them; a flood from a foreign publisher can push a real one out) or "
                  "keep_all (none is dropped for a newer one: a flooding publisher loses only its own messages; "
                  "rotor-twin run: in lockstep, and for a recording monitor)", choices=INPUT_HISTORIES)


def expected_simulators_option(consequence: str) -> Option:
    """The ``expected_simulators`` option of the nodes that read the simulator's topics (a plant of your own);
    ``consequence`` says what the node does with a publisher it does not name."""
    return Option("expected_simulators", "rotor_sim", "", "node names (comma-separated; a name with / is matched "
                  "with its namespace) accepted as publishers of the simulator's per-sample topics, a plant of your "
                  f"own among them; {consequence}")


#: parameters rclpy declares itself, or reads from a parameters file by prefix
ROS_OWN = frozenset({"use_sim_time", "start_type_description_service"})
ROS_OWN_PREFIXES = ("qos_overrides.",)


def unknown_parameters(names: Iterable[str], options: Iterable[Option]) -> str | None:
    """The names a node with ``options`` does not have, each with the closest known one, and what it
    accepts (one line), or None when it knows them all."""
    import difflib

    options = tuple(options)
    known = {o.name for o in options} | {f"{s}.{f.name}" for s, f in field_specs()} | ROS_OWN
    unknown = sorted(n for n in names if n not in known and not n.startswith(ROS_OWN_PREFIXES))
    if not unknown:
        return None
    hints = []
    for n in unknown:
        close = difflib.get_close_matches(n, sorted(known), n=1)
        hints.append(f"{n} (did you mean {close[0]}?)" if close else n)
    return (f"unknown parameter(s) {', '.join(hints)}; accepted: the options {', '.join(o.name for o in options)} "
            "and the twin parameters section.field (docs/PARAMETERS.md)")


def refuse_unknown(node: Node, options: Iterable[Option]) -> None:
    """Refuse, before the node starts, a parameter given to it (``--params-file``, ``-p``) that it does
    not have: a misspelled name would otherwise be ignored silently (rclpy's default)."""
    why = unknown_parameters(getattr(node, "_parameter_overrides", {}) or {}, options)
    if why:
        raise ParameterError(f"{node.get_name()}: {why}")


def exit_flush_option(default_s: float = 4.0) -> Option:
    """The ``exit_flush_s`` option of every node: how long it waits on its way out for its readers."""
    return Option("exit_flush_s", default_s, "s", "stopping, wait up to this long until every reader acknowledged "
                  "the messages already published (reliable QoS), so that a slow recorder still gets the run's last "
                  "samples (a reader that died never acknowledges; a launcher's grace after SIGINT is about 5 s; "
                  "rotor-twin run: the recording monitor's drain time); 0 = do not wait", 0.0, 3600.0)


def run_end_option() -> Option:
    """The ``run_end_s`` option of the nodes that watch their input for silence."""
    return Option("run_end_s", 0.0, "s", "the simulated time of the run's last sample, when it is known (rotor-twin "
                  "run: its --duration): a silence after it is the end of the run, logged once, not stale input; "
                  "0 = not known", 0.0, 1e9, live=True)
