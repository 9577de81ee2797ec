"""Values that make another value impossible: each rule across sections refuses its file with
the file, the key, the numbers and the fix (before, each of these files loaded and started a
run that could not work, or was refused by the path check with a fix that could not help)."""

import math

import numpy as np
import pytest
import yaml
from rosutil import CONFIG

from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario import rules
from cbf_transport_scenario.scenario_file import load_config

PAPER = CONFIG / 'paper.yaml'


def scenario(tmp_path, **sections):
    path = tmp_path / 'rule.yaml'
    path.write_text(yaml.safe_dump({'base': str(PAPER), **sections}))
    return path


CASES = [
    ('hover above z_max', {'controller': {'thrust_limits': {'z_max': 18.0}}},
     ['controller.thrust_limits.z_max: 18 N: the team cannot even hover', 'UAV 1 needs u_z = 18.64 N',
      'raise z_max above 19.14 N']),
    ('hover below z_min', {'controller': {'thrust_limits': {'z_min': 15.0}}},
     ['controller.thrust_limits.z_min: 15 N: the team cannot hover', 'UAV 2 needs only u_z = 14.22 N', 'lower z_min below 13.72 N']),
    ('tension floor', {'controller': {'split': {'tension_min': 5.0, 'mode': 'constrained'}}},
     ['controller.split.tension_min: 5 N', '[8.83, 4.41, 4.41] N', 'lower it below 4.41 N']),
    ('max_thrust below hover', {'simulator': {'max_thrust': 15.0}},
     ['simulator.max_thrust: 15 N: the plant would refuse the hover thrust of UAV 1 (18.64 N)']),
    ('max_thrust below the limits', {'simulator': {'max_thrust': 40.0}},
     ['simulator.max_thrust: 40 N: the thrust limits let a UAV command up to |u| = 53.15 N',
      'raise max_thrust to at least 53.15 N']),
    ('cone margin', {'controller': {'split': {'cone_margin': 0.2}}},
     ['controller.split.cone_margin: 0.2 rad is not smaller than system.cone_half_angle']),
    ('kill after the end', {'faults': {'kill': ['uav2:25.0']}},
     ['faults.kill: uav2:25 comes at or after the end of the run (run.duration = 20 s)']),
    ('command timeout', {'simulator': {'mode': 'realtime', 'command_timeout': 0.004}, 'launch': {'preflight': 'off'}},
     ['simulator.command_timeout: 0.004 s is not longer than one control period (0.005 s']),
    ('sampled loop', {'simulator': {'control_rate': 5.0, 'substeps': 200}},
     ['simulator.control_rate: 5 Hz: the attitude loop', 'sampled every 200 ms is unstable',
      'it needs more than 5.13 Hz']),
    ('rk4 step', {'simulator': {'control_rate': 10.0, 'substeps': 1}},
     ['simulator.substeps: 1 at 10 Hz gives an RK4 step of 100 ms', 'use substeps >= 3']),
    ('preflight', {'simulator': {'mode': 'realtime', 'control_rate': 10.0, 'substeps': 100},
                   'launch': {'preflight_duration': 0.4}},
     ['launch.preflight_duration: 0.4 s at 10 Hz measures the pace over 3 steps', 'at least 0.533 s']),
    ('centre of mass outside', {'system': {'attachment_points': [[0.4, 0.0, 0.2], [0.3, 0.3, 0.2], [0.3, -0.3, 0.2]]}},
     ['system.attachment_points', 'centre of mass', 'not inside the polygon', 'some cable would have to push']),
]


@pytest.mark.parametrize('name, sections, words', CASES, ids=[c[0] for c in CASES])
def test_an_impossible_combination_is_refused(tmp_path, name, sections, words):
    path = scenario(tmp_path, **sections)
    with pytest.raises(ConfigError) as e:
        load_config(path)
    msg = str(e.value)
    assert msg.startswith(str(path)), msg
    for w in words:
        assert w in msg, f'{w!r} not in: {msg}'


HOVER = {'type': 'hover'}          # at rest: the path check asks no more than the rules
RT = {'mode': 'realtime'}
NO_PREFLIGHT = {'launch': {'preflight': 'off'}}

