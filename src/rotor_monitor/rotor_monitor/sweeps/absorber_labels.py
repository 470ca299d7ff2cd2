"""Reference labels of points with a passive absorber (MODEL.md §5.3), and the router that sends every
batch of points to the labeller of its state: 4 states (the disk, :mod:`.reference_labels`, unchanged) or 8
(the disk, then the absorber).

A point whose ``absorber.kind`` is ``tmd`` or ``nes`` is integrated with its eight states by
:func:`rotor_controller.offline.absorber_loop.batch_absorber` (the continuous PD law; a step that crosses
r_s = c0 is split at the crossing as the 4-state kernels split it).  Its label is drawn as in
:mod:`.reference_labels`, by the same rule and thresholds (:func:`.reference_labels.label_from_record`), from:

* the **strict Poincaré period** of the eight scaled section coordinates (:func:`.scaling.scale_of`: the
  absorber's scaled as the disk's), so a disk orbit that repeats while the absorber still drifts is not
  periodic;
* the **largest Lyapunov exponent** of the 8-dimensional section map (Benettin): a fiducial and a copy
  ‖δz‖ = :data:`~.reference_labels.D0` apart in the eight scaled coordinates, both members of the batch
  kernel, renormalised after every revolution along their separation.  λ is in 1/τ with τ = ω_s t of the
  disk (:func:`rotor_sim.model.groups.natural_frequency`), as without an absorber.  The absorber adds two
  degrees of freedom; the exponent is the largest of the eight, so an absorber mode that is only lightly
  damped shows as a λ closer to 0 than the disk's own decay;
* the **dense contact check**: the disk's r_s/c0 at every RK4 step of ``n_dense`` revolutions.

A batch mixing points with and without an absorber is refused (a sweep or a map never mixes them: the
kind is not a swept parameter).  Points without one go to :mod:`.reference_labels` exactly as before, so
their results are bit-identical.
"""

from __future__ import annotations

import math

import numpy as np
from rotor_controller.offline.absorber_loop import N_STATE, absorber_inputs, batch_absorber, batch_poincare_absorber
from rotor_controller.offline.closed_loop import batch_poincare, poincare_phases, rk4_pd_absorber
from rotor_sim.jit import njit, prange
from rotor_sim.model.params import TwinParams
from rotor_sim.physics.plant import P_C0, P_XIX, P_XIY

from rotor_monitor.sweeps import reference_labels as rl
from rotor_monitor.sweeps.benettin import benettin_run
from rotor_monitor.sweeps.dense_orbit import start_state
from rotor_monitor.sweeps.dense_orbit import state_width as width_of
from rotor_monitor.sweeps.scaling import revolution_tau, scale_of

#: a fixed unit direction of the initial perturbation in the eight scaled coordinates (deterministic labels)
_DIR8 = np.array([1.0, -0.7, 0.4, 0.9, 0.6, 0.8, -0.5, 0.3])
_DIR8 = _DIR8 / np.linalg.norm(_DIR8)


def state_width(points: list[TwinParams]) -> int:
    """4 when no point carries an absorber, 8 when all do (:func:`.dense_orbit.state_width`); a mixed batch is a
    ValueError."""
    widths = {width_of(q) for q in points}
    if len(widths) > 1:
        raise ValueError("points: a batch mixes points with and without an absorber; label them apart")
    return widths.pop() if widths else 4


def start_states(points: list[TwinParams], states0=None) -> np.ndarray:
    """SI start states (N, width): rest by default; 4 values per point given to an absorber point put the
    absorber at the disk's place and velocity (:func:`.dense_orbit.start_state`)."""
    n, w = len(points), state_width(points)
    if states0 is None:
        return np.zeros((n, w))
    s = np.array(states0, dtype=np.float64).reshape(n, -1)
    return np.stack([start_state(q, row) for q, row in zip(points, s)]).reshape(n, w)


# -- the eight-state measurements -----------------------------------------------------------------
class _Packed8:
    """Kernel inputs of N absorber points, each duplicated (fiducial i, perturbed N + i)."""

    def __init__(self, points: list[TwinParams]):
        P, G, om, A = absorber_inputs(points)
        phi = poincare_phases(points)
        self.P, self.G, self.A = np.concatenate([P, P]), np.concatenate([G, G]), np.concatenate([A, A])
        self.omega, self.phi = np.concatenate([om, om]), np.concatenate([phi, phi])
        self.scale = np.stack([scale_of(q, N_STATE) for q in points])
        self.rev_tau = np.array([revolution_tau(q) for q in points])


def benettin8(points: list[TwinParams], states0, n_rev: int, steps_per_rev: int = 400, d0: float = rl.D0,
              progress=None, threads: str | int = "auto"):
    """:func:`.reference_labels.benettin` on the eight states: ``(lam, section, final)``, lam (N,) in 1/τ (nan
    if a copy stopped being finite), section (N, n_rev, 8) SI, final (N, 8)."""
    n = len(points)
    pk = _Packed8(points)
    fid = np.array(states0, dtype=np.float64).reshape(n, N_STATE)
    spr = int(steps_per_rev)

    def one_revolution(states, out):
        batch_absorber(states, pk.G, pk.phi, pk.omega, spr, 1, pk.P, pk.A, out)

    return benettin_run(fid, _DIR8, pk.scale, pk.rev_tau, n_rev, one_revolution, d0, progress, threads)


