"""Cable states from the estimated bodies, and their covariance by first-order propagation.

For UAV i, from the payload ``(x_L, v_L, R_L, Omega_L)`` and the UAV ``(x_i, v_i)``::

    d_i     = x_i - x_L - R_L rho_i,          q_i = d_i / |d_i|
    w_i     = v_i - v_L - R_L (Omega_L x rho_i)   (the UAV's velocity relative to its attachment point)
    omega_i = q_i x w_i / l_i

(``v_i = v_L + R_L (Omega_L x rho_i) + l_i omega_i x q_i`` with ``omega_i . q_i = 0`` gives
``q_i x (v_i - ...) = l_i omega_i``; the radial part of ``w_i``, zero for a rigid cable, is
discarded, and ``omega_i . q_i = 0`` by construction.)

Errors (first order): ``e = [dx_L, dv_L, dtheta, dOmega, dx_i, dv_i]`` (18), with
``R_L = R^ exp(hat(dtheta))`` (``kalman.py``), so ``d(R rho) = -R hat(rho) dtheta``,
``d(R (Omega x rho)) = -R hat(Omega x rho) dtheta - R hat(rho) dOmega``; with
``G = (I - q q^T) / |d|``::

    dq     = G (dx_i - dx_L + R hat(rho) dtheta)
    dw     = dv_i - dv_L + R hat(Omega x rho) dtheta + R hat(rho) dOmega
    domega = (hat(q) dw - hat(w) dq) / l

:func:`cable_jacobian` returns ``J`` (6 x 18) of ``(q_i, omega_i)``; their covariance is
``J Sigma_e J^T`` with ``Sigma_e`` block-diagonal in the three filters (their cross-covariances
are zero: the filters are separate).
"""

from __future__ import annotations

import math

import numpy as np

from cbf_transport_common.geometry import hat


def cross(a, b) -> np.ndarray:
    """``a x b`` of two 3-vectors (``np.cross`` costs 20-60 us a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def cross_rows(a, b) -> np.ndarray:
    """``a x b`` row by row (``(..., 3)`` arrays, broadcast against each other)."""
    a, b = np.asarray(a), np.asarray(b)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def cable_states(x_L, v_L, R, Omega, x_uav, v_uav, rho, l) -> tuple[np.ndarray, np.ndarray]:
    """``(q, omega)`` (N, 3) (unit [-], [rad/s]; world) of every cable at once, by the module
    docstring's formulas: ``x_uav``, ``v_uav`` (N, 3) [m, m/s; world], ``rho`` (N, 3) [m; body],
    ``l`` (N,) [m], the payload's ``Omega`` [rad/s; body]. (Scalar code: for three or four cables
    it costs a quarter of the same in numpy's small-array calls.)"""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(R, dtype=float).tolist()
    x0, x1, x2 = np.asarray(x_L, dtype=float).tolist()
    v0, v1, v2 = np.asarray(v_L, dtype=float).tolist()
    o0, o1, o2 = np.asarray(Omega, dtype=float).tolist()
    q, om = [], []
    for (a0, a1, a2), (b0, b1, b2), (p0, p1, p2), li in zip(
            np.asarray(x_uav, dtype=float).reshape(-1, 3).tolist(), np.asarray(v_uav, dtype=float).reshape(-1, 3).tolist(),
            np.asarray(rho, dtype=float).reshape(-1, 3).tolist(), np.asarray(l, dtype=float).reshape(-1).tolist()):
        d0 = a0 - x0 - (r00 * p0 + r01 * p1 + r02 * p2)          # x_i - x_L - R rho_i
        d1 = a1 - x1 - (r10 * p0 + r11 * p1 + r12 * p2)
        d2 = a2 - x2 - (r20 * p0 + r21 * p1 + r22 * p2)
        nd = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        q0, q1, q2 = d0 / nd, d1 / nd, d2 / nd
        c0, c1, c2 = o1 * p2 - o2 * p1, o2 * p0 - o0 * p2, o0 * p1 - o1 * p0    # Omega x rho_i
        w0 = b0 - v0 - (r00 * c0 + r01 * c1 + r02 * c2)          # v_i - v_L - R (Omega x rho_i)
        w1 = b1 - v1 - (r10 * c0 + r11 * c1 + r12 * c2)
        w2 = b2 - v2 - (r20 * c0 + r21 * c1 + r22 * c2)
        q.append((q0, q1, q2))
        om.append(((q1 * w2 - q2 * w1) / li, (q2 * w0 - q0 * w2) / li, (q0 * w1 - q1 * w0) / li))
    return np.array(q), np.array(om)


