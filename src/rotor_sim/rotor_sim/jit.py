"""numba JIT for the integration kernels, with a switch to run them as plain Python.

The kernels are written in plain scalar Python (``math`` only, no numpy calls inside the
loops), so the same source runs interpreted or compiled.  They are compiled unless
``ROTOR_TWIN_NO_JIT`` is set; ``bench/bench_integrator.py`` measures what the compilation buys.
"""

from __future__ import annotations

import os

import numba

#: Whether the kernels are compiled (``ROTOR_TWIN_NO_JIT`` unset or empty).
JIT_ENABLED = not os.environ.get("ROTOR_TWIN_NO_JIT")


def njit(func=None, *, parallel: bool = False):
    """Compile ``func`` with ``numba.njit`` when :data:`JIT_ENABLED`, else return it unchanged."""

    def wrap(f):
        if not JIT_ENABLED:
            return f
        return numba.njit(f, cache=False, parallel=parallel, fastmath=False)

    return wrap(func) if func is not None else wrap


#: ``numba.prange`` when compiling (parallel loops over a batch), ``range`` otherwise.
prange = numba.prange if JIT_ENABLED else range
