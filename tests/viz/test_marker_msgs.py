"""The MarkerArray converter: a scene survives rclpy serialization unchanged."""

from __future__ import annotations

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from scenes import SYSTEM, make_step
from visualization_msgs.msg import Marker as MarkerMsg
from visualization_msgs.msg import MarkerArray

from cbf_transport_viz import marker_msgs
from cbf_transport_viz import markers as mk


def scene():
    ref = np.c_[np.linspace(0, 5, 30), np.sin(np.linspace(0, 5, 30)), np.zeros(30)]
    return mk.flight_markers(make_step(seed=4), SYSTEM, reference_path=ref, flown_path=ref[:7],
                             style=mk.MarkerStyle(d_show=10.0, lifetime=0.25))


def assert_same(a: mk.Marker, b: mk.Marker):
    assert (a.ns, a.id, a.type, a.action, a.text, a.frame_id, a.stamp_ns) == \
        (b.ns, b.id, b.type, b.action, b.text, b.frame_id, b.stamp_ns)
    for f in ('position', 'orientation', 'scale', 'points', 'colors'):
        np.testing.assert_array_equal(np.asarray(getattr(a, f), dtype=float),
                                      np.asarray(getattr(b, f), dtype=float), err_msg=f'{a.key} {f}')
    # ColorRGBA is float32
    np.testing.assert_allclose(a.color, b.color, atol=1e-7)
    assert abs(a.lifetime - b.lifetime) < 1e-9


def test_marker_array_round_trips_through_serialization():
    ms = scene()
    msg = marker_msgs.to_marker_array(ms)
    assert isinstance(msg, MarkerArray) and len(msg.markers) == len(ms)
    raw = serialize_message(msg)
    back = deserialize_message(raw, MarkerArray)
    got = marker_msgs.from_marker_array(back)
    assert len(got) == len(ms)
    for a, b in zip(ms, got):
        assert_same(a, b)
    assert all(marker_msgs.finite_marker(m) for m in back.markers)


def test_message_fields_are_the_markers_constants():
    msg = marker_msgs.to_marker_array(scene())
    types = {m.ns: m.type for m in msg.markers if m.action == MarkerMsg.ADD}
    assert types['payload'] == MarkerMsg.CUBE and types['uav'] == MarkerMsg.CYLINDER
    assert types['cable'] == MarkerMsg.LINE_STRIP and types['cone'] == MarkerMsg.TRIANGLE_LIST
    assert types['separation'] == MarkerMsg.LINE_LIST
    assert types['separation_label'] == MarkerMsg.TEXT_VIEW_FACING
    assert mk.DELETE == MarkerMsg.DELETE and mk.ADD == MarkerMsg.ADD
    assert {m.header.frame_id for m in msg.markers} == {'world'}
    assert msg.markers[0].lifetime.nanosec == 250_000_000


# --- marker_cdr: the wire bytes without message objects --------------------------------------

def test_marker_cdr_bytes_equal_rclpy_serialize():
    from cbf_transport_viz import marker_cdr
    ms = scene()
    rng = np.random.default_rng(3)
    ms[0].colors = rng.uniform(0, 1, (5, 4))               # a per-point colour sequence too
    ms[1].text = 'h\u00e9llo'                                # UTF-8 text
    ms[2].stamp_ns = 12 * 10**9 + 345
    w = marker_cdr.encode(ms)
    ours, theirs = bytes(w.buf), serialize_message(marker_msgs.to_marker_array(ms))
    assert len(ours) == len(theirs)
    pad = np.zeros(len(ours), bool)
    for off, n in w.padding:
        pad[off:off + n] = True
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(theirs, np.uint8)
    assert np.array_equal(a[~pad], b[~pad]), 'every byte but the padding (rclpy leaves it unset)'
    assert not a[pad].any()
    back = marker_msgs.from_marker_array(deserialize_message(ours, MarkerArray))
    assert len(back) == len(ms)
    for x, y in zip(back, ms):
        y.color = np.float32(y.color).astype(float)
        y.colors = np.float32(y.colors).astype(float)
        assert_same(x, y)


def test_marker_cdr_of_an_empty_array():
    from cbf_transport_viz import marker_cdr
    assert marker_cdr.marker_array_bytes([]) == serialize_message(MarkerArray())
