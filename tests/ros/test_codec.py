"""The wire codec (``cdr.py``, ``conversions.py``) is bit-exact with rclpy's serialiser: on random
messages of every type the graph sends as bytes, ``encode_*`` gives exactly the bytes of
``rclpy.serialization.serialize_message``, and ``decode_*`` reads rclpy's bytes back into the
same values. No ROS graph is started (serialisation only)."""

import math
import random

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from cbf_transport_common import conversions as cv
from cbf_transport_common import states
from cbf_transport_common.cdr import Codec, Layout
from cbf_transport_msgs.msg import (
    AllocatorCommand,
    AllocatorStatus,
    SafetyStatus,
    Separations,
    TeamCommand,
    TeamState,
    ThrustCommand,
    UavState,
)

RNG = random.Random(20261216)


def rnd_float() -> float:
    # every exponent range, signs, exact zeros
    return RNG.choice([0.0, -0.0, RNG.uniform(-1, 1), RNG.uniform(-1e6, 1e6), RNG.gauss(0, 1e-12)])


def rnd_stamp() -> int:
    return RNG.randrange(0, 2 ** 31 - 1) * 1_000_000_000 + RNG.randrange(0, 1_000_000_000)


def vec3():
    return np.array([rnd_float() for _ in range(3)])


def unit_quat():
    q = np.array([RNG.gauss(0, 1) for _ in range(4)])
    return q / np.linalg.norm(q)


def rnd_team(n: int) -> states.TeamState:
    stamp = rnd_stamp()
    p = states.PayloadState(stamp, vec3(), vec3(), orientation=unit_quat(), angular_velocity=vec3())
    cables = [states.CableState(stamp, i, vec3(), vec3(), rnd_float(), vec3(), vec3(), rnd_float(),
                                RNG.random() < 0.5, RNG.randrange(3)) for i in range(1, n + 1)]
    fb = [states.UavFeedback(i, RNG.random() < 0.5, rnd_stamp(), vec3(), RNG.random() < 0.5)
          for i in range(1, n + 1)]
    return states.TeamState(stamp, RNG.randrange(2 ** 63), p, cables, fb)


def team_msg(s: states.TeamState) -> TeamState:
    """The same team state built as a message object, field by field (independent of the codec)."""
    from geometry_msgs.msg import Point, Quaternion, Vector3
    m = TeamState()
    m.header.stamp = cv.time_from_ns(s.stamp_ns)
    m.header.frame_id = 'world'
    m.step = s.step
    m.payload_position = Point(x=s.payload.position[0], y=s.payload.position[1], z=s.payload.position[2])
    m.payload_velocity = Vector3(x=s.payload.velocity[0], y=s.payload.velocity[1], z=s.payload.velocity[2])
    o = s.payload.orientation
    m.payload_orientation = Quaternion(x=o[0], y=o[1], z=o[2], w=o[3])
    w = s.payload.angular_velocity
    m.payload_angular_velocity = Vector3(x=w[0], y=w[1], z=w[2])
    for c, f in zip(s.cables, s.feedback):
        u = UavState(uav_index=c.uav_index, status=c.status, cable_length=c.length, tension=c.tension,
                     slack=c.slack, command_valid=f.command_valid, constraint_active=f.constraint_active)
        u.cable_direction = Vector3(x=c.direction[0], y=c.direction[1], z=c.direction[2])
        u.cable_angular_velocity = Vector3(x=c.angular_velocity[0], y=c.angular_velocity[1],
                                           z=c.angular_velocity[2])
        u.position = Point(x=c.uav_position[0], y=c.uav_position[1], z=c.uav_position[2])
        u.velocity = Vector3(x=c.uav_velocity[0], y=c.uav_velocity[1], z=c.uav_velocity[2])
        u.command_stamp = cv.time_from_ns(f.command_stamp_ns)
        u.disturbance_estimate = Vector3(x=f.disturbance_estimate[0], y=f.disturbance_estimate[1],
                                         z=f.disturbance_estimate[2])
        m.uavs.append(u)
    return m


