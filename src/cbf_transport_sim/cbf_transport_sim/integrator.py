"""Fixed-step, deterministic RK4 for the payload-and-cables system.

Method: the classic four-stage Runge-Kutta method applied to the equations of motion written
in the embedding space R^3 x R^3 x R^{3x3} x R^3 x (R^3)^N x (R^3)^N::

    x' = v,  v' = x_L'',  R' = R hat(Omega)  (4),  Omega' = Omega_L',
    q_i' = omega_i x q_i  (5),  omega_i' = (3)

(with eqs. (1)-(3) from :class:`~cbf_transport_sim.dynamics.PayloadCableModel`, which are smooth
off the manifold too), followed after every step by a projection back onto the configuration
manifold: ``R`` to the nearest rotation (``project_to_so3``, polar decomposition), ``q_i`` to the
unit sphere, ``omega_i`` to the plane perpendicular to the new ``q_i``.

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
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from cbf_transport_common.geometry import project_to_so3

from .dynamics import PayloadCableModel, PlantState, cross_rows

#: ``d(t) -> (d_xL (3,), d_xi (N, 3), d_RL (3,))``
DisturbanceFn = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class RK4Integrator:
    """One RK4 step of :class:`PayloadCableModel` plus the projection (see the module docstring).

    The state is packed into one flat vector ``y = [x, v, R (row-major), Omega, q, omega]`` so
    that the stage combinations are single vector operations; the model reads views of the
    stage vectors (no copies). ``project=False`` switches the projection off (for experiments).
    """

    def __init__(self, model: PayloadCableModel, project: bool = True):
        self.model = model
        self.project = project
        n = model.n
        self.n = n
        self.size = 18 + 6 * n
        self._iq = slice(18, 18 + 3 * n)
        self._iw = slice(18 + 3 * n, 18 + 6 * n)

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
        n = self.n
        R = y[6:15].reshape(3, 3)
        Om = y[15:18]
        q = y[self._iq].reshape(n, 3)
        w = y[self._iw].reshape(n, 3)
        xdd, om_dot, w_dot, tension = self.model._accelerations(R, Om, q, w, u, d[0], d[1], d[2])
        o0, o1, o2 = Om.tolist()
        dy = np.empty(self.size)
        dy[0:3] = y[3:6]                                                  # x' = v
        dy[3:6] = xdd
        dy[6:15] = (R @ np.array([[0.0, -o2, o1], [o2, 0.0, -o0], [-o1, o0, 0.0]])).reshape(9)  # (4)
        dy[15:18] = om_dot
        dy[self._iq] = cross_rows(w, q).reshape(-1)                       # (5)
        dy[self._iw] = w_dot.reshape(-1)                                  # (3)
        return dy, tension

    # --- step ------------------------------------------------------------------------------
    def step_flat(self, y: np.ndarray, u: np.ndarray, disturbances: DisturbanceFn, t: float,
                  h: float) -> tuple[np.ndarray, float]:
        """One step of length ``h`` from ``(t, y)``; returns ``(y_new, min stage tension)``."""
        d0 = disturbances(t)
        dm = disturbances(t + 0.5 * h)
        d1 = disturbances(t + h)
        k1, t1 = self.derivative(y, u, d0)
        k2, t2 = self.derivative(y + (0.5 * h) * k1, u, dm)
        k3, t3 = self.derivative(y + (0.5 * h) * k2, u, dm)
        k4, t4 = self.derivative(y + h * k3, u, d1)
        y_new = y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if self.project:
            self.project_flat(y_new)
        t_min = min(float(t1.min()), float(t2.min()), float(t3.min()), float(t4.min()))
        return y_new, t_min

    def step(self, state: PlantState, u: np.ndarray, disturbances: DisturbanceFn, t: float,
             h: float) -> tuple[PlantState, float]:
        """One step of length ``h`` from ``(t, state)``; returns ``(new state, min stage tension)``."""
        y_new, t_min = self.step_flat(self.pack(state), u, disturbances, t, h)
        return self.view(y_new), t_min

    def project_flat(self, y: np.ndarray) -> None:
        """Project the flat state ``y`` onto SO(3) x (TS^2)^N in place."""
        n = self.n
        y[6:15] = project_to_so3(y[6:15].reshape(3, 3)).reshape(9)
        q = y[self._iq].reshape(n, 3)
        q /= np.sqrt(np.einsum('ij,ij->i', q, q))[:, None]
        w = y[self._iw].reshape(n, 3)
        w -= q * np.einsum('ij,ij->i', q, w)[:, None]
