"""The team's state from motion-capture frames: what the controllers take today
(``PayloadState`` and one ``CableState`` per UAV), predicted to the control time, with covariances
and the error bounds of the measurement-robust CBF margin (docs/paper/measurement_robust_cbf.md).

One filter per body (``kalman.py``): the payload's position, velocity and acceleration bias, its
attitude, angular velocity and angular acceleration bias (error-state on SO(3)), each UAV's
position, velocity and acceleration bias. The filters live at the
**capture time of the last frame** (``filter_ns``). Between frames and to the control time the
mean is predicted by the coupled model over the commanded thrusts (``predictor.py``; that is the
acceleration input of every body) plus each body's estimated bias, the covariances by each
filter's linear model.

* :meth:`TeamEstimator.add_frame`: the first frame initialises (velocities 0, with
  ``initial_velocity`` / ``initial_angular_velocity`` as their uncertainty); a later one predicts
  the filters to its capture time and fuses its poses; a frame captured at or before
  ``filter_ns`` (a duplicate, or one that overtook another on a link that reorders) is ignored and
  counted (``frames_ignored``): refiltering it would need the filters' history, and one frame
  carries little. Dropped frames need nothing: the next frame predicts over the gap.
* :meth:`TeamEstimator.add_command`: a commanded thrust (N, 3) with its stamp, held from it.
* :meth:`TeamEstimator.estimate` (t): the filters predicted to ``t >= filter_ns`` (latency
  compensation; the filters themselves are not changed) as the controllers' states, and
  ``info``: covariances, ``k_sigma`` error bounds (``eps_q``, ``eps_omega`` per UAV: the inputs of
  ``cbf.robust_margin``), the prediction's age and ``stale`` (age > ``max_horizon``). The
  covariances and bounds are computed when ``info`` is first read for one of them (:class:`Info`):
  the controllers' state does not wait for them.

Cable states: ``q_i``, ``omega_i`` from the bodies (``cables.py``) and their covariance by
first-order propagation; the reported UAV positions and velocities are those of the cable model
(``x_L + R rho_i + l_i q_i``), the tensions the model's under the command in force and no
disturbance. No rclpy here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from cbf_transport_common.geometry import hat
from cbf_transport_common.states import ACTIVE, CableState, PayloadState
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.sensors import MocapFrame, body_names

from .cables import bounds, cable_covariance, cable_jacobian, cable_states, cross_rows
from .kalman import AttitudeFilter, TranslationFilter
from .params import EstimatorParams
from .predictor import CommandHistory, ModelPredictor


class TeamEstimate(NamedTuple):
    """What :meth:`TeamEstimator.estimate` returns (unpacks as ``payload, cables, info``)."""

    payload: PayloadState
    cables: list
    info: 'Info'


class Info(Mapping):
    """A read-only mapping of the keys ``now`` (given) and of those ``later()`` returns, which it
    calls once, when one of them (or the whole mapping) is first read."""

    def __init__(self, now: dict, later: Callable[[], dict], later_keys: tuple):
        self._d, self._later, self._later_keys = dict(now), later, later_keys

    def _complete(self) -> None:
        if self._later is not None:
            self._d.update(self._later())
            self._later = None

    def __getitem__(self, key):
        if key not in self._d:
            self._complete()
        return self._d[key]

    def __iter__(self):
        self._complete()
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d) + (len(self._later_keys) if self._later is not None else 0)

    def __contains__(self, key) -> bool:
        return key in self._d or (self._later is not None and key in self._later_keys)


#: the keys of ``info`` computed on first reading (:class:`Info`)
_LATER = ('cov_x_L', 'cov_v_L', 'cov_R_L', 'cov_Omega_L', 'cov_uav_position', 'cov_cable', 'cov_q', 'cov_omega',
          'eps_x_L', 'eps_v_L', 'eps_R_L', 'eps_Omega_L', 'eps_q', 'eps_omega')


class _Bodies:
    """The filters of one moment: the payload's two and one per UAV."""

    def __init__(self, trans: TranslationFilter, att: AttitudeFilter, uavs: list):
        self.trans, self.att, self.uavs = trans, att, uavs

    def copy(self) -> '_Bodies':
        """Copies of the filters (sharing arrays that no filter changes in place: ``kalman.py``)."""
        return _Bodies(self.trans.copy(), self.att.copy(), [u.copy() for u in self.uavs])