def same_wire(cls, ours: bytes, theirs: bytes, sizes=None, strings=None) -> bool:
    """Equal bytes, but for the padding CDR leaves unspecified (rclpy leaves stale memory there)
    and the up to 4 bytes rclpy may append to a message that ends in an empty sequence."""
    lay = Codec(cls).layout(sizes, {'header.frame_id': 'world', **(strings or {})})
    return len(ours) == lay.size + 4 and 0 <= len(theirs) - len(ours) <= 4 and \
        lay.without_padding(theirs) == lay.without_padding(ours) == ours


def same_bits(a, b) -> bool:
    return np.asarray(a, float).tobytes() == np.asarray(b, float).tobytes()


@pytest.mark.parametrize('n', [1, 3, 4, 7])
def test_team_state_is_bit_exact_with_rclpy(n):
    for _ in range(50):
        s = rnd_team(n)
        wire = serialize_message(team_msg(s))
        assert same_wire(TeamState, cv.encode_team_state(s), wire, {'uavs': n})
        back = cv.decode_team_state(wire)
        assert back.stamp_ns == s.stamp_ns and back.step == s.step
        assert same_bits(back.payload.orientation, s.payload.orientation)
        assert same_bits(back.payload.position, s.payload.position)
        assert same_bits(back.payload.rotation, s.payload.rotation)
        for c0, c1, f0, f1 in zip(s.cables, back.cables, s.feedback, back.feedback):
            for f in ('direction', 'angular_velocity', 'uav_position', 'uav_velocity'):
                assert same_bits(getattr(c0, f), getattr(c1, f)), f
            assert (c0.uav_index, c0.status, c0.slack) == (c1.uav_index, c1.status, c1.slack)
            assert same_bits([c0.length, c0.tension], [c1.length, c1.tension])
            assert (f0.command_valid, f0.command_stamp_ns, f0.constraint_active) == \
                (f1.command_valid, f1.command_stamp_ns, f1.constraint_active)
            assert same_bits(f0.disturbance_estimate, f1.disturbance_estimate)


def test_commands_and_telemetry_are_bit_exact_with_rclpy():
    for _ in range(100):
        st = rnd_stamp()
        a = states.AllocatorCommand(st, RNG.randrange(1, 9), *(vec3() for _ in range(7)), RNG.random() < .5)
        wire = cv.encode_allocator_command(a)
        m = deserialize_message(wire, AllocatorCommand)
        assert same_wire(AllocatorCommand, wire, serialize_message(m))
        assert same_bits(cv.decode_allocator_command(wire).angular_velocity_error, a.angular_velocity_error)
        assert m.hold_estimates == a.hold_estimates and m.uav_index == a.uav_index
        t = states.ThrustCommand(st, RNG.randrange(1, 9), vec3(), vec3(), RNG.random() < .5)
        wire = cv.encode_thrust_command(t)
        m = deserialize_message(wire, ThrustCommand)
        assert same_wire(ThrustCommand, wire, serialize_message(m)) and m.thrust.y == t.thrust[1]
        back = cv.decode_thrust_command(serialize_message(m))
        assert same_bits(back.disturbance_estimate, t.disturbance_estimate) and back.stamp_ns == st
        s = states.SafetyStatus(st, 2, *(rnd_float() for _ in range(4)), True, RNG.randrange(6),
                                rnd_float(), rnd_float())
        wire = cv.encode_safety_status(s)
        m = deserialize_message(wire, SafetyStatus)
        assert same_wire(SafetyStatus, wire, serialize_message(m)) and m.qp_status == s.qp_status
        assert cv.decode_safety_status(wire) == s
        pairs = [(i, j, rnd_float(), RNG.randrange(2)) for i in range(1, 4) for j in range(i + 1, 5)]
        wire = cv.encode_separations(st, pairs)
        m = deserialize_message(wire, Separations)
        assert same_wire(Separations, wire, serialize_message(m), {'pairs': len(pairs)}) and len(m.pairs) == len(pairs)
        assert cv.decode_separations(wire) == (st, pairs)


