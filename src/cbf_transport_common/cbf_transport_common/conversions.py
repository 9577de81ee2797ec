"""The one module that touches message fields: the graph's messages <-> the plain states of
``states.py``, as wire bytes.

Every node publishes serialised bytes and subscribes with ``raw=True``: ``encode_*`` packs a
state into exactly the CDR bytes rclpy would serialise for the same message (``cdr.py``; tested
bit for bit against ``rclpy.serialization``), and ``decode_*`` reads such bytes -- whoever sent
them, a node of this project, a bridge in C++ or a bag -- back into the state. So every ROS tool
still reads every topic, and no Python message object is built on the control path. Every
float64 goes through unchanged: a state survives a round trip bit for bit (the payload's
attitude travels as its quaternion).

No rclpy. ``Measurements`` (motion-capture frames: names and nested arrays; one small message a
step) is built and read as a message object (``measurements_msg`` / ``measurements_of``), as are
``nav_msgs/Odometry`` (``odometry_msg``). ``PlantStatus`` is built as a message object (``plant_status_msg``): it carries free
text and is sent only every ``status_period``. So are the live reference's ``PathSegments`` (sent
only when a client sends a path; its coefficient arrays differ in length from segment to segment)
and ``PathStatus`` (free text, one per request): ``path_request_of`` / ``path_status_msg``.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time

from cbf_transport_msgs.msg import (
    AllocatorCommand,
    AllocatorStatus,
    Measurements,
    MocapFrame,
    NamedPose,
    PathSegment,
    PathSegments,
    PathStatus,
    PlantStatus,
    SafetyStatus,
    Separations,
    TeamCommand,
    TeamState,
    ThrustCommand,
)

from . import states
from .cdr import Codec

WORLD = 'world'
_NS = 1_000_000_000
_FRAME = {'header.frame_id': WORLD}

_team = Codec(TeamState)
_command = Codec(AllocatorCommand)
_team_command = Codec(TeamCommand)
_thrust = Codec(ThrustCommand)
_safety = Codec(SafetyStatus)
_alloc_status = Codec(AllocatorStatus)
_separations = Codec(Separations)


class DecodeError(ValueError):
    """Bytes that are not the expected message (the text names what was expected)."""


# -- primitives --------------------------------------------------------------------------------
def time_from_ns(stamp_ns: int) -> Time:
    return Time(sec=int(stamp_ns // _NS), nanosec=int(stamp_ns % _NS))


def ns_from_time(t: Time) -> int:
    return int(t.sec) * _NS + int(t.nanosec)


def _sec_nsec(stamp_ns: int) -> tuple[int, int]:
    return int(stamp_ns // _NS), int(stamp_ns % _NS)


def stamp_ns_of(msg) -> int:
    """The header stamp of a message object, in integer nanoseconds."""
    return ns_from_time(msg.header.stamp)


def _v(a) -> tuple[float, float, float]:
    return float(a[0]), float(a[1]), float(a[2])


def _arr(vals, k: int, n: int = 3) -> np.ndarray:
    return np.array(vals[k:k + n], dtype=float)


def _unpack(codec: Codec, data: bytes, what: str) -> tuple:
    try:
        vals, lay = codec.unpack(data)
    except (ValueError, UnicodeDecodeError) as exc:
        raise DecodeError(f'not a {what} message: {exc}') from None
    return vals, lay


def stamp_ns_of_bytes(data: bytes) -> int:
    """The header stamp [ns] of the wire bytes of any message that starts with a Header."""
    sec, nsec = np.frombuffer(data, dtype='<i4', count=2, offset=4)
    return int(sec) * _NS + int(np.uint32(nsec))


# -- the team state: plant -> allocator, UAVs ------------------------------------------------------
_UAV_VALUES = 24


def encode_team_state(s: states.TeamState) -> bytes:
    p = s.payload
    vals: list = [*_sec_nsec(s.stamp_ns), int(s.step), *_v(p.position), *_v(p.velocity),
                  *(float(x) for x in p.orientation), *_v(p.angular_velocity)]
    for c, f in zip(s.cables, s.feedback):
        vals += [int(c.uav_index), int(c.status), *_v(c.direction), *_v(c.angular_velocity),
                 float(c.length), *_v(c.uav_position), *_v(c.uav_velocity), float(c.tension),
                 bool(c.slack), bool(f.command_valid), *_sec_nsec(f.command_stamp_ns),
                 *_v(f.disturbance_estimate), bool(f.constraint_active)]
    return _team.pack(vals, {'uavs': len(s.cables)}, _FRAME)


def decode_team_state(data: bytes) -> states.TeamState:
    v, lay = _unpack(_team, data, 'cbf_transport_msgs/TeamState')
    stamp = v[0] * _NS + v[1]
    payload = states.PayloadState(stamp, _arr(v, 3), _arr(v, 6), orientation=_arr(v, 9, 4),
                                  angular_velocity=_arr(v, 13))
    cables, feedback = [], []
    for k in range(16, len(v), _UAV_VALUES):
        i = int(v[k])
        cables.append(states.CableState(stamp, i, _arr(v, k + 2), _arr(v, k + 5), float(v[k + 8]),
                                        _arr(v, k + 9), _arr(v, k + 12), float(v[k + 15]),
                                        bool(v[k + 16]), int(v[k + 1])))
        feedback.append(states.UavFeedback(i, bool(v[k + 17]), v[k + 18] * _NS + v[k + 19],
                                           _arr(v, k + 20), bool(v[k + 23])))
    return states.TeamState(stamp, int(v[2]), payload, cables, feedback)


# -- allocator -> UAV ----------------------------------------------------------------------------
def encode_allocator_command(s: states.AllocatorCommand) -> bytes:
    return _command.pack(_command_values(s), None, _FRAME)


def _command_values(s: states.AllocatorCommand) -> list:
    return [*_sec_nsec(s.stamp_ns), int(s.uav_index), *_v(s.desired_cable_force),
            *_v(s.payload_acceleration), *_v(s.payload_angular_acceleration),
            *_v(s.position_error), *_v(s.velocity_error), *_v(s.attitude_error),
            *_v(s.angular_velocity_error), bool(s.hold_estimates)]


_COMMAND_VALUES = 25


def _command_of(v, k: int = 0) -> states.AllocatorCommand:
    return states.AllocatorCommand(v[k] * _NS + v[k + 1], int(v[k + 2]), _arr(v, k + 3), _arr(v, k + 6),
                                   _arr(v, k + 9), _arr(v, k + 12), _arr(v, k + 15), _arr(v, k + 18),
                                   _arr(v, k + 21), bool(v[k + 24]))


def decode_allocator_command(data: bytes) -> states.AllocatorCommand:
    v, _ = _unpack(_command, data, 'cbf_transport_msgs/AllocatorCommand')
    return _command_of(v)


# -- allocator -> every UAV, in one message (launch.command_layout: team) -------------------------
def encode_team_command(stamp_ns: int, commands: list[states.AllocatorCommand]) -> bytes:
    """The commands of one step (each names its UAV) as one ``TeamCommand``."""
    vals: list = [*_sec_nsec(stamp_ns)]
    for c in commands:
        vals += _command_values(c)
    return _team_command.pack(vals, {'commands': len(commands)},
                              {**_FRAME, 'commands.header.frame_id': WORLD})


def decode_team_command(data: bytes) -> list[states.AllocatorCommand]:
    """-> the commands of the message, in its order."""
    v, _ = _unpack(_team_command, data, 'cbf_transport_msgs/TeamCommand')
    return [_command_of(v, k) for k in range(2, len(v), _COMMAND_VALUES)]


def command_for(data: bytes, uav_index: int) -> states.AllocatorCommand | None:
    """UAV ``uav_index``'s command in a ``TeamCommand`` (None when the message has none for it:
    the allocator no longer commands that UAV). Only that element is built."""
    v, _ = _unpack(_team_command, data, 'cbf_transport_msgs/TeamCommand')
    for k in range(2, len(v), _COMMAND_VALUES):
        if v[k + 2] == uav_index:
            return _command_of(v, k)
    return None


# -- UAV -> plant --------------------------------------------------------------------------------
def encode_thrust_command(s: states.ThrustCommand) -> bytes:
    return _thrust.pack([*_sec_nsec(s.stamp_ns), int(s.uav_index), *_v(s.thrust),
                         *_v(s.disturbance_estimate), bool(s.constraint_active)], None, _FRAME)


def decode_thrust_command(data: bytes) -> states.ThrustCommand:
    v, _ = _unpack(_thrust, data, 'cbf_transport_msgs/ThrustCommand')
    return states.ThrustCommand(v[0] * _NS + v[1], int(v[2]), _arr(v, 3), _arr(v, 6), bool(v[9]))


# -- telemetry -----------------------------------------------------------------------------------
def encode_safety_status(s: states.SafetyStatus) -> bytes:
    return _safety.pack([*_sec_nsec(s.stamp_ns), int(s.uav_index), float(s.barrier),
                         float(s.barrier_rate), float(s.constraint_margin), float(s.relaxation),
                         bool(s.constraint_active), int(s.qp_status), float(s.solve_time),
                         float(s.correction)], None, _FRAME)


def decode_safety_status(data: bytes) -> states.SafetyStatus:
    v, _ = _unpack(_safety, data, 'cbf_transport_msgs/SafetyStatus')
    return states.SafetyStatus(v[0] * _NS + v[1], int(v[2]), v[3], v[4], v[5], v[6], bool(v[7]),
                               int(v[8]), v[9], v[10])


def encode_allocator_status(d) -> bytes:
    """``allocator.AllocatorStatusData`` -> wire bytes (the reference attitude as its quaternion)."""
    vals = [*_sec_nsec(d.stamp_ns), *_v(d.reference_position), *_v(d.reference_velocity),
            *(float(x) for x in d.reference_orientation), *_v(d.desired_force), *_v(d.desired_moment),
            float(d.wrench_residual), int(d.split_status), float(d.solve_time),
            *_v(d.payload_force_disturbance_estimate), *_v(d.payload_moment_disturbance_estimate),
            bool(d.estimates_held), *(int(i) for i in d.active_uavs)]
    return _alloc_status.pack(vals, {'active_uavs': len(d.active_uavs)}, _FRAME)


def decode_allocator_status(data: bytes) -> dict:
    """-> a dict of the message's fields (arrays for vectors; ``active_uavs`` a list)."""
    v, _ = _unpack(_alloc_status, data, 'cbf_transport_msgs/AllocatorStatus')
    return {'stamp_ns': v[0] * _NS + v[1], 'reference_position': _arr(v, 2),
            'reference_velocity': _arr(v, 5), 'reference_orientation': _arr(v, 8, 4),
            'desired_force': _arr(v, 12), 'desired_moment': _arr(v, 15), 'wrench_residual': v[18],
            'split_status': int(v[19]), 'solve_time': v[20],
            'payload_force_disturbance_estimate': _arr(v, 21),
            'payload_moment_disturbance_estimate': _arr(v, 24), 'estimates_held': bool(v[27]),
            'active_uavs': [int(i) for i in v[28:]]}


