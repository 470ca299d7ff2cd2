"""The twin's parameter set: one typed, validated object in SI units.

Every field carries its unit, a description and its accepted range in the dataclass
metadata; the validator, the ROS 2 parameter declarations of the nodes and the parameter
reference in ``docs/`` are all generated from that one table.  The set is stored as a
ROS 2 parameters file (``/**: ros__parameters: {section: {field: value}}``), so the same
YAML file is passed to ``--ros-args --params-file`` and to :func:`load_params`.

The dimensionless groups of MODEL.md are derived from this set (:mod:`rotor_sim.model.groups`);
they are never entered here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or outside its range."""


def _f(default, unit: str, desc: str, lo=None, hi=None, *, lo_open=False, hi_open=False, choices=None):
    meta = dict(unit=unit, description=desc, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, choices=choices)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class RotorParams:
    """Disk, shaft and unbalance (MODEL.md §1)."""

    mass_kg: float = _f(3.0, "kg", "disk mass m", 0.0, 1e5, lo_open=True)
    damping_ns_per_m: float = _f(51.0, "N s/m", "viscous damping c", 0.0, 1e7)
    stiffness_n_per_m: float = _f(3.5e5, "N/m", "mean linear shaft stiffness k", 0.0, 1e10, lo_open=True)
    cubic_stiffness_n_per_m3: float = _f(
        7.0e10, "N/m^3", "mean cubic shaft stiffness k_n (hardening)", 0.0, 1e18)
    stiffness_asymmetry_n_per_m: float = _f(
        1.75e4, "N/m", "linear stiffness asymmetry dk (k_xi,eta = k +/- dk); must be below k", 0.0, 1e10)
    cubic_stiffness_asymmetry_n_per_m3: float = _f(
        1.4e10, "N/m^3", "cubic stiffness asymmetry dk_n; must not exceed k_n", 0.0, 1e18)
    eccentricity_m: float = _f(
        1.25e-4, "m", "mass eccentricity e (unbalance m e); at most 1 cm: 20 times the default air gap and 10 times "
        "the largest the presets and tests use (an orbit of r = e alone would rub)", 0.0, 0.01)
    spin_speed_rad_s: float = _f(
        410.0, "rad/s", "shaft spin speed Omega (counter-clockwise); at most 10,000 rad/s (95,000 rpm, the top of "
        "AMB spindles; the default 50 us step still gives 12 steps per revolution there)", 0.0, 1e4)
    gravity_m_s2: float = _f(9.81, "m/s^2", "gravity normal to the shaft (0 = vertical rotor)", 0.0, 100.0)


