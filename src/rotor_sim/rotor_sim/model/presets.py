"""Named parameter presets.

``default`` is a plausible laboratory rig (docs/MODEL_CHOICES.md and docs/PHENOMENA.md give the reasoning): a 3 kg disk
on a 350 kN/m shaft (ω_s = 342 rad/s, 54 Hz), a 0.5 mm air gap, a four-pole AMB of 200 turns
and 3 cm² poles at 1.25 A bias, a PD law sampled at 1 kHz with one period of delay, spinning
at 410 rad/s (3,900 rpm, Ω̄ = 1.2, just above the first critical).  Its groups are close to
MODEL.md's defaults (μ = 0.05, α = 0.05, δ = −0.168, λ1 = 0.05, λ3 = 0.01, f = 0.25,
Γ = 0.50, β = 25, μ_r = 0.1).

The other presets are changes to it, stated either in SI (``si``) or in dimensionless groups
(``groups``, realised on the default rig by :func:`rotor_sim.model.groups.params_from_groups`).
"""

from __future__ import annotations

from typing import Any

from rotor_sim.model.groups import params_from_groups
from rotor_sim.model.params import ParameterError, TwinParams

#: the rub rig of the regime presets, in dimensionless groups (realised on the default rig)
RUB_RIG: dict[str, float] = {"delta": -0.1, "mu": 0.1, "lambda1": 0.15, "f": 0.16, "mu_r": 0.1}
#: a weakly tuned PD on the rub rig: p = 1 cancels the bearing's negative stiffness, d is small
WEAK_PD: dict[str, float] = {"p": 1.0, "d": 0.08}

#: a TMD of mass ratio m_a/m = 0.05 on the rub rig with Den Hartog's tuning to the rotor's mode (coils off, the
#: shaft at the sag of m + m_a: k = 588.6 kN/m, omega_p = 443.0 rad/s; physics.absorber_force.den_hartog, to 3 digits)
TMD_ON_RUB_RIG: dict[str, Any] = {"kind": "tmd", "mass_kg": 0.15, "stiffness_n_per_m": 2.67e4, "damping_ns_per_m": 16.1}
#: an NES of the same mass and damper whose cubic spring resonates with the rotor's mode, (3/4) k_a3 a^2 = m_a wp^2,
#: at a relative amplitude a = c0/2 = 0.25 mm
NES_ON_RUB_RIG: dict[str, Any] = {"kind": "nes", "mass_kg": 0.15, "stiffness_n_per_m": 0.0, "damping_ns_per_m": 16.1,
                                  "cubic_stiffness_n_per_m3": 6.3e11}

