"""The data of an orbit figure: one parameter point integrated densely after its transient,
its Poincaré section and the amplitude spectrum of the whirl u + i v."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rotor_controller.offline.closed_loop import batch_poincare
from rotor_sim.model.params import TwinParams

from rotor_monitor.sweeps.dense_orbit import dense_orbit
from rotor_monitor.sweeps.scaling import to_scaled


@dataclass
class OrbitData:
    """Dense samples (dimensionless) of ``n_rev`` revolutions after the transient."""

    rev: np.ndarray  # (n,) time in shaft revolutions since the start of the record
    u: np.ndarray
    v: np.ndarray
    section: np.ndarray  # (n_rev, 2) (u, v) at the section phase
    freq_over_spin: np.ndarray  # (m,) two-sided frequency / spin frequency
    amplitude: np.ndarray  # (m,) |spectrum| of u + i v, in c0 (a circular whirl of radius A shows A)
    samples_per_rev: int
    revs_shown: int
    phase0: float


def whirl_spectrum(u: np.ndarray, v: np.ndarray, samples_per_rev: int) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided amplitude spectrum of w = u + i v (Hann window, amplitude-normalised), against
    frequency in units of the spin frequency (+: forward whirl, −: backward whirl)."""
    w = (u - u.mean()) + 1j * (v - v.mean())
    win = np.hanning(w.size)
    spec = np.fft.fftshift(np.fft.fft(w * win)) / win.sum()
    freq = np.fft.fftshift(np.fft.fftfreq(w.size, d=1.0 / samples_per_rev))
    return freq, np.abs(spec)


def orbit_data(p: TwinParams, state0=None, n_transient: int = 500, n_rev: int = 400, samples_per_rev: int = 100,
               steps_per_rev: int = 400, revs_shown: int = 12) -> OrbitData:
    """Integrate ``p`` (continuous law) from ``state0`` (SI, default rest): ``n_transient``
    revolutions with the batch kernel, then ``n_rev`` densely (:func:`.dense_orbit.dense_orbit`)."""
    s0 = np.zeros((1, 4)) if state0 is None else np.asarray(state0, float).reshape(1, 4)
    if n_transient > 0:
        _, s0 = batch_poincare([p], n_transient, steps_per_rev, s0, p.numerics.poincare_phase_rad)
    t, st = dense_orbit(p, s0[0], n_rev, steps_per_rev, samples_per_rev)
    z = to_scaled(st, p)
    u, v = z[:, 0], z[:, 1]
    sec = z[samples_per_rev - 1::samples_per_rev, :2]
    freq, amp = whirl_spectrum(u, v, samples_per_rev)
    rev = np.arange(1, u.size + 1) / samples_per_rev
    return OrbitData(rev=rev, u=u, v=v, section=sec, freq_over_spin=freq, amplitude=amp,
                     samples_per_rev=samples_per_rev, revs_shown=revs_shown, phase0=p.numerics.poincare_phase_rad)
