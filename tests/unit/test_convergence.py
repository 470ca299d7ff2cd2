"""Convergence of the fixed-step integration (MODEL.md §4; figures in docs/NUMERICS.md).

Run ``pytest tests/unit/test_convergence.py -q -s`` to see the measured figures.

1. Without rub the RK4 kernel is 4th order against a DOP853 reference (rtol 1e-12).
2. With rub (the contact stiffness switches on at ρ = 1, so the right-hand side has a kink, and
   the kernel splits every step at the switch, ``rotor_sim.physics.contact_event``): a step crossing
   the contact keeps RK4's 4th order against a DOP853 reference restarted at each switch
   (which the unsplit kernel does not); the default step against half of it over 50
   revolutions meets 1e-4 c0 on annular rub (permanent contact), periodic impacts, and the
   quasi-periodic rub of preset ``off``.
3. The sampled-data PD (zero delay, zero-order hold) converges to the continuous law at
   1st order in the control period.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_controller.offline.closed_loop import simulate_continuous, simulate_sampled
from rotor_sim.model.groups import params_from_groups
from rotor_sim.model.presets import preset
from rotor_sim.physics.integrators import make_rk4
from rotor_sim.physics.plant import P_KR, P_M, P_MUR, pack_plant
from scipy.integrate import solve_ivp

rk4 = make_rk4(pd_currents)
plain_rk4 = make_rk4(pd_currents, contact_events=False)  # no split at the contact switch
DEFAULT_STEP = preset("default").numerics.step_s


def fixed_step(p, t_end, h, record=1e-3, state0=None, t0=0.0, kernel=rk4):
    """States (x, y, vx, vy) every ``record`` s up to ``t0 + t_end``, from ``state0`` at time
    ``t0`` (default: rest at the centre at t = 0)."""
    P, G, Om = pack_plant(p), law_vector(p), p.rotor.spin_speed_rad_s
    m, n = int(round(record / h)), int(round(t_end / record))
    assert abs(m * h - record) < 1e-12 * record
    s = np.zeros(4) if state0 is None else np.array(state0, dtype=np.float64)
    out = np.empty((n, 4))
    for k in range(n):
        kernel(s, G, Om * (t0 + k * record), Om, 0.0, h, m, P)  # the phase Ω t is set exactly each record
        out[k] = s
    return out


def reference(p, t_end, record=1e-3):
    """DOP853 on the same right-hand side (rk4.deriv), rtol 1e-12, atol 1e-15 c0."""
    P, G, Om = pack_plant(p), law_vector(p), p.rotor.spin_speed_rad_s
    t = np.arange(1, int(round(t_end / record)) + 1) * record
    sol = solve_ivp(lambda tt, s: rk4.deriv(s[0], s[1], s[2], s[3], G, Om * tt, Om, 0.0, P), (0.0, t[-1]),
                    np.zeros(4), method="DOP853", rtol=1e-12, atol=1e-15 * p.amb.air_gap_m, t_eval=t)
    assert sol.success
    return sol.y.T


def pos_err(a, b, c0):
    """Largest position error over the run, in units of c0."""
    return float(np.abs(a[:, :2] - b[:, :2]).max() / c0)


@pytest.mark.parametrize("name", ["pd", "bias_only"])
def test_rk4_is_fourth_order_without_rub(name):
    """Errors at h = 200, 100, 50, 25 µs over 0.1 s (6.5 revolutions, from rest).

    Accept a ratio 12..20 per halving (asymptotically 16 = 2⁴).  The next error term is
    O(ω h) relative with ω h ≤ 0.08 at the largest step (ω ≈ 410 rad/s), i.e. ratios within
    ~10 % of 16; the DOP853 reference (rtol 1e-12, ≈ 2e-13 c0) is 100× below the smallest
    RK4 error (≈ 3e-11 c0), so it does not flatten the ratio.  A 3rd-order scheme (ratio 8) or a phase
    error in the stages (ratio 2–4) fails it.
    """
    p = preset(name)
    c0, t_end = p.amb.air_gap_m, 0.1
    ref = reference(p, t_end)
    assert np.hypot(ref[:, 0], ref[:, 1]).max() < 0.9 * c0  # no rub anywhere
    steps = [2e-4, 1e-4, 5e-5, 2.5e-5]
    errs = [pos_err(fixed_step(p, t_end, h), ref, c0) for h in steps]
    ratios = [a / b for a, b in zip(errs, errs[1:])]
    print(f"\n[{name}] RK4 vs DOP853, max |error|/c0 at h = {steps}: "
          + ", ".join(f"{e:.3e}" for e in errs) + "; ratios " + ", ".join(f"{r:.2f}" for r in ratios))
    assert all(12.0 <= r <= 20.0 for r in ratios), ratios
    assert errs[2] < 1e-8  # the default step (50 µs) is accurate to 1e-8 c0 here


def half_step_error(p, n_rev=50, settle_s=2.0):
    """max |x(h) − x(h/2)| / c0 over ``n_rev`` revolutions with h the default step, started on
    the steady motion: ``settle_s`` (≈ 130 revolutions) from rest first, at the default step
    (any state near the attractor serves; both runs start from the same one)."""
    c0, T = p.amb.air_gap_m, 2 * math.pi / p.rotor.spin_speed_rad_s
    s0 = fixed_step(p, settle_s, DEFAULT_STEP)[-1]
    t_end = math.ceil(n_rev * T * 1e3) / 1e3  # whole records of 1 ms covering n_rev revolutions
    a = fixed_step(p, t_end, DEFAULT_STEP, state0=s0, t0=settle_s)
    b = fixed_step(p, t_end, DEFAULT_STEP / 2, state0=s0, t0=settle_s)
    rho = np.hypot(b[:, 0], b[:, 1]) / c0
    return pos_err(a, b, c0), rho.max(), float(np.mean(rho > 1.0))


def periodic_impacts():
    """A point with intermittent rub and a period-1 Poincaré section (found by a sweep on the
    ``off`` rig): Ω̄ = 1.45, μ_r = 0.1, λ1 = 0.15, f = 0.4, μ = 0.2; in contact ~45 % of the time."""
    return params_from_groups(dict(Omega=1.45, mu_r=0.1, lambda1=0.15, f=0.4, mu=0.2), preset("off"), mode="off")


RUB_CASES = {
    # name: (point, expected contact fraction range of the 1 ms records)
    "annular rub (mu_r = 0)": (lambda: preset("off").replace(contact={"friction": 0.0}), (1.0, 1.0)),
    "periodic impacts": (periodic_impacts, (0.2, 0.8)),
    "preset off": (lambda: preset("off"), (0.1, 0.5)),
}


@pytest.mark.parametrize("case", list(RUB_CASES))
def test_default_step_with_rub(case):
    """Criterion (issue 2): the default step and half of it differ by < 1e-4 c0 over 50
    revolutions of the steady motion.

    * annular rub: preset ``off`` with μ_r = 0 settles into permanent contact (a synchronous
      full rub, ρ ≈ 1.03), so the stiff contact (penetration frequency √(1+β) ω_s ≈ 1740 rad/s,
      ω h ≈ 0.09) is integrated but no switch is crossed: measured ≈ 1.5e-7 c0.
    * periodic impacts / preset ``off`` (quasi-periodic Poincaré section): every entry into and
      exit from contact crosses the kink of the contact force; with the steps split at the
      switch, measured 2.6e-5 and 1.8e-5 c0 (3.1e-3 and 1.2e-3 c0 unsplit).
    """
    make, (lo, hi) = RUB_CASES[case]
    err, rho_max, frac = half_step_error(make())
    print(f"\n[{case}] h = {DEFAULT_STEP:g} s vs h/2 over 50 rev: {err:.3e} c0, max rho {rho_max:.4f}, "
          f"in contact {100 * frac:.1f} % of records")
    assert rho_max > 1.01 and lo <= frac <= hi  # it rubs, in the way the case says
    assert err < 1e-4


def contact_entry(p, settle_s=2.0, probe=1e-4):
    """(state, t): the start of the first ``probe``-long step into contact after ``settle_s``
    of run-up from rest."""
    c0 = p.amb.air_gap_m
    s, t = fixed_step(p, settle_s, DEFAULT_STEP)[-1], settle_s
    for _ in range(1000):
        a = fixed_step(p, probe, probe, record=probe, state0=s, t0=t)[-1]
        if math.hypot(s[0], s[1]) <= c0 < math.hypot(a[0], a[1]):
            return s, t
        s, t = a, t + probe
    raise AssertionError("no contact within 0.1 s")


def piecewise_reference(p, state0, t0, t_end, record):
    """DOP853 (rtol 1e-13, atol 1e-16 c0) restarted at every contact switch, each piece on a
    smooth right-hand side (the contact force, MODEL.md §1.2, continued across r = c0 while in
    contact, absent while not), the switch located on DOP853's dense output.  Returns the
    states every ``record`` s and the switch times."""
    P, G, Om, c0 = pack_plant(p), law_vector(p), p.rotor.spin_speed_rad_s, p.amb.air_gap_m
    P0 = P.copy()
    P0[P_KR] = 0.0
    kr, mur, m = P[P_KR], P[P_MUR], P[P_M]

    def rhs(t, s, on):
        vx, vy, ax, ay = rk4.deriv(s[0], s[1], s[2], s[3], G, Om * t, Om, 0.0, P0)
        if on:
            q = kr * (1.0 - c0 / math.hypot(s[0], s[1])) / m
            ax, ay = ax - q * (s[0] - mur * s[1]), ay - q * (s[1] + mur * s[0])
        return [vx, vy, ax, ay]

    def switch(t, s, on):
        return s[0] ** 2 + s[1] ** 2 - c0 ** 2

    switch.terminal = True
    times = t0 + record * np.arange(1, int(round(t_end / record)) + 1)
    s, t, on, out, switches = np.array(state0, dtype=np.float64), t0, False, [], []
    while True:
        switch.direction = -1.0 if on else 1.0
        sol = solve_ivp(rhs, (t, times[-1]), s, method="DOP853", rtol=1e-13, atol=1e-16 * c0,
                        t_eval=times[times > t], events=switch, args=(on,))
        assert sol.success
        out.append(np.asarray(sol.y).reshape(4, -1).T)
        if sol.status != 1:
            return np.vstack(out), switches
        t, s, on = sol.t_events[0][0], sol.y_events[0][0], not on
        switches.append(t)


@pytest.mark.parametrize("case", ["periodic impacts", "preset off"])
def test_contact_crossing_keeps_fourth_order(case):
    """The steps that cross r = c0 are split at the crossing: through one impact (entry and
    exit, 4 ms from just before it), errors at h = 100, 50, 25, 12.5 µs against a reference
    restarted at each switch fall by 12..20 per halving (measured 15.9–17.1), and 2.3e-7 /
    3.3e-7 c0 at the default step.  The same kernel unsplit (``contact_events=False``) fails
    that band (ratios 0.2–24, erratic): the test would see a missing split."""
    p = RUB_CASES[case][0]()
    c0, record, t_end = p.amb.air_gap_m, 4e-4, 4e-3
    s0, t0 = contact_entry(p)
    ref, switches = piecewise_reference(p, s0, t0, t_end, record)
    assert len(switches) == 2 and switches[-1] < t0 + t_end - record  # in and out of contact
    steps = [1e-4, 5e-5, 2.5e-5, 1.25e-5]
    errs = {k: [pos_err(fixed_step(p, t_end, h, record, s0, t0, kernel), ref, c0) for h in steps]
            for k, kernel in (("split", rk4), ("plain", plain_rk4))}
    ratios = {k: [a / b for a, b in zip(e, e[1:])] for k, e in errs.items()}
    for k in errs:
        print(f"\n[{case}] {k}, vs DOP853 through one impact, max |error|/c0 at h = {steps}: "
              + ", ".join(f"{e:.3e}" for e in errs[k]) + "; ratios " + ", ".join(f"{r:.2f}" for r in ratios[k]))
    assert all(12.0 <= r <= 20.0 for r in ratios["split"]), ratios
    assert errs["split"][1] < 1e-6
    assert not all(12.0 <= r <= 20.0 for r in ratios["plain"]), ratios


def test_sampled_pd_converges_to_continuous():
    """Zero delay, control rate 1, 2, 4, 8 kHz, the same RK4 step (12.5 µs) for both loops,
    0.2 s of preset ``pd`` from rest.  The zero-order hold lags the continuous law by T/2 on
    average, so the error is O(T): accept a ratio 1.7..2.3 per halving of T (measured 2.00–2.01;
    the O(T²) term is ~ω T ≈ 0.4 relative at 1 kHz, shrinking per halving)."""
    p0 = preset("pd")
    c0, h, t_end = p0.amb.air_gap_m, 1.25e-5, 0.2
    cont = simulate_continuous(p0.replace(numerics={"step_s": h}), n_periods=int(round(t_end * 1000)))
    errs = []
    for rate in (1000.0, 2000.0, 4000.0, 8000.0):
        p = p0.replace(controller={"rate_hz": rate, "delay_periods": 0}, numerics={"step_s": h})
        samp = simulate_sampled(p, n_periods=int(round(t_end * rate)), delay=0)
        errs.append(pos_err(samp.state[:: int(round(rate / 1000))], cont.state, c0))
    ratios = [a / b for a, b in zip(errs, errs[1:])]
    print("\n[pd] sampled (delay 0) vs continuous, max |error|/c0 at 1, 2, 4, 8 kHz: "
          + ", ".join(f"{e:.3e}" for e in errs) + "; ratios " + ", ".join(f"{r:.3f}" for r in ratios))
    assert all(1.7 <= r <= 2.3 for r in ratios), ratios
    assert errs[-1] < 1e-2
