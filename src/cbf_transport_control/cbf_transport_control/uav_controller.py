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

Steps 1-9 run in the compiled kernels of ``uav_kernels.py`` (``uav_begin``: steps 1-7 up to the
QP; ``uav_end``: steps 8-9), OSQP in between when the nominal input violates the row or the box.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm  # with the module, not at the first step: the import takes 0.05-0.2 s

from cbf_transport_common.observation import layout
from cbf_transport_common.states import AllocatorCommand, CableState, PayloadState, SafetyStatus, ThrustCommand
from cbf_transport_common.system import SystemParams

from . import uav_kernels as K
from .params import ControllerParams
from .qp import CbfQp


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

    The state is in ``s`` (z, z', z'', the last input: float64 (12,)) and ``si`` (int64: has it
    run, its last stamp [ns]); ``uav_kernels.qd_advance`` advances it (here and inside the UAV's
    step, which is given these buffers and :meth:`transition_for`).
    """

    def __init__(self, bandwidth: float, damping: float, s: np.ndarray | None = None,
                 si: np.ndarray | None = None):
        self.w = float(bandwidth)
        self.zeta = float(damping)
        self._phi: dict[int, np.ndarray] = {}
        self._phi_unused = np.zeros(15)
        self.s = np.zeros(12) if s is None else s
        self.si = np.zeros(2, dtype=np.int64) if si is None else si
        self.reset()

    def _transition(self, dt_ns: int) -> np.ndarray:
        """Rows 0-2 of exp(A dt) for the state (z, z', z'', u(t_{k-1}), du/dt), row-major (15,)."""
        phi = self._phi.get(dt_ns)
        if phi is None:
            w, c = self.w, 2.0 * self.zeta + 1.0
            A = np.zeros((5, 5))
            A[0, 1] = A[1, 2] = 1.0
            A[2, :4] = [-w ** 3, -c * w * w, -c * w, w ** 3]
            A[3, 4] = 1.0
            phi = np.ascontiguousarray(expm(A * (dt_ns * 1e-9))[:3].ravel())
            if len(self._phi) > 64:
                self._phi.clear()
            self._phi[dt_ns] = phi
        return phi

    def transition_for(self, stamp_ns: int) -> np.ndarray:
        """The transition :func:`uav_kernels.qd_advance` needs to advance to ``stamp_ns``."""
        si = self.si
        if si[0]:
            dt = stamp_ns - int(si[1])
            if 0 < dt <= 1_000_000_000:
                return self._transition(dt)
        return self._phi_unused

    def reset(self) -> None:
        self.s[:] = 0.0
        self.si[:] = 0

    def update(self, stamp_ns: int, u) -> tuple[list[float], list[float]]:
        """Advance to ``stamp_ns``, the input ramping to ``u`` (3 floats); return ``(z', z'')``."""
        K.qd_advance(self.s, self.si, int(stamp_ns), (float(u[0]), float(u[1]), float(u[2])),
                     self.transition_for(stamp_ns))
        return self.s[3:6].tolist(), self.s[6:9].tolist()


HOLD_DAMPING = 1.5     # [1/s] velocity damping of the hold input (UavController.hold)


def _rest(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A team observation of ``n`` UAVs at rest (R = I, q_i = e3) and hover commands (N, C_SIZE)."""
    L = layout(n)
    obs = np.zeros(L.size)
    obs[L.R:L.R + 9:4] = 1.0
    obs[L.Q + 2:L.W:3] = 1.0
    cmds = np.zeros((n, K.C_SIZE))
    cmds[:, K.C_MU + 2] = 6.0
    return obs, cmds


def _warm(P: np.ndarray, buf: np.ndarray, ibuf: np.ndarray, team: bool = False) -> None:
    """Run the step's kernels once on scratch copies (``P``, ``buf``, ``ibuf``: one UAV's, or a
    team's with ``team``): numba compiles them on their first call on a machine (seconds; cached
    on disk beside ``uav_kernels.py``), so do it at construction rather than in the first step."""
    n = len(P) if team else 1
    obs, cmds = _rest(n)
    b, ib, outs = buf.copy(), ibuf.copy(), np.zeros((n, K.O_SIZE))
    if team:
        K.uav_team_begin(P, b, ib, obs, n, cmds, 0, outs, np.zeros(n, dtype=np.int64))
    else:
        K.uav_begin(P, b, ib, obs, n, 0, cmds[0], 0, outs[0])
        K.uav_end(P, b, ib, obs, n, 0, cmds[0], 0, outs[0])


class UavController:
    """UAV ``index`` (1-based): :meth:`step` maps one step's inputs to (ThrustCommand, SafetyStatus).

    The step runs in the compiled kernels of ``uav_kernels.py`` on flat buffers; OSQP is called
    in between when the nominal input violates the row or the box. :meth:`step_arrays` is the
    same step on the team observation and the allocator's command row (the in-process run
    calls it without building message objects).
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
        if c.bound not in ('paper', 'tight'):
            raise ValueError(f"bound must be 'paper' or 'tight', got {c.bound!r}")
        lim = params.thrust_limits
        self.limits = lim.enabled
        self.u_min = (-lim.xy_max, -lim.xy_max, lim.z_min)
        self.u_max = (lim.xy_max, lim.xy_max, lim.z_max)
        self.qp = CbfQp(params.qp, relaxation=c.relaxation, weight=c.relaxation_weight,
                        linear=c.relaxation_linear, limits=lim.enabled)
        self.diff = QdDifferentiator(params.qd_filter.bandwidth, params.qd_filter.damping)
        e = params.estimators
        self.est_max = e.max_xi if e.clamp else math.inf
        share = (self.m + system.payload_mass / system.n) * self.g
        u_safe = np.array([0.0, 0.0, share])
        if self.limits:
            u_safe = np.clip(u_safe, self.u_min, self.u_max)
        self.u_safe = u_safe
        self.P = self._constants()
        self.buf = np.zeros(K.B_SIZE)              # uav_kernels.B_*: state, transition, work area
        self.buf[K.B_ST + 5] = 1.0                 # q^d = e3 until the first |mu^d| > 0
        self.buf[K.B_PHI_DT] = -1.0                # no transition yet
        self.ibuf = np.zeros(4, dtype=np.int64)    # the estimate's and the differentiator's stamps
        self._views()
        self._out = np.zeros(K.O_SIZE)
        self._obs = np.zeros(24)                   # one UAV's team observation (N = 1) for step()
        self._cmd = np.zeros(K.C_SIZE)
        _warm(self.P, self.buf, self.ibuf)
        self.keep_last = False              # store intermediate values in self.last (tests)
        self.last: dict = {}

    def _views(self) -> None:
        self.st = self.buf[K.B_ST:K.B_DS]          # Delta-bar_xi used at this step, the held q^d
        self.work = self.buf[K.B_WORK:]
        self.diff.s = self.buf[K.B_DS:K.B_PHI]
        self.diff.si = self.ibuf[2:4]

    def adopt(self, P: np.ndarray, buf: np.ndarray, ibuf: np.ndarray) -> None:
        """Move this controller's constants and state into the given rows (a ``UavTeam``'s)."""
        P[:], buf[:], ibuf[:] = self.P, self.buf, self.ibuf
        self.P, self.buf, self.ibuf = P, buf, ibuf
        self._views()

    def set_transition(self, stamp: int) -> None:
        """Put the differentiator's transition to ``stamp`` into ``buf`` (``uav_kernels.NEEDS_PHI``)."""
        dt = stamp - int(self.ibuf[3])
        self.buf[K.B_PHI:K.B_PHI_DT] = self.diff._transition(dt)
        self.buf[K.B_PHI_DT] = dt

    def solve_qp(self, obs: np.ndarray, n: int, i: int, cmd: np.ndarray, stamp: int, out: np.ndarray) -> None:
        """The QP of a step that ``uav_kernels.uav_begin`` left at NEEDS_QP, then its end."""
        work, lim = self.work, self.limits
        res = self.qp.solve(work[K.W_UN:K.W_UN + 3], work[K.W_A:K.W_A + 3], float(work[K.W_B]),
                            work[K.W_LO:K.W_LO + 3] if lim else None, work[K.W_HI:K.W_HI + 3] if lim else None)
        work[K.W_UT:K.W_UT + 3] = res.u
        work[K.W_SLACK] = res.slack
        work[K.W_STATUS] = res.status
        work[K.W_TSOLVE] = res.solve_time
        K.uav_end(self.P, self.buf, self.ibuf, obs, n, i, cmd, stamp, out)

    def _constants(self) -> np.ndarray:
        """``P`` of ``uav_kernels`` (see its ``P_*`` offsets)."""
        c, e, p = self.p.cbf, self.p.estimators, self.p
        P = np.zeros(K.P_SIZE)
        P[[K.P_M, K.P_L, K.P_ML]] = self.m, self.l, self.ml
        P[K.P_RHO:K.P_RHO + 3] = self.rho
        P[[K.P_G, K.P_ML_PAYLOAD, K.P_COS, K.P_SIN]] = self.g, self.m_L, self.cos_tc, self.sin_tc
        P[[K.P_KQ, K.P_KW]] = p.cable.k_q, p.cable.k_omega
        P[[K.P_CBF, K.P_TILT, K.P_ALPHA, K.P_BETA]] = c.enabled, c.barrier == 'tilt', c.alpha, c.beta
        P[[K.P_TAU, K.P_GAMMA, K.P_DELTA, K.P_TIGHT]] = c.tilt_horizon, c.tilt_rate, c.delta, c.bound == 'tight'
        P[K.P_LIMITS] = self.limits
        P[K.P_UMIN:K.P_UMIN + 3] = self.u_min
        P[K.P_UMAX:K.P_UMAX + 3] = self.u_max
        P[K.P_SKIP] = self.qp.skip
        P[[K.P_EST, K.P_GAMMA_XI, K.P_CX, K.P_CR, K.P_CQ]] = e.enabled, e.gamma_xi, e.c_x, e.c_R, e.c_q
        P[[K.P_EST_MAX, K.P_HOLD_ON_CONSTRAINT]] = self.est_max, e.hold_on_constraint
        P[K.P_USAFE:K.P_USAFE + 3] = self.u_safe
        r = c.robust
        P[[K.P_MR, K.P_EPSQ, K.P_EPSW, K.P_EPSA]] = r.enabled, r.eps_q, r.eps_omega, r.eps_accel
        P[[K.P_TH, K.P_TMAX, K.P_FRATE]] = r.sample_period + r.latency, r.tension_max, r.force_rate
        return P

    @property
    def D(self) -> tuple[float, float, float]:
        """Delta-bar_xi, the estimate the next step uses [N; world]."""
        return tuple(self.st[0:3].tolist())

    @property
    def q_d(self) -> tuple[float, float, float]:
        """The last desired cable direction q^d."""
        return tuple(self.st[3:6].tolist())

    # ------------------------------------------------------------------------------------
    def step_arrays(self, stamp: int, obs: np.ndarray, n: int, i: int, cmd: np.ndarray,
                    out: np.ndarray) -> None:
        """One step on flat buffers: ``obs`` the team observation of ``n`` UAVs (this UAV is
        ``i``, 0-based, in it), ``cmd`` the allocator's command row (``uav_kernels.C_*``);
        writes ``out`` (``uav_kernels.O_*``)."""
        code = K.uav_begin(self.P, self.buf, self.ibuf, obs, n, i, cmd, stamp, out)
        if code == K.NEEDS_PHI:
            self.set_transition(stamp)
            code = K.uav_begin(self.P, self.buf, self.ibuf, obs, n, i, cmd, stamp, out)
        if code == K.NEEDS_QP:
            self.solve_qp(obs, n, i, cmd, stamp, out)

    def step(self, payload: PayloadState, cable: CableState, cmd: AllocatorCommand
             ) -> tuple[ThrustCommand, SafetyStatus]:
        stamp = cmd.stamp_ns
        np.concatenate((np.ravel(payload.rotation), payload.angular_velocity, cable.direction,
                        cable.angular_velocity), out=self._obs[6:24])
        c = self._cmd
        np.concatenate((cmd.desired_cable_force, cmd.payload_acceleration, cmd.payload_angular_acceleration,
                        cmd.position_error, cmd.velocity_error, cmd.attitude_error, cmd.angular_velocity_error),
                       out=c[:K.C_HOLD])
        c[K.C_HOLD] = 1.0 if cmd.hold_estimates else 0.0
        out = self._out
        self.step_arrays(stamp, self._obs, 1, 0, c, out)
        status = int(out[K.O_STATUS])
        if self.keep_last and status != SafetyStatus.QP_SAFE_HOLD:
            w = self.work

            def v(k):
                return w[k:k + 3].copy()
            self.last = dict(u_nom=v(K.W_UN), u_tilde=v(K.W_UT), u_known=v(K.W_UK), q_d=v(K.W_QD),
                             omega_d=v(K.W_WD), omega_d_dot=v(K.W_WDD), e_q=v(K.W_EQ), e_omega=v(K.W_EW),
                             a_i=v(K.W_AI), row=(v(K.W_A), float(w[K.W_B0]), float(w[K.W_BND])),
                             D_used=v(K.W_DUSED))
        active = bool(out[K.O_ACTIVE])
        thrust = ThrustCommand(stamp, self.index, out[K.O_U:K.O_U + 3].copy(), out[K.O_D:K.O_D + 3].copy(), active)
        safety = SafetyStatus(stamp, self.index, float(out[K.O_H]), float(out[K.O_HDOT]), float(out[K.O_MARGIN]),
                              float(out[K.O_SLACK]), active, status, float(out[K.O_TSOLVE]), float(out[K.O_CORR]))
        return thrust, safety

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
        thrust = ThrustCommand(stamp, self.index, u, self.st[0:3].copy(), True)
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
        thrust = ThrustCommand(stamp, self.index, self.u_safe.copy(), self.st[0:3].copy(), True)
        safety = SafetyStatus(stamp, self.index, h, hd, 0.0, 0.0, True, SafetyStatus.QP_SAFE_HOLD, 0.0, 0.0)
        return thrust, safety


