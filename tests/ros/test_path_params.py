"""The allocator node builds the same path from its ROS parameters as the launcher's check of the
config file (ros.declare_config with the new trajectory types: keys required in a branch, path
files given by absolute name)."""

from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter

from cbf_transport_common.ros import declare_config
from cbf_transport_common.validation import ConfigError
from cbf_transport_control.trajectories import trajectory_from_section
from cbf_transport_scenario.scenario_file import load_config

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def flat(d, prefix=''):
    for k, v in d.items():
        key = f'{prefix}.{k}' if prefix else k
        if isinstance(v, dict):
            yield from flat(v, key)
        else:
            yield key, v


@pytest.mark.ros
@pytest.mark.parametrize('name', ['waypoints.yaml', 'path_file.yaml', 'figure8.yaml', 'circle.yaml'])
def test_node_builds_the_same_path_from_its_parameters(ros, name, monkeypatch, tmp_path):
    cfg = load_config(CONFIG / name)
    monkeypatch.chdir(tmp_path)           # a node's working directory must not matter
    overrides = [Parameter(k, value=v) for k, v in flat(cfg.params['trajectory'])]
    node = ros.node(f'allocator_{name.split(".")[0]}', parameter_overrides=overrides)
    traj = declare_config(node, lambda s: trajectory_from_section(s, cfg.system, cfg['controller']), 'trajectory')
    ref = cfg['trajectory']
    assert type(traj) is type(ref)
    for t in (0.0, 3.3, 10.0, 17.9, 30.0):
        a, b = traj.at(t), ref.at(t)
        np.testing.assert_allclose(np.concatenate([a.x, a.v, a.a, [a.yaw, a.yaw_rate]]),
                                   np.concatenate([b.x, b.v, b.a, [b.yaw, b.yaw_rate]]), atol=1e-12)
    for key, value in flat(cfg.params['trajectory']):     # the node shows what it uses
        got = node.get_parameter(key).value
        assert (list(got) if isinstance(value, list) else got) == value, key


@pytest.mark.ros
def test_node_refuses_a_too_fast_path(ros):
    cfg = load_config(CONFIG / 'figure8.yaml')
    params = dict(flat(cfg.params['trajectory']), **{'trajectory.period': 6.0})
    node = ros.node('allocator_fast', parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    with pytest.raises(ConfigError, match='too aggressive'):
        declare_config(node, lambda s: trajectory_from_section(s, cfg.system, cfg['controller']), 'trajectory')
