"""The local CBF does the safety work (issue 11): with the default controller (minimum-norm split,
each UAV's robust CBF) on the paper's scenario, the cones are left without the CBF and held with
it. These tests fail if the CBF stops mattering, or stops working.

In process (``closed_loop``), 20 s, disturbances of section 5.1 on; tests/ros/test_cbf_graph.py
runs the same comparison once through the node graph.
"""

from pathlib import Path

import pytest

from cbf_transport_inprocess import closed_loop as rr

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml'

FOUR_UAVS = {'system': {'attachment_points': [[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2],
                                              [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]]}}


def metrics(cbf: bool, start: str, extra: dict | None = None) -> dict:
    cfg = rr.load(CONFIG, rr.overrides_for(cbf=cbf, start=start, sets=extra))
    if not extra or 'controller' not in extra:
        assert cfg['controller'].split.mode == 'min_norm'   # the default is the design
    res = rr.run(cfg)
    return res.metrics(cfg['run'].window_start)


def assert_safe(m: dict) -> None:
    assert not m['diverged'], m['reason']
    assert m['min_h'] >= 0.0, m['min_h']
    assert m['min_D'] > 0.0, m['min_D']
    assert m['position_rms'] < 0.02, m['position_rms']
    assert m['slack_steps'] == 0
    assert m['cbf_active_steps'] > 0 or m['min_h'] > 0.005      # either it worked or it had no work


@pytest.mark.slow
@pytest.mark.parametrize('start, worst_h_without', [('paper', -0.05), ('smooth', 0.0)])
def test_three_uavs_leave_the_cone_without_the_cbf_and_keep_it_with(start, worst_h_without):
    off = metrics(False, start)
    assert not off['diverged'], off['reason']
    assert off['min_h'] < worst_h_without, off['min_h']
    on = metrics(True, start)
    assert_safe(on)
    assert on['cbf_active_steps'] > 100


@pytest.mark.slow
def test_four_uavs_leave_the_cone_without_the_cbf_and_keep_it_with():
    off = metrics(False, 'paper', FOUR_UAVS)
    assert off['min_h'] < 0.0, off['min_h']
    on = metrics(True, 'paper', FOUR_UAVS)
    assert_safe(on)
    assert on['cbf_active_steps'] > 100
    assert_safe(metrics(True, 'smooth', FOUR_UAVS))


@pytest.mark.slow
def test_constrained_split_makes_the_local_cbf_redundant():
    """The central safety layer: with ``split.mode: constrained`` the cones hold even without the
    UAVs' CBF (the allocator keeps every desired cable direction inside the cone)."""
    m = metrics(False, 'paper', {'controller': {'split': {'mode': 'constrained'}}})
    assert not m['diverged'], m['reason']
    assert m['min_h'] >= 0.0, m['min_h']
    assert m['split_active_steps'] > 0
