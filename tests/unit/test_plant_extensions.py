"""The optional plant terms of MODEL.md §5 against closed forms: a motor's unbalanced magnetic
pull (§5.1) and a stator offset (§5.2); with both off the plant is bit for bit today's."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from rotor_controller.offline.closed_loop import simulate_continuous, simulate_sampled
from rotor_monitor.sweeps.bifurcation import group_name, point_at
from rotor_sim.analysis.linear import frequencies, stability
from rotor_sim.analysis.sensitivity import standstill_equilibrium
from rotor_sim.engine.sim_engine import SimEngine
from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.model.presets import preset
from rotor_sim.physics.plant import contact_force, pack_plant
from rotor_sim.physics.rub_force import rub_force
from rotor_sim.physics.ump_force import MU0, ump_force, ump_stiffness

#: sha256 (first 16 hex) of the whole state history and the final state, computed with the code
#: before the extensions existed (1,500 control periods from rest; off_chaos rubs)
GOLDEN = {
    ("pd", "sampled"): ("3406ccad670763b2", [-0.00020871518383607356, 6.420147980227848e-05,
                                            -0.023220798953974178, -0.08505747382334686]),
    ("off_chaos", "sampled"): ("07b95f3957e12771", [0.00040985619599860607, 0.00028879329002784703,
                                                   -0.12219249700564522, 0.1707748552187141]),
    ("pd", "continuous"): ("f6fc8ea3ab61aa45", None),
    ("pd_weak_chaos", "continuous"): ("74d8efe860db2d03", None),
}


def with_motor(p: TwinParams, current_a: float = 3.0) -> TwinParams:
    return p.replace(motor={"field_current_a": current_a})


@pytest.mark.parametrize("name, law", list(GOLDEN))
def test_with_every_extension_off_the_trajectories_are_bit_identical_to_before(name, law):
    tr = (simulate_sampled if law == "sampled" else simulate_continuous)(preset(name), n_periods=1500)
    digest, final = GOLDEN[(name, law)]
    assert hashlib.sha256(np.ascontiguousarray(tr.state).tobytes()).hexdigest()[:16] == digest
    if final is not None:
        assert tr.state[-1].tolist() == final


def test_the_pull_s_stiffness_is_the_closed_form_and_its_small_eps_slope():
    p = with_motor(TwinParams().replace(motor={"variation_coefficient": 0.8}))
    m = p.motor
    k_u = math.pi * MU0 * m.radius_m * m.length_m * (m.mmf_coefficient * m.field_current_a) ** 2 / (2 * m.air_gap_m**3)
    assert ump_stiffness(p) == pytest.approx(0.8 * k_u, rel=1e-12)
    assert MU0 == pytest.approx(1.25663706e-6, rel=1e-8)
    k, d = ump_stiffness(p), m.air_gap_m
    x = 1e-7 * d  # ε = 1e-7: the cubic part is 1.25e-14 of the linear one
    fx, fy = ump_force(x, 0.0, k, d)
    assert fx / x == pytest.approx(k, rel=1e-12) and fy == 0.0
    for eps in (0.1, 0.5):  # the cubic part: F = α k δ (ε + 5ε³/4), radial
        r = eps * d
        fx, fy = ump_force(r * 0.6, r * 0.8, k, d)
        assert math.hypot(fx, fy) == pytest.approx(k * d * (eps + 1.25 * eps**3), rel=1e-12)
        assert fx / fy == pytest.approx(0.75, rel=1e-12)  # along (x, y): outwards
    assert ump_stiffness(TwinParams()) == 0.0  # no field current: no pull


def test_the_integrated_free_vibration_rings_at_the_softened_frequency():
    """Coils off, no gravity, no unbalance, symmetric linear shaft: a 1 µm release rings at
    √((k − α_u k_u)/m), the pull's small-ε stiffness taken off the shaft's (FFT peak, 0.5 %), also when the
    field current is changed live on a simulator built without it."""
    base = TwinParams().replace(controller={"mode": "off"}, rotor={
        "gravity_m_s2": 0.0, "eccentricity_m": 0.0, "cubic_stiffness_n_per_m3": 0.0,
        "stiffness_asymmetry_n_per_m": 0.0, "cubic_stiffness_asymmetry_n_per_m3": 0.0, "damping_ns_per_m": 0.0})
    for current, live in ((0.0, False), (4.0, False), (4.0, True)):
        p = with_motor(base, current)
        eng = SimEngine(with_motor(base, 0.0) if live else p, state0=[1e-6, 0.0, 0.0, 0.0])
        if live:  # the simulator's live change of motor.field_current_a (sim_node.apply_changes)
            eng.set_pull(p)
            assert np.array_equal(eng.P, pack_plant(p))  # the engine built with that current, bit for bit
        n = 8192
        x = np.empty(n)
        for k in range(n):
            eng.tick(np.zeros(4))
            x[k] = eng.state[0]
        spec = np.abs(np.fft.rfft(x * np.hanning(n)))
        f = np.fft.rfftfreq(n, p.control_period_s)
        j = int(np.argmax(spec[1:])) + 1
        a, b, c = np.log(spec[j - 1: j + 2])
        f_peak = f[j] + 0.5 * (a - c) / (a - 2 * b + c) * (f[1] - f[0])
        expected = math.sqrt((p.rotor.stiffness_n_per_m - ump_stiffness(p)) / p.rotor.mass_kg) / (2 * math.pi)
        assert f_peak == pytest.approx(expected, rel=5e-3)
        assert frequencies(p)["open_loop_x_rad_s"] == pytest.approx(2 * math.pi * expected, rel=1e-12)


def test_the_linear_analysis_and_the_commissioning_model_carry_the_negative_stiffness():
    p = preset("pd_tuned")
    ku = ump_stiffness(with_motor(p, 5.0))
    eq0, eq1 = standstill_equilibrium(p), standstill_equilibrium(with_motor(p, 5.0))
    # the pull is zero at the centre: its Jacobian at the (near-centre) equilibrium is α_u k_u (1 + O(ε²))
    assert np.diag(eq0.shaft_stiffness_n_per_m - eq1.shaft_stiffness_n_per_m) == pytest.approx([ku, ku], rel=1e-3)
    s0, s1 = stability(p), stability(with_motor(p, 5.0))
    assert s1.kp_margin_a_per_m < s0.kp_margin_a_per_m  # the critical k_p rises by α_u k_u / k_i
    soft = with_motor(preset("off_quasi"), 8.7)  # coils off: α_u k_u = 598 kN/m > k = 588 kN/m
    assert not stability(soft).stable


def test_a_pure_stator_offset_shifts_the_contact_circle():
    p = preset("off_chaos")
    c0 = p.amb.air_gap_m
    q = p.replace(stator={"offset_x_m": 0.2 * c0, "offset_y_m": -0.1 * c0})
    P, Q = pack_plant(p), pack_plant(q)
    for x, y in ((1.1 * c0, 0.0), (0.0, -1.05 * c0), (0.9 * c0, 0.5 * c0)):
        assert contact_force(np.array([x, y, 0, 0]), Q) == contact_force(
            np.array([x - 0.2 * c0, y + 0.1 * c0, 0, 0]), P)
    tr = simulate_sampled(q, n_periods=3000)
    xi = np.array([0.2 * c0, -0.1 * c0])
    r_s = np.hypot(tr.state[:, 0] - xi[0], tr.state[:, 1] - xi[1]) / c0
    forces = np.array([contact_force(s, Q) for s in tr.state])
    touching = np.hypot(forces[:, 0], forces[:, 1]) > 0
    assert touching.any() and np.array_equal(touching, r_s > 1.0)  # contact exactly outside the shifted circle
    # the contact points lie on the shifted circle (penetration < 5 %), at bearing-centre radii
    # c0 |u + ξ/c0| that a centred circle would never touch (measured 0.78 … 0.96 c0)
    r_b = np.hypot(tr.state[:, 0], tr.state[:, 1])[touching] / c0
    assert r_s[touching].max() < 1.05 and r_b.max() < 1.0 and r_b.max() - r_b.min() > 0.1
    eng = SimEngine(q, state0=[xi[0] + 1.01 * c0, xi[1], 0.0, 0.0])
    assert eng.in_contact and rub_force(1.01 * c0, 0.0, 1.0, 0.0, c0)[0] < 0


@pytest.mark.parametrize("changes, field", [
    ({"stator": {"offset_x_m": 5e-4}}, "stator.offset_x_m, stator.offset_y_m: the offset"),
    ({"motor": {"field_current_a": 1.0, "air_gap_m": 4e-4}}, "motor.air_gap_m:"),
    ({"motor": {"field_current_a": -1.0}}, "motor.field_current_a:"),
])
def test_bad_extension_parameters_are_refused_in_one_line(changes, field):
    with pytest.raises(ParameterError) as exc:
        TwinParams().replace(**changes)
    assert str(exc.value).startswith(field) and "\n" not in str(exc.value)


def test_a_sweep_steps_an_si_parameter_on_the_preset_s_rig():
    base = preset("off_quasi")
    assert group_name("motor.field_current_a") == "motor.field_current_a"
    q = point_at(base, "motor.field_current_a", 2.5)
    assert q.motor.field_current_a == 2.5 and q.rotor == base.rotor and q.controller == base.controller
    with pytest.raises(ParameterError, match="motor.nope"):
        group_name("motor.nope")