def _label_points8(points, states, n_record, steps_per_rev, max_record, progress, threads):
    """:func:`.reference_labels.label_points` on the eight states (the same run-on of transient points)."""
    return rl.label_with(benettin8, points, states, n_record, steps_per_rev, max_record, progress, threads)


@njit(parallel=True)
def _contact_stats8(states, G, phi0, omega, steps_per_rev, n_rev, P, A, rho_max, contact):
    """Per member: largest r_s/c0 of the disk and fraction of steps with r_s > c0, at every step (as
    :mod:`.dense_orbit`'s kernel, on the 8-state kernel)."""
    for i in prange(states.shape[0]):
        s = states[i, :4].copy()
        sa = states[i, 4:].copy()
        h = 2.0 * math.pi / (omega[i] * steps_per_rev)
        c0 = P[i, P_C0]
        big = 0.0
        n_in = 0
        for _ in range(n_rev):
            for j in range(steps_per_rev):
                phi = phi0[i] + 2.0 * math.pi * j / steps_per_rev
                rk4_pd_absorber(s, sa, G[i], phi, omega[i], 0.0, h, 1, P[i], A[i])
                u = s[0] - P[i, P_XIX]
                w = s[1] - P[i, P_XIY]
                rr = math.sqrt(u * u + w * w) / c0
                if not rr <= big:  # also propagates NaN
                    big = rr
                if rr > 1.0:
                    n_in += 1
        rho_max[i] = big
        contact[i] = n_in / (n_rev * steps_per_rev)
        states[i, :4] = s
        states[i, 4:] = sa


def contact_stats8(points: list[TwinParams], states0, n_rev: int, steps_per_rev: int = 400):
    """:func:`.dense_orbit.contact_stats` on the eight states: ``(rho_max, contact_fraction, final_states)``."""
    n = len(points)
    P, G, om, A = absorber_inputs(points)
    s = np.array(states0, dtype=np.float64).reshape(n, N_STATE).copy()
    rho_max, frac = np.empty(n), np.empty(n)
    _contact_stats8(s, G, poincare_phases(points), om, int(steps_per_rev), int(n_rev), P, A, rho_max, frac)
    return rho_max, frac, s


# -- the router: the same calls, 4 or 8 states --------------------------------------------------
def transient(points: list[TwinParams], n_rev: int, steps_per_rev: int, states) -> np.ndarray:
    """The SI states (N, width) after ``n_rev`` revolutions from ``states`` (N, width), discarded."""
    if state_width(points) == 4:
        return batch_poincare(points, n_rev, steps_per_rev, states, poincare_phases(points))[1]
    return batch_poincare_absorber(points, n_rev, steps_per_rev, states, poincare_phases(points))[1]


def label_points(points: list[TwinParams], states, n_record: int = 1000, steps_per_rev: int = 400,
                 max_record: int | None = None, progress=None, threads: str | int = "auto"):
    """:func:`.reference_labels.label_points` for points of 4 or 8 states (sections and finals of that width)."""
    if state_width(points) == 4:
        return rl.label_points(points, states, n_record, steps_per_rev, max_record, progress, threads)
    return _label_points8(points, states, n_record, steps_per_rev, max_record, progress, threads)


def dense_check(points: list[TwinParams], labels, final, n_dense: int, steps_per_rev: int = 400):
    """:func:`.reference_labels.dense_check` for points of 4 or 8 states (``final`` is advanced)."""
    if state_width(points) == 4:
        return rl.dense_check(points, labels, final, n_dense, steps_per_rev)
    n = len(points)
    rho_max, frac = np.full(n, math.nan), np.full(n, math.nan)
    ok = np.isfinite(final).all(axis=1)
    if n_dense > 0 and ok.any():
        idx = np.nonzero(ok)[0]
        rm, fr, fin = contact_stats8([points[i] for i in idx], final[idx], n_dense, steps_per_rev)
        rho_max[idx], frac[idx], final[idx] = rm, fr, fin
    return rl._with_contact(labels, rho_max, frac)


def reference_labels(points: list[TwinParams], states0=None, n_transient: int = 500, n_record: int = 1000,
                     n_dense: int = 100, steps_per_rev: int = 400, max_record: int | None = None,
                     progress=None, threads: str | int = "auto"):
    """:func:`.reference_labels.reference_labels` (the same call, the same results) for points of 4 or 8
    states; ``states0`` SI (N, 4) or, with an absorber, (N, 8).  Section and final states of that width."""
    if state_width(points) == 4:
        return rl.reference_labels(points, states0, n_transient, n_record, n_dense, steps_per_rev, max_record,
                                   progress, threads)
    s0 = start_states(points, states0)
    if n_transient > 0:
        s0 = transient(points, n_transient, steps_per_rev, s0)
        if progress is not None:
            progress(n_transient)
    labels, section, final = _label_points8(points, s0, n_record, steps_per_rev, max_record, progress, threads)
    labels = dense_check(points, labels, final, n_dense, steps_per_rev)
    if progress is not None:
        progress(n_dense)
    return labels, section, final


def reference_label(p: TwinParams, state0=None, **kw) -> rl.ReferenceLabel:
    """The reference label of one point, with or without an absorber (keywords as :func:`reference_labels`)."""
    labels, _, _ = reference_labels([p], None if state0 is None else [state0], **kw)
    return labels[0]