#: name -> (description, SI changes, group changes)
PRESETS: dict[str, tuple[str, dict[str, Any], dict[str, float]]] = {
    "default": ("the laboratory rig, PD control, 3,900 rpm", {}, {}),
    "pd": ("tuned for the 1 kHz twin (p = 0, d = 0.68): the shaft carries the negative bearing stiffness, the "
           "derivative damps; stable up to 4 periods of delay, steady r/c0 <= 0.51 at every speed", {}, {}),
    "bias_only": ("coils at bias current, no feedback (negative stiffness k_s), 1,430 rpm: below "
                  "the bias-only critical of 242 rad/s",
                  {"controller": {"mode": "bias_only"}, "rotor": {"spin_speed_rad_s": 150.0}}, {}),
    "off": ("coils de-energised (the paper's 'without control'), inside the rub range",
            {"controller": {"mode": "off"}}, {}),
    # -- regimes of MODEL.md §3 claim 4 (docs/PHENOMENA.md): one rub rig, stated in groups on the
    # default rig (δ = −0.1, μ = 0.1, λ1 = 0.15, f = 0.16, μ_r = 0.1; the rest as default), its
    # spin speed Ω̄ chosen inside each regime's window; labels from rest at the bearing centre.
    "off_period3": ("rub rig, coils off, Ω̄ = 0.9375 (σ = −0.063): period-3 rub orbit "
                    "(window Ω̄ ≈ 0.937–0.938 of a period-adding cascade)",
                    {"controller": {"mode": "off"}}, {**RUB_RIG, "Omega": 0.9375}),
    "off_quasi": ("rub rig, coils off, Ω̄ = 1.0 (σ = −0.0003): quasi-periodic rub (torus, λ ≈ 0; "
                  "band Ω̄ ≈ 0.97–1.19)", {"controller": {"mode": "off"}}, {**RUB_RIG, "Omega": 1.0}),
    "off_chaos": ("rub rig, coils off, Ω̄ = 0.949 (σ = −0.051): chaotic rub (λ ≈ 0.08/τ; window "
                  "Ω̄ ≈ 0.9465–0.952)", {"controller": {"mode": "off"}}, {**RUB_RIG, "Omega": 0.949}),
    "pd_weak_period3": ("rub rig, weakly tuned PD (p = 1: no net bearing stiffness, d = 0.08), Ω̄ = 0.99: "
                        "period-3 rub orbit (window Ω̄ ≈ 0.9875–0.9925)", {}, {**RUB_RIG, **WEAK_PD, "Omega": 0.99}),
    "pd_weak_quasi": ("rub rig, weakly tuned PD (p = 1, d = 0.08), Ω̄ = 1.1: quasi-periodic rub "
                      "(band Ω̄ ≈ 1.05–1.2)", {}, {**RUB_RIG, **WEAK_PD, "Omega": 1.1}),
    "pd_weak_chaos": ("rub rig, weakly tuned PD (p = 1, d = 0.08), Ω̄ = 0.97: chaotic rub (λ ≈ 0.06/τ; "
                      "window Ω̄ ≈ 0.9625–0.975)", {}, {**RUB_RIG, **WEAK_PD, "Omega": 0.97}),
    "pd_tuned": ("rub rig, well tuned PD (p = 0.5, d = 1.0): r/c0 <= 0.29 from Ω̄ = 0.6 to 2.2 (σ = −0.4 … 1.2), "
                 "which holds the uncontrolled rub range Ω̄ ≈ 0.94–2.15, and back off the stator after a knock; "
                 "stable as sampled by the twin up to 2 periods of delay (spectral radius 0.90 at 1)",
                 {}, {**RUB_RIG, "p": 0.5, "d": 1.0, "Omega": 1.0}),
    # -- the related studies' machines (MODEL.md §5, docs/PHENOMENA.md): a motor's magnetic pull
    "off_chaos_ump": ("off_chaos with a motor on the shaft at field current I_j = 2 A (negative stiffness "
                      "alpha_u k_u = 31.6 kN/m, 5 % of the shaft's): the pull turns the chaotic rub into a torus",
                      {"controller": {"mode": "off"}, "motor": {"field_current_a": 2.0}}, {**RUB_RIG, "Omega": 0.949}),
    "pd_tuned_ump": ("pd_tuned with a motor at I_j = 7.5 A (alpha_u k_u = 444 kN/m): the pull, which lowers the "
                     "response up to 7 A, overcomes the bearing (the sampled loop is unstable, spectral radius "
                     "1.003) and the rotor rubs the stator",
                     {"motor": {"field_current_a": 7.5}}, {**RUB_RIG, "p": 0.5, "d": 1.0, "Omega": 1.0}),
    # -- passive absorbers on the disk (MODEL.md §5.3): off_chaos with a TMD or an NES of mass ratio 0.05
    "off_chaos_tmd": ("off_chaos with a tuned mass damper on the disk (m_a = 0.15 kg, Den Hartog's tuning to the "
                      "rotor's mode, omega_a = 421.9 rad/s: k_a = 26.7 kN/m, c_a = 16.1 N s/m): the chaotic rub "
                      "becomes a periodic-1 orbit off the stator (r/c0 0.75)",
                      {"controller": {"mode": "off"}, "absorber": TMD_ON_RUB_RIG}, {**RUB_RIG, "Omega": 0.949}),
    "off_chaos_nes": ("off_chaos with a nonlinear energy sink on the disk (m_a = 0.15 kg, c_a = 16.1 N s/m, cubic "
                      "k_a3 = 6.3e11 N/m^3: resonant with the rotor's mode at a relative amplitude of c0/2): "
                      "the chaotic rub becomes a torus (quasi-periodic, lambda ~ 0) that still rubs, 51 % of the "
                      "time in contact (peak r/c0 1.014)",
                      {"controller": {"mode": "off"}, "absorber": NES_ON_RUB_RIG}, {**RUB_RIG, "Omega": 0.949}),
}


def preset_names() -> list[str]:
    return list(PRESETS)


def preset(name: str) -> TwinParams:
    """The parameter set of a named preset."""
    try:
        _, si, grp = PRESETS[name]
    except KeyError:
        raise ParameterError(f"preset: unknown {name!r}; accepted: {', '.join(PRESETS)}") from None
    p = TwinParams().replace(**si)
    if grp:
        p = params_from_groups(grp, p)
    return p