def encode_separations(stamp_ns: int, pairs) -> bytes:
    """``pairs``: iterable of (i, j, D, kind) as returned by ``separation.separations``."""
    vals: list = [*_sec_nsec(stamp_ns)]
    n = 0
    for i, j, d, kind in pairs:
        vals += [int(i), int(j), float(d), int(kind)]
        n += 1
    return _separations.pack(vals, {'pairs': n}, _FRAME)


def decode_separations(data: bytes) -> tuple[int, list[tuple[int, int, float, int]]]:
    v, _ = _unpack(_separations, data, 'cbf_transport_msgs/Separations')
    return v[0] * _NS + v[1], [(int(v[k]), int(v[k + 1]), v[k + 2], int(v[k + 3]))
                                for k in range(2, len(v), 4)]


def plant_status_msg(stamp_ns: int, **fields) -> PlantStatus:
    """A ``PlantStatus`` message object (``fields``: its fields by name)."""
    m = PlantStatus()
    m.header.stamp = time_from_ns(stamp_ns)
    m.header.frame_id = WORLD
    for k, val in fields.items():
        setattr(m, k, val)
    return m


# -- the live reference (message objects: rare, variable shape) -----------------------------------
def path_request_of(m: PathSegments) -> states.PathRequest:
    """A ``PathSegments`` message -> :class:`states.PathRequest` (values as sent; the allocator
    checks them, ``live_reference.py``)."""
    segs = [states.PathSegment(float(s.duration), np.array(s.x, dtype=float), np.array(s.y, dtype=float),
                               np.array(s.z, dtype=float), np.array(s.yaw, dtype=float)) for s in m.segments]
    return states.PathRequest(int(m.id), ns_from_time(m.start_time), float(m.transition), bool(m.relative),
                              segs, m.header.frame_id)


