"""GrowthWatch (pure): it measures the growth factor per period of an exponential orbit, flags it
once, and stays quiet on steady, decaying and forced-build-up orbits, on bounded chaotic rub, and
across a clock jump back.  The loops are the library's offline sampled PD, so these are the
orbits the monitor sees from the lockstep twin."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.live.growth_watch import GROWING, SETTLED, GrowthWatch
from rotor_sim.analysis.linear import sampled_spectral_radius
from rotor_sim.model.presets import preset


def feed(w, rho, k0=0):
    return [(k0 + k, e) for k, r in enumerate(rho) if (e := w.add(k0 + k, float(r)))]


def whirl(n, rate, a0=1e-3, w=0.35, ripple=0.0):
    """r/c0 of an oscillation growing by ``rate`` per period (w rad/period), with a forced ripple."""
    k = np.arange(n)
    return np.abs(a0 * rate ** k * np.cos(w * k)) + a0 * ripple * (1 + np.cos(0.15 * k))


@pytest.mark.parametrize("rate", [1.005, 1.0126, 1.03])
def test_exponential_growth_is_measured_and_flagged_once(rate):
    w = GrowthWatch()
    n = int(math.log(0.9 / 1e-3) / math.log(rate))  # up to r/c0 = 0.9
    ev = feed(w, whirl(n, rate))
    assert [e for _, e in ev] == [GROWING], ev
    assert ev[0][0] <= 12 * w.block_periods  # one window (100 periods) and a block or two
    # block peaks of |cos| sampled at 0.35 rad/period wobble; 0.1 % of the rate is well within that
    assert w.rate == pytest.approx(rate, abs=1e-3)
    ttc = w.periods_to_stator()
    assert ttc is None or ttc > 0


@pytest.mark.parametrize("kind", ["steady", "decaying", "zero"])
def test_quiet_when_not_growing(kind):
    w = GrowthWatch()
    n = 3000
    rho = {"steady": whirl(n, 1.0, a0=0.3, ripple=0.05), "decaying": whirl(n, 0.995, a0=0.5),
           "zero": np.zeros(n)}[kind]
    assert feed(w, rho) == []
    assert w.state == SETTLED


def test_settles_with_hysteresis_when_growth_stops():
    w = GrowthWatch()
    grow = whirl(400, 1.01)
    flat = np.full(600, grow[-20:].max())
    ev = feed(w, np.concatenate([grow, flat]))
    assert [e for _, e in ev] == [GROWING, SETTLED]


def test_clock_back_resets():
    w = GrowthWatch()
    feed(w, whirl(300, 1.01))
    assert w.state == GROWING
    assert w.add(0, 0.001) is None and w.state == SETTLED and not w.blocks


def test_refuses_bad_settings():
    for kw in ({"block_periods": 0}, {"window_blocks": 3}, {"warn_rate": 1.0}, {"warn_rate": math.nan}):
        with pytest.raises(ValueError):
            GrowthWatch(**kw)


def _sym(p):
    """Symmetric shaft, 1 % of the unbalance: the linear plant the spectral radius is computed for."""
    return p.replace(rotor={"spin_speed_rad_s": 150.0, "eccentricity_m": 0.01 * p.rotor.eccentricity_m,
                            "stiffness_asymmetry_n_per_m": 0.0, "cubic_stiffness_asymmetry_n_per_m3": 0.0})


@pytest.mark.parametrize("delay", [6, 7])
def test_library_loop_unstable_by_delay_is_flagged_before_the_stator(delay):
    p = _sym(preset("pd"))
    rho = max(sampled_spectral_radius(p, a, delay) for a in (0, 1))
    assert rho > 1.0
    tr = simulate_sampled(p, n_periods=1500, delay=delay)
    hit = int(np.argmax(tr.rho >= 1.0))
    assert tr.rho[hit] >= 1.0
    w = GrowthWatch()
    ev = feed(w, tr.rho[:hit + 1])
    assert ev and ev[0][1] == GROWING
    k_flag = ev[0][0]
    assert tr.rho[k_flag] < 0.1 and hit - k_flag > 100, (k_flag, hit)  # flagged early: a tenth of the gap
    assert w.rate == pytest.approx(rho, abs=0.005)  # on the way: the fit over the growing part


@pytest.mark.parametrize("name", ["pd", "default", "pd_tuned", "off_chaos", "pd_weak_chaos", "off_quasi"])
def test_presets_at_their_own_delay_are_not_flagged(name):
    """Stable loops, and bounded rub (the stator limits it: chaotic, not exponential)."""
    tr = simulate_sampled(preset(name), n_periods=3000)
    assert feed(GrowthWatch(), tr.rho) == []
