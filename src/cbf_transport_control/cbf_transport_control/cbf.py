"""The conic control barrier function of section 4 and its rows for the per-UAV QP.

Frame and notation: ``e3`` up, ``q`` the unit cable direction from the payload to the UAV,
``omega`` the cable's angular velocity (world, ``omega . q = 0``), ``u~`` the free input of
eq. (22), so that the closed cable loop is (eq. 24, exact with the feed-forward of eq. 22)::

    omega' = hat(q) (u~ + Delta) / (m l),   q'' = (I - q q^T)(u~ + Delta) / (m l) + hat(omega)^2 q.

Every row is returned as ``(a, b0, bnd)``: the constraint on ``u~`` is ``a . u~ <= b0 - bnd``,
where ``b0 - a . (u~ + Delta)`` is *exactly* the constrained quantity (psi_2 for the HOCBF,
``B' + gamma B`` for the tilt barrier) for a disturbance ``Delta``, and ``bnd`` >= ``-a . Delta``
for every ``|Delta| <= delta`` (worst case, the paper's eq. 34 or the tight bound).

``hocbf`` -- the paper (eqs. 30-35, corrected in docs/paper/notes.md): ``h = q . e3 - cos(theta_c)``,
``psi_1 = h' + alpha h``, ``psi_2 = h'' + (alpha + beta) h' + alpha beta h >= 0``::

    a  = hat(q)^2 e3 / (m l) = (q q_z - e3) / (m l)
    b0 = e3 . hat(omega)^2 q + (alpha + beta) e3 . (omega x q) + alpha beta h
    bnd = 2 delta / (m l)  ('paper', eq. 34)   or   |(I - q q^T) e3| delta / (m l)  ('tight').

Its failure mode (docs/paper/findings.md): ``|a| = sin(angle(q, e3)) / (m l)`` vanishes at the cone's axis,
where ``psi_2 = -|omega|^2 + alpha beta (1 - cos theta_c) - bnd`` whatever the input: a cable
crossing the axis faster than ``sqrt(alpha beta (1 - cos theta_c))`` (0.83 rad/s) makes the row
demand an unbounded input, and with the paper's bound the row is infeasible at the axis even at
rest unless ``alpha beta > 2 delta / (m l (1 - cos theta_c))`` (52 for the 5.1 numbers). This is
not a tuning problem: on the sphere every smooth function of ``q_z`` has zero gradient at the
axis, so the second-order condition cannot be met there by any input.

``tilt`` -- the robust variant's barrier. With ``r = [q_x, q_y]`` the horizontal part of ``q``
(``q_z > 0``: the cone is ``|r| <= R = sin(theta_c)``) and a horizon ``tau``::

    p = r + tau r',     B = R^2 - |p|^2 >= 0,     B' + gamma B >= 0.

* ``B >= 0`` keeps the cone invariant: ``tau r' + r = p`` is a stable first-order filter, so
  ``r(t)`` is a convex combination of ``r(0)`` and past values of ``p``; all lie in the disc of
  radius ``R``, hence ``|r(t)| <= R``, i.e. ``h >= 0`` (exact cone, no polyhedral loss).
* Relative degree one in ``u~``, with ``a = 2 tau (I - q q^T) [p; 0] / (m l)``:
  ``|a| >= 2 tau |p| cos(theta_c) / (m l)`` inside the cone, so the input authority vanishes only
  where ``p = 0`` -- where ``B = R^2`` is maximal and the row (``b0 = gamma R^2 > 0``) holds with
  any input. Every other term of ``b0`` is O(|p|), so the correction the row demands is bounded
  by ``m l (|r'| / tau + |omega|^2 |r|) / cos(theta_c) + delta`` -- a few newtons, never 1,579 N::

    b0 = -2 p . r' - 2 tau p . [hat(omega)^2 q]_xy + gamma (R^2 - |p|^2)
       = -2 p . r' + 2 tau |omega|^2 p . r + gamma (R^2 - |p|^2)      (omega . q = 0)
         (from r'' = [(I - q q^T)(u~ + Delta) / (m l) + hat(omega)^2 q]_xy)
    bnd = |a| delta ('tight')   or   2 (2 tau |p| / (m l)) delta ('paper'-style, as eq. 34).

  The tilt barrier needs ``q_z > 0``; below the horizontal the caller falls back to the HOCBF row.
* ``tau`` is the braking horizon: the tilt predicted ``tau`` seconds ahead must stay in the cone.

The rows are computed by the compiled kernels of ``uav_kernels.py`` (the UAV's step calls them
there); the functions here return ``a`` as a (3,) array. ``barrier``, ``barrier_rate``,
``tilt_state``, ``tilt_barrier`` and ``tilt_rate_condition`` are references for the tests.
"""

