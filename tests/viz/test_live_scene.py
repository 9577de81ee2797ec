"""The live scene: frames of team states (the box at the payload pose, static parts sent
rarely, the path flown in chunks that add up to every position), and the visualiser's config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenes import SYSTEM

from cbf_transport_common import geometry, separation
from cbf_transport_common.states import RELEASED, CableState, PayloadState, TeamState, UavFeedback
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_scenario.options import default_config
from cbf_transport_scenario.scenario_file import load_config
from cbf_transport_viz import live_scene as ls
from cbf_transport_viz import markers as mk

DT_NS = 33_000_000


def team(k: int, rng=None, released=()) -> TeamState:
    """A consistent team state at step k: the payload moves along x, cables tilted at random."""
    rng = rng or np.random.default_rng(k)
    x_l = np.array([0.1 * k, 0.3 * math.sin(0.2 * k), 1.0])
    r_l = geometry.expm_so3(rng.normal(0, 0.1, 3))
    quat = geometry.rotation_to_quaternion(r_l)
    cables, fb = [], []
    for i in range(SYSTEM.n):
        ang, az = 0.6 * SYSTEM.cone_half_angle * rng.uniform(), rng.uniform(0, 2 * math.pi)
        q = np.array([math.sin(ang) * math.cos(az), math.sin(ang) * math.sin(az), math.cos(ang)])
        anchor = x_l + r_l @ SYSTEM.attachment_points[i]
        x = anchor + SYSTEM.cable_length[i] * q
        cables.append(CableState(k * DT_NS, i + 1, q, np.zeros(3), float(SYSTEM.cable_length[i]),
                                 x, np.zeros(3), 5.0, status=RELEASED if i + 1 in released else 0))
        fb.append(UavFeedback(i + 1, True, k * DT_NS, np.zeros(3), False))
    payload = PayloadState(k * DT_NS, x_l, np.zeros(3), rotation=r_l, orientation=quat,
                           angular_velocity=np.zeros(3))
    return TeamState(k * DT_NS, k, payload, cables, fb)


def keys(frame, ns):
    return sorted(m.id for m in frame if m.ns == ns and m.action == mk.ADD)


def test_frame_box_is_the_payload_pose_and_the_scene_is_well_formed():
    ref = np.c_[np.linspace(0, 5, 40), np.zeros(40), np.ones(40)]
    scene = ls.LiveScene(SYSTEM, ref)
    t = team(3)
    frame = scene.frame(t)
    assert len({m.key for m in frame}) == len(frame), 'one (ns, id) per frame'
    box = next(m for m in frame if m.ns == 'payload')
    np.testing.assert_array_equal(box.position, t.payload.position)
    np.testing.assert_allclose(box.orientation, t.payload.orientation, atol=1e-15)
    for c in t.cables:
        cable = next(m for m in frame if m.key == ('cable', c.uav_index))
        np.testing.assert_allclose(cable.points[1], c.uav_position)
        np.testing.assert_allclose(cable.points[0], c.uav_position - c.length * c.direction)
    np.testing.assert_array_equal(next(m for m in frame if m.ns == 'reference').points, ref)
    want = separation.separations(np.array([c.uav_position for c in t.cables]),
                                  np.array([c.uav_position - c.length * c.direction for c in t.cables]),
                                  SYSTEM.uav_size, SYSTEM.uav_thickness)
    assert scene.last_step.separations == want
    assert all(m.frame_id == 'world' and m.stamp_ns == t.stamp_ns for m in frame)


def test_static_parts_go_out_rarely_and_the_path_flown_adds_up():
    scene = ls.LiveScene(SYSTEM, np.zeros((5, 3)) + [0, 0, 1], refresh_period=1.0, chunk_points=8)
    frames = [scene.frame(team(k)) for k in range(100)]      # 3.3 s of plant time
    with_ref = [k for k, f in enumerate(frames) if any(m.ns == 'reference' for m in f)]
    # the first frame, then the first at or after each further second of plant time
    assert with_ref == [0, 31, 62, 93]
    # chunk c is the open chunk of frames until it closes: its last send holds its final points
    last = {}
    for f in frames:
        for m in f:
            if m.ns == 'flown' and m.action == mk.ADD:
                last[m.id] = m.points
    path = np.concatenate([last[c][:-1] for c in sorted(last)[:-1]] + [last[max(last)]])
    want = np.array([team(k).payload.position for k in range(100)])
    np.testing.assert_array_equal(path, want)
    np.testing.assert_array_equal(scene.flown(), want)
    # between two refreshes a frame carries only the open chunk (and a chunk as it closes)
    sizes = [sum(1 for m in f if m.ns == 'flown') for f in frames]
    assert max(sizes[k] for k in range(1, 100) if k not in with_ref) <= 2
    assert sizes[93] == 93 // 7 + 1, "a refresh: every closed chunk (one closes every 7 frames) and the open one"


def test_track_keeps_the_path_and_a_new_run_clears_it():
    scene = ls.LiveScene(SYSTEM, np.zeros((0, 3)), chunk_points=4)
    for k in range(10):
        scene.track(team(k))
    assert len(scene.flown()) == 10
    frame = scene.frame(team(2))                 # plant time went back: a new run
    deleted = [m.id for m in frame if m.ns == 'flown' and m.action == mk.DELETE]
    assert deleted == list(range(4)), 'the old chunks 0..3 are deleted'
    assert len(scene.flown()) == 1
    ref = next(m for m in frame if m.ns == 'reference')
    assert ref.action == mk.DELETE, 'no reference path: its marker is deleted'


def test_a_released_uav_is_not_drawn_and_has_no_pairs():
    scene = ls.LiveScene(SYSTEM, np.zeros((0, 3)))
    frame = scene.frame(team(5, released=(2,)))
    assert keys(frame, 'uav') == [1, 3] and keys(frame, 'cable') == [1, 3]
    assert all(2 not in (i, j) for i, j, _, _ in scene.last_step.separations)
    assert len(scene.last_step.separations) == 1


def test_sampled_path_is_the_allocators_trajectory():
    cfg = load_config(default_config())
    traj = cfg['trajectory']
    path = ls.sample_path(traj, 2.0, dt=0.5)
    assert path.shape == (5, 3)
    np.testing.assert_array_equal(path[3], traj.at(1.5).x)
    assert len(ls.sample_path(traj, 0.0)) == int(ls.OPEN_HORIZON / ls.PATH_DT) + 1


@pytest.mark.parametrize('key, value, words', [
    ('refresh_period', 0.0, 'refresh_period'),
    ('chunk_points', 1, 'chunk_points'),
    ('foxglove_port', 70000, 'foxglove_port'),
    ('colour', 1, 'colour'),
])
def test_visualizer_params_name_a_bad_value(key, value, words):
    with pytest.raises(ConfigError, match=words):
        ls.VisualizerParams.from_section(Section({key: value}, 'scenario.yaml', 'visualizer'))


def test_launch_visualizer_needs_a_viz_rate():
    cfg = load_config(default_config(), {'launch': {'visualizer': True}})
    assert cfg.launch.visualizer and cfg.run.viz_rate == 30.0
    graph = cfg.node_params('visualizer')['graph']
    assert graph['viz_rate'] == 30.0 and graph['visualizer'] is True
    assert cfg.node_params('plant')['graph']['visualizer'] is True, 'the plant waits for it'
    assert load_config(default_config()).node_params('plant')['graph']['visualizer'] is False
    assert 'trajectory' in cfg.node_params('visualizer')
    with pytest.raises(ConfigError, match='viz_rate'):
        load_config(default_config(), {'launch': {'visualizer': True}, 'run': {'viz_rate': 0}})
