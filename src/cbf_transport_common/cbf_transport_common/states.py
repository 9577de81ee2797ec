"""Plain data the plant hands to the controllers, mirroring the messages field for field.

The node wrappers convert messages to and from these (``conversions.py``); the in-process
reference run passes them directly. ``observe_*`` in the plant builds them exactly as a
controller decodes the messages (the attitude goes through the quaternion), so the
distributed graph and the in-process run see bit-identical inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import quaternion_to_rotation, rotation_to_quaternion


def stamp_to_seconds(stamp_ns: int) -> float:
    """The one conversion of a plant stamp (integer nanoseconds) to seconds used everywhere."""
    return stamp_ns * 1e-9


@dataclass
class PayloadState:
    """Payload state at one step (the ``payload_*`` fields of ``cbf_transport_msgs/TeamState``).

    The message carries the attitude as a quaternion, so the quaternion is the primary field:
    give ``orientation`` ([x, y, z, w]) or ``rotation``; either way ``orientation`` is set and
    ``rotation`` is recomputed from it, exactly as a receiver of the message decodes it. A
    plant that builds this from its true R_L and a controller that builds it from the message
    therefore hold bit-identical values.
    """

    stamp_ns: int           # plant time [ns]
    position: np.ndarray    # x_L [m; world]
    velocity: np.ndarray    # v_L [m/s; world]
    rotation: np.ndarray | None = None   # R_L, body -> world (3, 3), decoded from orientation
    angular_velocity: np.ndarray | None = None  # Omega_L [rad/s; body]
    orientation: np.ndarray | None = None  # R_L as a unit quaternion [x, y, z, w]

    def __post_init__(self):
        if self.orientation is None:
            if self.rotation is None:
                raise ValueError('PayloadState needs rotation or orientation')
            self.orientation = rotation_to_quaternion(np.asarray(self.rotation, dtype=float))
        self.orientation = np.asarray(self.orientation, dtype=float)
        self.rotation = quaternion_to_rotation(self.orientation)
        if self.angular_velocity is None:
            raise ValueError('PayloadState needs angular_velocity')

    @property
    def t(self) -> float:
        return stamp_to_seconds(self.stamp_ns)


#: ``CableState.status`` (``cbf_transport_msgs/UavState``): flying on its own commands; lost (its
#: commands no longer applied, cable on); lost with its cable released from the payload.
ACTIVE, STOPPED, RELEASED = 0, 1, 2


@dataclass
class CableState:
    """Cable i and its UAV at one step (an element of ``cbf_transport_msgs/TeamState.uavs``)."""

    stamp_ns: int
    uav_index: int          # 1-based
    direction: np.ndarray   # q_i [-; world]
    angular_velocity: np.ndarray  # omega_i [rad/s; world]
    length: float           # l_i [m]
    uav_position: np.ndarray  # x_i [m; world]
    uav_velocity: np.ndarray  # v_i [m/s; world]
    tension: float          # [N]
    slack: bool = False     # the cable is slack (rigid-cable plant: tension <= 0)
    status: int = ACTIVE    # ACTIVE, STOPPED or RELEASED


@dataclass
class UavFeedback:
    """What the plant applied of UAV i's last command, as the team state carries it: the
    allocator's inputs from the UAVs (``TeamState.uavs[i]``: command_*, disturbance_estimate,
    constraint_active)."""

    uav_index: int
    command_valid: bool                 # a command of this UAV has been applied
    command_stamp_ns: int               # its stamp [ns]
    disturbance_estimate: np.ndarray    # Delta-bar_xi of that command [N; world]
    constraint_active: bool             # its CBF flag (anti-windup)

    @classmethod
    def of(cls, thrust: 'ThrustCommand') -> 'UavFeedback':
        return cls(thrust.uav_index, True, thrust.stamp_ns, np.asarray(thrust.disturbance_estimate, float),
                   bool(thrust.constraint_active))


@dataclass
class TeamState:
    """The whole team at one plant step (``cbf_transport_msgs/TeamState``)."""

    stamp_ns: int
    step: int
    payload: PayloadState
    cables: list[CableState]
    feedback: list[UavFeedback]

    @property
    def t(self) -> float:
        return stamp_to_seconds(self.stamp_ns)

    @property
    def n(self) -> int:
        return len(self.cables)


@dataclass
class AllocatorCommand:
    """The allocator's command to UAV i (see ``cbf_transport_msgs/AllocatorCommand``)."""

    stamp_ns: int
    uav_index: int
    desired_cable_force: np.ndarray        # mu_i^d [N; world]
    payload_acceleration: np.ndarray       # x_L'' [m/s^2; world]
    payload_angular_acceleration: np.ndarray  # Omega_L' [rad/s^2; body]
    position_error: np.ndarray             # e_xL [m; world]
    velocity_error: np.ndarray             # e_vL [m/s; world]
    attitude_error: np.ndarray             # e_RL [-; body]
    angular_velocity_error: np.ndarray     # e_Omega [rad/s; body]
    hold_estimates: bool