@dataclass(frozen=True)
class AmbParams:
    """Four-pole active magnetic bearing (MODEL.md §1.1, Schweitzer & Maslen notation)."""

    turns: int = _f(200, "1", "coil turns per pole N", 1, 100000)
    pole_area_m2: float = _f(3.0e-4, "m^2", "pole face area A", 0.0, 1.0, lo_open=True)
    pole_angle_rad: float = _f(
        math.pi / 8, "rad", "pole angle alpha (half-angle of each horseshoe)", 0.0, math.pi / 2, hi_open=True)
    bias_current_a: float = _f(1.25, "A", "bias (magnetising) current I0", 0.0, 1000.0)
    air_gap_m: float = _f(5.0e-4, "m", "nominal air gap c0, also the rub clearance", 0.0, 0.1, lo_open=True)
    force_model: str = _f("maclaurin3", "", "magnetic force law", choices=("maclaurin3", "exact"))
    saturate: bool = _f(False, "", "clamp every pole current to [0, max_current_a]", choices=(False, True))
    max_current_a: float = _f(5.0, "A", "amplifier limit I_max (used when saturate is true)", 0.0, 1000.0, lo_open=True)
    min_gap_fraction: float = _f(
        0.05, "1", "exact force law: smallest gap used, as a fraction of c0 (keeps it finite in contact)",
        0.0, 1.0, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class ContactParams:
    """Rub-impact against the stator (MODEL.md §1.2)."""

    stiffness_n_per_m: float = _f(8.75e6, "N/m", "stator contact stiffness k_r", 0.0, 1e12)
    friction: float = _f(0.1, "1", "Coulomb friction coefficient mu_r", 0.0, 2.0)


@dataclass(frozen=True)
class ControllerParams:
    """PD law of the AMB (MODEL.md §1.1, §2 controller modes)."""

    mode: str = _f("pd", "", "off: coils de-energised; bias_only: I0, no feedback; pd: the PD law",
                   choices=("off", "bias_only", "pd"))
    kp_a_per_m: float = _f(0.0, "A/m", "proportional gain k_p (i = k_p x + k_d xdot)", -1e9, 1e9)
    kd_as_per_m: float = _f(5.0, "A s/m", "derivative gain k_d", -1e9, 1e9)
    rate_hz: float = _f(1000.0, "Hz", "control (sample) rate of the twin", 0.0, 1e6, lo_open=True)
    delay_periods: int = _f(1, "1", "transport delay of the sampled PD in control periods (real time has 1)", 0, 1000)


@dataclass(frozen=True)
class NumericsParams:
    """Fixed-step integration and Poincare sampling (MODEL.md §4)."""

    step_s: float = _f(5.0e-5, "s", "RK4 step; must divide the control period exactly", 0.0, 1.0, lo_open=True)
    poincare_phase_rad: float = _f(0.0, "rad", "shaft phase of the stroboscopic Poincare section",
                                   0.0, 2 * math.pi, hi_open=True)


@dataclass(frozen=True)
class MotorParams:
    """Unbalanced magnetic pull of a motor/generator on the shaft (MODEL.md §5.1); off while
    ``field_current_a`` is 0.  Its stator is centred on the bearing centre (the disk's rest)."""

    radius_m: float = _f(0.04, "m", "rotor radius R of the motor/generator", 0.0, 10.0, lo_open=True)
    length_m: float = _f(0.04, "m", "active length L", 0.0, 10.0, lo_open=True)
    air_gap_m: float = _f(1.0e-3, "m", "mean air gap delta_u of the motor (not the AMB's c0); must exceed the rub "
                          "clearance, which protects it", 0.0, 0.1, lo_open=True)
    field_current_a: float = _f(0.0, "A", "field current I_j (0 = no magnetic pull)", 0.0, 1e4)
    mmf_coefficient: float = _f(50.0, "1", "fundamental-MMF coefficient K_j (effective turns)", 0.0, 1e6)
    variation_coefficient: float = _f(1.0, "1", "variation coefficient alpha_u of the pull (of order 1)", 0.0, 10.0)


@dataclass(frozen=True)
class StatorParams:
    """The stator's offset from the bearing centre (MODEL.md §5.2): contact at |(x, y) − ξ| > c0."""

    offset_x_m: float = _f(0.0, "m", "stator centre xi_x from the bearing centre; |xi| must be below c0", -0.1, 0.1)
    offset_y_m: float = _f(0.0, "m", "stator centre xi_y from the bearing centre", -0.1, 0.1)


@dataclass(frozen=True)
class AbsorberParams:
    """A passive absorber riding on the disk (MODEL.md §5.3): tuned mass damper or nonlinear energy sink.

    ``tmd``: linear spring k_a; ``nes``: purely cubic spring k_a3; ``none`` (the default) leaves the plant
    exactly as without it.  Which paths carry it: MODEL.md §5.3."""

    kind: str = _f("none", "", "none: no absorber; tmd: tuned mass damper (linear spring); nes: nonlinear "
                   "energy sink (purely cubic spring)", choices=("none", "tmd", "nes"))
    mass_kg: float = _f(0.15, "kg", "absorber mass m_a (mass ratio m_a/m = 0.05 with the default disk); must be "
                        "positive unless kind is none", 0.0, 1e5)
    damping_ns_per_m: float = _f(8.8, "N s/m", "absorber damping c_a to the disk", 0.0, 1e7)
    stiffness_n_per_m: float = _f(
        8.0e3, "N/m", "linear absorber stiffness k_a (tmd: > 0; nes: 0); the defaults are Den Hartog's tuning "
        "for the default PD loop", 0.0, 1e10)
    cubic_stiffness_n_per_m3: float = _f(
        0.0, "N/m^3", "cubic absorber stiffness k_a3 (nes: > 0; tmd: 0)", 0.0, 1e18)


SECTIONS: dict[str, type] = {
    "rotor": RotorParams,
    "amb": AmbParams,
    "contact": ContactParams,
    "controller": ControllerParams,
    "numerics": NumericsParams,
    "motor": MotorParams,
    "stator": StatorParams,
    "absorber": AbsorberParams,
}


@dataclass(frozen=True)
class TwinParams:
    """The whole parameter set of the twin (SI units)."""

    rotor: RotorParams = field(default_factory=RotorParams)
    amb: AmbParams = field(default_factory=AmbParams)
    contact: ContactParams = field(default_factory=ContactParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    numerics: NumericsParams = field(default_factory=NumericsParams)
    motor: MotorParams = field(default_factory=MotorParams)
    stator: StatorParams = field(default_factory=StatorParams)
    absorber: AbsorberParams = field(default_factory=AbsorberParams)

    def __post_init__(self):
        for name, cls in SECTIONS.items():
            sec = getattr(self, name)
            if not isinstance(sec, cls):
                raise ParameterError(f"{name}: expected a {cls.__name__}, got {type(sec).__name__}")
            for f in fields(sec):
                _check_field(f"{name}.{f.name}", f, getattr(sec, f.name))
        _check_cross(self)

    # -- derived conveniences -------------------------------------------------------------
    @property
    def control_period_s(self) -> float:
        return 1.0 / self.controller.rate_hz

    @property
    def substeps(self) -> int:
        """Integrator steps per control period (exact integer, checked at construction)."""
        return int(round(self.control_period_s / self.numerics.step_s))

    def replace(self, **changes: Mapping[str, Any]) -> TwinParams:
        """A copy with ``section={field: value}`` changes applied and validated."""
        return from_dict(changes, base=self)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}

    def flat(self) -> dict[str, Any]:
        """``{"section.field": value}``: the names the ROS 2 nodes declare."""
        return {f"{s}.{k}": v for s, sec in self.to_dict().items() for k, v in sec.items()}


# ---------------------------------------------------------------------------------------
def field_specs():
    """Yield ``(section, dataclass field)`` for every parameter, in declaration order."""
    for name, cls in SECTIONS.items():
        for f in fields(cls):
            yield name, f


def describe_range(f) -> str:
    m = f.metadata
    if m["choices"] is not None:
        return "one of " + ", ".join(repr(c) if isinstance(c, str) else str(c).lower() for c in m["choices"])
    lo = "(" if m["lo_open"] else "["
    hi = ")" if m["hi_open"] else "]"
    return f"{lo}{m['lo']:g}, {m['hi']:g}{hi} {m['unit']}".rstrip()


def _check_field(path: str, f, value):
    m = f.metadata
    want = f.type if isinstance(f.type, type) else {"float": float, "int": int, "str": str, "bool": bool}[f.type]
    accepted = describe_range(f)
    if want is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"{path}: expected true or false, got {value!r}")
        return
    if want is str:
        if not isinstance(value, str) or value not in m["choices"]:
            raise ParameterError(f"{path}: got {value!r}; accepted: {accepted}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{path}: expected a number ({accepted}), got {type(value).__name__} {value!r}")
    if want is int and not isinstance(value, int):
        raise ParameterError(f"{path}: expected an integer ({accepted}), got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{path}: got {value!r}; accepted: a finite number in {accepted}")
    lo, hi = m["lo"], m["hi"]
    if lo is not None and (value < lo or (m["lo_open"] and value == lo)):
        raise ParameterError(f"{path}: {value!r} is out of range; accepted: {accepted}")
    if hi is not None and (value > hi or (m["hi_open"] and value == hi)):
        raise ParameterError(f"{path}: {value!r} is out of range; accepted: {accepted}")


