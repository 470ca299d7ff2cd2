"""Where the spectra of a waterfall come from (:mod:`.waterfall`).

* :func:`sweep_waterfall`: the steady state of every point of a continuation sweep
  (:func:`.bifurcation.sweep`, one direction): after the point's transient and record, its last
  state is integrated ``n_rev`` whole revolutions more (:func:`.dense_orbit.dense_orbit`,
  ``samples_per_rev`` samples each), and the spectrum of those revolutions is taken on the order
  grid (whole revolutions put every order p/q with q | n_rev on a bin).  Rows carry the
  point's reference label.  With an absorber (MODEL.md §5.3) the points are integrated on their eight
  states and the spectrum is the disk's whirl.
* :func:`run_waterfall`: short-time spectra of a recorded run (a run-up or a coast-down: the
  simulator's speed ramp, ``run_up_s`` / ``speed_ramp_rad_s2``), windows of ``window_s``
  seconds every ``hop_s``, each against the mean spin speed of its window, the window's linear
  trend removed first (the static sag follows the speed).  A window that holds fewer than
  ``min_revs`` revolutions is left out (its orders are not resolved).
"""

from __future__ import annotations

import math

import numpy as np
from rotor_sim.model.params import ParameterError, TwinParams

from rotor_monitor.sweeps.bifurcation import group_name, planned_revolutions, point_at, sweep
from rotor_monitor.sweeps.dense_orbit import dense_orbit
from rotor_monitor.sweeps.orbit_data import whirl_spectrum
from rotor_monitor.sweeps.scaling import to_si
from rotor_monitor.sweeps.waterfall import Waterfall

#: the swept quantity of a run's waterfall
SPEED_AXIS = "spin_speed_rad_s"


def sweep_waterfall(param: str, values, base: TwinParams, direction: str = "up", fixed: dict | None = None,
                    n_transient: int = 200, n_record: int = 200, n_rev: int = 128, samples_per_rev: int = 40,
                    steps_per_rev: int = 400, preset_name: str = "", progress=None) -> Waterfall:
    """Steady-state spectra of ``param`` swept through ``values`` (see the module notes).

    ``progress`` (optional, tqdm-like ``update``) counts simulated revolutions.
    """
    if direction not in ("up", "down"):
        raise ParameterError(f"--sweep: expected up or down, got {direction!r}")
    if steps_per_rev % samples_per_rev:
        raise ParameterError(f"--samples-per-rev: must divide --steps-per-rev {steps_per_rev}, got {samples_per_rev}")
    g = group_name(param)
    res = sweep(g, values, base, direction, fixed, n_transient=n_transient, n_record=n_record, n_dense=0,
                n_keep=1, steps_per_rev=steps_per_rev, preset_name=preset_name, progress=progress or False)
    n_fft = n_rev * samples_per_rev
    freq = np.fft.fftshift(np.fft.fftfreq(n_fft, d=1.0 / samples_per_rev))
    amps = np.full((res.values.size, n_fft), np.nan)
    f_spin = np.empty(res.values.size)
    classes = []
    for k, v in enumerate(res.values):
        p = point_at(base, g, v, fixed)
        f_spin[k] = p.rotor.spin_speed_rad_s / (2 * math.pi)
        lab = res.labels[0][k]
        classes.append(lab.name)
        s0 = to_si(res.final[0, k], p)  # with an absorber its eight states
        if lab.kind != "unbounded" and np.all(np.isfinite(s0)):
            _, st = dense_orbit(p, s0, n_rev, steps_per_rev, samples_per_rev)
            if np.all(np.isfinite(st)):
                amps[k] = whirl_spectrum(st[:, 0], st[:, 1], samples_per_rev)[1]
        if progress is not None:
            progress.update(n_rev)
    return Waterfall(axis_name=g, axis_unit="", axis=res.values, f_spin_hz=f_spin, freq=freq, freq_unit="X",
                     amplitude_m=amps, classes=classes, air_gap_m=base.amb.air_gap_m)


def planned_sweep_revolutions(n_values: int, n_transient: int, n_record: int, n_rev: int) -> int:
    """Revolutions :func:`sweep_waterfall` integrates (its progress total)."""
    return planned_revolutions(n_values, 1, n_transient, n_record, 0) + n_values * n_rev


def run_waterfall(t, x, y, omega, window_s: float, hop_s: float, air_gap_m: float,
                  min_revs: float = 4.0) -> Waterfall:
    """Short-time spectra of a run against its spin speed (see the module notes).

    ``t`` (s), ``x``, ``y`` (m) and ``omega`` (rad/s per sample) of evenly spaced samples.
    """
    from scipy.signal import detrend

    t = np.asarray(t, float)
    z = np.asarray(x, float) + 1j * np.asarray(y, float)
    omega = np.asarray(omega, float)
    if t.size < 16:
        raise ParameterError(f"--bag: {t.size} samples; a waterfall needs at least 16")
    dt = float(np.median(np.diff(t)))
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 0.01 * dt:
        raise ParameterError("--bag: the samples are not evenly spaced (a waterfall needs a run at a fixed rate)")
    n_win = int(round(window_s / dt))
    n_hop = max(1, int(round(hop_s / dt)))
    if n_win < 16 or n_win > t.size:
        raise ParameterError(f"--window: {window_s:g} s is {n_win} samples; expected 16 to {t.size} (the run)")
    rows, speeds, times = [], [], []
    for start in range(0, t.size - n_win + 1, n_hop):
        sl = slice(start, start + n_win)
        w = float(np.mean(omega[sl]))
        if not math.isfinite(w) or abs(w) / (2 * math.pi) * window_s < min_revs:
            continue
        zw = detrend(z[sl].real) + 1j * detrend(z[sl].imag)  # the sag moves with the speed: no line at 0
        rows.append(whirl_spectrum(zw.real, zw.imag, 1.0 / dt)[1])
        speeds.append(w)
        times.append(float(np.mean(t[sl])))
    if not rows:
        raise ParameterError(f"--bag: no window of {window_s:g} s holds {min_revs:g} revolutions of the shaft")
    freq = np.fft.fftshift(np.fft.fftfreq(n_win, d=dt))
    speeds_a = np.array(speeds)
    return Waterfall(axis_name=SPEED_AXIS, axis_unit="rad/s", axis=speeds_a, f_spin_hz=speeds_a / (2 * math.pi),
                     freq=freq, freq_unit="Hz", amplitude_m=np.array(rows), classes=[""] * len(rows),
                     air_gap_m=air_gap_m, times_s=np.array(times))
