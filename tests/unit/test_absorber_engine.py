"""The 8-state held-current kernel (rotor_sim.physics.absorber_integrator) and the simulator's engine with a
passive absorber (MODEL.md §5.3).

(a) with every coupling constant zero the kernel's disk is the 4-state kernel's bit for bit, through rub
    crossings (the same step, hold and contact splitting: adding 0.0 changes no bit);
(b) (the continuous-law variant of the same factory runs rotor_controller.offline.absorber_loop: its checks
    through rub are in tests/unit/test_absorber_sweeps.py);
(c) through rub with a TMD it converges at 4th order against a fine reference (the same kernel at h/64,
    itself within 1e-13 c0 of h/128): ratios per halving in 12–20, the band of docs/NUMERICS.md §2 (2⁴
    with an O(ω h) correction); the plain kernel, not split at the crossing, is tens of times worse;
(d) the engine: kind none is the engine of before (absorber_state None, the 4-state kernel, bit for bit);
    with a TMD it is the offline sampled reference bit for bit (lockstep stays exact), the absorber
    starts at rest on the disk and the rest under gravity stays static.
"""

from __future__ import annotations

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector, pole_currents
from rotor_controller.offline.closed_loop import AbsorberTrajectory, simulate_sampled
from rotor_sim.engine.sim_engine import SimEngine
from rotor_sim.model.presets import preset
from rotor_sim.physics.absorber_force import absorber_vector
from rotor_sim.physics.absorber_integrator import loaded_plant, make_rk4_absorber, rk4_absorber_held
from rotor_sim.physics.integrators import held_currents, rk4_held
from rotor_sim.physics.plant import pack_plant, stator_rho

TMD = {"kind": "tmd"}  # the defaults: m_a = 0.15 kg, k_a = 8 kN/m, c_a = 8.8 N s/m
plain_held_8 = make_rk4_absorber(held_currents, contact_events=False)


def contact_switches(state, P) -> int:
    """Samples between which the disk touches or leaves the stator."""
    inside = stator_rho(state[:, 0], state[:, 1], P) > 1.0
    return int(np.count_nonzero(inside[1:] != inside[:-1]))


# -- (a) ---------------------------------------------------------------------------------------
def test_a_decoupled_absorber_leaves_the_4_state_kernel_bit_for_bit_through_rub():
    p = preset("off_chaos")
    tr = simulate_sampled(p, n_periods=300)
    P, h, n = pack_plant(p), p.numerics.step_s, p.substeps
    A = absorber_vector(p)  # kind none: every coupling constant 0
    assert not A[[0, 2, 3, 4]].any()
    s4, s8, sa = tr.state[0].copy(), tr.state[0].copy(), np.array([1e-4, -2e-4, 0.3, -0.1])
    for k in range(300):
        rk4_held(s4, tr.currents[k], tr.phase[k], tr.omega[k], 0.0, h, n, P)
        rk4_absorber_held(s8, sa, tr.currents[k], tr.phase[k], tr.omega[k], 0.0, h, n, P, A)
        assert np.array_equal(s8, s4), k
    assert contact_switches(tr.state, P) >= 40  # the steps split at the stator are in it (80 switches)


# -- (c) ---------------------------------------------------------------------------------------
def test_the_held_kernel_is_fourth_order_through_rub_with_a_tmd():
    p = preset("off_chaos").replace(absorber=TMD)
    tr = simulate_sampled(p, n_periods=120)
    P, A, T, h0, c0 = loaded_plant(p), absorber_vector(p), p.control_period_s, p.numerics.step_s, p.amb.air_gap_m
    k0 = int(np.argmax(stator_rho(tr.state[:, 0], tr.state[:, 1], P) > 1.0)) - 3  # 3 periods before the 1st contact
    n_per = 5
    assert k0 > 0 and contact_switches(tr.state[k0:k0 + n_per + 1], P) >= 2  # in and out of the stator

    def run(kernel, h):
        s, sa = tr.state[k0].copy(), tr.absorber[k0].copy()
        for k in range(k0, k0 + n_per):  # the loop's own held currents, replayed
            kernel(s, sa, tr.currents[k], tr.phase[k], tr.omega[k], 0.0, h, int(round(T / h)), P, A)
        return np.concatenate([s[:2], sa[:2]])

    ref = run(rk4_absorber_held, h0 / 64)
    assert np.abs(ref - run(rk4_absorber_held, h0 / 128)).max() < 1e-12 * c0
    steps = (2 * h0, h0, h0 / 2, h0 / 4)
    err = np.array([np.abs(run(rk4_absorber_held, h) - ref).max() / c0 for h in steps])
    ratios = err[:-1] / err[1:]
    assert np.all((ratios > 12) & (ratios < 20)), (err, ratios)  # measured 17.7, 16.4, 16.1
    assert err[1] < 1e-6  # 1.3e-7 c0 at the default step over 5 periods
    plain = np.array([np.abs(run(plain_held_8, h) - ref).max() / c0 for h in steps[2:]])
    assert np.all(plain > 10 * err[2:]), plain  # measured 86 and 66 times


