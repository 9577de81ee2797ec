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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import vee
from cbf_transport_common.system import SystemParams

from .allocation import polygon_tangent
from .estimators import EulerEstimate, rate_RL, rate_xL
from .params import ControllerParams, cone_half_angle_for_split
from .trajectories import Reference


def attitude_errors(R: np.ndarray, Omega: np.ndarray, Rd: np.ndarray, Omega_d: np.ndarray,
                    Omega_d_dot: np.ndarray):
    """``e_R``, ``e_Omega``, ``Omega_b^d``, ``Omega_b^d'`` (all body frame; see module docstring)."""
    RtRd = R.T @ Rd
    e_R = 0.5 * vee(Rd.T @ R - RtRd)
    wd = RtRd @ Omega_d
    return e_R, Omega - wd, wd, RtRd @ Omega_d_dot


@dataclass
class PayloadErrors:
    """Tracking errors of one step: e_x, e_v [world], e_R, e_Omega [body]."""

    e_x: np.ndarray
    e_v: np.ndarray
    e_R: np.ndarray
    e_Omega: np.ndarray


class PayloadController:
    """Eqs. (12)-(13) with the payload estimators of eqs. (25)-(26) as state."""

    def __init__(self, system: SystemParams, params: ControllerParams):
        self.sys = system
        self.p = params
        self.m_L = system.payload_mass
        self.J = np.array(system.payload_inertia, dtype=float)
        self.rho = np.array(system.attachment_points, dtype=float)
        self.g_e3 = np.array([0.0, 0.0, system.gravity])
        lim = params.payload_limits
        sp = params.split
        tan_in = polygon_tangent(cone_half_angle_for_split(system.cone_half_angle, sp), sp.facets)
        self.a_cap = lim.accel_fraction * system.gravity * tan_in
        e = params.estimators
        clamp = e.clamp
        self.est_xL = EulerEstimate(3, e.max_xL if clamp else None)
        self.est_RL = EulerEstimate(3, e.max_RL if clamp else None)
        self.limited = False     # the bounded PD changed the feedback this step (anti-windup)

    def errors(self, x, v, R, Omega, ref: Reference) -> tuple[PayloadErrors, np.ndarray, np.ndarray]:
        e_R, e_W, wd, wd_dot = attitude_errors(R, Omega, ref.R, ref.Omega, ref.Omega_dot)
        return PayloadErrors(x - ref.x, v - ref.v, e_R, e_W), wd, wd_dot

    def wrench(self, x, v, R, Omega, ref: Reference, par_force_sum: np.ndarray,
               par_moment_sum: np.ndarray):
        """F^d [N; world], M^d [N m; body] and the errors.

        ``par_force_sum = sum_i Delta-bar_xi^par`` [world] and ``par_moment_sum = sum_i hat(rho_i)
        R^T Delta-bar_xi^par`` [body] come from the UAVs' estimates (the allocator computes them).
        """
        g = self.p.payload
        err, wd, wd_dot = self.errors(x, v, R, Omega, ref)
        F = (self.m_L * (self.feedback(err.e_x, err.e_v, ref.a) + ref.a + self.g_e3)
             - self.est_xL.value - par_force_sum)
        Jw = self.J @ wd
        wxJw = np.array([wd[1] * Jw[2] - wd[2] * Jw[1], wd[2] * Jw[0] - wd[0] * Jw[2],
                         wd[0] * Jw[1] - wd[1] * Jw[0]])             # hat(Omega_b^d) J Omega_b^d
        M = (-self.est_RL.value - g.k_R * err.e_R - g.k_Omega * err.e_Omega + wxJw
             + self.J @ wd_dot - par_moment_sum)
        return F, M, err

    def feedback(self, e_x: np.ndarray, e_v: np.ndarray, a_d: np.ndarray) -> np.ndarray:
        """The PD part of eq. (12) per unit mass [m/s^2]: ``-k_x e_x - k_v e_v``, or its bounded
        form (``params.PayloadLimits``) in the robust variant."""
        g = self.p.payload
        lim = self.p.payload_limits
        self.limited = False
        if not lim.enabled:
            return -g.k_x * e_x - g.k_v * e_v
        # desired approach velocity -y(e_x): linear (k_x / k_v) e_x near the reference, the
        # braking curve sqrt(2 A (|e| - d/2)) beyond d = A / (k_x / k_v)^2, at most V
        pg = g.k_x / g.k_v
        ne = math.sqrt(float(e_x @ e_x))
        d_lin = lim.approach_accel / (pg * pg)
        if ne > d_lin:
            speed = math.sqrt(2.0 * lim.approach_accel * (ne - 0.5 * d_lin))
            y = e_x * (min(speed, lim.max_approach_speed) / ne)
            self.limited = True
        else:
            y = e_x * pg
            if pg * ne > lim.max_approach_speed:
                y *= lim.max_approach_speed / (pg * ne)
                self.limited = True
        a = -g.k_v * (e_v + y)
        # keep the total horizontal demand |a_d,xy + s a_xy| inside the cap (largest s in [0, 1])
        cap = self.a_cap
        dx, dy = float(a_d[0]), float(a_d[1])
        fx, fy = float(a[0]), float(a[1])
        ff = fx * fx + fy * fy
        if ff > 0.0 and (dx + fx) ** 2 + (dy + fy) ** 2 > cap * cap:
            df = dx * fx + dy * fy
            disc = df * df - ff * (dx * dx + dy * dy - cap * cap)
            s = (-df + math.sqrt(disc)) / ff if disc > 0.0 else 0.0
            s = min(max(s, lim.min_fraction * cap / math.sqrt(ff)), 1.0)
            a[:2] *= s
            self.limited = True
        return a

    def update_estimates(self, stamp_ns: int, err: PayloadErrors, hold: bool) -> None:
        """Eqs. (25)-(26): advance the payload estimates to the value of the next step."""
        e = self.p.estimators
        if not e.enabled:
            return
        self.est_xL.advance(stamp_ns, rate_xL(e.gamma_xL, self.m_L, err.e_x, err.e_v, e.c_x), hold)
        self.est_RL.advance(stamp_ns, rate_RL(e.gamma_RL, err.e_R, err.e_Omega, e.c_R), hold)
