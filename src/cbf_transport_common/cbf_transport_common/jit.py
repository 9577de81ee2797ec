"""The one numba switch of the project: compile the scalar kernels of the plant
(``cbf_transport_sim/dynamics.py``) and of the controllers (``cbf_transport_control/*_kernels.py``)
or leave them to the interpreter.

``compiler(ENV_VAR)`` gives ``(enabled, kernel, inline)``: when numba is installed and
``ENV_VAR`` is not ``0``/``false``/``no``/``off``, ``kernel`` compiles a function with numba
(``nopython``, ``nogil``, cached on disk beside the file that defines it) and ``inline`` does the
same with ``inline='always'`` (for small helpers: inlined into their callers instead of compiled
once per argument type); otherwise both return the function unchanged, and the same body runs
interpreted (for debugging; the two agree to round-off, tests/sim/test_plant_reference.py
and tests/control/test_kernels.py).

numba's on-disk cache notices edits only to the file that defines a compiled function, not to
the files of the kernels it calls: a kernel therefore calls only kernels of its own file.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import NamedTuple


class Compiler(NamedTuple):
    enabled: bool
    kernel: Callable
    inline: Callable


def _interpreted(fn):
    return fn


def compiler(env_var: str) -> Compiler:
    """The compiler of one family of kernels, switched off by ``env_var=0`` in the environment."""
    if os.environ.get(env_var, '1').strip().lower() in ('0', 'false', 'no', 'off'):
        return Compiler(False, _interpreted, _interpreted)
    try:
        import numba
    except ImportError:
        return Compiler(False, _interpreted, _interpreted)
    return Compiler(True, numba.njit(cache=True, nogil=True),
                    numba.njit(cache=True, nogil=True, inline='always'))
