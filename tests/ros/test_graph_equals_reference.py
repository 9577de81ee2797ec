"""In lockstep, the distributed graph's bag and the in-process reference run agree to 1e-9 on
every state at every step, and the bag's metrics equal the in-process metrics."""

import math

import numpy as np
import pytest
from rosutil import CONFIG

from cbf_transport_analysis.metrics import flight_metrics
from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_common import topics as T
from cbf_transport_inprocess import closed_loop
from cbf_transport_launch.launcher import Launcher
from cbf_transport_recording.bag import bag_counts
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 1.5
FIELDS = ('x', 'v', 'R', 'Omega', 'x_ref', 'R_ref', 'q', 'omega', 'uav_position', 'tension', 'h',
          'D', 'thrust', 'mu_d', 'qp_time', 'relaxation')


# the controllers' model off the plant's (they get ScenarioConfig.controller_system as their
# system parameters), under the seeded random disturbance profile
MISMATCH = {'mismatch': {'payload_mass': 0.2, 'cable_length': 0.05, 'attachment_points': 0.1, 'seed': 1},
            'disturbances': {'profile': 'random', 'seed': 2, 'gust_rate': 2.0}}


@pytest.mark.parametrize('cbf, extra', [(True, {}), (False, {}), (True, MISMATCH),
                                        (True, {'launch': {'command_layout': 'team'}})],
                         ids=['cbf', 'no_cbf', 'mismatch_random', 'team_command'])
def test_graph_bag_equals_in_process_run(tmp_path, cbf, extra):
    over = {'run': {'duration': DURATION}, 'controller': {'cbf': {'enabled': cbf}}, **extra}
    cfg = load_config(CONFIG / 'paper.yaml', over)
    assert Launcher(cfg, tmp_path / 'graph', quiet=True).run() == 0
    graph = flight_from_bag(tmp_path / 'graph' / 'bag')
    counts = bag_counts(tmp_path / 'graph' / 'bag')
    team = extra.get('launch', {}).get('command_layout') == 'team'    # every command in one message a step
    assert counts.get(T.TEAM_COMMAND, 0) == (round(DURATION * 200) if team else 0), counts
    assert counts.get(T.allocator_command(1), 0) == (0 if team else round(DURATION * 200)), counts
    ref = closed_loop.run(load_config(CONFIG / 'paper.yaml', over))
    k = len(ref.t)
    assert k == round(DURATION * 200) and graph.steps == k
    np.testing.assert_array_equal(np.round(graph.t * 1e9), np.round(ref.t * 1e9))
    worst = {}
    for name in FIELDS:
        a, b = np.asarray(getattr(graph, name), float), np.asarray(getattr(ref, name), float)
        if name == 'qp_time':          # wall-clock times of the solves: only which ran must agree
            a, b = (a > 0).astype(float), (b > 0).astype(float)
        worst[name] = float(np.max(np.abs(a - b)))
    for name in ('slack', 'qp_status', 'cbf_active', 'split_status', 'estimates_held'):
        worst[name] = float(np.sum(np.asarray(getattr(graph, name)) != np.asarray(getattr(ref, name))))
    assert max(worst.values()) <= 1e-9, worst
    mg, mr = flight_metrics(graph), flight_metrics(ref)
    for key in ('min_h', 'min_D', 'min_tension', 'position_rms', 'cbf_active_steps', 'slack_steps',
                'relaxed_steps', 'max_thrust'):
        assert mg[key] == pytest.approx(mr[key], abs=1e-9) or (math.isnan(mg[key]) and math.isnan(mr[key])), key
