"""The per-body Kalman filters: a linear one for a position, velocity and acceleration bias, an
error-state (multiplicative) one for an attitude, angular velocity and angular acceleration bias
on SO(3).

Each holds a mean and a 9 x 9 covariance, order (position-like, rate, bias). The model of one
body, per axis::

    p' = v,   v' = a_model + b + w_a,   b' = w_b

``a_model`` is the acceleration the coupled payload-and-cables model gives under the commands
(``predictor.py`` integrates it for the **mean**), ``b`` a slowly varying acceleration the model
does not know (the disturbances, mostly; a random walk of density ``sigma_b``), ``w_a`` white
(density ``sigma_a``). :meth:`predict_covariance` grows the covariance over ``dt`` by::

    F = [[I, dt I, dt^2/2 I], [0, I, dt I], [0, 0, I]]
    Q = sigma_a^2 [[dt^3/3, dt^2/2, 0], [dt^2/2, dt, 0], [0, 0, 0]]
        + sigma_b^2 [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]

(each entry times I; for the attitude ``F[0:3, 0:3] = exp(-hat(Omega) dt)``: the body-frame error
of ``R = R^ exp(hat(dtheta))`` rotates with the body), and :meth:`add_bias` moves the mean by
the bias over ``dt`` (``p += b dt^2/2``, ``v += b dt``) after the model's prediction. Updates
(a measured position or attitude, ``H = [I 0 0]``) are Joseph-form.

The translation filter's axes do not interact: ``F``, ``Q``, ``H`` and the measurement noise are
the same 3 x 3 on each axis (``kron(., I3)``), so from a covariance of that form (its first
frame's) its 9 x 9 covariance stays ``kron(C, I3)``: it keeps the 3 x 3 ``C`` (position,
velocity, bias of one axis) and does each step in 3 x 3 (``P`` gives the 9 x 9 when asked).

Attitude error convention: ``R_true = R^ exp(hat(dtheta))``, ``dtheta`` a body-frame rotation vector
[rad]; a measured attitude ``R_m`` gives the residual ``log(R^^T R_m)``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from cbf_transport_common.geometry import expm_so3, vee


def log_so3(r: np.ndarray) -> np.ndarray:
    """The rotation vector ``w`` with ``expm_so3(w) = r`` (|w| <= pi) [rad]."""
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    angle = math.acos(c)
    skew = vee(r - r.T)
    if angle < 1e-6:
        return 0.5 * skew * (1.0 + angle * angle / 6.0)
    if angle > math.pi - 1e-6:         # near pi: the axis from the symmetric part
        b = 0.5 * (r + np.eye(3))
        k = int(np.argmax(np.diag(b)))
        axis = b[:, k] / math.sqrt(max(b[k, k], 1e-300))
        if float(axis @ skew) < 0.0:
            axis = -axis
        return axis * angle
    return skew * (angle / (2.0 * math.sin(angle)))


_EYE3, _EYE9 = np.eye(3), np.eye(9)


@functools.lru_cache(maxsize=512)
def _transition(dt: float) -> np.ndarray:
    """F of the module docstring (read-only: one array per ``dt``, the same few recur)."""
    F = np.eye(9)
    for k in range(3):
        F[k, 3 + k] = F[3 + k, 6 + k] = dt
        F[k, 6 + k] = 0.5 * dt * dt
    F.flags.writeable = False
    return F


@functools.lru_cache(maxsize=512)
def _transition_axis(dt: float) -> np.ndarray:
    """F of one axis (3 x 3; read-only, cached as :func:`_transition`)."""
    f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    f.flags.writeable = False
    return f


@functools.lru_cache(maxsize=512)
def _process_axis(dt: float, sigma_a: float, sigma_b: float) -> np.ndarray:
    """Q of one axis (3 x 3; read-only, cached as :func:`_transition`)."""
    a, b = sigma_a * sigma_a, sigma_b * sigma_b
    d2, d3, d4, d5 = dt * dt, dt ** 3, dt ** 4, dt ** 5
    m = np.array([[a * d3 / 3.0 + b * d5 / 20.0, a * d2 / 2.0 + b * d4 / 8.0, b * d3 / 6.0],
                  [a * d2 / 2.0 + b * d4 / 8.0, a * dt + b * d3 / 3.0, b * d2 / 2.0],
                  [b * d3 / 6.0, b * d2 / 2.0, b * dt]])
    m.flags.writeable = False
    return m


@functools.lru_cache(maxsize=512)
def _process(dt: float, sigma_a: float, sigma_b: float) -> np.ndarray:
    """Q of the module docstring (read-only, cached as :func:`_transition`)."""
    Q = np.kron(_process_axis(dt, sigma_a, sigma_b), _EYE3)
    Q.flags.writeable = False
    return Q


def _update(P: np.ndarray, y: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The correction ``K y`` (9,), the Joseph-form covariance and the normalised innovation
    squared, for ``H = [I 0 0]`` and measurement noise ``r I``."""
    S_inv = np.linalg.inv(P[0:3, 0:3] + r * _EYE3)      # 3 x 3, symmetric positive definite
    K = P[:, 0:3] @ S_inv
    A = _EYE9.copy()
    A[:, 0:3] -= K
    out = A @ P @ A.T + r * (K @ K.T)
    return K @ y, 0.5 * (out + out.T), float(y @ S_inv @ y)


