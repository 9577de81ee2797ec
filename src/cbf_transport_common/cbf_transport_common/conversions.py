"""The one module that touches message fields: messages <-> the plain states of ``states.py``.

No rclpy: the message classes of ``cbf_transport_msgs`` are plain Python. Every float64 field
goes through unchanged, so a state survives a round trip bit for bit (the attitude travels as
the quaternion ``PayloadState.orientation``).
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Quaternion, Vector3

from cbf_transport_msgs.msg import (AllocatorCommand, AllocatorStatus, CableState, PayloadState,
                                    PlantStatus, SafetyStatus, SeparationPair, Separations,
                                    ThrustCommand)

from . import states

WORLD = 'world'
_NS = 1_000_000_000


# -- primitives --------------------------------------------------------------------------------
def time_from_ns(stamp_ns: int) -> Time:
    return Time(sec=int(stamp_ns // _NS), nanosec=int(stamp_ns % _NS))


def ns_from_time(t: Time) -> int:
    return int(t.sec) * _NS + int(t.nanosec)


def vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def quat(q) -> Quaternion:
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def arr(m) -> np.ndarray:
    """Vector3 or Point -> (3,) float array."""
    return np.array([m.x, m.y, m.z])


def quat_arr(m) -> np.ndarray:
    return np.array([m.x, m.y, m.z, m.w])


def _header(msg, stamp_ns: int):
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = WORLD
    return msg


def stamp_ns_of(msg) -> int:
    """The stamp of any message of the graph, in integer nanoseconds."""
    return ns_from_time(msg.header.stamp)


# -- payload and cables ------------------------------------------------------------------------
def payload_state_to_msg(s: states.PayloadState) -> PayloadState:
    m = _header(PayloadState(), s.stamp_ns)
    m.position = point(s.position)
    m.velocity = vec(s.velocity)
    m.orientation = quat(s.orientation)
    m.angular_velocity = vec(s.angular_velocity)
    return m


def payload_state_from_msg(m: PayloadState) -> states.PayloadState:
    return states.PayloadState(stamp_ns_of(m), arr(m.position), arr(m.velocity),
                               orientation=quat_arr(m.orientation),
                               angular_velocity=arr(m.angular_velocity))


def cable_state_to_msg(s: states.CableState) -> CableState:
    m = _header(CableState(), s.stamp_ns)
    m.uav_index = int(s.uav_index)
    m.direction = vec(s.direction)
    m.angular_velocity = vec(s.angular_velocity)
    m.length = float(s.length)
    m.uav_position = point(s.uav_position)
    m.uav_velocity = vec(s.uav_velocity)
    m.tension = float(s.tension)
    return m


def cable_state_from_msg(m: CableState) -> states.CableState:
    return states.CableState(stamp_ns_of(m), int(m.uav_index), arr(m.direction),
                             arr(m.angular_velocity), float(m.length), arr(m.uav_position),
                             arr(m.uav_velocity), float(m.tension))


# -- allocator <-> UAV -------------------------------------------------------------------------
def allocator_command_to_msg(s: states.AllocatorCommand) -> AllocatorCommand:
    m = _header(AllocatorCommand(), s.stamp_ns)
    m.uav_index = int(s.uav_index)
    m.desired_cable_force = vec(s.desired_cable_force)
    m.payload_acceleration = vec(s.payload_acceleration)
    m.payload_angular_acceleration = vec(s.payload_angular_acceleration)
    m.position_error = vec(s.position_error)
    m.velocity_error = vec(s.velocity_error)
    m.attitude_error = vec(s.attitude_error)
    m.angular_velocity_error = vec(s.angular_velocity_error)
    m.hold_estimates = bool(s.hold_estimates)
    return m


def allocator_command_from_msg(m: AllocatorCommand) -> states.AllocatorCommand:
    return states.AllocatorCommand(
        stamp_ns_of(m), int(m.uav_index), arr(m.desired_cable_force), arr(m.payload_acceleration),
        arr(m.payload_angular_acceleration), arr(m.position_error), arr(m.velocity_error),
        arr(m.attitude_error), arr(m.angular_velocity_error), bool(m.hold_estimates))


def thrust_command_to_msg(s: states.ThrustCommand) -> ThrustCommand:
    m = _header(ThrustCommand(), s.stamp_ns)
    m.uav_index = int(s.uav_index)
    m.thrust = vec(s.thrust)
    m.disturbance_estimate = vec(s.disturbance_estimate)
    m.constraint_active = bool(s.constraint_active)
    return m


def thrust_command_from_msg(m: ThrustCommand) -> states.ThrustCommand:
    return states.ThrustCommand(stamp_ns_of(m), int(m.uav_index), arr(m.thrust),
                                arr(m.disturbance_estimate), bool(m.constraint_active))


def safety_status_to_msg(s: states.SafetyStatus) -> SafetyStatus:
    m = _header(SafetyStatus(), s.stamp_ns)
    m.uav_index = int(s.uav_index)
    m.barrier = float(s.barrier)
    m.barrier_rate = float(s.barrier_rate)
    m.constraint_margin = float(s.constraint_margin)
    m.relaxation = float(s.relaxation)
    m.constraint_active = bool(s.constraint_active)
    m.qp_status = int(s.qp_status)
    m.solve_time = float(s.solve_time)
    m.correction = float(s.correction)
    return m


def safety_status_from_msg(m: SafetyStatus) -> states.SafetyStatus:
    return states.SafetyStatus(stamp_ns_of(m), int(m.uav_index), m.barrier, m.barrier_rate,
                               m.constraint_margin, m.relaxation, bool(m.constraint_active),
                               int(m.qp_status), m.solve_time, m.correction)


# -- plant outputs -----------------------------------------------------------------------------
def separations_to_msg(stamp_ns: int, pairs) -> Separations:
    """``pairs``: iterable of (i, j, D, kind) as returned by ``separation.separations``."""
    m = _header(Separations(), stamp_ns)
    m.pairs = [SeparationPair(i=int(i), j=int(j), distance=float(d), kind=int(k))
               for i, j, d, k in pairs]
    return m


def separations_from_msg(m: Separations) -> list[tuple[int, int, float, int]]:
    return [(p.i, p.j, p.distance, p.kind) for p in m.pairs]


def _fill_from(msg, data, skip=('header',)):
    """Fill ``msg`` from the same-named attributes of ``data`` (a status dataclass), converting
    arrays to Vector3/Point/Quaternion by the field's declared type."""
    for name, typ in msg.get_fields_and_field_types().items():
        if name in skip:
            continue
        val = getattr(data, name)
        if typ == 'geometry_msgs/Vector3':
            val = vec(val)
        elif typ == 'geometry_msgs/Point':
            val = point(val)
        elif typ == 'geometry_msgs/Quaternion':
            val = quat(val)
        elif typ in ('double', 'float'):
            val = float(val)
        elif typ == 'boolean':
            val = bool(val)
        elif typ.startswith(('uint', 'int')):
            val = int(val)
        elif typ.startswith('sequence<uint') or typ.startswith('sequence<int'):
            val = [int(x) for x in val]
        setattr(msg, name, val)
    return msg


def allocator_status_to_msg(data) -> AllocatorStatus:
    """``allocator.AllocatorStatusData`` (the message's field names; the reference attitude as
    the matrix ``reference_rotation``) -> message."""
    from .geometry import rotation_to_quaternion
    m = _fill_from(_header(AllocatorStatus(), data.stamp_ns), data,
                   skip=('header', 'reference_orientation'))
    m.reference_orientation = quat(rotation_to_quaternion(np.asarray(data.reference_rotation)))
    return m


def finite(*vectors) -> bool:
    """True when every component of every vector is a finite float."""
    return all(math.isfinite(float(x)) for v in vectors for x in np.ravel(v))


__all__ = [n for n in dir() if not n.startswith('_')] + ['AllocatorStatus', 'PlantStatus']
