"""Liveness and bad input (issue 6, item 2): a UAV node whose allocator is silent sends the
documented safe hold (QP_SAFE_HOLD, hold on its current cable geometry) within
graph.peer_timeout instead of waiting; NaN in its inputs gives QP_SAFE_HOLD too; a rogue
publisher of thrust for a UAV that is not configured is reported by the plant and ignored."""

import sys

import numpy as np
import pytest
from rosutil import Child, wait_for

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.paramfile import write_params_file
from cbf_transport_common.ros import qos
from cbf_transport_common.states import AllocatorCommand, CableState, PayloadState, TeamState, UavFeedback
from cbf_transport_control.uav_controller import HOLD_DAMPING
from cbf_transport_msgs.msg import AllocatorCommand as AllocatorCommandMsg
from cbf_transport_msgs.msg import SafetyStatus, ThrustCommand
from cbf_transport_msgs.msg import TeamState as TeamStateMsg

pytestmark = [pytest.mark.ros]


def uav_child(ros, tmp_path, peer_timeout, **sections):
    from rosutil import CONFIG

    from cbf_transport_scenario.scenario_file import load_config
    cfg = load_config(CONFIG / 'paper.yaml', {'faults': {'peer_timeout': peer_timeout}, **sections})
    p = cfg.node_params('uav')
    p['uav'] = {'index': 1}
    p['graph']['record'] = False        # no recorder here: the test's subscriptions stand in for plant + allocator
    f = write_params_file(tmp_path / 'uav1.yaml', '/uav1/uav_controller', p)
    from cbf_transport_launch.launcher import find_executable
    exe = find_executable('cbf_transport_control', 'uav_node')
    return Child([exe, '--ros-args', '-r', '__node:=uav_controller', '-r', '__ns:=/uav1',
                  '--params-file', str(f), '-p', 'use_sim_time:=false'], ros.env,
                 tmp_path / 'uav1.log', 'uav1'), cfg


def test_silent_allocator_gives_safe_hold_and_nan_too(ros, tmp_path):
    peer_timeout = 3.0
    child, cfg = uav_child(ros, tmp_path, peer_timeout=peer_timeout)
    node = ros.node('fake_graph')
    q = qos(topics.LOCKSTEP)
    got = {'thrust': [], 'safety': []}
    node.create_subscription(ThrustCommand, topics.thrust_command(1), got['thrust'].append, q)
    ros.node('fake_allocator').create_subscription(ThrustCommand, topics.thrust_command(1),
                                                   lambda m: None, q)
    node.create_subscription(SafetyStatus, topics.safety_status(1), got['safety'].append, q)
    pub_t = node.create_publisher(TeamStateMsg, topics.TEAM_STATE, q)
    pub_a = node.create_publisher(AllocatorCommandMsg, topics.allocator_command(1), q)
    try:
        wait_for(lambda: pub_t.get_subscription_count() >= 1 and pub_a.get_subscription_count() >= 1,
                 30, 'the UAV node to subscribe')
        z = np.zeros(3)
        qdir = np.array([0.1, 0.0, 1.0]) / np.linalg.norm([0.1, 0.0, 1.0])
        vel = np.array([0.2, 0.0, 0.0])

        def state(k):
            stamp = k * 5_000_000
            cables = [CableState(stamp, i, qdir, z, 1.0, qdir, vel, 5.0) for i in (1, 2, 3)]
            fb = [UavFeedback(i, False, 0, z, False) for i in (1, 2, 3)]
            pub_t.publish(cv.encode_team_state(TeamState(stamp, k, PayloadState(stamp, z, z, np.eye(3), z),
                                                         cables, fb)))
            return stamp

        # step 0 with a NaN command -> safe hold at once
        s0 = state(0)
        nan = np.array([np.nan, 0.0, 0.0])
        pub_a.publish(cv.encode_allocator_command(AllocatorCommand(s0, 1, nan, z, z, z, z, z, z, False)))
        wait_for(lambda: len(got['safety']) >= 1, 30, 'the answer to a NaN command')
        assert got['safety'][0].qp_status == SafetyStatus.QP_SAFE_HOLD
        t0 = got['thrust'][0].thrust
        assert np.all(np.isfinite([t0.x, t0.y, t0.z]))
        # step 1: states only, the allocator stays silent -> safe hold after peer_timeout
        state(1)
        wait_for(lambda: len(got['safety']) >= 2, 10, 'the safe hold of a silent allocator')
        assert got['safety'][1].qp_status == SafetyStatus.QP_SAFE_HOLD
        t1 = got['thrust'][1].thrust
        u = np.array([t1.x, t1.y, t1.z])
        sysp = cfg.system
        m, g = sysp.uav_mass[0], sysp.gravity
        t_h = sysp.payload_mass * g / sysp.n / max(qdir[2], 0.5)
        expect = np.clip(np.array([0, 0, m * g]) + t_h * qdir - HOLD_DAMPING * m * vel,
                         [-20, -20, 0], [20, 20, 45])
        np.testing.assert_allclose(u, expect, atol=1e-9)   # hold on the current cable geometry
        # once silent, later steps are answered at once: a second wait for the allocator would take
        # peer_timeout again, and the log would name it a second time
        state(2)
        wait_for(lambda: len(got['safety']) >= 3, 0.8 * peer_timeout, 'the safe hold of the next step, without a second wait')
        assert got['safety'][2].qp_status == SafetyStatus.QP_SAFE_HOLD
        assert child.output().count('the allocator is silent') == 1, child.output()
    finally:
        child.stop()