def path_segments_msg(r: states.PathRequest, stamp_ns: int = 0) -> PathSegments:
    """:class:`states.PathRequest` -> a ``PathSegments`` message (``stamp_ns``: when sent)."""
    m = PathSegments()
    m.header.stamp = time_from_ns(stamp_ns)
    m.header.frame_id = r.frame_id
    m.id = int(r.id)
    m.start_time = time_from_ns(int(r.start_ns))
    m.transition = float(r.transition)
    m.relative = bool(r.relative)
    m.segments = [PathSegment(duration=float(s.duration), x=[float(c) for c in s.x], y=[float(c) for c in s.y],
                              z=[float(c) for c in s.z], yaw=[float(c) for c in s.yaw]) for s in r.segments]
    return m


def path_status_msg(a: states.PathAnswer) -> PathStatus:
    """:class:`states.PathAnswer` -> a ``PathStatus`` message."""
    m = PathStatus()
    m.header.stamp = time_from_ns(max(int(a.stamp_ns), 0))
    m.header.frame_id = WORLD
    m.id, m.accepted, m.reason = int(a.id), bool(a.accepted), str(a.reason)
    m.switch_time = time_from_ns(int(a.switch_ns))
    m.transition = float(a.transition)
    m.path_start_time = time_from_ns(int(a.path_start_ns))
    m.path_end_time = time_from_ns(int(a.path_end_ns))
    m.time_scale = float(a.time_scale)
    return m


