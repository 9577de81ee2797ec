"""Payload controller: desired force F^d and moment M^d (eqs. 12-13) and the payload's
disturbance estimators (eqs. 25-26).

Corrected as in docs/paper/notes.md::

    F^d = m_L (-k_x e_x - k_v e_v + x_L^d'' + g e3) - Delta-bar_xL - sum_i Delta-bar_xi^par        (12)
    M^d = -Delta-bar_RL - k_R e_R - k_Omega e_Omega + hat(Omega_b^d) J_L Omega_b^d + J_L Omega_b^d'
          - sum_i hat(rho_i) R_L^T Delta-bar_xi^par                                             (13)

with ``Omega_b^d = R_L^T R^d Omega^d``, ``Omega_b^d' = R_L^T R^d Omega^d'`` (the printed form, as in
Lee 2018), ``e_x = x_L - x^d``, ``e_v = v_L - v^d``, ``e_R = ((R^d)^T R_L - R_L^T R^d)^vee / 2``
(body), ``e_Omega = Omega_L - Omega_b^d`` (body), and ``Delta-bar_xi^par = q_i q_i^T Delta-bar_xi``.

Why these signs: with ``u_i^par`` of eq. (11) the payload obeys exactly (docs/paper/notes.md)
``m_L (x_L'' + g e3) = Delta_xL + sum (mu_i + Delta_xi^par)`` and
``J Omega' + Omega x J Omega = Delta_RL + sum hat(rho_i) R^T (mu_i + Delta_xi^par)``; with
``mu_i = mu_i^d`` and perfect estimates the errors obey ``e_x'' = -k_x e_x - k_v e_v`` and Lee's
attitude error dynamics.

The allocator's step runs these equations in ``allocator_kernels.payload_wrench`` (with
``pd_feedback`` and ``attitude_errors``); :class:`PayloadController` holds what they need (the
payload estimators, the cap of the bounded PD) and :meth:`PayloadController.wrench` calls the same
kernel on its own (for tests and tools).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.system import SystemParams

from . import allocator_kernels as K
from .allocation import polygon_tangent
from .estimators import EulerEstimate
from .params import ControllerParams, cone_half_angle_for_split
from .trajectories import Reference


def _t(v) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _rows(m) -> tuple:
    return _t(m[0]), _t(m[1]), _t(m[2])


def attitude_errors(R: np.ndarray, Omega: np.ndarray, Rd: np.ndarray, Omega_d: np.ndarray,
                    Omega_d_dot: np.ndarray):
    """``e_R``, ``e_Omega``, ``Omega_b^d``, ``Omega_b^d'`` (all body frame; see module docstring)."""
    return tuple(np.array(v) for v in K.attitude_errors(_rows(R), _t(Omega), _rows(Rd), _t(Omega_d),
                                                        _t(Omega_d_dot)))


@dataclass
class PayloadErrors:
    """Tracking errors of one step: e_x, e_v [world], e_R, e_Omega [body]."""

    e_x: np.ndarray
    e_v: np.ndarray
    e_R: np.ndarray
    e_Omega: np.ndarray


class PayloadController:
    """Eqs. (12)-(13) with the payload estimators of eqs. (25)-(26) as state (``est_xL``,
    ``est_RL``) and ``a_cap`` [m/s^2], the horizontal cap of the bounded PD."""

    def __init__(self, system: SystemParams, params: ControllerParams):
        self.sys = system
        self.p = params
        lim = params.payload_limits
        sp = params.split
        tan_in = polygon_tangent(cone_half_angle_for_split(system.cone_half_angle, sp), sp.facets)
        self.a_cap = lim.accel_fraction * system.gravity * tan_in
        e = params.estimators
        clamp = e.clamp
        self.est_xL = EulerEstimate(3, e.max_xL if clamp else None)
        self.est_RL = EulerEstimate(3, e.max_RL if clamp else None)
        self.limited = False     # the bounded PD changed the feedback in the last wrench()

    def constants(self, PA: np.ndarray) -> None:
        """Write the payload controller's entries of the allocator kernels' ``PA``."""
        sys, p = self.sys, self.p
        g, lim, e = p.payload, p.payload_limits, p.estimators
        PA[K.A_ML], PA[K.A_G] = sys.payload_mass, sys.gravity
        J = np.array(sys.payload_inertia, dtype=float).reshape(3, 3)
        PA[K.A_J:K.A_J + 9] = J.ravel()
        PA[K.A_JINV:K.A_JINV + 9] = np.linalg.inv(J).ravel()
        PA[[K.A_KX, K.A_KV, K.A_KR, K.A_KW]] = g.k_x, g.k_v, g.k_R, g.k_Omega
        PA[[K.A_LIMITS, K.A_APPROACH, K.A_VMAX, K.A_MINFRAC, K.A_CAP]] = (
            lim.enabled, lim.approach_accel, lim.max_approach_speed, lim.min_fraction, self.a_cap)
        PA[[K.A_EST, K.A_GXL, K.A_GRL, K.A_CX, K.A_CR]] = e.enabled, e.gamma_xL, e.gamma_RL, e.c_x, e.c_R
        PA[K.A_MAXXL] = self.est_xL.max_norm if self.est_xL.max_norm is not None else np.inf
        PA[K.A_MAXRL] = self.est_RL.max_norm if self.est_RL.max_norm is not None else np.inf
        PA[K.A_HOLD_ON_CONSTRAINT] = e.hold_on_constraint

    def wrench(self, x, v, R, Omega, ref: Reference, par_force_sum: np.ndarray,
               par_moment_sum: np.ndarray):
        """F^d [N; world], M^d [N m; body] and the errors (the allocator kernel's
        ``payload_wrench`` with the current estimates).

        ``par_force_sum = sum_i Delta-bar_xi^par`` [world] and ``par_moment_sum = sum_i hat(rho_i)
        R^T Delta-bar_xi^par`` [body] come from the UAVs' estimates (the allocator computes them).
        """
        PA = np.zeros(K.A_SIZE)
        self.constants(PA)
        ref_buf = np.concatenate((ref.x, ref.v, ref.a, np.ravel(ref.R), ref.Omega, ref.Omega_dot)).astype(float)
        F, M, e_x, e_v, e_R, e_W, limited = K.payload_wrench(
            PA, _t(x), _t(v), _rows(R), _t(Omega), ref_buf, _t(self.est_xL.value), _t(self.est_RL.value),
            _t(par_force_sum), _t(par_moment_sum))
        self.limited = bool(limited)
        err = PayloadErrors(np.array(e_x), np.array(e_v), np.array(e_R), np.array(e_W))
        return np.array(F), np.array(M), err
