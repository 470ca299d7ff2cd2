"""The PD law of the AMB (MODEL.md §1.1) as pure functions, continuous and sampled.

Control currents i_x = k_p x + k_d ẋ, i_y = k_p y + k_d ẏ; pole +x carries I0 − i_x, pole −x
I0 + i_x (a positive x is pulled back), likewise +y/−y with i_y.  The modes of MODEL.md §2
are expressed through the law vector ``G = [I0, k_p, k_d]``: ``off`` is [0, 0, 0] (coils
de-energised), ``bias_only`` is [I0, 0, 0].

* :func:`pd_currents` is the continuous law (the paper): evaluated at every integrator stage.
* :class:`SampledPD` is the twin's law: sampled once per control period, held (zero-order
  hold) and applied ``delay`` periods later.
"""

from __future__ import annotations

import numpy as np
from rotor_sim.engine.delay_line import DelayLine
from rotor_sim.jit import njit
from rotor_sim.model.groups import effective_bias, effective_gains
from rotor_sim.model.params import TwinParams


@njit
def pd_currents(x, y, vx, vy, G):
    """Pole currents (A) of poles +x, +y, −x, −y for state (m, m/s) and ``G = [I0, k_p, k_d]``."""
    i0 = G[0]
    ix = G[1] * x + G[2] * vx
    iy = G[1] * y + G[2] * vy
    return i0 - ix, i0 - iy, i0 + ix, i0 + iy


def law_vector(p: TwinParams) -> np.ndarray:
    """``G = [I0, k_p, k_d]`` for the controller mode of ``p`` (SI)."""
    kp, kd = effective_gains(p)
    return np.array([effective_bias(p), kp, kd], dtype=np.float64)


def pole_currents(state, G) -> np.ndarray:
    """The four pole currents (A) for one state, as an array."""
    return np.array(pd_currents(float(state[0]), float(state[1]), float(state[2]), float(state[3]), G))


class SampledPD:
    """Sampled-data PD with zero-order hold and a delay of ``delay`` control periods.

    :meth:`sample` takes the measurement of sample k and returns the currents to hold over
    period k: those computed from sample k − delay.  Until ``delay`` samples have arrived the
    held currents are the bias currents [I0]*4 (what the amplifiers carry before any command).
    """

    def __init__(self, G, delay: int = 0):
        self.G = np.asarray(G, dtype=np.float64)
        self.line = DelayLine(delay, np.full(4, self.G[0]))

    def sample(self, state) -> np.ndarray:
        return self.line.push(pole_currents(state, self.G))
