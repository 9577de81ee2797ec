"""The local CBF does the safety work through the node graph too (issue 11): the default
controller on the paper's scenario, recorded and measured from the bags. Without the CBF the
cones are left (h < -0.05 in the first second); with it they hold, the UAVs stay apart, no cable
goes slack and the payload tracks."""

import pytest
from rosutil import CONFIG

from cbf_transport_analysis.metrics import flight_metrics
from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_launch.launcher import Launcher
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 20.0          # the paper's scenario; the run without the CBF leaves the cone within 1 s


def graph_metrics(tmp_path, cbf: bool, duration: float) -> dict:
    cfg = load_config(CONFIG / 'paper.yaml', {'run': {'duration': duration},
                                              'controller': {'cbf': {'enabled': cbf}}})
    assert cfg['controller'].split.mode == 'min_norm' and cfg['trajectory'].start == 'paper'
    out = tmp_path / ('cbf' if cbf else 'nocbf')
    assert Launcher(cfg, out, quiet=True).run() == 0
    return flight_metrics(flight_from_bag(out / 'bag'), cfg.run.window_start)


def test_through_the_graph_the_cbf_keeps_the_cones_the_minimum_norm_split_leaves(tmp_path):
    off = graph_metrics(tmp_path, cbf=False, duration=2.0)
    assert off['min_h'] < -0.05, off['min_h']
    on = graph_metrics(tmp_path, cbf=True, duration=DURATION)
    assert on['min_h'] >= 0.0, on['min_h']
    assert on['min_D'] > 0.0 and on['slack_steps'] == 0
    assert on['cbf_active_steps'] > 100
    assert on['error_samples'] == round((DURATION - 5.0) * 200)
    assert on['position_rms'] < 0.02, on['position_rms']