#: For every rule of ``rules.RULES``: the sections of a file just inside its limit (it loads) and
#: just outside (refused, naming the key).
BOUNDARIES = {
    'hover_within_thrust_limits': [          # hover u_z 18.64 / 14.22 N, delta 0.5 N of reserve
        ({'controller': {'thrust_limits': {'z_max': 19.15}}, 'trajectory': HOVER},
         {'controller': {'thrust_limits': {'z_max': 19.13}}, 'trajectory': HOVER}, 'thrust_limits.z_max'),
        ({'controller': {'thrust_limits': {'z_min': 13.71}}, 'trajectory': HOVER},
         {'controller': {'thrust_limits': {'z_min': 13.73}}, 'trajectory': HOVER}, 'thrust_limits.z_min')],
    'tension_floor_below_the_hover_share': [   # the lightest hover share 4.41 N
        ({'controller': {'split': {'tension_min': 4.40, 'mode': 'constrained'}}, 'trajectory': HOVER},
         {'controller': {'split': {'tension_min': 4.42, 'mode': 'constrained'}}, 'trajectory': HOVER}, 'tension_min')],
    'plant_accepts_the_commands': [           # the thrust limits allow |u| up to 53.15 N
        ({'simulator': {'max_thrust': 53.16}}, {'simulator': {'max_thrust': 53.14}}, 'simulator.max_thrust')],
    'cone_margin_inside_the_cone': [          # theta_c = pi / 16 = 0.19635 rad
        ({'controller': {'split': {'cone_margin': 0.1963}}, 'trajectory': HOVER},
         {'controller': {'split': {'cone_margin': 0.1964}}, 'trajectory': HOVER}, 'cone_margin')],
    'kills_happen_during_the_run': [          # run.duration 20 s
        ({'faults': {'kill': ['uav2:19.99']}}, {'faults': {'kill': ['uav2:20.0']}}, 'faults.kill')],
    'command_timeout_longer_than_a_period': [  # one period 5 ms
        ({'simulator': {**RT, 'command_timeout': 0.0051}, **NO_PREFLIGHT},
         {'simulator': {**RT, 'command_timeout': 0.005}, **NO_PREFLIGHT}, 'command_timeout')],
    'control_rate_holds_the_loops': [         # needs more than 5.13 Hz
        ({'simulator': {'control_rate': 6.25, 'substeps': 160}},
         {'simulator': {'control_rate': 5.0, 'substeps': 200}}, 'simulator.control_rate')],
    'rk4_step_resolves_the_motion': [         # 10 Hz: at least 3 substeps
        ({'simulator': {'control_rate': 10.0, 'substeps': 3}},
         {'simulator': {'control_rate': 10.0, 'substeps': 2}}, 'simulator.substeps')],
    'preflight_measures_enough_steps': [      # 10 Hz x 0.75: at least 0.533 s for 4 steps
        ({'simulator': {**RT, 'control_rate': 10.0, 'substeps': 100, 'command_timeout': 0.5},
          'launch': {'preflight_duration': 0.54}},
         {'simulator': {**RT, 'control_rate': 10.0, 'substeps': 100, 'command_timeout': 0.5},
          'launch': {'preflight_duration': 0.53}}, 'preflight_duration')],
    'link_faults_need_realtime': [
        ({'simulator': RT, 'faults': {'link_drop': 0.1}, **NO_PREFLIGHT},
         {'faults': {'link_drop': 0.1}}, 'simulator.mode: realtime')],
    'visualizer_needs_viz_rate': [
        ({'launch': {'visualizer': True}, 'run': {'viz_rate': 0.001}},
         {'launch': {'visualizer': True}, 'run': {'viz_rate': 0.0}}, 'run.viz_rate')],
    'sensors_the_plant_can_give': [           # substeps at 1 kHz; command_timeout 0.5 s; 120 Hz frames
        ({'sensors': {'enabled': True, 'rate': 1000.0}}, {'sensors': {'enabled': True, 'rate': 1000.1}}, 'sensors.rate'),
        ({'sensors': {'enabled': True, 'latency': 0.49}, 'estimator': {'max_horizon': 1.0}},
         {'sensors': {'enabled': True, 'latency': 0.5}, 'estimator': {'max_horizon': 1.0}}, 'sensors.latency'),
        ({'sensors': {'enabled': True, 'latency': 0.01}, 'estimator': {'max_horizon': 0.0267}},
         {'sensors': {'enabled': True, 'latency': 0.01}, 'estimator': {'max_horizon': 0.0266}}, 'estimator.max_horizon')],
}


def test_every_rule_has_its_limits_tested():
    """A rule added to ``rules.RULES`` without a boundary case below fails here."""
    missing = [r.__name__ for r in rules.RULES if r.__name__ not in BOUNDARIES]
    assert not missing, f'add just-inside / just-outside cases to BOUNDARIES for {missing}'
    for f in sorted(CONFIG.glob('*.yaml')):
        load_config(f)


@pytest.mark.parametrize('rule, inside, outside, key', [
    (rule, i, o, k) for rule, cases in BOUNDARIES.items() for i, o, k in cases],
    ids=[f'{rule}:{k}' for rule, cases in BOUNDARIES.items() for _, _, k in cases])
def test_each_rule_refuses_just_outside_its_limit_and_accepts_just_inside(tmp_path, rule, inside, outside, key):
    load_config(scenario(tmp_path, **inside))
    with pytest.raises(ConfigError) as e:
        load_config(scenario(tmp_path, **outside))
    assert key in str(e.value), str(e.value)


def test_a_run_that_ends_before_its_metrics_window_warns(tmp_path):
    cfg = load_config(scenario(tmp_path, run={'duration': 3.0}))
    assert any('run.window_start = 5 s is not before the end of the run' in w for w in cfg.warnings)


def test_the_sampled_loop_rule_predicts_where_the_closed_loop_breaks(tmp_path):
    """The refusal is physics: the paper scenario in process holds at 8 Hz (allowed) and
    diverges at 5 Hz (refused: the attitude and cable loops sampled every 200 ms)."""
    from cbf_transport_inprocess.closed_loop import run
    from cbf_transport_sim.plant import PlantParams
    cfg = load_config(scenario(tmp_path, simulator={'control_rate': 8.0, 'substeps': 125},
                               trajectory={'start': 'smooth'}))
    ok = run(cfg, duration=8.0)
    assert not ok.diverged and ok.metrics(5.0)['position_rms'] < 0.05
    cfg.objects['simulator'] = PlantParams(control_rate=5.0, substeps=200)    # what the rule refuses
    bad = run(cfg, duration=8.0)
    assert bad.diverged, bad.reason


def test_fastest_motion_of_the_paper_scenario():
    cfg = load_config(PAPER)
    w, what = rules.fastest_motions(cfg.objects)[0]
    assert 'attitude loop' in what and math.isclose(w, (0.8 / 0.078 + math.sqrt((0.8 / 0.078) ** 2 - 4 * 1.5 / 0.078)) / 2,
                                                    rel_tol=1e-9)
    assert cfg['simulator'].step_seconds * w < 0.01        # the 1 ms step is far inside the limit
    assert np.isfinite(w)
