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

from . import allocator_kernels as AK
from . import uav_kernels as UK


def _t(v) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def rate_xL(gamma: float, m_L: float, e_x: np.ndarray, e_v: np.ndarray, c_x: float) -> np.ndarray:
    """Eq. (25) [N/s; world] (``allocator_kernels.rate_xL``, which the allocator's step runs)."""
    return np.array(AK.rate_xL(float(gamma), float(m_L), _t(e_x), _t(e_v), float(c_x)))


def rate_RL(gamma: float, e_R: np.ndarray, e_Omega: np.ndarray, c_R: float) -> np.ndarray:
    """Eq. (26) [N m/s; body] (``allocator_kernels.rate_RL``)."""
    return np.array(AK.rate_RL(float(gamma), _t(e_R), _t(e_Omega), float(c_R)))


def rate_xi(gamma: float, m_L: float, m_i: float, l_i: float, q, R, rho, e_x, e_v, e_R, e_Omega,
            e_q, e_omega, c_x: float, c_R: float, c_q: float) -> tuple[float, float, float]:
    """Eq. (27) [N/s; world]: ``gamma q q^T ((e_v + c_x e_x) / m_L - R hat(rho) (e_Omega + c_R e_R))
    - gamma / (m_i l_i) hat(q) (e_omega + c_q e_q)`` on 3-sequences (``R`` by rows)
    (``uav_kernels.rate_xi``, which the UAV's step runs)."""
    return UK.rate_xi(float(gamma), float(m_L), float(m_i), float(l_i), _t(q), _t(R[0]), _t(R[1]), _t(R[2]),
                      _t(rho), _t(e_x), _t(e_v), _t(e_R), _t(e_Omega), _t(e_q), _t(e_omega), float(c_x),
                      float(c_R), float(c_q))


class EulerEstimate:
    """One disturbance estimate integrated on the stamps (see the module docstring).

    Parameters:
        dim: size of the estimate (3).
        max_norm: radius of the clamp (``None`` or ``inf``: no clamp).

    The value is ``value`` (float64, updated in place) and its last stamp is in ``si`` (int64:
    has one, the stamp [ns]); ``allocator_kernels.euler_advance`` advances them (here and inside
    the allocator's step, which is given these buffers).
    """

    def __init__(self, dim: int = 3, max_norm: float | None = None):
        self.value = np.zeros(dim)
        self.max_norm = None if max_norm is None or not math.isfinite(max_norm) else float(max_norm)
        self.si = np.zeros(2, dtype=np.int64)

    def reset(self, value: np.ndarray | None = None) -> None:
        self.value[:] = 0.0 if value is None else np.asarray(value, dtype=float)
        self.si[:] = 0

    def interval(self, stamp_ns: int) -> float:
        """``t_k - t_{k-1}`` [s] (0 at the first call or for a repeated/older stamp)."""
        if not self.si[0] or stamp_ns <= int(self.si[1]):
            return 0.0
        return (stamp_ns - int(self.si[1])) * 1e-9

    def advance(self, stamp_ns: int, rate: np.ndarray, hold: bool) -> np.ndarray:
        """Return ``D_{k+1}`` (and store it) from ``D_k``, the rate of step k and the interval."""
        AK.euler_advance(self.value, self.si, int(stamp_ns), np.asarray(rate, dtype=float), bool(hold),
                         math.inf if self.max_norm is None else self.max_norm)
        return self.value.copy()