def cable_state(x_L, v_L, R, Omega, x_i, v_i, rho, l: float) -> tuple[np.ndarray, np.ndarray]:
    """``(q_i, omega_i)`` (unit [-], [rad/s]; world) of one cable (:func:`cable_states`;
    ``rho`` [m; body], ``Omega`` [rad/s; body], ``l`` [m])."""
    q, om = cable_states(x_L, v_L, R, Omega, x_i, v_i, rho, [l])
    return q[0], om[0]


def cable_jacobian(x_L, v_L, R, Omega, x_i, v_i, rho, l: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q_i, omega_i, J)``: the cable state and the Jacobian J (6 x 18) of ``(q_i, omega_i)``
    with respect to ``e = [dx_L, dv_L, dtheta, dOmega, dx_i, dv_i]`` (module docstring)."""
    rho = np.asarray(rho, dtype=float)
    d = np.asarray(x_i) - np.asarray(x_L) - R @ rho
    nd = float(np.linalg.norm(d))
    q = d / nd
    oxr = cross(Omega, rho)
    w = np.asarray(v_i) - np.asarray(v_L) - R @ oxr
    omega = cross(q, w) / l
    G = (np.eye(3) - np.outer(q, q)) / nd
    Rh = R @ hat(rho)
    hq, hw = hat(q), hat(w)
    J = np.zeros((6, 18))
    # dq
    J[0:3, 0:3] = -G
    J[0:3, 6:9] = G @ Rh
    J[0:3, 12:15] = G
    # domega = (hat(q) dw - hat(w) dq) / l
    J[3:6, :] = -hw @ J[0:3, :] / l
    J[3:6, 3:6] += -hq / l
    J[3:6, 6:9] += hq @ R @ hat(oxr) / l
    J[3:6, 9:12] += hq @ Rh / l
    J[3:6, 15:18] += hq / l
    return q, omega, J


def cable_covariance(J: np.ndarray, P_trans: np.ndarray, P_att: np.ndarray, P_uav: np.ndarray) -> np.ndarray:
    """``J Sigma_e J^T`` (6 x 6, order q, omega) with ``Sigma_e = blockdiag(P_trans, P_att, P_uav)``
    (each 6 x 6: payload position-velocity, attitude-angular velocity, UAV position-velocity)."""
    out = J[:, 0:6] @ P_trans @ J[:, 0:6].T + J[:, 6:12] @ P_att @ J[:, 6:12].T + J[:, 12:18] @ P_uav @ J[:, 12:18].T
    return 0.5 * (out + out.T)


def bound(P: np.ndarray, k_sigma: float) -> float:
    """``k_sigma sqrt(largest eigenvalue of P)``: the radius of the ball that holds the
    ``k_sigma`` ellipsoid of ``P`` (same units as the square root of P's entries)."""
    return float(bounds(np.asarray(P)[None], k_sigma)[0])


def bounds(Ps: np.ndarray, k_sigma: float) -> np.ndarray:
    """:func:`bound` of each matrix of the stack ``Ps`` (m, 3, 3), in one LAPACK call."""
    return k_sigma * np.sqrt(np.maximum(np.linalg.eigvalsh(Ps)[:, -1], 0.0))
