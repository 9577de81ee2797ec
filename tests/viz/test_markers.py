"""The marker core: a well-formed scene that matches the state it was built from (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenes import SYSTEM, make_step  # noqa: E402

from cbf_transport_common import geometry, separation
from cbf_transport_common.system import SystemParams
from cbf_transport_viz import markers as mk


def by_key(markers):
    return {m.key: m for m in markers}


def test_scene_is_well_formed():
    step = make_step()
    ref = np.c_[np.linspace(0, 5, 50), np.zeros(50), np.zeros(50)]
    ms = mk.flight_markers(step, SYSTEM, reference_path=ref, flown_path=ref[:10],
                           style=mk.MarkerStyle(d_show=10.0))
    keys = [m.key for m in ms]
    assert len(keys) == len(set(keys)), 'one (ns, id) per object'
    added = [m for m in ms if m.action == mk.ADD]
    assert {m.ns for m in added} == {'payload', 'cable', 'cone', 'uav', 'separation',
                                     'separation_label', 'reference', 'flown'}
    for m in ms:
        assert m.frame_id == 'world' and m.stamp_ns == step.stamp_ns
    for m in added:
        assert np.all(np.asarray(m.scale) > 0), m.key
        assert np.all((m.color >= 0) & (m.color <= 1)) and m.color.shape == (4,), m.key
        assert np.all(np.isfinite(m.points)) and np.all(np.isfinite(m.position)), m.key
        assert np.linalg.norm(m.orientation) == pytest.approx(1.0), m.key
        if m.type == mk.LINE_STRIP:
            assert len(m.points) >= 2
        if m.type == mk.LINE_LIST:
            assert len(m.points) % 2 == 0 and len(m.points) > 0
        if m.type == mk.TRIANGLE_LIST:
            assert len(m.points) % 3 == 0 and len(m.points) > 0
            assert np.all(m.scale == 1.0)
    assert sum(m.ns == 'separation' for m in added) == 3


def test_box_pose_equals_the_payload_state():
    rot = geometry.expm_so3(np.array([0.3, -0.2, 1.1]))
    step = make_step(rotation=rot)
    box = by_key(mk.flight_markers(step, SYSTEM))[('payload', 0)]
    assert box.type == mk.CUBE
    np.testing.assert_array_equal(box.position, step.payload_position)
    np.testing.assert_allclose(geometry.quaternion_to_rotation(box.orientation), rot, atol=1e-12)
    np.testing.assert_array_equal(box.scale, SYSTEM.payload_size)
    # a quaternion gives the same box as the matrix
    quat_step = mk.FlightStep(step.stamp_ns, step.payload_position, geometry.rotation_to_quaternion(rot),
                              step.cable_directions, step.uav_positions, step.attachment_points,
                              step.barrier)
    box_q = by_key(mk.flight_markers(quat_step, SYSTEM))[('payload', 0)]
    np.testing.assert_allclose(geometry.quaternion_to_rotation(box_q.orientation), rot, atol=1e-12)


def test_cables_cones_and_uavs_sit_on_the_state():
    step = make_step(seed=3)
    m = by_key(mk.flight_markers(step, SYSTEM))
    th = SYSTEM.cone_half_angle
    for i in range(1, SYSTEM.n + 1):
        cable = m[('cable', i)]
        np.testing.assert_allclose(cable.world_points(), [step.attachment_points[i - 1],
                                                          step.uav_positions[i - 1]])
        uav = m[('uav', i)]
        np.testing.assert_array_equal(uav.position, step.uav_positions[i - 1])
        np.testing.assert_allclose(uav.scale, [SYSTEM.uav_size, SYSTEM.uav_size, SYSTEM.uav_thickness])
        cone = m[('cone', i)]
        np.testing.assert_array_equal(cone.position, step.attachment_points[i - 1])
        v = cone.world_points() - step.attachment_points[i - 1]
        rim = v[np.linalg.norm(v, axis=1) > 1e-9]
        np.testing.assert_allclose(np.linalg.norm(rim, axis=1), SYSTEM.cable_length[i - 1])
        np.testing.assert_allclose(np.arccos(rim[:, 2] / np.linalg.norm(rim, axis=1)), th, atol=1e-12)
        # the UAV (cable inside the cone) is inside the cone's slant height and angle
        d = step.uav_positions[i - 1] - step.attachment_points[i - 1]
        assert math.acos(d[2] / np.linalg.norm(d)) < th
        assert cone.color[3] < 0.5, 'the cone is translucent'


def test_cable_colour_is_monotone_in_h():
    h_full = 1 - math.cos(SYSTEM.cone_half_angle)
    hs = np.linspace(-0.5 * h_full, 1.5 * h_full, 201)
    cols = np.array([mk.barrier_color(h, h_full) for h in hs])
    assert np.all(np.diff(cols[:, 0]) <= 1e-12), 'red never rises with h'
    assert np.all(np.diff(cols[:, 1]) >= -1e-12), 'green never falls with h'
    assert cols[0, 0] > 0.8 > cols[0, 1], 'red at and outside the boundary'
    assert cols[-1, 1] > 0.7 > cols[-1, 0], 'green well inside'
    assert np.all((cols >= 0) & (cols <= 1))
    assert mk.barrier_color(float('nan'), h_full) == mk.H_UNKNOWN
    # through flight_markers: the cable nearer the boundary is redder
    greens = []
    for tilt in (0.1, 0.95):
        step = make_step(seed=5, tilt=tilt)
        m = by_key(mk.flight_markers(step, SYSTEM))
        greens.append([m[('cable', i)].color[1] - m[('cable', i)].color[0] for i in (1, 2, 3)])
    assert np.all(np.array(greens[0]) > np.array(greens[1]))


def test_separation_shown_below_the_threshold_with_the_right_ends():
    step = make_step(seed=1)
    pairs = separation.separations(step.uav_positions, step.attachment_points, SYSTEM.uav_size,
                                   SYSTEM.uav_thickness)
    ds = sorted(p[2] for p in pairs)
    threshold = 0.5 * (ds[0] + ds[1])
    m = by_key(mk.flight_markers(step, SYSTEM, style=mk.MarkerStyle(d_show=threshold)))
    shown = [k for k, v in m.items() if k[0] == 'separation' and v.action == mk.ADD]
    assert len(shown) == 1
    i, j, d, kind = min(pairs, key=lambda p: p[2])
    pid = mk.pair_id(i, j, SYSTEM.n)
    assert shown == [('separation', pid)]
    line = m[('separation', pid)].world_points()
    if kind == separation.UAV_UAV:
        np.testing.assert_allclose(line, step.uav_positions[[i - 1, j - 1]])
        assert np.hypot(*(line[0] - line[1])[:2]) - SYSTEM.uav_size == pytest.approx(d)
    else:
        assert np.hypot(*(line[0] - line[1])[:2]) - 0.5 * SYSTEM.uav_size == pytest.approx(d)
    assert f'{d:.2f}' in m[('separation_label', pid)].text
    # given pairs are used as given; none below the threshold: every pair deleted
    fake = [(a, b, 5.0, 0) for a, b, _, _ in pairs]
    step2 = mk.FlightStep(**{**step.__dict__, 'separations': fake})
    m2 = mk.flight_markers(step2, SYSTEM, style=mk.MarkerStyle(d_show=threshold))
    assert all(x.action == mk.DELETE for x in m2 if x.ns.startswith('separation'))


def test_ids_are_stable_and_missing_objects_are_deleted():
    step = make_step(seed=2)
    full = mk.flight_markers(step, SYSTEM, reference_path=np.zeros((5, 3)) + [[0, 0, 0]] * 5,
                             flown_path=np.arange(15.0).reshape(5, 3))
    x = step.uav_positions.copy()
    x[1] = np.nan
    broken = mk.FlightStep(**{**step.__dict__, 'uav_positions': x})
    part = mk.flight_markers(broken, SYSTEM, reference_path=None, flown_path=np.zeros((1, 3)))
    assert [m.key for m in full] == [m.key for m in part]
    p = by_key(part)
    for ns in ('cable', 'cone', 'uav'):
        assert p[(ns, 2)].action == mk.DELETE and p[(ns, 1)].action == mk.ADD
    assert p[('reference', 0)].action == mk.DELETE and p[('flown', 0)].action == mk.DELETE
    assert by_key(full)[('flown', 0)].action == mk.ADD


def test_bad_inputs_are_named():
    step = make_step()
    with pytest.raises(ValueError, match='system parameters have 4'):
        mk.flight_markers(step, SystemParams(uav_mass=np.ones(4), cable_length=np.ones(4),
                                             attachment_points=np.zeros((4, 3))))
    with pytest.raises(ValueError, match='cable_width'):
        mk.MarkerStyle(cable_width=0.0)
    with pytest.raises(ValueError, match='payload_orientation'):
        mk.as_quaternion(np.eye(2))


def test_core_modules_import_no_rclpy():
    """The 3D views run where only the bag is (no ROS graph): none of their modules imports rclpy
    or the visualization_msgs classes."""
    import subprocess
    import sys
    code = ('import sys; import cbf_transport_viz.markers, cbf_transport_analysis.run_arrays, '
            'cbf_transport_viz.animate, cbf_transport_viz.bag_scene, '
            'cbf_transport_viz.live_scene, cbf_transport_viz.marker_cdr, '
            'cbf_transport_viz.marker_bag, cbf_transport_viz.foxglove_live; '
            'bad = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "visualization_msgs")]; '
            'assert not bad, bad')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
