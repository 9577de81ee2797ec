"""Bad sensor, actuator and estimator settings are refused before the run, each naming the key
and the fix."""

import pytest
from rosutil import CONFIG

from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario.scenario_file import load_config

LAB = CONFIG / 'paper_lab.yaml'


@pytest.mark.parametrize('over, named', [
    ({'sensors': {'rate': -5.0}}, 'sensors.rate'),
    ({'sensors': {'rate': 5000.0}}, 'sensors.rate'),                    # above the substep rate (1 kHz)
    ({'sensors': {'latency': 0.6}}, 'sensors.latency'),                 # above simulator.command_timeout (0.5 s)
    ({'sensors': {'dropout': 1.0}}, 'sensors.dropout'),
    ({'sensors': {'dropout': -0.1}}, 'sensors.dropout'),
    ({'sensors': {'jitter': 0.01}}, 'sensors.jitter'),                  # a frame period is 8.3 ms
    ({'sensors': {'position_nosie': 0.001}}, 'position_nosie'),        # a key the plant does not know
    ({'estimator': {'max_horizon': 0.01}}, 'estimator.max_horizon'),    # shorter than the delay and a lost frame
    ({'actuators': {'lag': -0.01}}, 'actuators.lag'),
    ({'controller': {'cbf': {'robust': {'eps_q': -1.0}}}}, 'eps_q'),
])
def test_refused_with_the_key_named(over, named):
    with pytest.raises(ConfigError) as e:
        load_config(LAB, over)
    assert named in str(e.value), str(e.value)


def test_just_inside_the_limits_is_accepted():
    cfg = load_config(LAB, {'sensors': {'rate': 1000.0, 'latency': 0.49, 'jitter': 0.0009, 'dropout': 0.99},
                            'estimator': {'max_horizon': 0.6}})
    assert cfg['sensors'].rate == 1000.0 and cfg['sensors'].dropout == 0.99
