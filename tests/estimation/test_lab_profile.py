"""The paper's scenario flown on what a lab team measures (config/paper_lab.yaml: motion capture
at 120 Hz, 10 ms late, 1 mm and 0.5 deg of noise, 1 % of the frames lost; a 30 ms motor lag; the
estimator; the measurement-robust margin), in process -- the graph gives the same numbers
(tests/estimation/test_estimator_graph.py)."""

import numpy as np
import pytest

from cbf_transport_inprocess import closed_loop
from cbf_transport_scenario.scenario_file import load_config

pytestmark = pytest.mark.slow
LAB = 'config/paper_lab.yaml'


def _run(root, over=None):
    res = closed_loop.run(load_config(root / LAB, over or {}))
    return res, res.metrics()


@pytest.fixture(scope='module')
def root():
    from rosutil import ROOT
    return ROOT


def test_the_lab_profile_flies_the_paper_scenario_inside_the_cones(root):
    res, m = _run(root)
    assert not m['lost'] and m['slack_steps'] == 0 and m['min_D'] > 0.0
    assert m['min_h'] >= 0.0, m['min_h']
    assert m['position_rms'] < 0.03, m['position_rms']
    e = m['estimation']                                   # the estimate against the truth, every step
    assert e['x_L']['rms'] < 0.002 and e['R_L_deg']['rms'] < 1.0 and e['q']['rms'] < 0.01, e
    assert 0.0 < e['omega']['rms'] < 0.1
    assert e['q_within_bound'] > 0.95 and e['omega_within_bound'] > 0.95
    # the controllers flew on the estimate, not on the truth
    assert not np.allclose(res.extra['estimate']['q'], res.q)


def test_without_the_cbf_the_same_estimates_leave_the_cones(root):
    _, m = _run(root, {'controller': {'cbf': {'enabled': False}}})
    assert m['min_h'] < -0.05


def test_the_robust_margin_keeps_the_cone_where_the_papers_cbf_on_the_same_estimates_leaves_it(root):
    noisy = {'sensors': {'position_noise': 0.003, 'attitude_noise': 0.026}}   # three times the lab's noise
    _, paper = _run(root, {**noisy, 'controller': {'cbf': {'robust': {'enabled': False}}}})
    _, robust = _run(root, noisy)
    assert paper['min_h'] < 0.0 <= robust['min_h'], (paper['min_h'], robust['min_h'])
    assert robust['slack_steps'] == 0 and robust['min_D'] > 0.0
