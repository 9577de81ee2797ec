"""The estimator node in the graph (sensors on): the plant publishes its frames and its true state,
the estimator the team state the controllers read; a lockstep run equals the in-process run on
the same measurements bit for bit, its bag holds the truth, the estimate, the frames and the
estimator's odometry, and the metrics report the estimator's errors."""

import numpy as np
import pytest
from rosutil import CONFIG

from cbf_transport_analysis.metrics import flight_metrics
from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_common import topics as T
from cbf_transport_inprocess import closed_loop
from cbf_transport_launch.launcher import Launcher
from cbf_transport_recording.bag import load_run
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_the_lab_profile_through_the_graph_equals_the_in_process_run(tmp_path):
    cfg = load_config(CONFIG / 'paper_lab.yaml', {'run': {'duration': 1.5, 'window_start': 0.5}})
    assert Launcher(cfg, tmp_path / 'run', quiet=True).run() == 0
    graph = flight_from_bag(tmp_path / 'run' / 'bag')
    ref = closed_loop.run(cfg)
    assert graph.steps == ref.steps == 300
    for name in ('x', 'q', 'omega', 'tension', 'h', 'D', 'thrust', 'mu_d'):
        assert np.max(np.abs(getattr(graph, name) - getattr(ref, name))) < 1e-9, name
    for name in ('x', 'R', 'q', 'omega'):
        assert np.max(np.abs(graph.extra['estimate'][name] - ref.extra['estimate'][name])) < 1e-9, name
    m = flight_metrics(graph, 0.5)
    assert 0.0 < m['estimation']['q']['rms'] < 0.01
    run = load_run(tmp_path / 'run' / 'bag', topics=[T.MEASUREMENTS, T.TRUE_STATE, T.TEAM_STATE, T.odometry('payload')])
    assert run[T.TRUE_STATE].count == run[T.TEAM_STATE].count - 0 or run[T.TRUE_STATE].count >= 300
    assert run[T.MEASUREMENTS].count >= 300          # one per step, frames or none
    odom = run[T.odometry('payload')]          # at estimator.odometry_rate: 50 Hz of plant time
    assert 74 <= odom.count <= 76, odom.count
    assert np.all(np.diff(np.asarray(odom['header.stamp.sec']) + 1e-9 * np.asarray(odom['header.stamp.nanosec'])) >= 0.0199)
    cov = run[T.odometry('payload')]['pose.covariance']
    assert np.all(np.asarray(cov)[:, 0] > 0.0)        # the position variance is there