def test_team_command_is_bit_exact_with_rclpy_and_each_uav_finds_its_own():
    for n in (0, 1, 3, 4):
        st = rnd_stamp()
        active = sorted(RNG.sample(range(1, 6), n))
        cmds = [states.AllocatorCommand(st, i, *(vec3() for _ in range(7)), RNG.random() < .5) for i in active]
        wire = cv.encode_team_command(st, cmds)
        m = deserialize_message(wire, TeamCommand)
        assert [c.uav_index for c in m.commands] == active and m.header.frame_id == 'world'
        assert same_wire(TeamCommand, wire, serialize_message(m), {'commands': n},
                         {'commands.header.frame_id': 'world'})
        back = cv.decode_team_command(serialize_message(m))
        assert [c.uav_index for c in back] == active
        for i in range(1, 6):
            mine = cv.command_for(wire, i)
            if i not in active:
                assert mine is None
                continue
            sent = cmds[active.index(i)]
            assert mine.uav_index == i and mine.stamp_ns == st and mine.hold_estimates == sent.hold_estimates
            for f in ('desired_cable_force', 'payload_acceleration', 'angular_velocity_error'):
                assert same_bits(getattr(mine, f), getattr(sent, f)), (i, f)
    with pytest.raises(cv.DecodeError, match='TeamCommand'):
        cv.command_for(wire[:-5], 1)


def test_allocator_status_with_empty_and_full_active_lists():
    from cbf_transport_control.allocator import AllocatorStatusData
    for active in ([], [1, 2, 3], [1, 3, 4, 5]):
        d = AllocatorStatusData(rnd_stamp(), vec3(), vec3(), np.eye(3), vec3(), vec3(), rnd_float(), 2,
                                rnd_float(), vec3(), vec3(), True, list(active))
        wire = cv.encode_allocator_status(d)
        m = deserialize_message(wire, AllocatorStatus)
        assert list(m.active_uavs) == active and m.split_status == 2
        ref = serialize_message(m)
        assert same_wire(AllocatorStatus, wire, ref, {'active_uavs': len(active)})
        back = cv.decode_allocator_status(ref)
        assert back['active_uavs'] == active and back['stamp_ns'] == d.stamp_ns


def test_a_message_of_another_shape_is_still_decoded():
    """Another frame_id and another number of UAVs than the cached layout: the general walker."""
    s = rnd_team(3)
    m = team_msg(s)
    m.header.frame_id = 'map'
    back = cv.decode_team_state(serialize_message(m))
    assert back.n == 3 and same_bits(back.payload.velocity, s.payload.velocity)
    back = cv.decode_team_state(cv.encode_team_state(rnd_team(5)))
    assert back.n == 5


def test_bad_bytes_get_a_named_error():
    with pytest.raises(cv.DecodeError, match='TeamState'):
        cv.decode_team_state(b'\x00\x01\x00\x00' + b'\x01' * 7)
    wire = cv.encode_thrust_command(states.ThrustCommand(5, 1, vec3(), vec3()))
    with pytest.raises(cv.DecodeError, match='ThrustCommand'):
        cv.decode_thrust_command(wire[:-12])


def test_layout_alignment_matches_rclpy_for_every_field_kind():
    """A layout built for each message class: size and names agree with rclpy's bytes."""
    for cls in (AllocatorCommand, ThrustCommand, SafetyStatus):
        lay = Layout(cls, strings={'header.frame_id': 'world'})
        m = cls()
        m.header.frame_id = 'world'
        assert lay.size + 4 == len(serialize_message(m))
        assert lay.count == len(lay.names) and not math.isnan(lay.count)
    assert len(Codec(TeamState).layout({'uavs': 3}, {'header.frame_id': 'world'}).names) == 16 + 3 * 24