class TeamEstimator:
    """Estimates the team's state from motion-capture frames (module docstring).

    Args:
        system: the model's physical parameters (the controllers' ``system``).
        params: the ``estimator`` section.
        initial_command: the thrust (N, 3) [N; world] assumed before the first command
            (default: the model's hover thrust).

    Counters: ``frames_used``, ``frames_ignored``; ``filter_ns`` (None before the first frame).
    """

    def __init__(self, system: SystemParams, params: EstimatorParams | None = None,
                 initial_command: np.ndarray | None = None):
        self.system = system
        self.params = EstimatorParams() if params is None else params
        self.model = PayloadCableModel(system)
        self.n = self.model.n
        self.names = body_names(self.n)
        self.predictor = ModelPredictor(self.model, self.params.step)
        u0 = self.model.hover_thrust() if initial_command is None else initial_command
        self.commands = CommandHistory(np.asarray(u0, dtype=float).reshape(self.n, 3), self.params.actuator_lag)
        self.rho = np.asarray(self.model.rho, dtype=float).reshape(self.n, 3)
        self.l = np.asarray(self.model.l, dtype=float).reshape(self.n)
        self.filter_ns: int | None = None
        self._b: _Bodies | None = None
        self.frames_used = 0
        self.frames_ignored = 0
        self.last_nis: dict = {}

    @property
    def ready(self) -> bool:
        """True once a frame has been fused (before that :meth:`estimate` refuses)."""
        return self._b is not None

    # --- inputs ------------------------------------------------------------------------------
    def add_command(self, stamp_ns: int, u: np.ndarray) -> None:
        """The thrusts (N, 3) [N; world] commanded at ``stamp_ns`` [ns], held from then."""
        self.commands.add(int(stamp_ns), u)

    def add_frame(self, frame: MocapFrame) -> bool:
        """Fuse one frame (module docstring). Returns False when it is ignored (captured at or
        before the filters' time)."""
        rows = [frame.index(name) for name in self.names]
        p = self.params
        if self._b is None:
            self._b = self._initial(frame, rows)
        else:
            if frame.capture_ns <= self.filter_ns:
                self.frames_ignored += 1
                return False
            self._b = self._predicted(self._b, self.filter_ns, frame.capture_ns)
            b = self._b
            nis = {'payload_position': b.trans.update(frame.positions[rows[0]], p.position_noise),
                   'payload_attitude': b.att.update(frame.rotation(self.names[0]), p.attitude_noise)}
            for i, f in enumerate(b.uavs):
                nis[self.names[i + 1]] = f.update(frame.positions[rows[i + 1]], p.position_noise)
            self.last_nis = nis
        self.filter_ns = int(frame.capture_ns)
        self.commands.prune(self.filter_ns)
        self.frames_used += 1
        return True

    def _initial(self, frame: MocapFrame, rows: list) -> _Bodies:
        p = self.params
        pos = np.diag([p.position_noise ** 2] * 3 + [p.initial_velocity ** 2] * 3 + [p.initial_accel_bias ** 2] * 3)
        att = np.diag([p.attitude_noise ** 2] * 3 + [p.initial_angular_velocity ** 2] * 3
                      + [p.initial_angular_accel_bias ** 2] * 3)
        z = np.zeros(3)
        trans = TranslationFilter(frame.positions[rows[0]], z, z, pos, p.payload_accel_noise, p.payload_accel_bias_noise)
        rot = AttitudeFilter(frame.rotation(self.names[0]), z, z, att, p.payload_angular_accel_noise,
                             p.payload_angular_accel_bias_noise)
        uavs = [TranslationFilter(frame.positions[rows[i + 1]], z, z, pos, p.uav_accel_noise, p.uav_accel_bias_noise)
                for i in range(self.n)]
        return _Bodies(trans, rot, uavs)

    # --- prediction --------------------------------------------------------------------------
    def _plant_state(self, b: _Bodies) -> PlantState:
        """The model's state of the bodies' means (the cables from ``cables.cable_states``; the
        arrays are the filters' own, which nothing changes in place)."""
        R, Om = b.att.R, b.att.Omega
        q, om = cable_states(b.trans.x, b.trans.v, R, Om, [f.x for f in b.uavs], [f.v for f in b.uavs], self.rho,
                             self.l)
        return PlantState(b.trans.x, b.trans.v, R, Om, q, om)

    @staticmethod
    def _grown(b: _Bodies, dt: float) -> _Bodies:
        """The filters ``b`` with their covariances predicted over ``dt`` [s] (a new object; the
        means as they are)."""
        out = b.copy()
        if dt > 0.0:
            out.att.predict_covariance(dt)          # at the angular velocity of b
            out.trans.predict_covariance(dt)
            for f in out.uavs:
                f.predict_covariance(dt)
        return out

    def _predicted(self, b: _Bodies, t0_ns: int, t1_ns: int, covariances: bool = True) -> _Bodies:
        """The filters ``b`` of ``t0`` predicted to ``t1`` [ns] (a new object): means by the model,
        covariances by each filter's model (``covariances`` False: left as they are)."""
        dt = (t1_ns - t0_ns) * 1e-9
        out = self._grown(b, dt) if covariances else b.copy()
        if t1_ns == t0_ns:
            return out
        s = self.predictor.predict(self._plant_state(b), t0_ns, t1_ns, self.commands)
        xi, vi = self.predictor.kinematics(s)
        out.trans.x, out.trans.v = s.x, s.v             # s is a new state of its own arrays
        out.att.R, out.att.Omega = s.R, s.Omega
        out.trans.add_bias(dt)
        out.att.add_bias(dt)
        for i, f in enumerate(out.uavs):
            f.x, f.v = xi[i], vi[i]
            f.add_bias(dt)
        return out

    # --- output ------------------------------------------------------------------------------
    def estimate(self, t_ns: int) -> TeamEstimate:
        """The team at ``t_ns`` [ns] (>= ``filter_ns``): the filters predicted there (module
        docstring). ``info`` keys: ``stamp_ns``, ``filter_ns``, ``age`` [s], ``stale``; the biases
        ``accel_bias_L`` [m/s^2; world], ``angular_accel_bias_L`` [rad/s^2; body],
        ``accel_bias_uav`` (N, 3) [m/s^2; world];
        covariances ``cov_x_L``, ``cov_v_L`` [m^2, m^2/s^2; world], ``cov_R_L`` [rad^2; body
        rotation vector], ``cov_Omega_L`` [rad^2/s^2; body], ``cov_uav_position`` (N, 3, 3),
        ``cov_cable`` (N, 6, 6: q_i then omega_i), ``cov_q``, ``cov_omega`` (N, 3, 3); the
        ``k_sigma`` bounds ``eps_x_L`` [m], ``eps_v_L`` [m/s], ``eps_R_L`` [rad], ``eps_Omega_L``
        [rad/s], ``eps_q`` (N,) [-], ``eps_omega`` (N,) [rad/s]; ``tension`` (N,) [N]."""
        if self._b is None:
            raise RuntimeError('TeamEstimator.estimate: no frame has been fused yet (see ready)')
        t_ns = int(t_ns)
        if t_ns < self.filter_ns:
            raise ValueError(f'TeamEstimator.estimate: t = {t_ns} ns is before the last frame ({self.filter_ns} ns); '
                             'the filters do not go back in time')
        base = self._b          # never changed: a frame replaces it (add_frame)
        b = self._predicted(base, self.filter_ns, t_ns, covariances=False)
        R, Om = b.att.R, b.att.Omega
        x_L, v_L = b.trans.x, b.trans.v
        payload = PayloadState(t_ns, x_L.copy(), v_L.copy(), rotation=R.copy(), angular_velocity=Om.copy())
        state = self._plant_state(b)
        tension = np.asarray(self.predictor.tensions(state, self.commands.applied(t_ns)), dtype=float).copy()
        q, om, rho, l = state.q, state.omega, self.rho, self.l
        xi = x_L + rho @ R.T + l[:, None] * q
        vi = v_L + rho @ (R @ hat(Om)).T + l[:, None] * cross_rows(om, q)
        cables = [CableState(t_ns, i + 1, q[i].copy(), om[i].copy(), float(l[i]), xi[i], vi[i], float(tension[i]),
                             bool(tension[i] <= 0.0), ACTIVE) for i in range(self.n)]
        age = (t_ns - self.filter_ns) * 1e-9
        now = {
            'stamp_ns': t_ns, 'filter_ns': self.filter_ns, 'age': age, 'stale': age > self.params.max_horizon,
            'tension': tension, 'accel_bias_L': b.trans.b.copy(), 'angular_accel_bias_L': b.att.beta.copy(),
            'accel_bias_uav': np.array([f.b for f in b.uavs]),
        }
        return TeamEstimate(payload, cables, Info(now, lambda: self._covariances(b, self._grown(base, age)), _LATER))

    def _covariances(self, b: _Bodies, grown: _Bodies) -> dict:
        """The keys ``_LATER`` of ``info`` at the predicted means ``b`` with the covariances of
        ``grown`` (:meth:`estimate`)."""
        n, k = self.n, self.params.k_sigma
        R, Om = b.att.R, b.att.Omega
        P, A = grown.trans.P, grown.att.P
        cov = np.zeros((n, 6, 6))
        for i, f in enumerate(b.uavs):
            _, _, J = cable_jacobian(b.trans.x, b.trans.v, R, Om, f.x, f.v, self.rho[i], self.l[i])
            cov[i] = cable_covariance(J, P[0:6, 0:6], A[0:6, 0:6], grown.uavs[i].P[0:6, 0:6])
        eps = bounds(np.concatenate([np.stack([P[0:3, 0:3], P[3:6, 3:6], A[0:3, 0:3], A[3:6, 3:6]]),
                                     cov[:, 0:3, 0:3], cov[:, 3:6, 3:6]]), k)
        return {
            'cov_x_L': P[0:3, 0:3].copy(), 'cov_v_L': P[3:6, 3:6].copy(),
            'cov_R_L': A[0:3, 0:3].copy(), 'cov_Omega_L': A[3:6, 3:6].copy(),
            'cov_uav_position': np.array([f.P[0:3, 0:3] for f in grown.uavs]),
            'cov_cable': cov, 'cov_q': cov[:, 0:3, 0:3].copy(), 'cov_omega': cov[:, 3:6, 3:6].copy(),
            'eps_x_L': float(eps[0]), 'eps_v_L': float(eps[1]), 'eps_R_L': float(eps[2]), 'eps_Omega_L': float(eps[3]),
            'eps_q': eps[4:4 + n].copy(), 'eps_omega': eps[4 + n:].copy(),
        }