# -- (d) ---------------------------------------------------------------------------------------
def test_without_an_absorber_the_engine_is_as_before():
    p = preset("off_chaos")
    other = p.replace(absorber={"mass_kg": 7.0, "damping_ns_per_m": 1.0, "cubic_stiffness_n_per_m3": 5.0})
    eng = SimEngine(other)
    assert eng.absorber_state is None and eng.absorber_displacement is None
    assert np.array_equal(eng.P, pack_plant(p))
    with pytest.raises(ValueError, match="^absorber_state0:"):
        SimEngine(p, absorber_state0=np.zeros(4))
    s, P = np.zeros(4), pack_plant(p)
    for k in range(200):
        c = eng.bias_currents * (1.0 + 0.01 * np.sin(0.3 * k))
        ph, om = eng.shaft.phase, eng.shaft.omega
        eng.tick(c)
        rk4_held(s, c, ph, om, 0.0, p.numerics.step_s, p.substeps, P)
        assert np.array_equal(eng.state, s)
    assert eng.rub_periods > 0


@pytest.mark.parametrize("delay, state0", [(1, None), (2, [2e-4, -1e-4, 0.05, 0.02])])
def test_with_a_tmd_the_engine_in_lockstep_is_the_offline_reference(delay, state0):
    p = preset("default").replace(absorber=TMD, controller={"delay_periods": delay})
    N = 1500
    ref = simulate_sampled(p, state0=state0, n_periods=N)
    assert isinstance(ref, AbsorberTrajectory) and ref.absorber.shape == (N + 1, 4)
    eng, G = SimEngine(p, state0=state0), law_vector(p)
    assert np.array_equal(eng.absorber_state, ref.absorber[0])
    assert np.array_equal(eng.absorber_state, eng.state)  # at rest on the disk: d = 0, no relative velocity
    for _ in range(N):
        assert eng.tick_lockstep(pole_currents(eng.state, G))
    assert np.array_equal(eng.state, ref.state[-1]) and np.array_equal(eng.absorber_state, ref.absorber[-1])
    assert np.array_equal(eng.absorber_displacement, ref.absorber[-1, :2] - ref.state[-1, :2])
    # the absorber is in the loop: at the 65 Hz unbalance, above its modes (34 and 42 Hz), it swings against
    # the disk (stroke on the disk 0.64 c0, the disk's orbit 0.45 c0) and shifts the disk's orbit by 2-3 % of c0
    stroke = np.hypot(*(ref.absorber[N // 2:, :2] - ref.state[N // 2:, :2]).T).max()
    assert stroke > 0.5 * p.amb.air_gap_m
    bare = simulate_sampled(p.replace(absorber={"kind": "none"}), state0=state0, n_periods=N)
    assert np.abs(bare.state[N // 2:, :2] - ref.state[N // 2:, :2]).max() > 0.01 * p.amb.air_gap_m


@pytest.mark.parametrize("absorber", [TMD, {"kind": "nes", "stiffness_n_per_m": 0.0, "cubic_stiffness_n_per_m3": 1e12}])
def test_the_absorber_s_weight_keeps_the_engine_s_rest_static(absorber):
    """No unbalance, no asymmetry, coils at bias: the disk and the absorber at rest stay put (the shaft sags
    under m + m_a, the absorber hangs at its rest on the disk); with the absorber's weight on the shaft but
    the sag of m alone the disk would sink by m_a g / k."""
    p = preset("default").replace(absorber=absorber, rotor={"eccentricity_m": 0.0, "stiffness_asymmetry_n_per_m": 0.0,
                                                            "cubic_stiffness_asymmetry_n_per_m3": 0.0})
    eng = SimEngine(p)
    for _ in range(100):
        eng.tick(eng.bias_currents)
    assert np.abs(eng.state[:2]).max() < 1e-15 and np.abs(eng.absorber_state[:2]).max() < 1e-15