class UavTeam:
    """Every UAV's :meth:`UavController.step_arrays` of one step in one compiled call
    (``uav_kernels.uav_team_begin``), the QPs in between as each UAV needs them: the same
    kernels on the same buffers (the controllers' constants and state move into rows of the
    team's arrays), for the in-process run."""

    def __init__(self, uavs: list[UavController]):
        self.uavs = list(uavs)
        n = self.n = len(self.uavs)
        self.P = np.zeros((n, K.P_SIZE))
        self.buf = np.zeros((n, K.B_SIZE))
        self.ibuf = np.zeros((n, 4), dtype=np.int64)
        self.codes = np.zeros(n, dtype=np.int64)
        for i, u in enumerate(self.uavs):
            u.adopt(self.P[i], self.buf[i], self.ibuf[i])
        _warm(self.P, self.buf, self.ibuf, team=True)

    def step_arrays(self, stamp: int, obs: np.ndarray, cmds: np.ndarray, outs: np.ndarray) -> None:
        """Every UAV's step: ``cmds`` (N, ``C_SIZE``) the allocator's rows, ``outs`` (N, ``O_SIZE``)."""
        n = self.n
        mask = K.uav_team_begin(self.P, self.buf, self.ibuf, obs, n, cmds, stamp, outs, self.codes)
        if mask:
            for i in range(n):
                if mask >> i & 1:
                    u, cmd, out = self.uavs[i], cmds[i], outs[i]
                    code = int(self.codes[i])
                    if code == K.NEEDS_PHI:
                        u.set_transition(stamp)
                        code = K.uav_begin(u.P, u.buf, u.ibuf, obs, n, i, cmd, stamp, out)
                    if code == K.NEEDS_QP:
                        u.solve_qp(obs, n, i, cmd, stamp, out)


__all__ = ['UavController', 'UavTeam', 'QdDifferentiator']
