"""docs/foxglove_layout.json: well formed, and every topic and field it reads is in the bags
(a run's bag with the graph's topics, and the marker bag cbf_markers makes from it; the bag of
a run with the visualiser: tests/ros/test_visualizer.py)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import bagsynth as S
import numpy as np
import pytest
from scenes import SYSTEM

from cbf_transport_common import topics as T
from cbf_transport_recording import bag
from cbf_transport_viz import bag_scene as scene
from cbf_transport_viz import marker_bag

LAYOUT = Path(__file__).resolve().parents[2] / 'docs' / 'foxglove_layout.json'
STEPS = 60


@pytest.fixture(scope='module')
def layout():
    return json.loads(LAYOUT.read_text())


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp('layout')
    S.write_synthetic_run(root / 'run' / 'bag', steps=STEPS)
    f, _, _ = scene.load_view(root / 'run' / 'bag')
    n = marker_bag.write_marker_bag(f, SYSTEM, root / 'markers', rate=10.0)
    return bag.load_run(root / 'run' / 'bag'), read_markers(root / 'markers'), f, n, root / 'markers'


def read_markers(path):
    """(log time, MarkerArray) of a marker bag, decoded by rosbags' own reader."""
    from rosbags.highlevel import AnyReader  # noqa: PLC0415
    with AnyReader([path], default_typestore=bag.make_typestore()) as reader:
        assert sorted(c.topic for c in reader.connections) == sorted(T.viz_topics())
        conns = [c for c in reader.connections if c.topic == T.VIZ_MARKERS]
        return [(ts, reader.deserialize(raw, c.msgtype)) for c, ts, raw in reader.messages(conns)]


def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node['first']) + _panel_ids(node['second'])


def referenced_paths(layout) -> list[str]:
    """Every message path the layout reads (3D topics and plot series, reference lines excluded)."""
    paths = []
    for pid, cfg in layout['configById'].items():
        if pid.startswith('3D!'):
            paths += [t for t, s in cfg['topics'].items() if s.get('visible')]
        if pid.startswith('Plot!'):
            for p in cfg['paths']:
                try:
                    float(p['value'])
                except ValueError:
                    paths.append(p['value'])
    return paths


def split_path(path: str) -> tuple[str, str]:
    """``/topic.field[0].sub.@fn`` -> (``/topic``, ``field.sub``)."""
    m = re.match(r'^(/[^.\[{]+)(.*)$', path)
    assert m, path
    fields = re.sub(r'\[[^\]]*\]', '', m.group(2)).lstrip('.')
    fields = '.'.join(f for f in fields.split('.') if f and not f.startswith('@'))
    return m.group(1), fields


def test_layout_is_well_formed(layout):
    assert set(_panel_ids(layout['layout'])) == set(layout['configById'])
    scene = [c for p, c in layout['configById'].items() if p.startswith('3D!')]
    assert len(scene) == 1 and scene[0]['followTf'] == 'world'
    assert marker_bag.MARKERS_TOPIC in scene[0]['topics']
    plots = {p: c for p, c in layout['configById'].items() if p.startswith('Plot!')}
    assert {'Plot!barrier', 'Plot!separation', 'Plot!tracking'} <= set(plots)
    for cfg in plots.values():
        for p in cfg['paths']:
            assert p['timestampMethod'] == 'receiveTime', 'bag time: plant stamps start at 0'


def test_every_path_exists_in_the_recorded_bags(layout, runs):
    run = runs[0]
    have = {t: run[t] for t in run.msgtypes}
    viz = bag.load_run(runs[4])
    have.update({t: viz[t] for t in viz.msgtypes})
    assert set(run.msgtypes) == set(T.graph_topics(3)), 'the synthetic bag has the graph\'s topics'
    for path in referenced_paths(layout):
        topic, fields = split_path(path)
        assert topic in have, f'{path}: topic {topic} is in no bag ({sorted(have)})'
        if fields:
            data = have[topic]
            assert any(k == fields or k.startswith(fields + '.') for k in data), \
                f'{path}: {topic} has no field {fields} ({sorted(data)[:12]} ...)'


def test_marker_bag_holds_the_scene_on_the_run_time_line(runs):
    _, markers, f, n, _ = runs
    keep = marker_bag.decimated_steps(f.t, 10.0)
    assert len(markers) == n == len(keep) == int(np.ceil(STEPS * S.DT * 10.0 - 1e-9))
    np.testing.assert_array_equal([ts for ts, _ in markers], f.log_time_ns[keep])
    for (_, msg), k in zip(markers, keep):
        stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msg.markers}
        assert stamps == {scene.stamp_ns_of(f, k)}
        assert {m.header.frame_id for m in msg.markers} == {'world'}
        assert len({(m.ns, m.id) for m in msg.markers}) == len(msg.markers)
        box = next(m for m in msg.markers if m.ns == 'payload')
        p = box.pose.position
        np.testing.assert_array_equal([p.x, p.y, p.z], f.x[k])
    flown = [next(m for m in msg.markers if m.ns == 'flown') for _, msg in markers[1:]]
    assert len(flown[-1].points) > len(flown[0].points) >= 2, 'the path flown grows'
    np.testing.assert_array_equal([[p.x, p.y, p.z] for p in flown[-1].points], f.x[keep])
