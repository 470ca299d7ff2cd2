"""Optional numba JIT for the integration kernels.

The kernels are written in plain scalar Python (``math`` only, no numpy calls inside the
loops), so the same source runs interpreted or compiled.  numba is used when it is
installed and ``ROTOR_TWIN_NO_JIT`` is not set; ``bench/bench_integrator.py`` measures what
the compilation buys.
"""

from __future__ import annotations

import os

try:  # pragma: no cover - exercised by whichever branch the environment provides
    if os.environ.get("ROTOR_TWIN_NO_JIT"):
        raise ImportError("JIT disabled by ROTOR_TWIN_NO_JIT")
    import numba as _numba

    JIT_ENABLED = True
except ImportError:  # pragma: no cover
    _numba = None
    JIT_ENABLED = False


def njit(func=None, *, parallel: bool = False):
    """Compile ``func`` with ``numba.njit`` when available, else return it unchanged."""

    def wrap(f):
        if not JIT_ENABLED:
            return f
        return _numba.njit(f, cache=False, parallel=parallel, fastmath=False)

    return wrap(func) if func is not None else wrap


#: ``numba.prange`` when compiling (parallel loops over a batch), ``range`` otherwise.
prange = _numba.prange if JIT_ENABLED else range