def _check_cross(p: TwinParams):
    r = p.rotor
    if r.stiffness_asymmetry_n_per_m >= r.stiffness_n_per_m:
        raise ParameterError(
            "rotor.stiffness_asymmetry_n_per_m: must be below rotor.stiffness_n_per_m "
            f"({r.stiffness_asymmetry_n_per_m:g} >= {r.stiffness_n_per_m:g}), else k - dk <= 0")
    if r.cubic_stiffness_asymmetry_n_per_m3 > r.cubic_stiffness_n_per_m3:
        raise ParameterError(
            "rotor.cubic_stiffness_asymmetry_n_per_m3: must not exceed rotor.cubic_stiffness_n_per_m3 "
            f"({r.cubic_stiffness_asymmetry_n_per_m3:g} > {r.cubic_stiffness_n_per_m3:g})")
    xi = math.hypot(p.stator.offset_x_m, p.stator.offset_y_m)
    if xi >= p.amb.air_gap_m:
        raise ParameterError(
            f"stator.offset_x_m, stator.offset_y_m: the offset |xi| = {xi:g} m must be below the clearance "
            f"amb.air_gap_m = {p.amb.air_gap_m:g} m (else the rotor at rest is in the stator)")
    if p.motor.field_current_a > 0 and p.motor.air_gap_m <= p.amb.air_gap_m + xi:
        raise ParameterError(
            f"motor.air_gap_m: {p.motor.air_gap_m:g} m must exceed the rub clearance amb.air_gap_m + |xi| = "
            f"{p.amb.air_gap_m + xi:g} m while motor.field_current_a > 0 (the touchdown protects the motor's gap)")
    _check_absorber(p.absorber)
    ratio = (1.0 / p.controller.rate_hz) / p.numerics.step_s
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ParameterError(
            f"numerics.step_s: {p.numerics.step_s!r} s does not divide the control period "
            f"1/controller.rate_hz = {1.0 / p.controller.rate_hz!r} s; accepted: period/n for a whole n >= 1")



