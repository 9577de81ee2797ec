"""Recorder node: every published message is in the bag; SIGTERM closes it, SIGKILL keeps it."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest

from cbf_transport_bench import message_roundtrip as smoke
from cbf_transport_common import topics as T
from cbf_transport_recording import bag

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90)]
N = 3


def _publishers(ctx):
    from rosgraph_msgs.msg import Clock

    import cbf_transport_msgs.msg as M
    from cbf_transport_common.ros import qos
    node = ctx.node('test_talker')
    samples = smoke.sample_messages()
    pubs, msgs = {}, {}
    for topic, msgtype in T.graph_topics(N).items():
        name = msgtype.split('/')[-1]
        cls = Clock if name == 'Clock' else getattr(M, name)
        pubs[topic] = node.create_publisher(cls, topic, qos(T.STATUS if topic in T.LATCHED_TOPICS else T.LOCKSTEP))
        msgs[topic] = Clock() if name == 'Clock' else samples[name]
    return pubs, msgs


def _start_recorder(ctx, tmp_path, path, name='recorder'):
    from rosutil import python_child
    return python_child(ctx, tmp_path, name, '-m', 'cbf_transport_recording.recorder_node',
                        '--ros-args', '-p', f'bag_path:={path}', '-p', f'num_uavs:={N}',
                        '-p', 'flush_interval:=0.2', '-p', 'extra_topics:=["/extra/clock:'
                        'rosgraph_msgs/msg/Clock"]')


def _publish(pubs, msgs, rounds, stamp0=0):
    """``rounds`` messages on every topic; stamps count up so the order can be checked."""
    for k in range(rounds):
        for topic, pub in pubs.items():
            m = msgs[topic]
            stamp = m.clock if topic == T.CLOCK_TOPIC else m.header.stamp
            stamp.sec, stamp.nanosec = stamp0 + k, 7
            pub.publish(m)
        time.sleep(0.002)     # paces the burst (~8000 msg/s), it does not wait for anything


def _wait_subscribed(pubs, rec, timeout=30):
    from rosutil import wait_for
    wait_for(lambda: (not rec.alive() and pytest.fail(rec.output())) or
             all(p.get_subscription_count() > 0 for p in pubs.values()), timeout,
             'the recorder to subscribe to every topic')


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM])
def test_recorder_counts_equal_published_counts(ros, tmp_path, stop):
    """Stopped right after the last publish (as the launcher does), the recorder still takes
    every message already sent before it closes the bag."""
    path = tmp_path / 'run'
    pubs, msgs = _publishers(ros)
    rec = _start_recorder(ros, tmp_path, path)
    try:
        _wait_subscribed(pubs, rec)
        rounds = 150
        _publish(pubs, msgs, rounds)
        expected = {t: rounds for t in T.graph_topics(N)} | {'/extra/clock': 0}
        os.killpg(rec.proc.pid, stop)
        rec.proc.wait(timeout=30)
        assert rec.proc.returncode == 0, rec.output()
    finally:
        rec.stop()
    out = rec.output()
    summary = json.loads(bag.counts_path(path).read_text())
    assert summary['counts'] == expected and summary['clean_close'] is True
    assert 'closed: %d messages' % (rounds * len(pubs)) in out
    run = bag.load_run(path)
    assert run.clean_close and not run.problems and run.counts == expected
    assert [p.name for p in path.glob('*.mcap')] == ['run.mcap']          # merged on close
    ts = run[T.TEAM_STATE]
    np.testing.assert_array_equal(ts['header.stamp.sec'], np.arange(rounds))
    sent = msgs[T.TEAM_STATE]
    assert ts['payload_position.x'][0] == sent.payload_position.x
    assert ts['header.frame_id'][0] == sent.header.frame_id
    assert ts['uavs.tension'].shape == (rounds, len(sent.uavs))
    active = run[T.ALLOCATOR_STATUS]['active_uavs']
    assert active.shape == (rounds, len(msgs[T.ALLOCATOR_STATUS].active_uavs))


def test_a_status_published_before_the_recorder_matched_is_recorded(ros, tmp_path):
    """/plant/status is transient local: statuses the plant sent before the recorder's
    subscription matched (the plant may start once the launcher's subscription is matched) reach
    the bag from the writer's history."""
    from rosutil import wait_for
    pubs, msgs = _publishers(ros)
    status = msgs[T.PLANT_STATUS]
    for k in range(3):
        status.header.stamp.sec = k
        pubs[T.PLANT_STATUS].publish(status)
    path = tmp_path / 'late'
    rec = _start_recorder(ros, tmp_path, path)
    try:
        _wait_subscribed(pubs, rec)
        wait_for(lambda: 'recording' in rec.output(), 30, 'the recorder to start recording')
        os.killpg(rec.proc.pid, signal.SIGINT)
        rec.proc.wait(timeout=30)
        assert rec.proc.returncode == 0, rec.output()
    finally:
        rec.stop()
    run = bag.load_run(path)
    assert run.counts[T.PLANT_STATUS] == 3 and run.counts[T.TEAM_STATE] == 0
    np.testing.assert_array_equal(run[T.PLANT_STATUS]['header.stamp.sec'], [0, 1, 2])


def test_recorder_killed_keeps_everything_flushed(ros, tmp_path):
    from rosutil import wait_for
    path = tmp_path / 'killed'
    pubs, msgs = _publishers(ros)
    rec = _start_recorder(ros, tmp_path, path)
    try:
        _wait_subscribed(pubs, rec)
        _publish(pubs, msgs, 40)
        expected = {t: 40 for t in T.graph_topics(N)} | {'/extra/clock': 0}
        wait_for(lambda: bag.bag_counts(path) == expected, 30, 'the first 40 rounds flushed')
        os.killpg(rec.proc.pid, signal.SIGKILL)
        rec.proc.wait(timeout=10)
    finally:
        rec.stop()
    run = bag.load_run(path)
    assert run.counts == expected and run.clean_close is False
    assert not bag.counts_path(path).exists()
    np.testing.assert_array_equal(run[T.TEAM_STATE]['header.stamp.sec'], np.arange(40))


def test_recorder_rejects_bad_parameters(ros, tmp_path):
    from rosutil import python_child
    (tmp_path / 'exists').mkdir()
    cases = [
        ([], 'bag_path is required'),
        (['-p', f'bag_path:={tmp_path / "exists"}'], 'exists already'),
        (['-p', f'bag_path:={tmp_path / "x"}', '-p', 'storage:=rosbag1'], 'storage'),
        (['-p', f'bag_path:={tmp_path / "y"}', '-p', 'extra_topics:=["nocolon"]'], 'extra_topics'),
    ]
    for k, (params, text) in enumerate(cases):
        child = python_child(ros, tmp_path, f'bad{k}', '-m', 'cbf_transport_recording.recorder_node',
                             '--ros-args', *params)
        try:
            child.proc.wait(timeout=30)
        finally:
            child.stop()
        assert child.proc.returncode == 2, child.output()
        assert text in child.output()
