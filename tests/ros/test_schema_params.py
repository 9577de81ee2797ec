"""The ROS parameters of a node come from the same schema as the YAML check: descriptions,
ranges and choices from the field specs, the variant's presets applied to the node's values,
and the node's object equal to the one the launcher read from the file."""

import pytest
from rclpy.parameter import Parameter
from rosutil import CONFIG

from cbf_transport_common.ros import declare_config
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError
from cbf_transport_control.params import ControllerParams
from cbf_transport_scenario.scenario_file import load_config
from cbf_transport_sim.plant import PlantParams

pytestmark = pytest.mark.ros


def flat(d, prefix=''):
    for k, v in d.items():
        key = f'{prefix}.{k}' if prefix else k
        if isinstance(v, dict):
            yield from flat(v, key)
        else:
            yield key, v


def test_descriptors_carry_the_schema(ros):
    node = ros.node('schema_descriptors')
    ctrl = declare_config(node, ControllerParams.from_section, 'controller')
    assert ctrl == ControllerParams()
    d = {x.name: x for x in node.describe_parameters(['controller.payload_gains.k_x', 'controller.split.mode',
                                                      'controller.qp.eps_abs', 'controller.split.facets'])}
    assert d['controller.payload_gains.k_x'].description == 'position gain in 1/s^2 (x m_L)'
    assert d['controller.payload_gains.k_x'].additional_constraints == 'range [0.0, None]'
    assert 'one of: min_norm, constrained' in d['controller.split.mode'].description
    r = d['controller.qp.eps_abs'].floating_point_range[0]
    assert (r.from_value, r.to_value) == (0.0, 1e-3)
    i = d['controller.split.facets'].integer_range[0]
    assert (i.from_value, i.to_value) == (4, 256)
    assert node.get_parameter('controller.cbf.barrier').value == 'tilt'      # resolved values are shown


def test_the_node_reads_what_the_launcher_checked(ros):
    cfg = load_config(CONFIG / 'paper_4uav_fault.yaml', {'controller': {'variant': 'printed'}})
    params = cfg.node_params('allocator')
    node = ros.node('schema_allocator', parameter_overrides=[
        Parameter(k, value=v) for k, v in flat(params) if k.startswith(('system.', 'controller.'))])
    assert declare_config(node, SystemParams.from_section, 'system').n == 4
    ctrl = declare_config(node, ControllerParams.from_section, 'controller')
    assert ctrl == cfg['controller'] and ctrl.variant == 'printed' and ctrl.cbf.barrier == 'hocbf'


def test_a_bad_parameter_names_the_parameter_and_the_fix(ros):
    node = ros.node('schema_bad', parameter_overrides=[Parameter('simulator.control_rate', value=300.0)])
    with pytest.raises(ConfigError, match=r'node schema_bad parameters: simulator.control_rate: .*whole number'):
        declare_config(node, PlantParams.from_section, 'simulator')
