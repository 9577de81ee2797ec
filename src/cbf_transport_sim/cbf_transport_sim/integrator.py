"""Fixed-step, deterministic RK4 for the payload-and-cables system.

Method: the classic four-stage Runge-Kutta method applied to the equations of motion written
in the embedding space R^3 x R^3 x R^{3x3} x R^3 x (R^3)^N x (R^3)^N::

    x' = v,  v' = x_L'',  R' = R hat(Omega)  (4),  Omega' = Omega_L',
    q_i' = omega_i x q_i  (5),  omega_i' = (3)

(with eqs. (1)-(3) from :class:`~cbf_transport_sim.cable_model.PayloadCableModel`, which are smooth
off the manifold too), followed after every step by a projection back onto the configuration
manifold: ``R`` to the nearest rotation (its orthogonal polar factor, by Newton-Schulz steps,
which for the O(h^5)-close matrices here agree with ``geometry.project_to_so3``'s SVD to
round-off), ``q_i`` to the unit sphere, ``omega_i`` to the plane perpendicular to the new ``q_i``.

Order: the exact flow leaves the manifold invariant, so the RK4 step is off it by O(h^5) only
and the projection moves the state by that much; a projection method keeps the order of its
underlying one-step method (Hairer, Lubich & Wanner, Geometric Numerical Integration, IV.4):
global error O(h^4). ``tests/sim/test_integrator.py`` measures the order (about 4).
Compared with a Lie-group method (RKMK / Crouch-Grossman) this needs no exponential per stage
and is simpler to check; the price is that intermediate stages are slightly off SO(3) x S^2,
which the smooth extension of the equations tolerates.

Inputs: the thrust ``u`` is held constant over the step (zero-order hold, as the plant holds a
command over a control period); the disturbances are evaluated at the stage times
``t, t + h/2 (once, shared by stages 2 and 3), t + h``. Everything is deterministic: same input,
same floating-point operations, bitwise the same result.

Implementation: the stages, their combinations and the projection run in one kernel,
``dynamics._rk4_step`` (scalar code, compiled by numba when available; see the implementation
note of ``dynamics.py``), on flat buffers; this class packs the state and the disturbance samples
for it.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from . import dynamics as _dyn
from .cable_model import PayloadCableModel
from .dynamics import PlantState

#: ``d(t) -> (d_xL (3,), d_xi (N, 3), d_RL (3,))``
DisturbanceFn = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def sample_flat(disturbances: DisturbanceFn, times) -> np.ndarray | list:
    """The disturbance samples at ``times`` one after the other, each flat as ``[d_xL, d_RL,
    d_x1, ..., d_xN]``, as a buffer for the kernels: by ``disturbances.flat_samples(times)`` when
    the model has it (those of ``disturbances.py``: one call, the same numbers; a list of floats
    or a flat float64 array), else by calling
    ``disturbances(t)`` for each time in turn."""
    flat_samples = getattr(disturbances, 'flat_samples', None)
    if flat_samples is not None:
        values = flat_samples(times)         # a list of floats, or a flat float64 array
        if isinstance(values, np.ndarray):
            return _dyn._flat(values) if _dyn.JIT else values.tolist()
        return _dyn._from_list(values)
    parts = []
    for t in times:
        d = disturbances(t)
        parts += (d[0], d[2], d[1])
    return _dyn._flat(*parts)


class RK4Integrator:
    """One RK4 step of :class:`PayloadCableModel` plus the projection (see the module docstring).

    The state is packed into one flat vector ``y = [x, v, R (row-major), Omega, q, omega]``
    (float64, 18 + 6N), the layout of the kernels; the scratch of the stages is kept here, so one
    integrator must not be shared between threads. ``project=False`` switches the projection off
    (for experiments).
    """

    def __init__(self, model: PayloadCableModel, project: bool = True):
        self.model = model
        self.project = project
        n = model.n
        self.n = n
        self.size = 18 + 6 * n
        self._iq = slice(18, 18 + 3 * n)
        self._iw = slice(18 + 3 * n, 18 + 6 * n)
        buf = _dyn._buffer
        self._ys = buf(self.size)
        self._K = buf(self.size, 4)
        self._T = buf(n)
        self._a = buf(self.size)      # intermediate states of steps_flat
        self._b = buf(self.size)
        self._d = buf(3 * (6 + 3 * n))  # one step's disturbance samples in pieces_flat
        # numba compiles the kernel on its first call (seconds; later processes load it from the
        # on-disk cache in milliseconds): do it now, on a hanging state at rest, not in a step
        y = np.zeros(self.size)
        y[6:15:4] = 1.0
        y[20:18 + 3 * n:3] = 1.0
        _dyn._rk4_step(_dyn._flat(y), _dyn._buffer(3 * n), _dyn._buffer(3 * (6 + 3 * n)), 1e-3, model._P, n,
                       True, self._ys, self._K, self._T, _dyn._buffer(self.size))
        _dyn._rk4_steps(_dyn._flat(y), _dyn._buffer(3 * n), _dyn._buffer(6 * (6 + 3 * n)), 1e-3, model._P, n,
                        True, 2, self._ys, self._K, self._T, self._a, self._b, _dyn._buffer(self.size))
        _dyn._rk4_pieces(_dyn._flat(y), _dyn._buffer(3 * n, 1), _dyn._buffer(3 * n, 1), _dyn._flat(np.full(1, 1e-3)),
                         np.full(1, 2) if _dyn.JIT else [2], 0.03, model._P, n, True, 1, self._ys, self._K, self._T,
                         self._a, self._b, self._d, _dyn._buffer(self.size))

    # --- packing ---------------------------------------------------------------------------
    def pack(self, s: PlantState) -> np.ndarray:
        """Flat state vector of ``s`` (a new array)."""
        f = np.asarray
        return np.concatenate((f(s.x, dtype=float).reshape(3), f(s.v, dtype=float).reshape(3),
                               f(s.R, dtype=float).reshape(9), f(s.Omega, dtype=float).reshape(3),
                               f(s.q, dtype=float).reshape(-1), f(s.omega, dtype=float).reshape(-1)))

    def view(self, y: np.ndarray) -> PlantState:
        """A :class:`PlantState` whose arrays are views into ``y`` (no copy)."""
        n = self.n
        return PlantState(y[0:3], y[3:6], y[6:15].reshape(3, 3), y[15:18],
                          y[self._iq].reshape(n, 3), y[self._iw].reshape(n, 3))

    def unpack(self, y: np.ndarray) -> PlantState:
        """A :class:`PlantState` owning copies of the entries of ``y``."""
        return self.view(y.copy())

    # --- derivative ------------------------------------------------------------------------
    def derivative(self, y: np.ndarray, u: np.ndarray, d: tuple) -> tuple[np.ndarray, np.ndarray]:
        """``(y', tension)`` at the flat state ``y`` under thrust ``u`` and disturbances ``d``."""
        m = self.model
        m._evaluate(y, u, _dyn._flat(d[0], d[2], d[1]), 'RK4Integrator.derivative')
        return np.array(m._dy), np.array(m._T)

    # --- step ------------------------------------------------------------------------------
    def step_flat(self, y: np.ndarray, u: np.ndarray, disturbances: DisturbanceFn, t: float,
                  h: float) -> tuple[np.ndarray, float]:
        """One step of length ``h`` from ``(t, y)``; returns ``(y_new, min stage tension)``."""
        n = self.n
        d = sample_flat(disturbances, (t, t + 0.5 * h, t + h))
        y = _dyn._flat(y)
        u = _dyn._flat(u)
        if len(y) != self.size or len(u) != 3 * n or len(d) != 3 * (6 + 3 * n):
            raise ValueError(f'RK4Integrator.step_flat: need y ({self.size},), u ({n}, 3) and disturbances '
                             f'(3,), ({n}, 3), (3,); got sizes {len(y)}, {len(u)} and {len(d)} for all three')
        out = _dyn._buffer(self.size)
        t_min = _dyn._rk4_step(y, u, d, float(h), self.model._P, n, bool(self.project),
                               self._ys, self._K, self._T, out)
        return (out if _dyn.JIT else np.array(out)), float(t_min)

    def steps_flat(self, y: np.ndarray, u: np.ndarray, disturbances: DisturbanceFn, t0: float,
                   h: float, steps: int, first: int = 0) -> tuple[np.ndarray, float]:
        """``steps`` steps of length ``h`` from ``(t0 + first h, y)`` with ``u`` held, in one kernel
        call: the same numbers as ``steps`` calls of :meth:`step_flat` at ``t0 + j h``,
        ``j = first .. first + steps - 1`` (the sample times are computed by the same
        expressions, so a run split into several calls with ``first`` equals one call, bit for
        bit); returns ``(y_new, min stage tension)``."""
        n = self.n
        times = []
        for j in range(first, first + steps):
            t = t0 + j * h
            times += (t, t + 0.5 * h, t + h)
        d = sample_flat(disturbances, times)
        y = _dyn._flat(y)
        u = _dyn._flat(u)
        if len(y) != self.size or len(u) != 3 * n or len(d) != 3 * steps * (6 + 3 * n):
            raise ValueError(f'RK4Integrator.steps_flat: need y ({self.size},), u ({n}, 3) and disturbances '
                             f'(3,), ({n}, 3), (3,); got sizes {len(y)}, {len(u)} and {len(d)} for all')
        out = _dyn._buffer(self.size)
        t_min = _dyn._rk4_steps(y, u, d, float(h), self.model._P, n, bool(self.project), int(steps),
                                self._ys, self._K, self._T, self._a, self._b, out)
        return (out if _dyn.JIT else np.array(out)), float(t_min)

    def pieces_flat(self, y: np.ndarray, pieces: list, lag: float = 0.0) -> tuple[np.ndarray, float]:
        """Steps from ``y`` over consecutive pieces of time, in one kernel call: ``pieces`` holds
        ``(h, steps, u, deviation)`` per piece, ``steps`` steps of ``h`` [s] under the thrust ``u``
        (N, 3) [N] held, plus on the UAVs' forces ``deviation (N, 3) exp(-s / lag)`` at ``s`` s
        into the piece (the first-order lag of time constant ``lag`` [s] from the force ``u +
        deviation`` applied at the piece's start, as ``actuators.LaggedDisturbances`` samples it;
        none for ``lag`` <= 0), and no other disturbance. Returns ``(y_new, min stage tension)``."""
        n, m = self.n, len(pieces)
        y = _dyn._flat(y)
        if len(y) != self.size or m < 1 or any(int(p[1]) < 1 for p in pieces):
            raise ValueError(f'RK4Integrator.pieces_flat: need y ({self.size},) and >= 1 pieces of >= 1 steps; '
                             f'got {len(y)} numbers and steps {[int(p[1]) for p in pieces]}')
        us = np.array([p[2] for p in pieces], dtype=np.float64).reshape(m, 3 * n)
        devs = np.array([p[3] for p in pieces], dtype=np.float64).reshape(m, 3 * n)
        hs = np.array([p[0] for p in pieces], dtype=np.float64)
        counts = np.array([int(p[1]) for p in pieces], dtype=np.int64)
        if not _dyn.JIT:
            us, devs, hs, counts = us.tolist(), devs.tolist(), hs.tolist(), counts.tolist()
        out = _dyn._buffer(self.size)
        t_min = _dyn._rk4_pieces(y, us, devs, hs, counts, float(lag), self.model._P, n, bool(self.project), m,
                                 self._ys, self._K, self._T, self._a, self._b, self._d, out)
        return (out if _dyn.JIT else np.array(out)), float(t_min)

    def step(self, state: PlantState, u: np.ndarray, disturbances: DisturbanceFn, t: float,
             h: float) -> tuple[PlantState, float]:
        """One step of length ``h`` from ``(t, state)``; returns ``(new state, min stage tension)``."""
        y_new, t_min = self.step_flat(self.pack(state), u, disturbances, t, h)
        return self.view(y_new), t_min

    def project_flat(self, y: np.ndarray) -> None:
        """Project the flat state ``y`` onto SO(3) x (TS^2)^N in place (``dynamics._project``)."""
        if len(y) != self.size:
            raise ValueError(f'RK4Integrator.project_flat: need y ({self.size},), got {len(y)} numbers')
        if _dyn.JIT and y.dtype == np.float64 and y.flags.c_contiguous and y.ndim == 1:
            _dyn._project(y, self.n)
        else:
            z = _dyn._flat(y)
            _dyn._project(z, self.n)
            y[:] = z
