"""``markers.Marker`` <-> ``visualization_msgs/Marker`` and ``MarkerArray`` (message classes only,
no rclpy node or context: usable in any process that has the message packages)."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker as MarkerMsg
from visualization_msgs.msg import MarkerArray

from .markers import Marker

MSG_TYPE = 'visualization_msgs/msg/MarkerArray'


def _time(ns: int) -> Time:
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _duration(seconds: float) -> Duration:
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _color(c) -> ColorRGBA:
    return ColorRGBA(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3]))


def to_marker_msg(m: Marker) -> MarkerMsg:
    """One :class:`markers.Marker` as a ``visualization_msgs/Marker``."""
    msg = MarkerMsg()
    msg.header = Header(stamp=_time(m.stamp_ns), frame_id=m.frame_id)
    msg.ns, msg.id, msg.type, msg.action = m.ns, int(m.id), int(m.type), int(m.action)
    p, o, s = (np.asarray(v, dtype=float) for v in (m.position, m.orientation, m.scale))
    msg.pose = Pose(position=Point(x=p[0], y=p[1], z=p[2]),
                    orientation=Quaternion(x=o[0], y=o[1], z=o[2], w=o[3]))
    msg.scale = Vector3(x=s[0], y=s[1], z=s[2])
    msg.color = _color(m.color)
    msg.lifetime = _duration(m.lifetime)
    msg.frame_locked = False
    msg.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in np.asarray(m.points, dtype=float)]
    msg.colors = [_color(c) for c in np.asarray(m.colors, dtype=float)]
    msg.text = m.text
    return msg


def to_marker_array(markers: list[Marker]) -> MarkerArray:
    """A scene (``markers.flight_markers``) as one ``visualization_msgs/MarkerArray``."""
    return MarkerArray(markers=[to_marker_msg(m) for m in markers])


def from_marker_msg(msg: MarkerMsg) -> Marker:
    """A ``visualization_msgs/Marker`` back as a :class:`markers.Marker` (the fields it has)."""
    p, o = msg.pose.position, msg.pose.orientation
    return Marker(
        ns=msg.ns, id=int(msg.id), type=int(msg.type), action=int(msg.action),
        position=np.array([p.x, p.y, p.z]), orientation=np.array([o.x, o.y, o.z, o.w]),
        scale=np.array([msg.scale.x, msg.scale.y, msg.scale.z]),
        color=np.array([msg.color.r, msg.color.g, msg.color.b, msg.color.a]),
        points=np.array([[q.x, q.y, q.z] for q in msg.points], dtype=float).reshape(-1, 3),
        colors=np.array([[c.r, c.g, c.b, c.a] for c in msg.colors], dtype=float).reshape(-1, 4),
        text=msg.text, lifetime=msg.lifetime.sec + msg.lifetime.nanosec * 1e-9,
        frame_id=msg.header.frame_id,
        stamp_ns=int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))


def from_marker_array(msg: MarkerArray) -> list[Marker]:
    return [from_marker_msg(m) for m in msg.markers]


def finite_marker(msg: MarkerMsg) -> bool:
    """Whether every number of a Marker message is finite (a viewer rejects NaN poses)."""
    vals = [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z,
            msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
            msg.pose.orientation.w, msg.scale.x, msg.scale.y, msg.scale.z]
    vals += [c for q in msg.points for c in (q.x, q.y, q.z)]
    return all(math.isfinite(v) for v in vals)
