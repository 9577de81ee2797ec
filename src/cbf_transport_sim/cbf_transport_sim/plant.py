"""The fixed-step plant: one control period = ``substeps`` RK4 steps with the thrust held.

Time is integer nanoseconds (``stamp_ns``, starting at 0); seconds are ``stamp_ns * 1e-9``
(``states.stamp_to_seconds``). The substep times are ``t_k + j h`` with
``h = control_period_ns * 1e-9 / substeps``.

No rclpy here: the simulator node and the in-process reference run both drive this class.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import quaternion_of, rotation_entries, rotation_to_quaternion
from cbf_transport_common.observation import layout
from cbf_transport_common.schema import Schema, spec, validate
from cbf_transport_common.states import ACTIVE, RELEASED, CableState, PayloadState, stamp_to_seconds
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import Section

from . import dynamics as _dyn
from .actuators import ActuatorParams, Actuators, LaggedDisturbances
from .cable_model import PayloadCableModel
from .dynamics import PlantState
from .integrator import DisturbanceFn, RK4Integrator, sample_flat
from .sensors import MocapSensor, SensorParams

MODES = ('lockstep', 'realtime')
#: The ceiling of ``simulator.control_rate`` [Hz]: five Python processes exchange several messages a
#: step, each delivery costing 0.1-0.3 ms of CPU, so the graph steps at about a kilohertz on two
#: cores (docs/results/bench.md); 10 kHz is far beyond any machine, and above it a run of a few
#: seconds would be hours of a stuck progress line.
MAX_CONTROL_RATE = 10_000.0


class PlantDiverged(RuntimeError):
    """The integration produced a non-finite state (step too large or an absurd input)."""


@dataclass(frozen=True)
class PlantParams(Schema):
    """The ``simulator`` section of a config file.

    Attributes:
        control_rate: control steps per second [Hz]; ``1e9 / control_rate`` must be a whole
            number of nanoseconds (200 Hz -> 5 000 000 ns).
        substeps: RK4 steps per control period (>= 1); 5 at 200 Hz gives a 1 ms step.
        mode: ``lockstep`` (a step is integrated once every UAV's command arrived) or
            ``realtime`` (wall-clock timer, last commands held). Used by the node only.
        command_timeout: real-time mode: a UAV whose command is older than this is stopped [s].
            Used by the node only.
        max_thrust: commands with ``|u_i|`` above this are refused as implausible [N]. Used by the
            node (see :meth:`thrust_acceptable`); the plant itself integrates what it is given.
        status_period: plant seconds between two ``/plant/status`` messages (the node also
            sends one at once when a UAV is stopped, a command is refused, or the run ends).
            Used by the node only.
    """

    control_rate: float = spec(200.0, lo=0.0, lo_open=True, hi=MAX_CONTROL_RATE, what=(
        f'control steps per second in Hz, at most {MAX_CONTROL_RATE:g} (the graph of Python nodes steps at most '
        'a few kHz on a desktop; docs/results/bench.md)'))
    substeps: int = spec(5, lo=1, what='RK4 steps per control period, e.g. 5 at 200 Hz (1 ms steps)')
    mode: str = spec('lockstep', choices=MODES, what=(
        'lockstep: a step is integrated once every command arrived; realtime: wall-clock timer'))
    command_timeout: float = spec(0.5, lo=0.0, lo_open=True, what=(
        'seconds without a command before a UAV is stopped (realtime mode)'))
    max_thrust: float = spec(100.0, lo=0.0, lo_open=True, what=(
        'largest plausible |u_i| in N; larger commands are refused'))
    status_period: float = spec(0.05, lo=0.0, lo_open=True, what=(
        'plant seconds between /plant/status messages (changes go out at once)'))

    def __post_init__(self):
        validate(self)       # the checks of a config file, for parameters built in code

    def check(self, sec: Section) -> None:
        """The control period must be a whole number of nanoseconds."""
        _check_rate(self.control_rate, lambda msg: sec.error('control_rate', msg))

    @property
    def control_period_ns(self) -> int:
        """One control period [ns] (exact by construction)."""
        return int(round(1e9 / self.control_rate))

    @property
    def step_seconds(self) -> float:
        """The RK4 step h = control period / substeps [s]."""
        return self.control_period_ns * 1e-9 / self.substeps

    def thrust_acceptable(self, u_i: np.ndarray) -> bool:
        """True when one UAV's command is a finite 3-vector with ``|u_i| <= max_thrust``."""
        u_i = np.asarray(u_i, dtype=float)
        if u_i.shape != (3,):
            return False
        # np.linalg.norm's own formula; a NaN or infinite entry makes it NaN or inf: not <= max_thrust
        return math.sqrt(float(u_i.dot(u_i))) <= self.max_thrust


def _check_rate(rate: float, err) -> None:
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0.0:
        raise err(f'must be a number > 0 Hz, got {rate!r}')
    period = 1e9 / rate
    if abs(period - round(period)) > 1e-6 or round(period) < 1:
        raise err(f'1e9 / {rate} = {period!r} ns is not a whole number of nanoseconds; pick a rate '
                  f'that divides 1e9 (e.g. 100, 200, 250, 400, 500, 1000 Hz)')


def initial_state_hanging(system: SystemParams, x_L: np.ndarray | None = None,
                          R: np.ndarray | None = None) -> PlantState:
    """The paper's start (section 5.1): payload at ``x_L`` (default 0) with attitude ``R``
    (default I), every cable vertical (``q_i = e3``), every velocity zero."""
    n = system.n
    x = np.zeros(3) if x_L is None else np.array(x_L, dtype=float).reshape(3)
    r = np.eye(3) if R is None else np.array(R, dtype=float).reshape(3, 3)
    q = np.zeros((n, 3))
    q[:, 2] = 1.0
    return PlantState(x, np.zeros(3), r, np.zeros(3), q, np.zeros((n, 3)))


class Plant:
    """The simulated system, advanced one control period at a time.

    Args:
        system: physical parameters.
        disturbances: ``d(t) -> (d_xL, d_xi, d_RL)`` (see ``disturbances.py``).
        control_period_ns: one control period [ns] (integer > 0).
        substeps: RK4 steps per control period (>= 1).
        initial_state: the state at ``stamp_ns = 0`` (copied, and projected onto the manifold).
        initial_thrust: the thrust (N, 3) taken as "last applied" before the first
            :meth:`step` (only used for the tension :meth:`observe` reports at stamp 0, and as
            the actuators' initial applied force); default zeros.
        actuators: the ``actuators`` section (``actuators.py``: force limits, lag of the applied
            force); None or inactive (``lag: 0``, no limits): the thrust is applied as commanded,
            exactly as without the argument.
        sensors: the ``sensors`` section (``sensors.py``); enabled: motion-capture frames of the
            states at the substep boundaries nearest the frame instants (:meth:`frames_due`),
            the integration unchanged bit for bit. Its rate must not exceed ``1 / h``.

    Construction runs the integration kernels once: with numba (``dynamics.JIT``) that compiles
    them the first time on a machine (cached on disk beside ``dynamics.py``) and loads them from
    that cache afterwards.

    With actuators, :attr:`applied_force` is the force each UAV applies now (the lag's state) and
    ``last_thrust`` (the tensions of :meth:`observe`) is that force.

    Counters (read them, for ``/plant/status``): ``steps``, ``slack_steps`` (control periods in
    which some tension was <= 0 at some RK stage of some substep), ``min_tension`` (smallest
    stage tension seen so far, +inf before the first step), ``last_min_tension`` (smallest stage
    tension of the last step), ``last_slack`` (was the last step slack).
    """

    def __init__(self, system: SystemParams, disturbances: DisturbanceFn, control_period_ns: int,
                 substeps: int, initial_state: PlantState, initial_thrust: np.ndarray | None = None,
                 actuators: ActuatorParams | None = None, sensors: SensorParams | None = None):
        if isinstance(control_period_ns, bool) or not isinstance(control_period_ns, (int, np.integer)) \
                or control_period_ns <= 0:
            raise ValueError(f'Plant: control_period_ns must be an integer > 0, got {control_period_ns!r}')
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f'Plant: substeps must be an integer >= 1, got {substeps!r}')
        self.system = system
        self.model = PayloadCableModel(system)
        self.integrator = RK4Integrator(self.model)
        self.disturbances = disturbances
        self.n = self.model.n
        self.control_period_ns = int(control_period_ns)
        self.substeps = int(substeps)
        self.h = self.control_period_ns * 1e-9 / self.substeps
        self.stamp_ns = 0
        self._check_state(initial_state)
        self._y = self.integrator.pack(initial_state)
        self.integrator.project_flat(self._y)
        self.last_thrust = np.zeros((self.n, 3)) if initial_thrust is None else self._check_thrust(initial_thrust)
        self.steps = 0
        self.slack_steps = 0
        self.min_tension = math.inf
        self.last_min_tension = math.inf
        self.last_slack = False
        self.actuators = None
        if actuators is not None and actuators.active:
            self.actuators = Actuators(actuators, self.n, self.last_thrust)
            self.last_thrust = self.actuators.applied
        self.sensor = None
        if sensors is not None and sensors.enabled:
            if sensors.rate * self.h > 1.0 + 1e-12:
                raise ValueError(f'Plant: sensors.rate {sensors.rate} Hz exceeds the substep rate 1 / h = '
                                 f'{1.0 / self.h:.6g} Hz (frames are captured at substep boundaries); lower '
                                 'sensors.rate or raise simulator.substeps')
            self.sensor = MocapSensor(sensors, self.n)
            self._capture_if_due(0)

    @classmethod
    def from_params(cls, system: SystemParams, params: PlantParams, disturbances: DisturbanceFn,
                    initial_state: PlantState, initial_thrust: np.ndarray | None = None,
                    actuators: ActuatorParams | None = None, sensors: SensorParams | None = None) -> 'Plant':
        """A plant with the control period and substeps of ``params`` (and the ``actuators`` and
        ``sensors`` sections, when given)."""
        return cls(system, disturbances, params.control_period_ns, params.substeps, initial_state, initial_thrust,
                   actuators, sensors)

    # --- state -----------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Plant time [s] = ``stamp_ns * 1e-9``."""
        return stamp_to_seconds(self.stamp_ns)

    @property
    def state(self) -> PlantState:
        """A copy of the current state."""
        return self.integrator.unpack(self._y)

    # --- stepping --------------------------------------------------------------------------
    def step(self, u: np.ndarray) -> None:
        """Integrate one control period with thrust ``u`` (N, 3) [N; world] held, advance ``stamp_ns``.

        Raises ValueError for a malformed or non-finite ``u`` (the state is left untouched) and
        :class:`PlantDiverged` if the state becomes non-finite.
        """
        u = self._check_thrust(u)
        t0 = self.t
        if self.actuators is None and self.sensor is None:
            y, t_min = self.integrator.steps_flat(self._y, u, self.disturbances, t0, self.h, self.substeps)
        else:
            y, t_min = self._step_with_devices(u, t0)
        if not np.isfinite(y).all() or not math.isfinite(t_min):
            raise PlantDiverged(f'plant state became non-finite in the step from t = {t0:.9f} s '
                                f'(thrust {u.tolist()}); the step h = {self.h} s is too large or the input absurd')
        self._y = y
        if self.actuators is None:
            self.last_thrust = u
        else:
            self.actuators.advance(self.actuators.saturate(u), self.control_period_ns * 1e-9)
            self.last_thrust = self.actuators.applied
        self.stamp_ns += self.control_period_ns
        self.steps += 1
        self.last_min_tension = t_min
        self.last_slack = t_min <= 0.0
        if self.last_slack:
            self.slack_steps += 1
        if t_min < self.min_tension:
            self.min_tension = t_min

    def _step_with_devices(self, u: np.ndarray, t0: float) -> tuple[np.ndarray, float]:
        """:meth:`step`'s integration with the actuators (the saturated command, the lag's
        deviation added at the RK4 stage times, ``actuators.LaggedDisturbances``) and the sensor
        (the period split at the substeps where a frame is captured, ``steps_flat(first=...)``:
        the same numbers as one call). Returns ``(y, min stage tension)``; the lag's state is
        advanced by the caller."""
        act, dist = self.actuators, self.disturbances
        if act is not None:
            u = act.saturate(u)
            if act.tau > 0.0:
                dist = LaggedDisturbances(dist, t0, act.applied - u, act.tau)
        y, t_min, j, s = self._y, math.inf, 0, self.substeps
        while j < s:
            jc = j + 1
            if self.sensor is not None:
                while jc < s and not self.sensor.due(self._boundary_ns(jc), self._half_ns):
                    jc += 1
            else:
                jc = s
            y, tm = self.integrator.steps_flat(y, u, dist, t0, self.h, jc - j, first=j)
            t_min = min(t_min, tm)
            self._capture_if_due(jc, y)
            j = jc
        return y, t_min

    @property
    def _half_ns(self) -> float:
        return 0.5 * self.control_period_ns / self.substeps

    def _boundary_ns(self, j: int) -> int:
        """Plant time of the end of substep j of the current period [ns] (rounded)."""
        return self.stamp_ns + int(round(j * self.control_period_ns / self.substeps))

    def _capture_if_due(self, j: int, y: np.ndarray | None = None) -> None:
        """Give the sensor the state ``y`` (default: the current one) at the end of substep ``j``
        of the current period when a frame is due there."""
        sensor = self.sensor
        if sensor is None or not sensor.due(self._boundary_ns(j), self._half_ns):
            return
        y = self._y if y is None else y
        n = self.n
        _, xi, vi = self.model._kinematics_flat(y)
        rot = np.broadcast_to(np.eye(3), (n + 1, 3, 3)).copy()
        rot[0] = np.asarray(y[6:15]).reshape(3, 3)
        sensor.capture(self._boundary_ns(j), self._half_ns, np.vstack((np.asarray(y[0:3])[None], xi)), rot,
                       np.vstack((np.asarray(y[3:6])[None], vi)),
                       np.vstack((np.asarray(y[15:18])[None], np.zeros((n, 3)))))

    def frames_due(self, t_ns: int | None = None) -> list:
        """The motion-capture frames (``sensors.MocapFrame``) arrived by ``t_ns`` [ns] (default:
        now), in capture order; ``[]`` without a sensor."""
        if self.sensor is None:
            return []
        return self.sensor.frames_due(self.stamp_ns if t_ns is None else t_ns)

    @property
    def applied_force(self) -> np.ndarray:
        """The force (N, 3) [N; world] each UAV applies now: the actuators' state, or the last
        command without actuators."""
        return self.last_thrust.copy()

    @property
    def released(self) -> set[int]:
        """1-based indices of the UAVs whose cable was released (``release``)."""
        return {i + 1 for i in range(self.n) if not self.model.attached[i]}

    def release(self, uav: int) -> None:
        """Release UAV ``uav``'s (1-based) cable from the payload (``PayloadCableModel.release``):
        the payload goes on with the other N - 1 cables; the released cable's direction is
        frozen (omega zeroed), its tension reads 0 and its thrust is ignored. Irreversible."""
        self.model.release(uav - 1)
        k = 18 + 3 * self.n + 3 * (uav - 1)
        self._y[k:k + 3] = 0.0

    # --- observation -----------------------------------------------------------------------
    def tensions(self) -> np.ndarray:
        """Tensions (N,) at the current state under the last applied thrust and ``d(t)`` [N]."""
        return self.model._tensions_flat(self._y, self.last_thrust, sample_flat(self.disturbances, (self.t,)))

    def observe(self) -> tuple[PayloadState, list[CableState]]:
        """The states a controller would decode from this step's messages.

        The attitude goes through the quaternion exactly as over the wire: ``orientation`` is
        ``rotation_to_quaternion(R)`` and ``rotation`` is ``quaternion_to_rotation(orientation)``
        (``PayloadState`` recomputes it, as ``conversions.decode_team_state`` does); vectors
        are fresh float64 arrays, scalars Python floats. ``uav_position``/``uav_velocity``
        are computed from the plant's own ``R`` (before the round trip) as the node publishes them.
        ``tension`` is the tension at the current state under the **last applied** thrust (the
        command of the previous step, or ``initial_thrust`` at stamp 0) and the disturbance at the
        current time: what a load cell would read if that command were still applied; ``slack``
        is ``tension <= 0``, ``status`` RELEASED for a released cable (ACTIVE otherwise: which
        UAVs are lost is the node's business).
        """
        y, n = self._y, self.n
        # as conversions.decode_team_state decodes it: orientation = the message's
        # quaternion, rotation = quaternion_to_rotation(orientation) (done by PayloadState)
        payload = PayloadState(self.stamp_ns, y[0:3].copy(), y[3:6].copy(),
                               orientation=np.array(rotation_to_quaternion(y[6:15].reshape(3, 3)), dtype=float),
                               angular_velocity=y[15:18].copy())
        _, xi, vi = self.model._kinematics_flat(y)
        tension = self.tensions()
        q = y[18:18 + 3 * n].reshape(n, 3)
        w = y[18 + 3 * n:18 + 6 * n].reshape(n, 3)
        length = self.model.l
        attached = self.model.attached
        cables = [CableState(self.stamp_ns, i + 1, q[i].copy(), w[i].copy(), float(length[i]), xi[i].copy(),
                             vi[i].copy(), float(tension[i]), bool(tension[i] <= 0.0 and attached[i]),
                             ACTIVE if attached[i] else RELEASED)
                  for i in range(n)]
        return payload, cables

    def observe_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`observe` as one flat row (``cbf_transport_common.observation``: the same numbers,
        plus the attachment points) written into ``out`` (float64, C-contiguous), without building
        state objects. Returns ``out``."""
        y, n, m = self._y, self.n, self.model
        L = layout(n)
        d = sample_flat(self.disturbances, (self.t,))
        _dyn._observe(y, _dyn._flat(self.last_thrust), d, m._P, n, m._dy, m._T, out, L.ATT, L.TENSION, L.SLACK,
                      L.STATUS)
        quat = quaternion_of(y[6:15].tolist())         # as rotation_to_quaternion, quaternion_to_rotation
        out[L.QUAT:L.size] = quat
        out[6:15] = rotation_entries(*quat)
        return out

    def uav_positions(self) -> np.ndarray:
        """x_i (N, 3) at the current state [m; world]."""
        return self.model._kinematics_flat(self._y)[1]

    def attachment_points_world(self) -> np.ndarray:
        """x_L + R rho_i (N, 3) at the current state [m; world]."""
        return self.model._kinematics_flat(self._y)[0]

    def energy(self) -> float:
        """Mechanical energy at the current state [J] (see ``PayloadCableModel.energy``)."""
        return self.model.energy(self.integrator.view(self._y))

    def constraint_errors(self) -> dict[str, float]:
        """Distance of the current state from the manifold (see ``PayloadCableModel.constraint_errors``)."""
        return self.model.constraint_errors(self.integrator.view(self._y))

    # --- checks ----------------------------------------------------------------------------
    def _check_thrust(self, u) -> np.ndarray:
        u = np.array(u, dtype=float)
        if u.shape != (self.n, 3):
            raise ValueError(f'Plant.step: thrust must have shape ({self.n}, 3), got {u.shape}')
        if not np.all(np.isfinite(u)):
            raise ValueError(f'Plant.step: thrust must be finite, got {u.tolist()}')
        return u

    def _check_state(self, s: PlantState) -> None:
        n = self.n
        shapes = {'x': (3,), 'v': (3,), 'R': (3, 3), 'Omega': (3,), 'q': (n, 3), 'omega': (n, 3)}
        for name, shape in shapes.items():
            a = np.asarray(getattr(s, name), dtype=float)
            if a.shape != shape:
                raise ValueError(f'Plant: state.{name} must have shape {shape}, got {a.shape}')
            if not np.all(np.isfinite(a)):
                raise ValueError(f'Plant: state.{name} must be finite')
        if np.any(np.abs(np.linalg.norm(np.asarray(s.q, dtype=float), axis=1) - 1.0) > 1e-6):
            raise ValueError('Plant: every state.q[i] must be a unit vector (to 1e-6)')
        r = np.asarray(s.R, dtype=float)
        if np.max(np.abs(r.T @ r - np.eye(3))) > 1e-6 or np.linalg.det(r) < 0.0:
            raise ValueError('Plant: state.R must be a rotation matrix (to 1e-6)')