def path_answer_of(m: PathStatus) -> states.PathAnswer:
    """A ``PathStatus`` message -> :class:`states.PathAnswer`."""
    return states.PathAnswer(stamp_ns_of(m), int(m.id), bool(m.accepted), str(m.reason),
                             ns_from_time(m.switch_time), float(m.transition),
                             ns_from_time(m.path_start_time), ns_from_time(m.path_end_time),
                             float(m.time_scale))


def measurements_msg(stamp_ns: int, frames: list, uav_status) -> Measurements:
    """``Measurements`` of ``frames`` (``states.MocapFrame``, oldest first), delivered up to
    ``stamp_ns``, with each UAV's status (``states.ACTIVE`` / ``STOPPED`` / ``RELEASED``)."""
    out = []
    for f in frames:
        m = MocapFrame()
        m.header.stamp = time_from_ns(f.capture_ns)
        m.header.frame_id = WORLD
        twist = f.velocities is not None
        for b, name in enumerate(f.names):
            p = NamedPose(name=str(name), has_velocity=twist)
            p.pose.position.x, p.pose.position.y, p.pose.position.z = _v(f.positions[b])
            q = f.orientations[b]
            p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w = (
                float(q[0]), float(q[1]), float(q[2]), float(q[3]))
            if twist:
                p.velocity.linear.x, p.velocity.linear.y, p.velocity.linear.z = _v(f.velocities[b])
                p.velocity.angular.x, p.velocity.angular.y, p.velocity.angular.z = _v(f.angular_velocities[b])
            m.poses.append(p)
        out.append(m)
    msg = Measurements(frames=out, uav_status=[int(s) for s in uav_status])
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = WORLD
    return msg


def measurements_of(msg: Measurements) -> tuple[int, list, list]:
    """``(stamp_ns, frames, uav_status)`` of a ``Measurements`` message (frames as
    ``states.MocapFrame``; a frame whose bodies are not all finite raises ``DecodeError``)."""
    frames = []
    for m in msg.frames:
        names = tuple(p.name for p in m.poses)
        pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in m.poses], dtype=float)
        quat = np.array([[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w]
                         for p in m.poses], dtype=float)
        twist = bool(m.poses) and all(p.has_velocity for p in m.poses)
        vel = np.array([[p.velocity.linear.x, p.velocity.linear.y, p.velocity.linear.z] for p in m.poses]) if twist else None
        ang = np.array([[p.velocity.angular.x, p.velocity.angular.y, p.velocity.angular.z] for p in m.poses]) if twist else None
        if pos.size and not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))):
            raise DecodeError(f'MocapFrame at {ns_from_time(m.header.stamp)} ns has non-finite poses')
        frames.append(states.MocapFrame(ns_from_time(m.header.stamp), names, pos.reshape(-1, 3), quat.reshape(-1, 4),
                                        vel, ang))
    return ns_from_time(msg.header.stamp), frames, [int(s) for s in msg.uav_status]


def odometry_msg(odom, stamp_ns: int, child: str, position, orientation, velocity, angular_velocity,
                 cov_pose: np.ndarray, cov_twist: np.ndarray):
    """Fill ``odom`` (a ``nav_msgs/Odometry``, the form robot_localization publishes) for one body:
    pose [m; world] and twist [m/s; world / rad/s; body] with their 6 x 6 covariances (position
    then rotation vector; linear then angular)."""
    odom.header.stamp = time_from_ns(stamp_ns)
    odom.header.frame_id = WORLD
    odom.child_frame_id = child
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    p.x, p.y, p.z = _v(position)
    q.x, q.y, q.z, q.w = (float(v) for v in orientation)
    t = odom.twist.twist
    t.linear.x, t.linear.y, t.linear.z = _v(velocity)
    t.angular.x, t.angular.y, t.angular.z = _v(angular_velocity)
    odom.pose.covariance = [float(v) for v in np.asarray(cov_pose, dtype=float).reshape(36)]
    odom.twist.covariance = [float(v) for v in np.asarray(cov_twist, dtype=float).reshape(36)]
    return odom


def finite(*vectors) -> bool:
    """True when every component of every vector is a finite float."""
    return all(math.isfinite(float(x)) for v in vectors for x in np.ravel(v))
