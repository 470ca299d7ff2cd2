"""Delays and drops between the controller and the simulator (fault_relay).

Delay: in lockstep the relay answers sample k with the currents the controller computed for
sample k − d; the simulator's own delay line adds ``controller.delay_periods`` (1).  The library
is given the total, d + 1.  For the ``pd`` gains it predicts (and the test asserts first) a stable
loop at a total of 3 periods and an unstable one at 6 and 7.  The twin must then show:

* its trajectory is the library's delayed sampled-data loop (:func:`simulate_sampled` with the
  total delay) to 1e-12 of the orbit size, as in tests/ros/test_twin_lockstep.py;
* stable: bounded, the transient settles;
* unstable: the orbit grows, and the growth factor per period measured from the twin's
  displacement is the predicted spectral radius; the monitor flags the growth on /diagnostics
  (WARN, ``rotor_monitor: growth``) before the rotor reaches the stator (r/c0 = 1).

The shaft is made symmetric and the unbalance 1 % of the preset's, which is what the spectral
radius describes. The library's linear analysis leaves out the 2Ω parametric terms. With the
asymmetric shaft, the gravity sag seen through the rotating asymmetry forces the rotor at 2Ω
to r/c0 ≈ 0.1 regardless of the unbalance, and that would hide the exponential. The small
unbalance keeps the exponential in the linear range (r/c0 < 0.2) for ~300 periods.

Drops: in real time, 10 % of the answers dropped (seeded) leave the loop stable. The simulator
holds the previous currents over a dropped period; the watchdog never fires; the relay reports
its drop count on /diagnostics.
"""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.launch.supervisor import node_argv
from rotor_sim.analysis.linear import sampled_spectral_radius
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import COIL_CURRENTS, COIL_CURRENTS_RAW, DIAGNOSTICS, DISPLACEMENT, VELOCITY
from support.ros_harness import CONTROLLER, MONITOR, SIM

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
SIM_DELAY = 1  # controller.delay_periods: the simulator's delay line in lockstep
BLOCK = 10  # periods per block of the envelope fit (the monitor's growth watch uses the same)
FIT_RANGE = (0.005, 0.2)  # r/c0 where the envelope is fitted: above the forced orbit, below any nonlinearity


def symmetric_pd():
    p = preset("pd")
    return p.replace(rotor={"spin_speed_rad_s": 150.0, "eccentricity_m": 0.01 * p.rotor.eccentricity_m,
                            "stiffness_asymmetry_n_per_m": 0.0, "cubic_stiffness_asymmetry_n_per_m3": 0.0},
                     controller={"delay_periods": SIM_DELAY})


def spectral_radius(p, total_delay):
    return max(sampled_spectral_radius(p, axis, total_delay) for axis in (0, 1))


def start_loop(ros, params, relay_overrides=None):
    """Controller (output remapped to the relay's input), relay, monitor, simulator; the relay is an
    expected publisher of the answers (not a foreign one: the publisher watch, docs/DEPLOYMENT.md)."""
    relayed = {"expected_controllers": "rotor_controller,fault_relay"}
    ros.nodes.start(CONTROLLER, params, ros_args=["-r", f"{COIL_CURRENTS}:={COIL_CURRENTS_RAW}"])
    ros.nodes.start_argv("relay", node_argv("rotor_controller.fault_relay", [params], relay_overrides))
    ros.nodes.start(MONITOR, params, overrides=relayed)
    ros.nodes.start(SIM, params, overrides=relayed)


def growth_fit(rho, lo, hi, block=BLOCK):
    """Growth factor per period: least squares through log(block peak of r/c0) where lo < peak < hi."""
    n = len(rho) // block * block
    peaks = np.nanmax(rho[:n].reshape(-1, block), axis=1)  # a block without any sample would be NaN
    first_hit = np.argmax(peaks >= hi) if np.any(peaks >= hi) else len(peaks)
    idx = np.array([i for i in range(first_hit) if peaks[i] > lo])  # NaN > lo is False
    assert len(idx) >= 8, f"only {len(idx)} blocks to fit"
    return math.exp(np.polyfit(idx * block, np.log(peaks[idx]), 1)[0]), len(idx)


def growth_flags(rec):
    return [(ns_from_stamp(a.header.stamp), s) for a in rec.get(DIAGNOSTICS) for s in a.status
            if s.name == "rotor_monitor: growth" and s.level == DiagnosticStatus.WARN]


