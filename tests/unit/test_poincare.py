"""Stroboscopic Poincaré sampling (MODEL.md §4): one sample per revolution at a fixed shaft
phase.  :func:`rotor_controller.offline.closed_loop.batch_poincare` takes an integer number of RK4
steps per revolution, so every sample falls exactly on the section phase (no interpolation)."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_controller.offline.closed_loop import batch_poincare
from rotor_sim.model.presets import preset
from rotor_sim.physics.integrators import make_rk4
from rotor_sim.physics.plant import pack_plant

rk4 = make_rk4(pd_currents)


def test_batch_samples_are_the_states_after_whole_revolutions():
    """Same kernel, same steps: the batch (parallel) path reproduces a serial run to round-off
    (1e-12 c0: the only difference allowed is the order of floating-point operations)."""
    points = [preset("pd"), preset("off"), preset("bias_only")]
    n_rev, spr = 20, 400
    out, final = batch_poincare(points, n_rev, spr, phase0=np.array([0.0, 1.0, 2.0]))
    for i, p in enumerate(points):
        P, G, Om = pack_plant(p), law_vector(p), p.rotor.spin_speed_rad_s
        s = np.zeros(4)
        for r in range(n_rev):
            rk4(s, G, float(i), Om, 0.0, 2 * math.pi / (Om * spr), spr, P)
            assert_allclose(out[i, r, :2], s[:2], rtol=0, atol=1e-12 * p.amb.air_gap_m)
        assert_allclose(final[i], s, rtol=1e-12)


def test_periodic_motion_gives_one_point():
    """Preset pd settles into a period-1 orbit (no rub): after 60 revolutions of transient
    (decay ≈ e^(−240 t), 60 rev ≈ 0.9 s) consecutive section points coincide to 1e-9 c0, while
    points at another phase differ from them by the orbit size (~0.2 c0)."""
    p = preset("pd")
    c0 = p.amb.air_gap_m
    out0, _ = batch_poincare([p], 80, 400, phase0=0.0)
    out1, _ = batch_poincare([p], 80, 400, phase0=math.pi / 2)
    tail0, tail1 = out0[0, 60:, :2] / c0, out1[0, 60:, :2] / c0
    assert np.abs(np.diff(tail0, axis=0)).max() < 1e-9
    assert np.abs(np.diff(tail1, axis=0)).max() < 1e-9
    assert np.hypot(*(tail0[-1] - tail1[-1])) > 0.05
