"""Benettin's largest Lyapunov exponent over a batch of parameter points, on states of any width.

The fiducial trajectory of each point and a copy perturbed by ``d0`` (in the scaled coordinates of
:mod:`.scaling`) are integrated as two members of one batch, one revolution per kernel call, and the
copy is renormalised after each revolution; the exponent is the mean log growth per revolution over
the revolution's length in τ.  The 4-state labels (:func:`.reference_labels.benettin`) and the 8-state
ones with an absorber (:func:`.absorber_labels.benettin8`) run this one loop with their own kernel.
"""

from __future__ import annotations

import time

import numpy as np
from rotor_sim.jit import JIT_ENABLED

#: thread choice of the one-revolution kernel calls of :func:`benettin_run` (``threads="auto"``,
#: docs/PHENOMENA.md §5): every PROBE_EVERY revolutions PROBE_CALLS calls are timed alternately
#: on all threads and on one, and the faster runs until the next probe.  Results do not depend
#: on it (the members are independent).
PROBE_EVERY = 256
PROBE_CALLS = 8


class ThreadPicker:
    """Chooses, by timing, the numba thread count of repeated small kernel calls (``threads``
    "auto"), or uses a fixed count."""

    def __init__(self, threads: str | int = "auto"):
        self.active = JIT_ENABLED and threads == "auto"
        self.fixed = None if threads == "auto" else int(threads)
        if JIT_ENABLED:
            import numba

            self.numba = numba
            self.default = numba.get_num_threads()
            self.active = self.active and self.default > 1
        self.choice = None
        self.times = {}

    def run(self, j: int, call) -> None:
        if not JIT_ENABLED:
            call()
            return
        if not self.active:
            n = self.fixed or self.default
            self.numba.set_num_threads(n)
            call()
            return
        k = j % PROBE_EVERY
        if k < PROBE_CALLS:
            n = self.default if k % 2 == 0 else 1
            self.numba.set_num_threads(n)
            t0 = time.perf_counter()
            call()
            self.times.setdefault(n, []).append(time.perf_counter() - t0)
            if k == PROBE_CALLS - 1:
                self.choice = min(self.times, key=lambda m: float(np.median(self.times[m])))
                self.times = {}
            return
        self.numba.set_num_threads(self.choice or self.default)
        call()

    def restore(self) -> None:
        if JIT_ENABLED:
            self.numba.set_num_threads(self.default)


def benettin_run(fid, direction, scale, rev_tau, n_rev: int, one_revolution, d0: float, progress=None,
                 threads: str | int = "auto"):
    """Benettin's loop on states of any width: ``fid`` (N, width) SI and a copy perturbed by ``d0`` along
    ``direction`` in the scaled coordinates (``scale`` (N, width)), advanced together as 2N batch members by
    ``one_revolution(states, out)`` and renormalised after each revolution; ``rev_tau`` (N,) a revolution in τ.
    ``(lam, section, final)``: lam (N,) in 1/τ (nan if a copy stopped being finite), section (N, n_rev, width)
    the fiducial's states after each revolution, final (N, width)."""
    n, width = fid.shape
    states = np.concatenate([fid, fid + d0 * direction * scale])
    out = np.empty((2 * n, 1, width))
    section = np.empty((n, n_rev, width))
    log_sum = np.zeros(n)
    picker = ThreadPicker(threads)
    try:
        for j in range(n_rev):
            picker.run(j, lambda: one_revolution(states, out))
            dz = (states[n:] - states[:n]) / scale
            dist = np.sqrt(np.sum(dz * dz, axis=1))
            with np.errstate(divide="ignore", invalid="ignore"):
                log_sum += np.log(dist / d0)
                states[n:] = states[:n] + (dz * (d0 / dist)[:, None]) * scale
            bad = ~np.isfinite(states[n:]).all(axis=1)  # a lost copy restarts; its exponent is nan
            if bad.any():
                states[n:][bad] = states[:n][bad] + d0 * direction * scale[bad]
            section[:, j] = states[:n]
            if progress is not None:
                progress(1)
    finally:
        picker.restore()
    with np.errstate(invalid="ignore"):
        lam = log_sum / (n_rev * rev_tau)
    return lam, section, states[:n].copy()