@pytest.mark.parametrize("relay_delay, stable", [(2, True), (5, False), (6, False)])
def test_delay_stability_matches_the_library(ros, relay_delay, stable):
    """Tolerances.  Trajectory: the same floating-point operations on both sides (lockstep), so 1e-12
    of the orbit size only allows for transport, as in test_twin_lockstep.  Growth factor: the
    block-peak fit applied to the library's own loop is within 2e-4 of the spectral radius (peaks
    of an oscillation sampled at 1 kHz, and the forced orbit under the growing mode); 1e-3 is five
    times that. It is still a ninth of the step in ρ from 6 to 7 periods of delay (1.0128 to
    1.0220), so the measurement tells the two delays apart."""
    p = symmetric_pd()
    total = relay_delay + SIM_DELAY
    rho_pred = spectral_radius(p, total)
    assert (rho_pred < 1.0) == stable, f"the library predicts rho = {rho_pred} at {total} periods of delay"
    n = 1000  # periods of the stable run
    T_ns = int(round(1e9 / p.controller.rate_hz))
    c0 = p.amb.air_gap_m
    params = ros.nodes.params(p, {
        # 3 subscribers: the controller, the monitor and this test's recorder (so it misses no sample).
        # No duration: the test stops the loop once its recorder has what it needs (a simulator that
        # exits at a duration takes the samples a lagging reader has not acknowledged with it).
        SIM: {"lockstep": True, "wait_subscribers": 3},
        MONITOR: {"rerun": "off", "classify": False}})
    rec = ros.recorder({DISPLACEMENT: PointStamped, VELOCITY: Vector3Stamped,
                        DIAGNOSTICS: DiagnosticArray})
    start_loop(ros, params, {"delay_periods": relay_delay})

    def far_enough(r):
        last = r.get(DISPLACEMENT)[-1:]
        return bool(last) and (ns_from_stamp(last[0].header.stamp) // T_ns >= n
                               or math.hypot(last[0].point.x, last[0].point.y) / c0 >= 1.2)

    assert rec.wait_for(far_enough, 90, poll=0.2), ros.nodes.log(SIM) + ros.nodes.log("relay")
    if not stable:  # the monitor lags the loop a little; its flag is stamped with the sample's time
        rec.wait_for(lambda r: growth_flags(r), 10)
    ros.nodes.kill(SIM, signal.SIGINT)
    assert rec.drained(DISPLACEMENT)
    disp = {}
    for m in rec.get(DISPLACEMENT):
        disp.setdefault(ns_from_stamp(m.header.stamp) // T_ns, (m.point.x, m.point.y))
    # The recorder may lose a few samples when the loaded machine lets it fall behind the simulator's
    # 1000-deep history (reliable keep-last); 98 % of them are required, the missing ones are left
    # out (NaN).
    n_got = max(disp) + 1
    assert n_got > (n if stable else 300) and len(disp) >= 0.98 * n_got, (len(disp), n_got)
    got = np.array([disp.get(k, (np.nan, np.nan)) for k in range(n_got)])
    have = np.isfinite(got[:, 0])
    ref = simulate_sampled(p, n_periods=n_got - 1, delay=total).state[:, :2]
    ok = have & np.all(np.isfinite(ref), axis=1) & (np.hypot(*ref.T) < 2 * c0)
    scale = np.abs(ref[ok]).max()
    assert np.abs(got[ok] - ref[ok]).max() <= 1e-12 * scale, "the twin is not the library's loop"

    rho = np.hypot(got[:, 0], got[:, 1]) / c0
    flags = growth_flags(rec)
    if stable:
        assert np.nanmax(rho) < 0.01, np.nanmax(rho)  # bounded: the forced orbit of 1 % unbalance, r/c0 ~ 1e-3
        late, end = np.nanmax(rho[600:800]), np.nanmax(rho[800:])
        early_dev = abs(np.nanmax(rho[:100]) - end)  # the build-up from rest
        assert abs(late - end) <= 0.02 * end and abs(late - end) < 0.2 * early_dev, (early_dev, late, end)
        assert not flags, [s.message for _, s in flags]
        return
    rate, blocks = growth_fit(rho, *FIT_RANGE)
    print(f"total delay {total}: predicted rho {rho_pred:.5f}, measured {rate:.5f} per period ({blocks} blocks)")
    assert abs(rate - rho_pred) <= 1e-3, (rate, rho_pred)
    # first contact; a sample the recorder missed is taken from the reference (equal where both exist)
    rho_all = np.where(have, rho, np.hypot(*ref.T) / c0)
    hit = int(np.argmax(rho_all >= 1.0))
    assert rho_all[hit] >= 1.0, "the unstable loop never reached the stator"
    assert flags, "the monitor did not flag the growth:\n" + ros.nodes.log(MONITOR)
    t_flag, status = flags[0]
    k_flag = t_flag // T_ns
    print(f"flagged at k = {k_flag} (r/c0 = {rho_all[k_flag]:.4f}), stator at k = {hit}: {status.message}")
    assert k_flag < hit and rho_all[:k_flag + 1].max() < 0.5, (k_flag, hit, rho_all[k_flag])
    est = float({kv.key: kv.value for kv in status.values}["rate_per_period"])
    assert est > 1.002 and abs(est - rho_pred) < 0.01, (est, rho_pred)


RTF = 0.25  # real_time_factor: 4 ms of wall time per period, room for the extra hop through the relay


@pytest.mark.flaky(reruns=2)  # real time on a shared machine: see test_twin_realtime.py
def test_ten_percent_drops_in_real_time_leave_the_loop_stable(ros):
    """Seed 2 draws at most 4 drops in a row in its first 20,000 draws, fewer than the watchdog's 5
    periods, so drops alone cannot fire the watchdog (the relay reports the longest run it
    dropped).  The loop runs at a quarter of real time (``real_time_factor`` 0.25: still paced by
    the wall clock, answers late or dropped are held over as at 1), since the relay adds a hop to
    each answer's path.  The run is skipped, with its figures, when one answer alone took longer
    than the watchdog's window: a stall of the shared machine, which fires the watchdog with or
    without drops (seen without the relay too).  The drop fraction must be 0.1 within 4 binomial
    standard deviations of the number of answers counted."""
    p = preset("pd").replace(rotor={"spin_speed_rad_s": 150.0})
    params = ros.nodes.params(p, {
        SIM: {"wait_subscribers": 2, "real_time_factor": RTF},
        MONITOR: {"rerun": "off", "classify": False}})
    rec = ros.recorder({DISPLACEMENT: PointStamped, DIAGNOSTICS: DiagnosticArray})
    start_loop(ros, params, {"drop_rate": 0.1, "seed": 2})
    assert rec.wait_for(lambda r: len(r.get(DISPLACEMENT)) > 2500, 40), ros.nodes.log(SIM)

    def last_values(r, hw):
        st = [s for a in r.get(DIAGNOSTICS) for s in a.status if s.hardware_id == hw]
        return {kv.key: kv.value for kv in st[-1].values} if st else {}

    assert rec.wait_for(lambda r: int(last_values(r, "fault_relay").get("received", 0)) > 1500, 5), \
        last_values(rec, "fault_relay")
    c = last_values(rec, "fault_relay")
    received, dropped = int(c["received"]), int(c["dropped"])
    assert int(c["forwarded"]) + dropped == received, c
    sd = math.sqrt(0.1 * 0.9 / received)
    assert abs(dropped / received - 0.1) < 4 * sd, c
    assert int(c["max_consecutive_drops"]) < 5, c  # never a watchdog window (5 periods) of answers in a row
    watchdog = [s.message for a in rec.get(DIAGNOSTICS) for s in a.status
                if s.hardware_id == "rotor_sim" and s.level == DiagnosticStatus.ERROR]
    sim = last_values(rec, "rotor_sim")
    window_s = 5 * p.control_period_s / RTF  # watchdog_periods (5) in wall time
    if watchdog and float(sim.get("latency_max_s", 0)) > window_s:
        pytest.skip(f"the machine stalled: an answer took {float(sim['latency_max_s']) * 1e3:.0f} ms, longer "
                    f"than the watchdog's {window_s * 1e3:.0f} ms ({sim})")
    assert not watchdog, (watchdog, sim)
    c0 = p.amb.air_gap_m
    rho = [math.hypot(m.point.x, m.point.y) / c0 for m in rec.get(DISPLACEMENT)]
    # the pd orbit at 150 rad/s: r/c0 = 0.15 (lockstep); the bound allows real-time jitter (see the watchdog test)
    assert max(rho[-1500:]) < 0.3, max(rho[-1500:])
    assert all(n.returncode is None for n in ros.nodes), "a node died:" + ros.nodes.logs()
