"""The local CBF does the safety work through the node graph too (issue 11): the default
controller on the paper's scenario, recorded and measured from the bags. Without the CBF the
cones are left (h < -0.05 in the first second); with it they hold, the UAVs stay apart, no cable
goes slack and the payload tracks. And the README's 20 s run through the graph is the in-process
run to round-off, every step of it: the numbers the README prints (``cbf_docs``, in process) are
the graph's."""

import pytest
from rosutil import CONFIG

from cbf_transport_analysis.metrics import flight_metrics
from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_launch.launcher import Launcher
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 20.0          # the paper's scenario; the run without the CBF leaves the cone within 1 s


def graph_metrics(tmp_path, cbf: bool, duration: float, compare: bool = False) -> dict:
    cfg = load_config(CONFIG / 'paper.yaml', {'run': {'duration': duration},
                                              'controller': {'cbf': {'enabled': cbf}}})
    assert cfg['controller'].split.mode == 'min_norm' and cfg['trajectory'].start == 'paper'
    out = tmp_path / ('cbf' if cbf else 'nocbf')
    assert Launcher(cfg, out, quiet=True).run() == 0
    graph = flight_from_bag(out / 'bag')
    if compare:
        import numpy as np

        from cbf_transport_inprocess import closed_loop
        ref = closed_loop.run(cfg)
        assert graph.steps == ref.steps == round(duration * 200)
        for name in ('x', 'v', 'R', 'Omega', 'q', 'omega', 'tension', 'h', 'D', 'thrust', 'mu_d', 'x_ref'):
            worst = float(np.max(np.abs(getattr(graph, name) - getattr(ref, name))))
            assert worst < 1e-9, (name, worst)
        assert np.array_equal(graph.cbf_active, ref.cbf_active)
    return flight_metrics(graph, cfg.run.window_start)


def test_through_the_graph_the_cbf_keeps_the_cones_the_minimum_norm_split_leaves(tmp_path):
    off = graph_metrics(tmp_path, cbf=False, duration=2.0)
    assert off['min_h'] < -0.05, off['min_h']
    on = graph_metrics(tmp_path, cbf=True, duration=DURATION, compare=True)
    assert on['min_h'] >= 0.0, on['min_h']
    assert on['min_D'] > 0.0 and on['slack_steps'] == 0
    assert on['cbf_active_steps'] > 100
    assert on['error_samples'] == round((DURATION - 5.0) * 200)
    assert on['position_rms'] < 0.02, on['position_rms']
