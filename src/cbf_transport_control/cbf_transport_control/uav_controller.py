"""UAV i's controller: cable tension and direction control with the conic-CBF safety filter.

One step, in order (eq. numbers of the paper, corrected as in docs/paper/notes.md):

1. ``a_i = x_L'' + g e3 + R_L hat(Omega_L)^2 rho_i - R_L hat(rho_i) Omega_L'`` (eq. 10 corrected),
   with the allocator's *predicted* ``x_L''``, ``Omega_L'`` (explicit; see ``allocator.py``).
2. ``mu_i = q q^T mu_i^d`` (18), ``u_par = mu_i - m l |omega|^2 q + m q q^T a_i`` (11).
3. ``q^d = mu^d / |mu^d|`` (19, no minus sign in this frame). If ``|mu^d| < 1e-6`` N the previous
   ``q^d`` is held (the direction is undefined; only the printed variant can get there).
4. ``(q^d)'``, ``(q^d)''`` from a filtered differentiator (:class:`QdDifferentiator`): each
   component of ``q^d`` drives a third-order low-pass ``w^3 / ((s + w)(s^2 + 2 zeta w s + w^2))``
   whose states are ``(z, z', z'')``, advanced exactly over the stamp interval with the input
   ramping linearly between its samples (first-order hold; transition matrix cached per
   interval); ``(q^d)' ~ z'``, ``(q^d)'' ~ z''``. Deterministic: it depends only on the stamps
   and the inputs. First step (or a stamp gap > 1 s): ``z = q^d``, ``z' = z'' = 0``.
5. ``omega^d = hat(q^d)(q^d)'`` (20 corrected), ``omega^d' = hat(q^d)(q^d)''`` (the derivative of
   20; ``hat((q^d)')(q^d)' = 0``).
6. ``e_q = hat(q^d) q``, ``e_omega = omega + hat(q)^2 omega^d``;
   ``u~_nom = -m l hat(q)(-k_q e_q - k_omega e_omega - (q . omega^d) q' - hat(q)^2 omega^d')
   - Delta-bar^perp`` (23), ``u_ff = -m hat(q)^2 a_i`` (22).
7. The safety filter (36): ``u~* = argmin |u~ - u~_nom|^2`` subject to the CBF row (``cbf.py``:
   ``hocbf`` or ``tilt``; the tilt barrier falls back to the HOCBF row if ``q_z <= 0``), and the
   thrust limits on the total ``u = u_par + u_ff + u~`` (``qp.py``). With the CBF off the nominal
   input is sent (clipped to the limits when they are enabled), status QP_DISABLED.
8. ``u_i = u_par + u_ff + u~*`` (37).
9. Eq. (27): the estimate ``Delta-bar_xi`` advances to the value of the next step, which goes out
   in ``ThrustCommand.disturbance_estimate`` (``estimators.rate_xi``, an Euler step over the stamp
   interval, clamped as ``estimators.EulerEstimate`` does). Held when the allocator says so
   (``hold_estimates``) or, with ``hold_on_constraint``, when this step's filter changed the
   nominal input.

Never NaN/inf: if any input is not finite, or the result is not finite, the *safe hold* input
``(m_i + m_L / N) g e3`` (this UAV's hover share, vertical; clipped to the limits) is sent with
status QP_SAFE_HOLD, and the estimate is not updated.

Stale inputs (the allocator silent for ``graph.peer_timeout``, see ``uav_node.py``):
:meth:`UavController.hold` sends the *hold on the current cable geometry* input
``u = m_i g e3 + T_h q_i - c m_i v_i`` with ``T_h = (m_L g / N) / max(q_i . e3, 0.5)`` (the
tension whose vertical part carries this UAV's hover share of the payload, along its cable),
damping ``c = HOLD_DAMPING`` on the UAV's own velocity (the team comes to rest where it is),
clipped to the thrust limits; status QP_SAFE_HOLD. With a non-finite cable state it is the
vertical safe hold above.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm  # with the module, not at the first step: the import takes 0.05-0.2 s

from cbf_transport_common.states import AllocatorCommand, CableState, PayloadState, SafetyStatus, ThrustCommand
from cbf_transport_common.system import SystemParams

from . import cbf as cbfmod
from .estimators import rate_xi
from .params import ControllerParams
from .qp import CbfQp


def _cross(a, b):
    """Cross product of two float triples (a tuple; numpy's cross costs ~10 us on 3-vectors)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class QdDifferentiator:
    """Third-order filtered differentiator of a 3-vector signal (see step 4 above).

    Each component of the input ``u`` drives ``z`` through ``w^3 / p(s)`` with
    ``p(s) = (s + w)(s^2 + 2 zeta w s + w^2)`` (a triple pole at ``-w`` for ``zeta = 1``), in
    companion form with the states ``(z, z', z'')``. Between two stamps the input is the straight
    line through its two samples (first-order hold), and the filter is advanced exactly over the
    interval (``expm`` of the companion matrix augmented with the ramp, cached per interval).
    Both choices matter at 200 Hz: with a zero-order hold the jumps of the staircase input reach
    ``z''`` through the third derivative and bias it by about ``w^3 |u'| dt^2``; with a
    second-order filter ``w^2 (u - z) - 2 zeta w z'`` carries the staircase directly. Lag
    ``(2 zeta + 1) / w``.
    """

    def __init__(self, bandwidth: float, damping: float):
        self.w = float(bandwidth)
        self.zeta = float(damping)
        self.reset()
        self._phi: dict[int, tuple] = {}

    def _transition(self, dt_ns: int) -> tuple:
        """Rows of exp(A dt) for the state (z, z', z'', u(t_{k-1}), du/dt) -> (z, z', z'')."""
        phi = self._phi.get(dt_ns)
        if phi is None:
            w, c = self.w, 2.0 * self.zeta + 1.0
            A = np.zeros((5, 5))
            A[0, 1] = A[1, 2] = 1.0
            A[2, :4] = [-w ** 3, -c * w * w, -c * w, w ** 3]
            A[3, 4] = 1.0
            m = expm(A * (dt_ns * 1e-9))
            phi = tuple(tuple(float(x) for x in m[r]) for r in range(3))
            if len(self._phi) > 64:
                self._phi.clear()
            self._phi[dt_ns] = phi
        return phi

    def reset(self) -> None:
        self.z: list[float] | None = None
        self.zd = [0.0, 0.0, 0.0]
        self.zdd = [0.0, 0.0, 0.0]
        self.u_prev = [0.0, 0.0, 0.0]
        self._last_ns: int | None = None

    def update(self, stamp_ns: int, u) -> tuple[list[float], list[float]]:
        """Advance to ``stamp_ns``, the input ramping to ``u`` (3 floats); return ``(z', z'')``."""
        if self.z is None or self._last_ns is None or stamp_ns - self._last_ns > 1_000_000_000:
            self.z = [float(u[0]), float(u[1]), float(u[2])]
            self.zd = [0.0, 0.0, 0.0]
            self.zdd = [0.0, 0.0, 0.0]
        elif stamp_ns > self._last_ns:
            dt = (stamp_ns - self._last_ns) * 1e-9
            p0, p1, p2 = self._transition(stamp_ns - self._last_ns)
            z, zd, zdd, up = self.z, self.zd, self.zdd, self.u_prev
            for j in range(3):
                s = (z[j], zd[j], zdd[j], up[j], (u[j] - up[j]) / dt)
                z[j] = p0[0] * s[0] + p0[1] * s[1] + p0[2] * s[2] + p0[3] * s[3] + p0[4] * s[4]
                zd[j] = p1[0] * s[0] + p1[1] * s[1] + p1[2] * s[2] + p1[3] * s[3] + p1[4] * s[4]
                zdd[j] = p2[0] * s[0] + p2[1] * s[1] + p2[2] * s[2] + p2[3] * s[3] + p2[4] * s[4]
        self.u_prev = [float(u[0]), float(u[1]), float(u[2])]
        self._last_ns = stamp_ns
        return self.zd, self.zdd


HOLD_DAMPING = 1.5     # [1/s] velocity damping of the hold input (UavController.hold)


class UavController:
    """UAV ``index`` (1-based): :meth:`step` maps one step's inputs to (ThrustCommand, SafetyStatus).

    The step computes in Python floats (3-vectors as tuples): numpy's per-call overhead on
    3-vectors would dominate its cost; OSQP gets numpy arrays only when it is called.
    """

    def __init__(self, index: int, system: SystemParams, params: ControllerParams):
        if not 1 <= index <= system.n:
            raise ValueError(f'UAV index must be in 1..{system.n}, got {index}')
        self.index = index
        self.sys = system
        self.p = params
        i = index - 1
        self.m = float(system.uav_mass[i])
        self.l = float(system.cable_length[i])
        self.ml = self.m * self.l
        self.rho = tuple(float(x) for x in system.attachment_points[i])
        self.g = float(system.gravity)
        self.m_L = float(system.payload_mass)
        self.cos_tc = math.cos(system.cone_half_angle)
        self.sin_tc = math.sin(system.cone_half_angle)
        c = params.cbf
        lim = params.thrust_limits
        self.limits = lim.enabled
        self.u_min = (-lim.xy_max, -lim.xy_max, lim.z_min)
        self.u_max = (lim.xy_max, lim.xy_max, lim.z_max)
        self.qp = CbfQp(params.qp, relaxation=c.relaxation, weight=c.relaxation_weight,
                        linear=c.relaxation_linear, limits=lim.enabled)
        self.diff = QdDifferentiator(params.qd_filter.bandwidth, params.qd_filter.damping)
        e = params.estimators
        self.est_max = e.max_xi if e.clamp else math.inf
        self.D = (0.0, 0.0, 0.0)            # Delta-bar_xi used at this step
        self._est_last_ns: int | None = None
        self.q_d = (0.0, 0.0, 1.0)
        share = (self.m + system.payload_mass / system.n) * self.g
        u_safe = np.array([0.0, 0.0, share])
        if self.limits:
            u_safe = np.clip(u_safe, self.u_min, self.u_max)
        self.u_safe = u_safe
        self.keep_last = False              # store intermediate values in self.last (tests)
        self.last: dict = {}

    # ------------------------------------------------------------------------------------
    def step(self, payload: PayloadState, cable: CableState, cmd: AllocatorCommand
             ) -> tuple[ThrustCommand, SafetyStatus]:
        stamp = cmd.stamp_ns
        q = cable.direction.tolist()
        om = cable.angular_velocity.tolist()
        R = payload.rotation.tolist()
        Om = payload.angular_velocity.tolist()
        mu_d = cmd.desired_cable_force.tolist()
        xdd = cmd.payload_acceleration.tolist()
        Omd = cmd.payload_angular_acceleration.tolist()
        e_x = cmd.position_error.tolist()
        e_v = cmd.velocity_error.tolist()
        e_R = cmd.attitude_error.tolist()
        e_W = cmd.angular_velocity_error.tolist()
        if not math.isfinite(sum(q) + sum(om) + sum(R[0]) + sum(R[1]) + sum(R[2]) + sum(Om) + sum(mu_d)
                             + sum(xdd) + sum(Omd) + sum(e_x) + sum(e_v) + sum(e_R) + sum(e_W)):
            return self._safe_hold(stamp, q, om)
        p = self.p
        m, ml = self.m, self.ml
        # 1-2: a_i, mu_i, u_par (eqs. 10, 18, 11)
        rho = self.rho
        w1 = _cross(Om, rho)
        w2v = _cross(Om, w1)
        w3 = _cross(rho, Omd)
        v = (w2v[0] - w3[0], w2v[1] - w3[1], w2v[2] - w3[2])
        a_i = (xdd[0] + _dot(R[0], v), xdd[1] + _dot(R[1], v), xdd[2] + self.g + _dot(R[2], v))
        qmu = _dot(q, mu_d)
        qa = _dot(q, a_i)
        ww = _dot(om, om)
        cpar = qmu - ml * ww + m * qa
        # u_known = u_par + u_ff = q (qmu - m l |w|^2 + m qa) + m (a_i - q qa)
        uk = tuple(q[j] * cpar + m * (a_i[j] - q[j] * qa) for j in range(3))
        # 3-5: q^d and its derivatives
        nmu = math.sqrt(_dot(mu_d, mu_d))
        if nmu > 1e-6:
            self.q_d = (mu_d[0] / nmu, mu_d[1] / nmu, mu_d[2] / nmu)
        qd = self.q_d
        qd_dot, qd_ddot = self.diff.update(stamp, qd)
        w_d = _cross(qd, qd_dot)
        w_d_dot = _cross(qd, qd_ddot)
        # 6: errors and the nominal input (eq. 23)
        e_q = _cross(qd, q)
        qwd = _dot(q, w_d)
        e_w = tuple(om[j] - (w_d[j] - q[j] * qwd) for j in range(3))
        q_dot = _cross(om, q)
        qwdd = _dot(q, w_d_dot)
        kq, kw = p.cable.k_q, p.cable.k_omega
        X = tuple(-kq * e_q[j] - kw * e_w[j] - qwd * q_dot[j] + (w_d_dot[j] - q[j] * qwdd)
                  for j in range(3))
        qX = _cross(q, X)
        D = self.D
        qD = _dot(q, D)
        un = tuple(-ml * qX[j] - (D[j] - q[j] * qD) for j in range(3))
        # 7: safety filter
        c = p.cbf
        a_np, b0, bnd = self._row(q, om)
        b = b0 - bnd
        a_row = a_np.tolist()
        slack = 0.0
        t_solve = 0.0
        if self.limits:
            lo = tuple(self.u_min[j] - uk[j] for j in range(3))
            hi = tuple(self.u_max[j] - uk[j] for j in range(3))
        if c.enabled:
            inside = _dot(a_row, un) <= b and (not self.limits or all(
                lo[j] <= un[j] <= hi[j] for j in range(3)))
            if inside and self.qp.skip:
                ut = un
                status = SafetyStatus.QP_SOLVED
            else:
                res = self.qp.solve(np.array(un), a_np, b, np.array(lo) if self.limits else None,
                                    np.array(hi) if self.limits else None)
                ut, slack, status, t_solve = res.u.tolist(), res.slack, res.status, res.solve_time
        else:
            ut = tuple(min(max(un[j], lo[j]), hi[j]) for j in range(3)) if self.limits else un
            status = SafetyStatus.QP_DISABLED
        u = [uk[0] + ut[0], uk[1] + ut[1], uk[2] + ut[2]]
        if not math.isfinite(u[0] + u[1] + u[2]):
            return self._safe_hold(stamp, q, om)
        dx, dy, dz = ut[0] - un[0], ut[1] - un[1], ut[2] - un[2]
        corr = math.sqrt(dx * dx + dy * dy + dz * dz)
        active = corr > 1e-9
        # 9: eq. (27) -- the estimate of the next step
        e = p.estimators
        D_next = D
        last = self._est_last_ns
        h_est = (stamp - last) * 1e-9 if last is not None and stamp > last else 0.0
        if last is None or stamp > last:
            self._est_last_ns = stamp
        if e.enabled and h_est > 0.0 and not (cmd.hold_estimates or (e.hold_on_constraint and active)):
            r = rate_xi(e.gamma_xi, self.m_L, self.m, self.l, q, R, rho, e_x, e_v, e_R, e_W, e_q, e_w,
                        e.c_x, e.c_R, e.c_q)
            Dn = [D[j] + h_est * r[j] for j in range(3)]
            nD = math.sqrt(_dot(Dn, Dn))
            if nD > self.est_max:
                Dn = [x * (self.est_max / nD) for x in Dn]
            if math.isfinite(nD):
                D_next = tuple(Dn)
        self.D = D_next
        h = q[2] - self.cos_tc
        hdot = om[0] * q[1] - om[1] * q[0]
        if self.keep_last:
            self.last = dict(u_nom=np.array(un), u_tilde=np.array(ut), u_known=np.array(uk),
                             q_d=np.array(qd), omega_d=np.array(w_d), omega_d_dot=np.array(w_d_dot),
                             e_q=np.array(e_q), e_omega=np.array(e_w), a_i=np.array(a_i),
                             row=(a_np, b0, bnd), D_used=np.array(D))
        thrust = ThrustCommand(stamp, self.index, np.array(u), np.array(D_next), bool(active))
        safety = SafetyStatus(stamp, self.index, h, hdot, b - _dot(a_row, ut), slack,
                              active, status, t_solve, corr)
        return thrust, safety

    def _row(self, q, om):
        c = self.p.cbf
        if c.barrier == 'tilt' and q[2] > 0.0:
            return cbfmod.tilt_row(q, om, self.m, self.l, c.tilt_horizon, c.tilt_rate, self.sin_tc,
                                   c.delta, c.bound)
        return cbfmod.hocbf_row(q, om, self.m, self.l, c.alpha, c.beta, self.cos_tc, c.delta, c.bound)

    def hold(self, stamp: int, cable: CableState) -> tuple[ThrustCommand, SafetyStatus]:
        """The hold-on-current-geometry input for stale inputs (see the module docstring)."""
        q = np.asarray(cable.direction, dtype=float)
        om = np.asarray(cable.angular_velocity, dtype=float)
        v = np.asarray(cable.uav_velocity, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(om))):
            return self._safe_hold(stamp, q, om)
        t_h = self.m_L * self.g / self.sys.n / max(float(q[2]), 0.5)
        u = np.array([0.0, 0.0, self.m * self.g]) + t_h * q - HOLD_DAMPING * self.m * v
        if self.limits:
            u = np.clip(u, self.u_min, self.u_max)
        h = float(q[2]) - self.cos_tc
        hd = float(om[0] * q[1] - om[1] * q[0])
        thrust = ThrustCommand(stamp, self.index, u, np.array(self.D), True)
        safety = SafetyStatus(stamp, self.index, h, hd, 0.0, 0.0, True, SafetyStatus.QP_SAFE_HOLD, 0.0, 0.0)
        return thrust, safety

    def _safe_hold(self, stamp: int, q, om) -> tuple[ThrustCommand, SafetyStatus]:
        try:
            h = float(q[2]) - self.cos_tc
            hd = float(om[0] * q[1] - om[1] * q[0])
        except (TypeError, IndexError, ValueError):
            h, hd = -2.0, 0.0
        h = h if math.isfinite(h) else -2.0
        hd = hd if math.isfinite(hd) else 0.0
        thrust = ThrustCommand(stamp, self.index, self.u_safe.copy(), np.array(self.D), True)
        safety = SafetyStatus(stamp, self.index, h, hd, 0.0, 0.0, True, SafetyStatus.QP_SAFE_HOLD, 0.0, 0.0)
        return thrust, safety


__all__ = ['UavController', 'QdDifferentiator']
