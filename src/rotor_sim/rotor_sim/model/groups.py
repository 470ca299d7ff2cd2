"""Dimensionless groups of MODEL.md §2, derived from the SI set, and the way back.

:func:`groups` derives every group from a :class:`~rotor_sim.model.params.TwinParams`;
:func:`params_from_groups` states a point in groups (for analysis presets) and realises it on
a physical rig.  The groups are never stored beside the SI values.

Choices MODEL.md leaves open (documented in docs/MODEL_CHOICES.md):

* The effective bias seen by the plant is 0 in controller mode ``off`` (coils de-energised),
  so Γ = p = d = 0 there; in ``bias_only`` p = d = 0.
* :func:`params_from_groups` keeps g (a horizontal rotor) and the air gap of the rig, and
  realises δ by choosing the shaft stiffness: ω_s² = g / (c0 |δ + α δ³|).  δ = 0 means a
  vertical rotor (g = 0) and then the rig's stiffness is kept.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from rotor_sim.model.params import ParameterError, TwinParams, from_dict

MU0 = 4e-7 * math.pi  # vacuum permeability, H/m (the pre-2019 exact value; 1e-10 relative)


def pole_constant(p: TwinParams) -> float:
    """η = μ0 N² A cos α / 4 in N m²/A²."""
    a = p.amb
    return MU0 * a.turns**2 * a.pole_area_m2 * math.cos(a.pole_angle_rad) / 4.0


def effective_bias(p: TwinParams) -> float:
    """Bias current the coils actually carry: 0 when the controller is ``off``."""
    return 0.0 if p.controller.mode == "off" else p.amb.bias_current_a


def effective_gains(p: TwinParams) -> tuple[float, float]:
    """(k_p, k_d) the law applies: zero unless the mode is ``pd``."""
    c = p.controller
    return (c.kp_a_per_m, c.kd_as_per_m) if c.mode == "pd" else (0.0, 0.0)


def static_sag(mass: float, k: float, kn: float, g: float) -> float:
    """Static sag y_s < 0 solving k y + k_n y³ = −m g (MODEL.md §1.3), in metres.

    k > 0 and k_n >= 0 make the cubic monotonic, so the real root is unique; it is found by
    Newton's method from the linear sag, which converges monotonically for a hardening spring.
    """
    w = mass * g
    if w == 0.0:
        return 0.0
    y = -w / k
    for _ in range(100):
        r = k * y + kn * y**3 + w
        y_new = y - r / (k + 3 * kn * y * y)
        if abs(y_new - y) <= 1e-15 * abs(y):
            return y_new
        y = y_new
    return y


def sag_of(p: TwinParams) -> float:
    r = p.rotor
    return static_sag(r.mass_kg, r.stiffness_n_per_m, r.cubic_stiffness_n_per_m3, r.gravity_m_s2)


@dataclass(frozen=True)
class Groups:
    """The dimensionless groups of MODEL.md §2 (derived; see :func:`groups`)."""

    mu: float
    alpha: float
    delta: float
    lambda1: float
    lambda3: float
    f: float
    Gamma: float
    p: float
    d: float
    beta: float
    mu_r: float
    Omega: float  # Ω̄ = Ω / ω_s

    @property
    def omega_x2(self) -> float:
        return 1.0 + self.alpha * self.delta**2

    @property
    def omega_y2(self) -> float:
        return 1.0 + 3.0 * self.alpha * self.delta**2

    @property
    def sigma(self) -> float:
        """Detuning σ = Ω̄ − ω_x (the bifurcation parameter)."""
        return self.Omega - math.sqrt(self.omega_x2)

    def to_dict(self) -> dict[str, float]:
        d = dataclasses.asdict(self)
        d.update(omega_x2=self.omega_x2, omega_y2=self.omega_y2, sigma=self.sigma)
        return d


def natural_frequency(p: TwinParams) -> float:
    """ω_s = √(k/m), the time scale of the dimensionless form, in rad/s."""
    return math.sqrt(p.rotor.stiffness_n_per_m / p.rotor.mass_kg)


def groups(p: TwinParams) -> Groups:
    """Derive every group of MODEL.md §2 from the SI parameter set."""
    r, a, c = p.rotor, p.amb, p.contact
    m, k, c0 = r.mass_kg, r.stiffness_n_per_m, a.air_gap_m
    ws = natural_frequency(p)
    i0 = effective_bias(p)
    kp, kd = effective_gains(p)
    return Groups(
        mu=r.damping_ns_per_m / (m * ws),
        alpha=r.cubic_stiffness_n_per_m3 * c0**2 / k,
        delta=sag_of(p) / c0,
        lambda1=r.stiffness_asymmetry_n_per_m / k,
        lambda3=r.cubic_stiffness_asymmetry_n_per_m3 * c0**2 / k,
        f=r.eccentricity_m / c0,
        Gamma=4.0 * pole_constant(p) * i0**2 / (m * c0**3 * ws**2),
        p=kp * c0 / i0 if i0 > 0 else 0.0,
        d=kd * c0 * ws / i0 if i0 > 0 else 0.0,
        beta=c.stiffness_n_per_m / k,
        mu_r=c.friction,
        Omega=r.spin_speed_rad_s / ws,
    )


GROUP_NAMES = tuple(f.name for f in dataclasses.fields(Groups))


def params_from_groups(values: dict[str, float], rig: TwinParams, mode: str | None = None) -> TwinParams:
    """Realise a point stated in dimensionless groups on a physical rig.

    Parameters
    ----------
    values : dict
        Groups by name (:data:`GROUP_NAMES`, or ``sigma`` instead of ``Omega``); a group not
        given keeps the rig's value.
    rig : TwinParams
        Supplies mass, air gap, g, the AMB geometry, control rate and numerics.
    mode : str, optional
        Controller mode; default the rig's.
    """
    unknown = set(values) - set(GROUP_NAMES) - {"sigma"}
    if unknown:
        raise ParameterError(f"groups: unknown {sorted(unknown)}; accepted: {', '.join(GROUP_NAMES)}, sigma")
    mode = mode or rig.controller.mode
    g = {**dataclasses.asdict(groups(rig.replace(controller={"mode": "pd"}))), **values}
    m, c0 = rig.rotor.mass_kg, rig.amb.air_gap_m
    delta, alpha = g["delta"], g["alpha"]
    if delta > 0:
        raise ParameterError("groups.delta: must be <= 0 (the rotor sags downwards)")
    if delta < 0:
        grav = rig.rotor.gravity_m_s2 or 9.81
        ws2 = grav / (c0 * abs(delta + alpha * delta**3))
    else:
        grav = 0.0
        ws2 = rig.rotor.stiffness_n_per_m / m
    ws = math.sqrt(ws2)
    k = m * ws2
    if "sigma" in values:
        g["Omega"] = values["sigma"] + math.sqrt(1.0 + alpha * delta**2)
    eta = pole_constant(rig)
    i0 = math.sqrt(g["Gamma"] * m * c0**3 * ws2 / (4.0 * eta))
    kp = g["p"] * i0 / c0
    kd = g["d"] * i0 / (c0 * ws)
    if g["Gamma"] == 0.0 and mode != "off":
        raise ParameterError("groups.Gamma: 0 means coils off; use mode 'off' or give Gamma > 0")
    out = from_dict(
        {
            "rotor": dict(
                stiffness_n_per_m=k,
                damping_ns_per_m=g["mu"] * m * ws,
                cubic_stiffness_n_per_m3=alpha * k / c0**2,
                stiffness_asymmetry_n_per_m=g["lambda1"] * k,
                cubic_stiffness_asymmetry_n_per_m3=g["lambda3"] * k / c0**2,
                eccentricity_m=g["f"] * c0,
                spin_speed_rad_s=g["Omega"] * ws,
                gravity_m_s2=grav,
            ),
            "amb": dict(bias_current_a=i0 if i0 > 0 else rig.amb.bias_current_a),
            "contact": dict(stiffness_n_per_m=g["beta"] * k, friction=g["mu_r"]),
            "controller": dict(mode=mode, kp_a_per_m=kp, kd_as_per_m=kd),
        },
        base=rig,
    )
    return out