def _check_absorber(a):
    """MODEL.md §5.3: a tmd has a linear spring only, a nes a cubic one only; both need a mass."""
    if a.kind == "none":
        return
    if a.mass_kg <= 0:
        raise ParameterError(f"absorber.mass_kg: must be > 0 for absorber.kind {a.kind!r} (got {a.mass_kg:g})")
    lin, cub = a.stiffness_n_per_m, a.cubic_stiffness_n_per_m3
    if a.kind == "tmd" and lin <= 0:
        raise ParameterError(f"absorber.stiffness_n_per_m: must be > 0 for absorber.kind 'tmd' (got {lin:g})")
    if a.kind == "tmd" and cub != 0:
        raise ParameterError(
            f"absorber.cubic_stiffness_n_per_m3: must be 0 for absorber.kind 'tmd' (linear spring; got {cub:g})")
    if a.kind == "nes" and cub <= 0:
        raise ParameterError(f"absorber.cubic_stiffness_n_per_m3: must be > 0 for absorber.kind 'nes' (got {cub:g})")
    if a.kind == "nes" and lin != 0:
        raise ParameterError(
            f"absorber.stiffness_n_per_m: must be 0 for absorber.kind 'nes' (purely cubic spring; got {lin:g})")

# ---------------------------------------------------------------------------------------
def _coerce(path: str, f, value):
    """YAML gives ints for ``3``: accept them for float fields; nothing else is converted."""
    want = f.type if isinstance(f.type, type) else {"float": float, "int": int, "str": str, "bool": bool}[f.type]
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def from_dict(data: Mapping[str, Any], base: TwinParams | None = None) -> TwinParams:
    """Build a validated set from ``{section: {field: value}}``, missing fields from ``base``."""
    base = base or TwinParams()
    if not isinstance(data, Mapping):
        raise ParameterError(f"parameters: expected a mapping of sections, got {type(data).__name__}")
    sections = {}
    for name, cls in SECTIONS.items():
        given = data.get(name, {})
        if given is None:
            given = {}
        if not isinstance(given, Mapping):
            raise ParameterError(f"{name}: expected a mapping of fields, got {type(given).__name__}")
        known = {f.name: f for f in fields(cls)}
        for key in given:
            if key not in known:
                raise ParameterError(
                    f"{name}.{key}: unknown parameter; accepted in '{name}': {', '.join(known)}")
        values = {k: _coerce(f"{name}.{k}", known[k], v) for k, v in given.items()}
        sec = getattr(base, name)
        for key, value in values.items():
            _check_field(f"{name}.{key}", known[key], value)
        sections[name] = dataclasses.replace(sec, **values)
    for name in data:
        if name not in SECTIONS:
            raise ParameterError(f"{name}: unknown section; accepted: {', '.join(SECTIONS)}")
    return TwinParams(**sections)