def test_the_runs_last_state_is_not_waited_on(ros, tmp_path):
    """In lockstep the allocator does not answer the run's last state (the plant will not step
    again); the UAV does not wait for that answer either, so a shutdown slower than
    graph.peer_timeout is not logged as a silent allocator (seen on a loaded machine)."""
    peer_timeout, steps = 0.5, 4
    child, cfg = uav_child(ros, tmp_path, peer_timeout=peer_timeout, run={'duration': steps * 0.005})
    node = ros.node('fake_graph')
    q = qos(topics.LOCKSTEP)
    got = []
    node.create_subscription(ThrustCommand, topics.thrust_command(1), got.append, q)
    pub_t = node.create_publisher(TeamStateMsg, topics.TEAM_STATE, q)
    pub_a = node.create_publisher(AllocatorCommandMsg, topics.allocator_command(1), q)
    try:
        wait_for(lambda: pub_t.get_subscription_count() >= 1 and pub_a.get_subscription_count() >= 1,
                 30, 'the UAV node to subscribe')
        z = np.zeros(3)
        qdir = np.array([0.0, 0.0, 1.0])
        for k in range(steps + 1):
            stamp = k * 5_000_000
            cables = [CableState(stamp, i, qdir, z, 1.0, qdir, z, 5.0) for i in (1, 2, 3)]
            fb = [UavFeedback(i, False, 0, z, False) for i in (1, 2, 3)]
            pub_t.publish(cv.encode_team_state(TeamState(stamp, k, PayloadState(stamp, z, z, np.eye(3), z),
                                                         cables, fb)))
            if k < steps:       # the allocator answers every state but the last
                pub_a.publish(cv.encode_allocator_command(AllocatorCommand(stamp, 1, np.array([0, 0, 5.0]),
                                                                           z, z, z, z, z, z, False)))
                wait_for(lambda: len(got) >= k + 1, 30, f'the thrust of step {k}')
        with pytest.raises(TimeoutError):     # three times the timeout: no hold, no error
            wait_for(lambda: 'silent' in child.output() or len(got) > steps, 3 * peer_timeout, 'a hold')
        assert len(got) == steps and '[ERROR]' not in child.output(), child.output()
    finally:
        child.stop()


def test_rogue_thrust_publisher_is_reported_and_ignored(ros, tmp_path):
    import os
    import subprocess

    from faultutil import scenario
    node = ros.node('rogue')
    pub = node.create_publisher(ThrustCommand, '/uav7/thrust_command', qos(topics.LOCKSTEP))
    cfg = scenario(tmp_path, run={'duration': 1.0})
    env = dict(ros.env)
    log = tmp_path / 'launch.log'
    with open(log, 'w') as f:
        proc = subprocess.Popen([sys.executable, '-u', '-m', 'cbf_transport_launch.launcher', '--config',
                                 str(cfg), '--out', str(tmp_path / 'out'), '--quiet'], env=env,
                                stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            def tick():
                m = ThrustCommand()
                m.uav_index = 7
                m.thrust.z = 1000.0
                pub.publish(m)
                return proc.poll() is not None
            wait_for(tick, 120, 'the launcher to finish', interval=0.05)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, 9)
    assert proc.returncode == 0, log.read_text()[-3000:]
    sim = (tmp_path / 'out' / 'logs' / 'simulator.log').read_text()
    assert 'rogue publisher' in sim and '/uav7/thrust_command' in sim
    from cbf_transport_recording.bag import load_run
    st = load_run(tmp_path / 'out' / 'bag', topics=['/plant/status'])['/plant/status']
    assert 'ignored rogue thrust publishers' in str(st['message'][-1])
    assert int(st['rejected_commands'][-1]) == 0          # never even taken in