class _BodyFilter:
    """What both filters hold alike: the noise densities ``sigma_a``, ``sigma_b`` and copies."""

    def __init__(self, sigma_a: float, sigma_b: float):
        self.sigma_a, self.sigma_b = float(sigma_a), float(sigma_b)

    def copy(self):
        """A copy that shares the arrays: no method changes an array in place (each assigns a new
        one), so the copy and the original evolve independently."""
        out = object.__new__(type(self))
        out.__dict__.update(self.__dict__)
        return out


class TranslationFilter(_BodyFilter):
    """Position ``x`` [m; world], velocity ``v`` [m/s; world] and acceleration bias ``b``
    [m/s^2; world] of one body; ``C`` (3 x 3) the covariance of one axis's (position, velocity,
    bias), the same on every axis (module docstring), ``P`` the 9 x 9 ``kron(C, I3)``;
    ``sigma_a`` [m/s^2/sqrt(Hz)] and ``sigma_b`` [m/s^3/sqrt(Hz)] the noise densities.

    ``P`` given (9 x 9) must be of that form: the same 3 x 3 on each axis, no cross-axis terms."""

    def __init__(self, x: np.ndarray, v: np.ndarray, b: np.ndarray, P: np.ndarray, sigma_a: float, sigma_b: float):
        super().__init__(sigma_a, sigma_b)
        P = np.array(P, dtype=float).reshape(9, 9)
        C = P[0::3, 0::3].copy()
        if not np.allclose(P, np.kron(C, _EYE3), rtol=1e-12, atol=1e-300):
            raise ValueError('TranslationFilter: P must be kron(C, I3), the same 3 x 3 covariance on every axis '
                             f'and none between axes (the filter keeps one axis); got\n{P}')
        self.C = C
        self.x = np.array(x, dtype=float).reshape(3)
        self.v = np.array(v, dtype=float).reshape(3)
        self.b = np.array(b, dtype=float).reshape(3)

    @property
    def P(self) -> np.ndarray:
        """The 9 x 9 covariance of ``(x, v, b)``: ``kron(C, I3)`` (a new array)."""
        return np.kron(self.C, _EYE3)

    def predict_covariance(self, dt: float) -> None:
        """``C <- f C f^T + q`` over ``dt`` [s] (one axis of ``P <- F P F^T + Q``; the mean is
        set by the caller)."""
        f = _transition_axis(dt)
        self.C = f @ self.C @ f.T + _process_axis(dt, self.sigma_a, self.sigma_b)

    def add_bias(self, dt: float) -> None:
        """Move the mean by the bias over ``dt`` [s]: ``x += b dt^2/2``, ``v += b dt``."""
        self.x = self.x + 0.5 * dt * dt * self.b
        self.v = self.v + dt * self.b

    def update(self, z: np.ndarray, std: float) -> float:
        """Fuse a measured position ``z`` [m] of noise ``std`` per axis [m] (one scalar Kalman
        update per axis, the same gain on each; Joseph form); returns the normalised innovation
        squared ``y^T S^-1 y`` (for checks)."""
        r = std * std
        C = self.C
        y = np.asarray(z, dtype=float).reshape(3) - self.x
        s = float(C[0, 0]) + r
        k = C[:, 0] / s
        self.x = self.x + k[0] * y
        self.v = self.v + k[1] * y
        self.b = self.b + k[2] * y
        A = _EYE3.copy()
        A[:, 0] -= k
        out = A @ C @ A.T + r * np.outer(k, k)
        self.C = 0.5 * (out + out.T)
        return float(y @ y) / s


class AttitudeFilter(_BodyFilter):
    """Attitude ``R`` (body -> world), angular velocity ``Omega`` [rad/s; body] and angular
    acceleration bias ``beta`` [rad/s^2; body] of the payload, covariance ``P`` (9 x 9) of the
    error ``(dtheta, dOmega, dbeta)`` (module docstring); ``sigma_a`` [rad/s^2/sqrt(Hz)],
    ``sigma_b`` [rad/s^3/sqrt(Hz)]."""

    def __init__(self, R: np.ndarray, Omega: np.ndarray, beta: np.ndarray, P: np.ndarray, sigma_a: float,
                 sigma_b: float):
        super().__init__(sigma_a, sigma_b)
        self.P = np.array(P, dtype=float).reshape(9, 9)
        self.R = np.array(R, dtype=float).reshape(3, 3)
        self.Omega = np.array(Omega, dtype=float).reshape(3)
        self.beta = np.array(beta, dtype=float).reshape(3)

    def predict_covariance(self, dt: float) -> None:
        """``P <- F P F^T + Q`` over ``dt`` [s] with ``F`` at the current ``Omega`` (the body-frame
        attitude error rotates with the body; the mean is set by the caller)."""
        F = _transition(dt).copy()
        F[0:3, 0:3] = expm_so3(-self.Omega * dt)
        self.P = F @ self.P @ F.T + _process(dt, self.sigma_a, self.sigma_b)

    def add_bias(self, dt: float) -> None:
        """Move the mean by the bias over ``dt`` [s]: ``R <- R exp(hat(beta dt^2/2))``,
        ``Omega += beta dt``."""
        self.R = self.R @ expm_so3(0.5 * dt * dt * self.beta)
        self.Omega = self.Omega + dt * self.beta

    def update(self, R_meas: np.ndarray, std: float) -> float:
        """Fuse a measured attitude ``R_meas`` of noise ``std`` per axis [rad]; returns the
        normalised innovation squared."""
        dx, self.P, nis = _update(self.P, log_so3(self.R.T @ np.asarray(R_meas, dtype=float).reshape(3, 3)),
                                  std * std)
        self.R = self.R @ expm_so3(dx[0:3])
        self.Omega = self.Omega + dx[3:6]
        self.beta = self.beta + dx[6:9]
        return nis
