"""numba for the controllers' kernels (``allocator_kernels.py``, ``uav_kernels.py``), as the
plant's ``cbf_transport_sim/dynamics.py`` does for eqs. (1)-(5).

``kernel`` compiles a function with numba (``nopython``, cached on disk beside its file) when
``JIT``, else leaves it to the interpreter: ``CBF_CONTROL_JIT=0`` in the environment switches
compilation off (the same code then runs on the same float64 buffers, for debugging; the two
agree to round-off, ``tests/control/test_kernels.py``).

numba's on-disk cache notices edits only to the file that defines a compiled function, not to
the files of the kernels it calls: a kernel therefore calls only kernels of its own file.
"""

from __future__ import annotations

import os

try:
    if os.environ.get('CBF_CONTROL_JIT', '1').strip() in ('0', 'false', 'no', 'off'):
        raise ImportError('CBF_CONTROL_JIT=0')
    import numba as _numba
except ImportError:
    _numba = None

#: True when the kernels are compiled by numba
JIT = _numba is not None


def kernel(fn):
    """Compile ``fn`` with numba (cached on disk beside its file) when ``JIT``, else leave it."""
    return _numba.njit(cache=True, nogil=True)(fn) if JIT else fn


def inline(fn):
    """:func:`kernel` for the small helpers (3-vector arithmetic, buffer access): numba inlines
    them into the kernels that call them (``inline='always'``) instead of compiling one function
    per argument type, which dominated the compile time."""
    return _numba.njit(cache=True, nogil=True, inline='always')(fn) if JIT else fn
