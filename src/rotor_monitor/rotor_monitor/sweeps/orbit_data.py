"""The data of an orbit figure: one parameter point integrated densely after its transient,
its Poincaré section and the amplitude spectrum of the whirl u + i v."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from rotor_controller.offline.absorber_loop import absorber_inputs, batch_absorber
from rotor_controller.offline.closed_loop import batch_inputs, batch_pd
from rotor_sim.jit import JIT_ENABLED
from rotor_sim.model.params import TwinParams

from rotor_monitor.sweeps.dense_orbit import CHUNK_REV, chunks, dense_orbit, start_state, state_width
from rotor_monitor.sweeps.dense_orbit import warm_up as warm_up_dense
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


def settle(p: TwinParams, state0=None, n_transient: int = 500, steps_per_rev: int = 400, progress=None) -> np.ndarray:
    """The SI state after ``n_transient`` revolutions (continuous law, the batch kernel of
    :func:`~rotor_controller.offline.closed_loop.batch_poincare`, or with an absorber of
    :func:`~rotor_controller.offline.absorber_loop.batch_poincare_absorber`) from ``state0`` (SI, default
    rest at the bearing centre), ending on the section phase: (4,), or (8,) with an absorber (4 values
    given put the absorber at the disk's place).

    ``progress`` (optional) is called with the revolutions done, in calls of
    :data:`.dense_orbit.CHUNK_REV` revolutions that give the same state bit for bit.
    """
    if p.rotor.spin_speed_rad_s <= 0:
        raise ValueError("rotor.spin_speed_rad_s: a Poincaré section needs a turning shaft")
    w = state_width(p)
    s = start_state(p, np.zeros(4) if state0 is None else state0).reshape(1, w)
    if n_transient <= 0:
        return s[0].copy()
    phi = np.array([p.numerics.poincare_phase_rad], dtype=np.float64)
    if w == 4:
        P, G, omega = batch_inputs([p])

        def advance(m, out):
            batch_pd(s, G, phi, omega, int(steps_per_rev), m, P, out)
    else:
        P, G, omega, A = absorber_inputs([p])

        def advance(m, out):
            batch_absorber(s, G, phi, omega, int(steps_per_rev), m, P, A, out)
    if progress is None:
        advance(int(n_transient), np.empty((1, int(n_transient), w)))
        return s[0]
    # the same kernel call in pieces, on one thread: a batch of one point gains nothing from more,
    # and on a busy machine every call would wait for them to wake
    out = np.empty((1, CHUNK_REV, w))
    with one_thread():
        for _, m in chunks(n_transient, progress):
            advance(m, out[:, :m])
            progress(m)
    return s[0]


def warm_up(p: TwinParams) -> None:
    """Compile the kernels of an orbit figure and of a reference label now (numba), so that a
    progress bar started afterwards measures the integration and not the compilation."""
    if state_width(p) == 8:
        P, G, omega, A = absorber_inputs([p])
        batch_absorber(np.zeros((1, 8)), G, np.zeros(1), omega, 4, 0, P, A, np.empty((1, 0, 8)))
    else:
        P, G, omega = batch_inputs([p])
        batch_pd(np.zeros((1, 4)), G, np.zeros(1), omega, 4, 0, P, np.empty((1, 0, 4)))
    warm_up_dense(p)


@contextmanager
def one_thread():
    """numba's parallel kernels on one thread meanwhile (the default restored after)."""
    if not JIT_ENABLED:
        yield
        return
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)


def orbit_data(p: TwinParams, state0=None, n_transient: int = 500, n_rev: int = 400, samples_per_rev: int = 100,
               steps_per_rev: int = 400, revs_shown: int = 12, progress=None) -> OrbitData:
    """Integrate ``p`` (continuous law) from ``state0`` (SI, default rest): ``n_transient``
    revolutions with the batch kernel (:func:`settle`), then ``n_rev`` densely
    (:func:`.dense_orbit.dense_orbit`).  ``progress`` (optional) is called with the revolutions
    done (of ``n_transient + n_rev``); the numbers do not depend on it."""
    s0 = settle(p, state0, n_transient, steps_per_rev, progress)
    t, st = dense_orbit(p, s0, n_rev, steps_per_rev, samples_per_rev, progress=progress)
    z = to_scaled(st, p)  # the disk's (u, v, u', v') first, with an absorber its four after
    u, v = z[:, 0], z[:, 1]
    sec = z[samples_per_rev - 1::samples_per_rev, :2]
    freq, amp = whirl_spectrum(u, v, samples_per_rev)
    rev = np.arange(1, u.size + 1) / samples_per_rev
    return OrbitData(rev=rev, u=u, v=v, section=sec, freq_over_spin=freq, amplitude=amp,
                     samples_per_rev=samples_per_rev, revs_shown=revs_shown, phase0=p.numerics.poincare_phase_rad)
