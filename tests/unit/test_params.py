"""The SI parameter set: every invalid kind is refused with the field and its accepted range;
YAML round trips; the shipped config files are the presets; groups round trip."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose
from rotor_sim.model.groups import GROUP_NAMES, groups, params_from_groups
from rotor_sim.model.params import ParameterError, TwinParams, from_dict, load_params, to_ros_yaml
from rotor_sim.model.presets import preset, preset_names

CONFIG = Path(__file__).resolve().parents[2] / "ros_ws" / "config"

# (changes, field named in the message, text of the accepted range in the message)
INVALID = {
    "zero mass": ({"rotor": {"mass_kg": 0.0}}, "rotor.mass_kg", "(0, 100000] kg"),
    "negative mass": ({"rotor": {"mass_kg": -3.0}}, "rotor.mass_kg", "(0, 100000] kg"),
    "zero gap": ({"amb": {"air_gap_m": 0.0}}, "amb.air_gap_m", "(0, 0.1] m"),
    "negative gap": ({"amb": {"air_gap_m": -5e-4}}, "amb.air_gap_m", "(0, 0.1] m"),
    "zero stiffness": ({"rotor": {"stiffness_n_per_m": 0.0}}, "rotor.stiffness_n_per_m", "(0, 1e+10] N/m"),
    "NaN": ({"rotor": {"damping_ns_per_m": math.nan}}, "rotor.damping_ns_per_m", "[0, 1e+07] N s/m"),
    "inf": ({"contact": {"stiffness_n_per_m": math.inf}}, "contact.stiffness_n_per_m", "[0, 1e+12] N/m"),
    "-inf": ({"controller": {"kp_a_per_m": -math.inf}}, "controller.kp_a_per_m", "[-1e+09, 1e+09] A/m"),
    "above range": ({"contact": {"friction": 2.5}}, "contact.friction", "[0, 2] 1"),
    "open upper bound": ({"amb": {"pole_angle_rad": math.pi / 2}}, "amb.pole_angle_rad", "[0, 1.5708) rad"),
    "unknown key": ({"rotor": {"mass": 3.0}}, "rotor.mass", "mass_kg, damping_ns_per_m"),
    "unknown section": ({"bearing": {"turns": 3}}, "bearing", "rotor, amb, contact, controller, numerics"),
    "string for float": ({"rotor": {"mass_kg": "3.0"}}, "rotor.mass_kg", "(0, 100000] kg"),
    "float for int": ({"amb": {"turns": 200.0}}, "amb.turns", "[1, 100000] 1"),
    "bool for float": ({"rotor": {"mass_kg": True}}, "rotor.mass_kg", "(0, 100000] kg"),
    "int for bool": ({"amb": {"saturate": 1}}, "amb.saturate", "true or false"),
    "unknown choice": ({"amb": {"force_model": "taylor"}}, "amb.force_model", "'maclaurin3', 'exact'"),
    "section not a mapping": ({"rotor": 3.0}, "rotor", "mapping"),
    "step not dividing period": ({"numerics": {"step_s": 3e-5}}, "numerics.step_s", "period/n"),
    "step longer than period": ({"numerics": {"step_s": 2e-3}}, "numerics.step_s", "period/n"),
    "absurd spin speed": ({"rotor": {"spin_speed_rad_s": 1e5}}, "rotor.spin_speed_rad_s", "[0, 10000] rad/s"),
    "absurd eccentricity": ({"rotor": {"eccentricity_m": 1.0}}, "rotor.eccentricity_m", "[0, 0.01] m"),
    "asymmetry above k": ({"rotor": {"stiffness_asymmetry_n_per_m": 3.5e5}}, "rotor.stiffness_asymmetry_n_per_m",
                          "below rotor.stiffness_n_per_m"),
}


@pytest.mark.parametrize("case", INVALID)
def test_invalid_parameter_is_refused_with_field_and_range(case):
    changes, field, accepted = INVALID[case]
    with pytest.raises(ParameterError) as exc:
        from_dict(changes)
    msg = str(exc.value)
    assert msg.startswith(field + ":") or f" {field}:" in msg, msg
    assert accepted in msg, msg


def test_invalid_parameter_in_a_file_names_file_and_field(tmp_path):
    text = to_ros_yaml(TwinParams()).replace("air_gap_m: 0.0005", "air_gap_m: -0.0005")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=r"bad\.yaml: amb\.air_gap_m: .*accepted: \(0, 0\.1\] m"):
        load_params(path)


def test_constructing_sections_directly_is_validated_too():
    from rotor_sim.model.params import RotorParams
    with pytest.raises(ParameterError, match=r"rotor\.mass_kg"):
        TwinParams(rotor=RotorParams(mass_kg=math.nan))


def test_step_dividing_period_is_accepted():
    p = from_dict({"numerics": {"step_s": 1e-3 / 7}})
    assert p.substeps == 7
    assert from_dict({"rotor": {"mass_kg": 3}}).rotor.mass_kg == 3.0  # YAML int for a float field


@pytest.mark.parametrize("name", preset_names())
def test_yaml_round_trip(tmp_path, name):
    p = preset(name)
    path = tmp_path / f"{name}.yaml"
    path.write_text(to_ros_yaml(p, header="# test\n"))
    assert load_params(path) == p


def test_yaml_round_trip_of_awkward_values(tmp_path):
    p = TwinParams().replace(rotor={"mass_kg": 1 / 3, "eccentricity_m": 1.2345678901234567e-7,
                                    "cubic_stiffness_n_per_m3": 1e17},
                             amb={"pole_angle_rad": math.pi / 7, "saturate": True, "force_model": "exact"},
                             controller={"kp_a_per_m": -12.5, "delay_periods": 3, "mode": "bias_only"})
    path = tmp_path / "p.yaml"
    path.write_text(to_ros_yaml(p))
    assert load_params(path) == p


def test_config_files_are_the_presets():
    files = {f.stem: f for f in CONFIG.glob("*.yaml")}
    assert set(files) == set(preset_names()), "every preset has a config file and vice versa"
    for name, path in files.items():
        assert yaml.safe_load(path.read_text()) == yaml.safe_load(to_ros_yaml(preset(name))), name
        assert load_params(path) == preset(name), name


def random_params(rng) -> TwinParams:
    k = rng.uniform(1e5, 1e6)
    kn = rng.uniform(0.0, 2e11)
    return TwinParams().replace(
        rotor=dict(mass_kg=rng.uniform(1.0, 10.0), damping_ns_per_m=rng.uniform(0.0, 200.0), stiffness_n_per_m=k,
                   cubic_stiffness_n_per_m3=kn, stiffness_asymmetry_n_per_m=rng.uniform(0.0, 0.2) * k,
                   cubic_stiffness_asymmetry_n_per_m3=rng.uniform(0.0, 1.0) * kn,
                   eccentricity_m=rng.uniform(0.0, 2e-4), spin_speed_rad_s=rng.uniform(0.0, 1500.0),
                   gravity_m_s2=float(rng.choice([0.0, 9.81, 3.7]))),
        amb=dict(bias_current_a=rng.uniform(0.3, 3.0), air_gap_m=rng.uniform(2e-4, 1e-3)),
        contact=dict(stiffness_n_per_m=rng.uniform(0.0, 40.0) * k, friction=rng.uniform(0.0, 0.3)),
        controller=dict(mode=str(rng.choice(["off", "bias_only", "pd"])), kp_a_per_m=rng.uniform(-1e3, 8e3),
                        kd_as_per_m=rng.uniform(-2.0, 30.0)))


@pytest.mark.parametrize("seed", range(12))
def test_groups_round_trip(seed):
    """params_from_groups(groups(p)) realised on the default rig has the groups of p.
    rtol 1e-12: δ is recovered through a Newton solve (converged to 1e-15) and a square root,
    everything else through a handful of products (≈ 10 ε)."""
    p = random_params(np.random.default_rng(seed))
    g = groups(p)
    q = params_from_groups(dataclasses.asdict(g), TwinParams(), mode=p.controller.mode)
    gq = groups(q)
    for name in GROUP_NAMES:
        assert_allclose(getattr(gq, name), getattr(g, name), rtol=1e-12, atol=1e-15, err_msg=name)


@pytest.mark.parametrize("name", preset_names())
def test_groups_round_trip_presets(name):
    p = preset(name)
    q = params_from_groups(dataclasses.asdict(groups(p)), p, mode=p.controller.mode)
    for field in GROUP_NAMES:
        assert_allclose(getattr(groups(q), field), getattr(groups(p), field), rtol=1e-12, atol=1e-15, err_msg=field)
