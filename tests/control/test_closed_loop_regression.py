"""Results are unchanged by the speed work (issue 5): the in-process closed loop (robust
variant with the CBF, paper and smooth starts, 6 s with disturbances) against the run of the
code as it was before this work's message changes (commit 7d55f85; generated then with
``reference_run.run`` and stored in ``data/closed_loop_reference.npz``). On the machine that
made it the difference is exactly 0; the tolerance allows for another BLAS, not for a change.
The graph = in-process test (tests/ros/test_graph_equals_reference.py) carries it to the graph."""

from pathlib import Path

import numpy as np
import pytest

from cbf_transport_bringup import reference_run
from cbf_transport_bringup.config import load_config

ROOT = Path(__file__).resolve().parents[2]
REF = np.load(Path(__file__).parent / 'data' / 'closed_loop_reference.npz')


@pytest.mark.parametrize('start', ['paper', 'smooth'])
def test_closed_loop_equals_the_stored_run(start):
    cfg = load_config(ROOT / 'config' / 'paper.yaml', {'run': {'duration': 6.0}, 'trajectory': {'start': start}})
    r = reference_run.run(cfg)
    for key in ('x', 'thrust', 'mu_d', 'h'):
        ref = REF[f'{start}_{key}']
        got = np.asarray(getattr(r, key))
        assert got.shape == ref.shape, key
        assert np.max(np.abs(got - ref)) < 1e-8, (key, float(np.max(np.abs(got - ref))))
