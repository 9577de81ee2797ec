"""A motion-capture system: frames of the poses of named rigid bodies, late, noisy, biased, some lost.

Bodies: ``payload``, ``uav1`` .. ``uavN``. A frame (:class:`MocapFrame`) holds, for every body,
its position [m; world] and attitude (unit quaternion [x, y, z, w], body -> world; the
``cbf_transport_common.geometry`` conversions), optionally its velocity [m/s; world] and angular
velocity [rad/s; body] (the tracker's twist estimates, ``twist: true``), stamped with its capture
time ``capture_ns`` (integer nanoseconds of plant time).

The model (:class:`MocapSensor`), per frame k:

* **capture instants**: ideally ``k / rate`` (k = 0, 1, ...); the plant offers the states at the
  boundaries of its RK4 substeps (a grid of ``h`` s), and the frame is captured at the grid point
  nearest its ideal instant (ties to the later one): its ``capture_ns`` is that grid point, so
  the stamp is exact and the intervals vary by up to one substep (120 Hz on a 1 ms grid: 8 or
  9 ms). The rate must not exceed the grid's (``Plant`` refuses it).
* **noise and bias**: ``p = p_true + position_bias + n_p``, ``R = R_true exp(hat(attitude_bias))
  exp(hat(n_a))`` (a body-frame rotation error: a misaligned marker set and jitter of the fit),
  ``n_p ~ N(0, position_noise^2 I)``, ``n_a ~ N(0, attitude_noise^2 I)`` per body and frame; twists
  ``v + n_v``, ``w + n_w`` (``velocity_noise``, ``angular_velocity_noise``). The rigid plant's UAVs
  are point masses: their attitude is reported as the identity (plus the errors), their angular
  velocity as zero.
* **dropout**: each frame is lost with probability ``dropout`` (Bernoulli, independent).
* **latency**: a frame arrives at ``capture + latency + j_k`` with ``j_k ~ U[0, jitter]``, in capture
  order: ``arrival_k = max(arrival_{k-1}, capture_k + latency + j_k)`` (a real link delivers in
  order, so a late frame holds back the ones behind it; ``jitter < 1 / rate``, required, makes
  that impossible but for the grid's rounding of the capture instants, which can shorten an
  interval by up to one substep).

All randomness comes from one ``numpy.random.Generator(seed)``, drawn in a fixed order per frame
(position noise, attitude noise, jitter, the dropout draw, then the twist noises with ``twist``):
the same settings and the same true poses give the same frames, and a lost frame does not shift
the noise of the next ones.

The plant calls :meth:`MocapSensor.due` / :meth:`MocapSensor.capture` at its substep boundaries and
:meth:`MocapSensor.frames_due` hands the frames that have arrived by a time. No rclpy here; the
``sensors`` section of a config file is :class:`SensorParams` (``enabled: false`` by default:
the graph runs on exact states).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import expm_so3, rotation_to_quaternion
from cbf_transport_common.schema import Schema, spec, validate
from cbf_transport_common.states import MocapFrame, body_names  # noqa: F401  (re-exported)
from cbf_transport_common.validation import Section

_TWIST = {'twist': True}


@dataclass(frozen=True)
class SensorParams(Schema):
    """The ``sensors`` section (defaults: a lab's motion capture, off).

    Attributes:
        enabled: the plant produces motion-capture frames (false: exact states only, as before).
        rate: frames per second [Hz] (> 0).
        latency: fixed delay from capture to arrival [s] (>= 0).
        jitter: extra delay, uniform in [0, jitter] [s] (>= 0, < 1 / rate).
        position_noise: standard deviation per axis [m].
        attitude_noise: standard deviation per axis of the rotation error [rad].
        dropout: probability that a frame is lost, in [0, 1).
        position_bias: constant error of every position [m; world] (3,).
        attitude_bias: constant rotation error of every attitude [rad; body] (3,) (a rotation vector).
        seed: seed of the sensor's random generator (int >= 0).
        twist: frames carry velocities and angular velocities too.
        velocity_noise: standard deviation per axis of the velocities [m/s] (with ``twist``).
        angular_velocity_noise: standard deviation per axis of the angular velocities [rad/s]
            (with ``twist``).
    """

    enabled: bool = spec(False, what='produce motion-capture frames; false = the exact states only')
    rate: float = spec(120.0, lo=0.0, lo_open=True, what='frames per second in Hz')
    latency: float = spec(0.010, lo=0.0, what='delay from capture to arrival in s')
    jitter: float = spec(0.0, lo=0.0, what='extra delay in s, uniform in [0, jitter]')
    position_noise: float = spec(0.001, lo=0.0, what='position noise (standard deviation per axis) in m')
    attitude_noise: float = spec(math.radians(0.5), lo=0.0, what=(
        'attitude noise (standard deviation per axis) in rad, e.g. 0.0087 for 0.5 deg'))
    dropout: float = spec(0.01, lo=0.0, hi=1.0, hi_open=True, what='fraction of frames lost, in [0, 1)')
    position_bias: np.ndarray = spec([0.0, 0.0, 0.0], shape=(3,), what='constant position error [x, y, z] in m')
    attitude_bias: np.ndarray = spec([0.0, 0.0, 0.0], shape=(3,), what=(
        'constant attitude error, a body-frame rotation vector in rad'))
    seed: int = spec(0, lo=0, what="seed of the sensor's random numbers")
    twist: bool = spec(False, what='frames carry velocities and angular velocities')
    velocity_noise: float = spec(0.01, lo=0.0, when=_TWIST, what='velocity noise in m/s')
    angular_velocity_noise: float = spec(0.02, lo=0.0, when=_TWIST, what='angular velocity noise in rad/s')

    def __post_init__(self):
        validate(self)       # the checks of a config file, for parameters built in code

    def check(self, sec: Section) -> None:
        """``jitter < 1 / rate``: with more jitter than a frame period the in-order delivery
        holds most frames back, and the latency becomes what ``jitter`` says, not ``latency``."""
        if self.jitter >= 1.0 / self.rate:
            raise sec.error('jitter', f'must be < 1 / rate = {1.0 / self.rate:.6g} s (one frame period), got '
                            f'{self.jitter}; lower jitter or raise latency (the fixed part of the delay)')


class MocapSensor:
    """Motion capture of the payload and ``n_uavs`` UAVs (see the module docstring).

    Counters: ``captured`` (frames captured, lost ones included), ``dropped``, ``delivered``
    (handed out by :meth:`frames_due`).
    """

    def __init__(self, params: SensorParams, n_uavs: int):
        if n_uavs < 1:
            raise ValueError(f'MocapSensor: need n_uavs >= 1, got {n_uavs}')
        self.params = params
        self.names = body_names(int(n_uavs))
        self.rng = np.random.default_rng(params.seed)
        self._k = 0                                   # index of the next ideal capture instant
        self._queue: deque[MocapFrame] = deque()
        self._last_arrival = None
        self._bias_p = np.asarray(params.position_bias, dtype=float)
        self._bias_r = expm_so3(np.asarray(params.attitude_bias, dtype=float))
        self.captured = 0
        self.dropped = 0
        self.delivered = 0

    def ideal_ns(self, k: int) -> float:
        """The ideal capture instant of frame k, ``k / rate`` [ns] (a float)."""
        return k * 1e9 / self.params.rate

    @property
    def next_capture_ns(self) -> float:
        """The ideal instant of the next capture [ns]."""
        return self.ideal_ns(self._k)

    def due(self, t_ns: int, half_ns: float) -> bool:
        """True when the next capture belongs to the grid point ``t_ns`` whose neighbours are
        ``2 half_ns`` apart (its ideal instant is before ``t_ns + half_ns``)."""
        return self.ideal_ns(self._k) < t_ns + half_ns

    def capture(self, t_ns: int, half_ns: float, positions: np.ndarray, rotations: np.ndarray,
                velocities: np.ndarray | None = None, angular_velocities: np.ndarray | None = None):
        """Capture the frame of the grid point ``t_ns`` [ns] from the true poses: ``positions``
        (B, 3) [m; world], ``rotations`` (B, 3, 3) body -> world, and with ``twist`` the true
        ``velocities`` (B, 3) [m/s; world] and ``angular_velocities`` (B, 3) [rad/s; body] (None:
        zeros). Every ideal instant before ``t_ns + half_ns`` is consumed (one frame). Returns the
        frame, or None when it is lost; a frame is queued for :meth:`frames_due`."""
        p = self.params
        b = len(self.names)
        positions = np.asarray(positions, dtype=float).reshape(b, 3)
        rotations = np.asarray(rotations, dtype=float).reshape(b, 3, 3)
        while self.ideal_ns(self._k) < t_ns + half_ns:
            self._k += 1
        rng = self.rng
        n_p = rng.normal(0.0, p.position_noise, (b, 3))
        n_a = rng.normal(0.0, p.attitude_noise, (b, 3))
        jit = rng.uniform(0.0, p.jitter)
        lost = rng.uniform() < p.dropout
        vel = ang = None
        if p.twist:
            v = np.zeros((b, 3)) if velocities is None else np.asarray(velocities, dtype=float).reshape(b, 3)
            w = np.zeros((b, 3)) if angular_velocities is None else np.asarray(angular_velocities, dtype=float).reshape(b, 3)
            vel = v + rng.normal(0.0, p.velocity_noise, (b, 3))
            ang = w + rng.normal(0.0, p.angular_velocity_noise, (b, 3))
        seq = self.captured
        self.captured += 1
        if lost:
            self.dropped += 1
            return None
        quats = np.array([rotation_to_quaternion(rotations[j] @ self._bias_r @ expm_so3(n_a[j])) for j in range(b)])
        arrival = int(t_ns) + int(round((p.latency + jit) * 1e9))
        if self._last_arrival is not None and arrival < self._last_arrival:
            arrival = self._last_arrival
        self._last_arrival = arrival
        frame = MocapFrame(int(t_ns), self.names, positions + self._bias_p + n_p, quats, vel, ang, arrival, seq)
        self._queue.append(frame)
        return frame

    def frames_due(self, t_ns: int) -> list[MocapFrame]:
        """The frames that have arrived by ``t_ns`` [ns] and were not handed out yet, in capture
        order (removed from the queue)."""
        out = []
        while self._queue and self._queue[0].arrival_ns <= t_ns:
            out.append(self._queue.popleft())
        self.delivered += len(out)
        return out

    @property
    def pending(self) -> int:
        """Frames captured and not lost that have not been handed out yet."""
        return len(self._queue)
