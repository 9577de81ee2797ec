"""The visualiser in the graph (cbf_launch --viz, a short lockstep run): the scene it publishes
is recorded with the run, each frame's box is the payload pose of the team state of its stamp,
its separations are the Flight's, and the Foxglove layout finds every topic and field it plots
in this real bag."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosutil import CONFIG
from test_foxglove_layout import LAYOUT, referenced_paths, split_path

from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_common import topics as T
from cbf_transport_recording import bag

pytestmark = [pytest.mark.ros, pytest.mark.slow]
DURATION = 1.0


@pytest.fixture(scope='module')
def viz_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('viz')
    cfg = tmp / 'scenario.yaml'
    cfg.write_text(yaml.safe_dump({'base': str(CONFIG / 'paper.yaml')}))
    res = subprocess.run([sys.executable, '-u', '-m', 'cbf_transport_launch.launcher', '--config',
                          str(cfg), '--out', str(tmp / 'out'), '--quiet', '--viz',
                          '--duration', str(DURATION)],
                         capture_output=True, text=True, timeout=240, start_new_session=True)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    return tmp / 'out', res.stdout


def test_the_scene_is_recorded_with_the_run(viz_run):
    out, log = viz_run
    assert 'every one of' in log and 'MISMATCH' not in log, 'published == recorded, /viz/* too'
    counts = bag.bag_counts(out / 'bag')
    assert counts[T.VIZ_MARKERS] == counts[T.VIZ_SEPARATIONS] > 0
    assert T.VIZ_TEAM_STATE not in counts, 'the plant\'s copy for the viewer is not recorded'
    published = json.loads((out / 'counts' / 'visualizer.json').read_text())
    assert published[T.VIZ_MARKERS] == counts[T.VIZ_MARKERS]
    assert (out / 'params' / 'visualizer.yaml').is_file()


def test_each_frame_shows_the_team_state_of_its_stamp(viz_run):
    out, _ = viz_run
    run = bag.load_run(out / 'bag', topics=[T.TEAM_STATE, T.VIZ_MARKERS, T.VIZ_SEPARATIONS])
    team, mk = run[T.TEAM_STATE], run[T.VIZ_MARKERS]
    row = {int(s): k for k, s in enumerate(team['stamp_ns'])}
    x, quat = team.vec('payload_position'), team.quat('payload_orientation')
    dt_ns = int(np.diff(team['stamp_ns'])[0])
    every = round(1e9 / dt_ns / 30.0)                       # control_rate / viz_rate
    stamps = []
    for k in range(mk.count):
        ns = list(mk['markers.ns'][k])
        sec, nsec = mk['markers.header.stamp.sec'][k], mk['markers.header.stamp.nanosec'][k]
        stamp = {int(a) * 10**9 + int(b) for a, b in zip(sec, nsec)}
        assert len(stamp) == 1, 'one stamp per frame'
        stamp = stamp.pop()
        stamps.append(stamp)
        assert set(mk['markers.header.frame_id'][k]) == {'world'}
        j = ns.index('payload')
        r = row[stamp]
        pos = [mk[f'markers.pose.position.{a}'][k][j] for a in 'xyz']
        ori = [mk[f'markers.pose.orientation.{a}'][k][j] for a in 'xyzw']
        np.testing.assert_array_equal(pos, x[r])
        np.testing.assert_allclose(ori, quat[r] / np.linalg.norm(quat[r]), atol=1e-15)
        for i in (1, 2, 3):                                 # the cable ends at UAV i
            c = next(m for m, (n, mid) in enumerate(zip(ns, mk['markers.id'][k])) if (n, mid) == ('cable', i))
            top = [mk[f'markers.points.{a}'][k][c][1] for a in 'xyz']
            np.testing.assert_array_equal(top, team.vec('uavs.position')[r, i - 1])
    assert all(s % (every * dt_ns) == 0 for s in stamps), 'every round(control_rate / viz_rate) steps'
    assert stamps == sorted(stamps) and stamps[0] == 0, 'the plant waited for the visualiser'
    # best effort, depth 1: a frame may be dropped only if the visualiser stalls a whole period
    assert len(stamps) >= 0.9 * (team.count - 1) // every + 1


def test_separations_equal_the_flights(viz_run):
    out, _ = viz_run
    f = flight_from_bag(out / 'bag')
    sep = bag.load_run(out / 'bag', topics=[T.VIZ_SEPARATIONS])[T.VIZ_SEPARATIONS]
    row = {int(round(t * 1e9)): k for k, t in enumerate(f.t)}
    checked = 0
    for s, d in zip(sep['stamp_ns'], sep['pairs.distance']):
        if int(s) in row:
            np.testing.assert_allclose(d, f.D[row[int(s)]], atol=1e-12)
            checked += 1
    assert checked >= sep.count - 1


def test_the_layout_finds_its_topics_in_the_recorded_bag(viz_run):
    out, _ = viz_run
    layout = json.loads(Path(LAYOUT).read_text())
    run = bag.load_run(out / 'bag', topics=[T.VIZ_SEPARATIONS, T.safety_status(1), T.safety_status(2),
                                            T.safety_status(3), T.allocator_command(1)])
    for path in referenced_paths(layout):
        topic, fields = split_path(path)
        assert topic in run.msgtypes, f'{path}: {topic} is not in the bag ({sorted(run.msgtypes)})'
        if fields:
            data = run[topic]
            assert data.count > 0, topic
            assert any(k == fields or k.startswith(fields + '.') for k in data), f'{path}: no {fields}'
