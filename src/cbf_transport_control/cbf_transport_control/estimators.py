"""Integral-action disturbance estimators, eqs. (25)-(27).

Read as in docs/paper/notes.md: the printed ``Delta'`` is the rate of the **estimate** ``Delta-bar``::

    Delta-bar_xL' = gamma_xL / m_L (e_v + c_x e_x)                                     (25)
    Delta-bar_RL' = gamma_RL (e_Omega + c_R e_R)                             [body]    (26)
    Delta-bar_xi' = gamma_xi q q^T ((e_v + c_x e_x) / m_L - R_L hat(rho_i)(e_Omega + c_R e_R))
                    - gamma_xi / (m_i l_i) hat(q)(e_omega + c_q e_q)                   (27)

The signs follow from the Lyapunov argument of Lee (2018) in this frame: the estimation error
``Delta - Delta-bar`` enters the payload's translational error as ``(Delta_xL + sum Delta_xi^par)/m_L``,
the attitude error through ``Delta_RL + sum hat(rho_i) R^T Delta_xi^par`` and the cable's through
``hat(q)(Delta_xi)/(m l)`` (eq. 24 with the ``-Delta-bar^perp`` of eq. 23); each rate cancels the
corresponding cross term (e.g. ``(e_omega + c_q e_q) . hat(q) D = -D . hat(q)(e_omega + c_q e_q)``).

Time stepping (explicit Euler on the stamps): the value used at step k is ``D_k``; the step
computes the rate from the errors of step k and returns ``D_{k+1} = D_k + h_k rate_k`` with
``h_k = t_k - t_{k-1}`` the last stamp interval (in lockstep the period is fixed, so this is the
interval to the next step; at the first step ``h = 0``: no update). ``D_{k+1}`` is what
``ThrustCommand.disturbance_estimate`` carries, so the UAV and the allocator use the same value
at step k+1. Anti-windup: ``hold=True`` skips the update (the value is carried over unchanged).
Optional clamp: the result is projected onto the ball of radius ``max_norm``.
"""

from __future__ import annotations

import math

import numpy as np


def rate_xL(gamma: float, m_L: float, e_x: np.ndarray, e_v: np.ndarray, c_x: float) -> np.ndarray:
    """Eq. (25) [N/s; world]."""
    return (e_v + c_x * e_x) * (gamma / m_L)


def rate_RL(gamma: float, e_R: np.ndarray, e_Omega: np.ndarray, c_R: float) -> np.ndarray:
    """Eq. (26) [N m/s; body]."""
    return (e_Omega + c_R * e_R) * gamma


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def rate_xi(gamma: float, m_L: float, m_i: float, l_i: float, q, R, rho, e_x, e_v, e_R, e_Omega,
            e_q, e_omega, c_x: float, c_R: float, c_q: float) -> tuple[float, float, float]:
    """Eq. (27) [N/s; world]: ``gamma q q^T ((e_v + c_x e_x) / m_L - R hat(rho) (e_Omega + c_R e_R))
    - gamma / (m_i l_i) hat(q) (e_omega + c_q e_q)``. Written in floats on 3-sequences (``R`` by
    rows), as the UAV's step calls it once per control period."""
    t = _cross(rho, (e_Omega[0] + c_R * e_R[0], e_Omega[1] + c_R * e_R[1], e_Omega[2] + c_R * e_R[2]))
    lin = tuple((e_v[j] + c_x * e_x[j]) / m_L - _dot(R[j], t) for j in range(3))
    ql = gamma * _dot(q, lin)
    r2 = _cross(q, tuple(e_omega[j] + c_q * e_q[j] for j in range(3)))
    k2 = gamma / (m_i * l_i)
    return tuple(q[j] * ql - r2[j] * k2 for j in range(3))


class EulerEstimate:
    """One disturbance estimate integrated on the stamps (see the module docstring).

    Parameters:
        dim: size of the estimate (3).
        max_norm: radius of the clamp (``None`` or ``inf``: no clamp).
    """

    def __init__(self, dim: int = 3, max_norm: float | None = None):
        self.value = np.zeros(dim)
        self.max_norm = None if max_norm is None or not math.isfinite(max_norm) else float(max_norm)
        self._last_ns: int | None = None

    def reset(self, value: np.ndarray | None = None) -> None:
        self.value = np.zeros_like(self.value) if value is None else np.array(value, dtype=float)
        self._last_ns = None

    def interval(self, stamp_ns: int) -> float:
        """``t_k - t_{k-1}`` [s] (0 at the first call or for a repeated/older stamp)."""
        if self._last_ns is None or stamp_ns <= self._last_ns:
            return 0.0
        return (stamp_ns - self._last_ns) * 1e-9

    def advance(self, stamp_ns: int, rate: np.ndarray, hold: bool) -> np.ndarray:
        """Return ``D_{k+1}`` (and store it) from ``D_k``, the rate of step k and the interval."""
        h = self.interval(stamp_ns)
        if self._last_ns is None or stamp_ns > self._last_ns:
            self._last_ns = stamp_ns
        if hold or h == 0.0 or not np.all(np.isfinite(rate)):
            return self.value
        new = self.value + rate * h
        if self.max_norm is not None:
            n = math.sqrt(float(new @ new))
            if n > self.max_norm:
                new *= self.max_norm / n
        self.value = new
        return new