@dataclass
class ThrustCommand:
    """UAV i's thrust (see ``cbf_transport_msgs/ThrustCommand``)."""

    stamp_ns: int
    uav_index: int
    thrust: np.ndarray                 # u_i [N; world]
    disturbance_estimate: np.ndarray   # Delta-bar_xi for the next step [N; world]
    constraint_active: bool = False    # the CBF row changed the nominal input (anti-windup flag)


@dataclass
class SafetyStatus:
    """UAV i's CBF filter at one step (see ``cbf_transport_msgs/SafetyStatus``)."""

    stamp_ns: int
    uav_index: int
    barrier: float
    barrier_rate: float
    constraint_margin: float
    relaxation: float
    constraint_active: bool
    qp_status: int
    solve_time: float
    correction: float

    QP_SOLVED = 0
    QP_SOLVED_INACCURATE = 1
    QP_INFEASIBLE_FALLBACK = 2
    QP_ERROR_FALLBACK = 3
    QP_DISABLED = 4
    QP_SAFE_HOLD = 5


class PlantStatus:
    """``cbf_transport_msgs/PlantStatus.STATE_*`` (for code that reads bags without the workspace)."""

    STATE_WAITING = 0
    STATE_RUNNING = 1
    STATE_FINISHED = 2
    STATE_ALL_LOST = 3
    STATE_FAILED = 4
    STATE_STOPPED = 5


class AllocatorStatus:
    """``cbf_transport_msgs/AllocatorStatus.SPLIT_*``."""

    SPLIT_MIN_NORM = 0
    SPLIT_CONSTRAINED = 1
    SPLIT_CONSTRAINED_ACTIVE = 2
    SPLIT_FALLBACK = 3
    SPLIT_DEGRADED = 4


@dataclass
class PathSegment:
    """One polynomial segment of a live path (``cbf_transport_msgs/PathSegment``): coefficients in
    increasing powers of the seconds since the segment's start."""

    duration: float         # [s]
    x: np.ndarray           # [m; world]
    y: np.ndarray
    z: np.ndarray
    yaw: np.ndarray         # [rad]


@dataclass
class PathRequest:
    """A live path for the allocator (``cbf_transport_msgs/PathSegments``)."""

    id: int
    start_ns: int                 # plant time of the switch [ns]; 0 = as soon as possible
    transition: float             # [s]; 0 = the shortest feasible
    relative: bool                # x, y, z are offsets from x(switch) + v(switch) transition / 2
    segments: list[PathSegment]
    frame_id: str = 'world'


@dataclass
class PathAnswer:
    """The allocator's answer to a :class:`PathRequest` (``cbf_transport_msgs/PathStatus``)."""

    stamp_ns: int                 # plant time of the allocator's last step when it decided [ns]
    id: int
    accepted: bool
    reason: str = ''
    switch_ns: int = 0            # steps stamped >= this follow the transition [ns]
    transition: float = 0.0       # [s]
    path_start_ns: int = 0        # the path's time 0 [ns]
    path_end_ns: int = 0          # its end [ns]
    time_scale: float = 1.0


@dataclass
class MocapFrame:
    """One motion-capture frame (``cbf_transport_msgs/MocapFrame``): the poses of the tracked bodies at
    one capture instant, in the order of ``names``.

    Attributes:
        capture_ns: capture time [ns; plant time].
        names: the bodies, ``('payload', 'uav1', ...)``.
        positions: (B, 3) [m; world].
        orientations: (B, 4) unit quaternions [x, y, z, w], body -> world.
        velocities: (B, 3) [m/s; world], or None (no twist).
        angular_velocities: (B, 3) [rad/s; body], or None.
        arrival_ns: when it arrives [ns; plant time].
        seq: its index k among the frames captured (lost ones included).
    """

    capture_ns: int
    names: tuple
    positions: np.ndarray
    orientations: np.ndarray
    velocities: np.ndarray | None = None
    angular_velocities: np.ndarray | None = None
    arrival_ns: int = 0
    seq: int = 0

    def index(self, name: str) -> int:
        """Row of body ``name``; KeyError naming the bodies there are."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f'MocapFrame: no body {name!r}; bodies: {", ".join(self.names)}') from None

    def rotation(self, name: str) -> np.ndarray:
        """The attitude of body ``name`` as a rotation matrix (3, 3), body -> world."""
        return quaternion_to_rotation(self.orientations[self.index(name)])


def body_names(n_uavs: int) -> tuple:
    """``('payload', 'uav1', ..., 'uavN')``."""
    return ('payload',) + tuple(f'uav{i + 1}' for i in range(n_uavs))
