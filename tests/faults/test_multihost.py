"""Several machines (issue 6, item 4): the simulator, the allocator, every UAV node and the
launcher+recorder ('ctl') each on an emulated host (a network namespace on a private bridge,
tests/netns.py; discovery by ROS_STATIC_PEERS, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). A short
lockstep scenario gives the same bag as on one host (1e-9); then, with 4 UAVs, one UAV's link is
cut mid-run and the run goes on without it (item 3 across the network). The namespaces are
removed afterwards even when the test fails; the hosts' only interfaces are lo and their veth
into the test's bridge, so no packet can leave them."""

import json
import subprocess

import netns
import numpy as np
import pytest
import yaml
from faultutil import launch, scenario
from rosutil import CONFIG, wait_for

from cbf_transport_recording.bag import load_run

pytestmark = [pytest.mark.ros, pytest.mark.slow,
              pytest.mark.skipif(netns.available() is not None, reason=str(netns.available()))]


def hosts_file(tmp_path, hosts, n):
    names = {'simulator': 'sim', 'allocator': 'alloc', 'recorder': 'ctl',
             **{f'uav{i}': f'uav{i}' for i in range(1, n + 1)}}
    table = {node: {'prefix': hosts.prefix_cmd(h), 'env': hosts.env(h, {})}
             for node, h in names.items()}
    path = tmp_path / 'hosts.json'
    path.write_text(json.dumps(table))
    return path


def interfaces(hosts, h):
    out = subprocess.run([*hosts.prefix_cmd(h), 'ip', '-o', 'link'], capture_output=True, text=True).stdout
    return sorted(line.split(':')[1].strip().split('@')[0] for line in out.splitlines())


def test_graph_across_hosts_equals_one_host_then_a_cut_link_loses_one_uav(tmp_path):
    import os
    cfg = scenario(tmp_path, run={'duration': 0.5})
    code, log, one = launch(tmp_path, cfg, out='one')
    assert code == 0, log[-3000:]
    names = ['ctl', 'sim', 'alloc', 'uav1', 'uav2', 'uav3']
    with netns.Hosts(names) as hosts:
        for h in names:
            assert interfaces(hosts, h) == ['eth0', 'lo'], interfaces(hosts, h)
        env = hosts.env('ctl', dict(os.environ))
        env.pop('ROS_DOMAIN_ID', None)
        code, log, multi = launch(tmp_path, cfg, '--hosts', str(hosts_file(tmp_path, hosts, 3)),
                                  out='multi', prefix=hosts.prefix_cmd('ctl'), env=env)
        assert code == 0, log[-3000:]
    assert not hosts.existing()
    a, b = load_run(one / 'bag'), load_run(multi / 'bag')
    # 101 states (t = 0 .. 1 s); the final one is not answered, so 100 thrusts
    for topic, fields, n in [('/team/state', ['payload_position', 'payload_velocity', 'payload_angular_velocity',
                                              'uavs.cable_direction'], 101),
                             ('/uav1/thrust_command', ['thrust'], 100)]:
        assert a[topic].count == b[topic].count == n
        for f in fields:
            assert np.max(np.abs(a[topic].vec(f) - b[topic].vec(f))) <= 1e-9, (topic, f)

    # 4 UAVs; UAV 2's link is cut at t >= 1 s: the plant stops it, the allocator drops it
    from cbf_transport_scenario.scenario_file import load_yaml
    data = load_yaml(CONFIG / 'paper_4uav_fault.yaml')
    data['run']['duration'] = 3.0
    data['faults'].update(kill=[], lockstep_timeout=3.0, peer_timeout=5.0)
    cfg4 = tmp_path / 'cut4.yaml'
    cfg4.write_text(yaml.safe_dump(data))
    names = ['ctl', 'sim', 'alloc', 'uav1', 'uav2', 'uav3', 'uav4']
    with netns.Hosts(names) as hosts:
        env = hosts.env('ctl', dict(os.environ))
        env.pop('ROS_DOMAIN_ID', None)
        import re
        import signal
        import sys
        out = tmp_path / 'cut'
        logf = tmp_path / 'cut.log'
        with open(logf, 'w') as f:
            proc = subprocess.Popen([*hosts.prefix_cmd('ctl'), sys.executable, '-u', '-m',
                                     'cbf_transport_launch.launcher', '--config', str(cfg4), '--out', str(out),
                                     '--hosts', str(hosts_file(tmp_path, hosts, 4)),
                                         '--progress-interval', '0.1'],
                                    stdout=f, stderr=subprocess.STDOUT, env=env, start_new_session=True)
            try:
                def progressed():
                    ts = [float(x) for x in re.findall(r'progress: t = +([0-9.]+)', logf.read_text())]
                    return ts and max(ts) >= 1.0
                wait_for(lambda: progressed() or proc.poll() is not None, 150, 'the 4-UAV run to pass t = 1 s',
                         interval=0.05)
                hosts.cut('uav2')
                code = proc.wait(timeout=150)
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
        assert code == 0, logf.read_text()[-3000:]
    assert not hosts.existing()
    run = load_run(out / 'bag', topics=['/allocator/status', '/plant/status', '/team/state'])
    assert run['/team/state'].count == 601
    last = run['/plant/status']['stopped_uavs'][-1]
    assert list(last) == [2]
    assert list(run['/allocator/status']['active_uavs'][-1]) == [1, 3, 4]
