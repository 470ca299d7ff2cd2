"""Named parameter presets.

``default`` is a plausible laboratory rig (docs/PRESETS.md gives the reasoning): a 3 kg disk
on a 350 kN/m shaft (ω_s = 342 rad/s, 54 Hz), a 0.5 mm air gap, a four-pole AMB of 200 turns
and 3 cm² poles at 1.25 A bias, a PD law sampled at 1 kHz with one period of delay, spinning
at 410 rad/s (3,900 rpm, Ω̄ = 1.2, just above the first critical).  Its groups are close to
MODEL.md's defaults (μ = 0.05, α = 0.05, δ = −0.168, λ1 = 0.05, λ3 = 0.01, f = 0.25,
Γ = 0.50, β = 25, μ_r = 0.1).

The other presets are changes to it, stated either in SI (``si``) or in dimensionless groups
(``groups``, realised on the default rig by :func:`rotor_sim.groups.params_from_groups`).
"""

from __future__ import annotations

from typing import Any

from .groups import params_from_groups
from .params import ParameterError, TwinParams

#: name -> (description, SI changes, group changes)
PRESETS: dict[str, tuple[str, dict[str, Any], dict[str, float]]] = {
    "default": ("the laboratory rig, PD control, 3,900 rpm", {}, {}),
    "pd": ("tuned for the 1 kHz twin (p = 0, d = 0.68): the shaft carries the negative bearing stiffness, the "
           "derivative damps; stable up to 4 periods of delay, r/c0 <= 0.51 at every speed", {}, {}),
    "bias_only": ("coils at bias current, no feedback (negative stiffness k_s), 1,430 rpm: below "
                  "the bias-only critical of 242 rad/s",
                  {"controller": {"mode": "bias_only"}, "rotor": {"spin_speed_rad_s": 150.0}}, {}),
    "off": ("coils de-energised (the paper's 'without control'), inside the rub range",
            {"controller": {"mode": "off"}}, {}),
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