def from_flat(flat: Mapping[str, Any], base: TwinParams | None = None) -> TwinParams:
    """Build from ``{"section.field": value}`` (the ROS 2 parameter names)."""
    nested: dict[str, dict[str, Any]] = {}
    for key, value in flat.items():
        sec, _, name = key.partition(".")
        if not name:
            raise ParameterError(f"{key}: expected 'section.field'; sections: {', '.join(SECTIONS)}")
        nested.setdefault(sec, {})[name] = value
    return from_dict(nested, base)


ROS_WILDCARD = "/**"


def params_from_ros_yaml(doc: Any, base: TwinParams | None = None) -> TwinParams:
    """Read the twin's parameters from a parsed ROS 2 parameters document.

    The twin's set sits in the ``/**`` (all nodes) block; blocks for single nodes may hold
    node options and are left to the nodes.
    """
    if not isinstance(doc, Mapping) or ROS_WILDCARD not in doc:
        raise ParameterError(
            "parameter file: expected a ROS 2 parameters file with a '/**:' block holding "
            "'ros__parameters:' (see ros_ws/config/default.yaml)")
    block = doc[ROS_WILDCARD]
    if not isinstance(block, Mapping) or "ros__parameters" not in block:
        raise ParameterError("parameter file: '/**' must hold a 'ros__parameters:' mapping")
    return from_dict(block["ros__parameters"] or {}, base)


def load_params(path: str | Path, base: TwinParams | None = None) -> TwinParams:
    """Load a ROS 2 parameters YAML file (safe loader) into a validated :class:`TwinParams`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError(f"parameter file {path}: cannot be read ({exc.strerror})") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path}: not valid YAML ({exc})") from exc
    try:
        return params_from_ros_yaml(doc, base)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def to_ros_yaml(p: TwinParams, header: str = "") -> str:
    """The set as a ROS 2 parameters file (floats always written with a decimal point)."""

    class _Dumper(yaml.SafeDumper):
        pass

    def _float(dumper, value):
        text = repr(float(value))
        if "e" in text and "." not in text.split("e")[0]:
            mant, exp = text.split("e")
            text = f"{mant}.0e{exp}"
        return dumper.represent_scalar("tag:yaml.org,2002:float", text)

    _Dumper.add_representer(float, _float)
    doc = {ROS_WILDCARD: {"ros__parameters": p.to_dict()}}
    body = yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False)
    return (header + body) if header else body