from __future__ import annotations

import numpy as np

from . import uav_kernels as K


def barrier(q, cos_theta_c: float) -> float:
    """``h = q . e3 - cos(theta_c)`` (eq. 30)."""
    return float(q[2]) - cos_theta_c


def barrier_rate(q, omega) -> float:
    """``h' = e3 . (omega x q)``."""
    return float(omega[0] * q[1] - omega[1] * q[0])


def _bound_is_tight(bound: str) -> bool:
    if bound not in ('paper', 'tight'):
        raise ValueError(f"bound must be 'paper' or 'tight', got {bound!r}")
    return bound == 'tight'


def _floats(v) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def hocbf_row(q, omega, m: float, l: float, alpha: float, beta: float, cos_theta_c: float,
              delta: float, bound: str = 'paper') -> tuple[np.ndarray, float, float]:
    """The HOCBF row of eq. (35) (docs/paper/notes.md' derivation): ``a . u~ <= b0 - bnd``.

    ``q``, ``omega``: sequences of 3 floats. Returns ``(a (3,), b0, bnd)``;
    ``psi_2 = b0 - a . (u~ + Delta)``. (``uav_kernels.hocbf_row``, which the UAV's step runs.)
    """
    a, b0, bnd = K.hocbf_row(_floats(q), _floats(omega), float(m), float(l), float(alpha), float(beta),
                             float(cos_theta_c), float(delta), _bound_is_tight(bound))
    return np.array(a), float(b0), float(bnd)


def _cross(a, b) -> np.ndarray:
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def tilt_state(q, omega, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``r`` (horizontal part of q), ``r'`` and ``p = r + tau r'`` (2-vectors)."""
    qd = _cross(omega, q)
    r = np.array([float(q[0]), float(q[1])])
    rd = qd[:2]
    return r, rd, r + tau * rd


def tilt_barrier(q, omega, tau: float, sin_theta_c: float) -> float:
    """``B = sin(theta_c)^2 - |r + tau r'|^2``."""
    _, _, p = tilt_state(q, omega, tau)
    return sin_theta_c * sin_theta_c - float(p @ p)


def tilt_row(q, omega, m: float, l: float, tau: float, gamma: float, sin_theta_c: float,
             delta: float, bound: str = 'tight') -> tuple[np.ndarray, float, float]:
    """The tilt barrier's row ``a . u~ <= b0 - bnd`` (``B' + gamma B = b0 - a . (u~ + Delta)``).

    ``q``, ``omega``: sequences of 3 floats. Returns ``(a (3,), b0, bnd)``.
    (``uav_kernels.tilt_row``, which the UAV's step runs.)
    """
    a, b0, bnd = K.tilt_row(_floats(q), _floats(omega), float(m), float(l), float(tau), float(gamma),
                            float(sin_theta_c), float(delta), _bound_is_tight(bound))
    return np.array(a), float(b0), float(bnd)


def tilt_rate_condition(q, omega, omega_dot, tau: float, gamma: float, sin_theta_c: float) -> float:
    """``B' + gamma B`` from the state and a given ``omega'`` (for tests)."""
    qd = _cross(omega, q)
    qdd = _cross(omega_dot, q) + _cross(omega, qd)
    p = qd[:2] * tau + np.asarray(q, dtype=float)[:2]
    pd = qd[:2] + tau * qdd[:2]
    return -2.0 * float(p @ pd) + gamma * (sin_theta_c ** 2 - float(p @ p))
