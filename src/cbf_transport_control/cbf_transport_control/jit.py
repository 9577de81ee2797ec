"""numba for the controllers' kernels (``allocator_kernels.py``, ``uav_kernels.py``):
``CBF_CONTROL_JIT=0`` in the environment runs them interpreted (``cbf_transport_common/jit.py``).

``JIT`` is True when they are compiled; ``kernel`` compiles a function, ``inline`` a small helper
(3-vector arithmetic, buffer access) that numba inlines into the kernels calling it.
"""

from cbf_transport_common.jit import compiler

JIT, kernel, inline = compiler('CBF_CONTROL_JIT')
