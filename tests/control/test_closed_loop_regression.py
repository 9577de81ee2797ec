"""Results stay unchanged: the in-process closed loop (the default controller, and the robust
variant with the constrained split; paper and smooth starts, 6 s, disturbances on) against the
stored run ``data/closed_loop_reference.npz``.

The stored run is regenerated only when a change of behaviour is intended, with
``python tests/control/test_closed_loop_regression.py --write`` (inside ``ros2_ws/cbf shell``).
The tolerance, 1e-6 in N, m and -, admits the round-off of another CPU or BLAS over 1,200
chaotic steps (1.9e-8 N was seen between two x86 machines) and nothing a real change makes.
The graph = in-process test (tests/ros/test_graph_equals_reference.py) carries it to the graph.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from cbf_transport_inprocess import closed_loop
from cbf_transport_scenario.scenario_file import load_config

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / 'data' / 'closed_loop_reference.npz'
KEYS = ('x', 'thrust', 'mu_d', 'h')
CASES = {'default': {}, 'constrained': {'controller': {'split': {'mode': 'constrained'}}}}
TOL = 1e-6


def _run(case: str, start: str):
    ov = {'run': {'duration': 6.0}, 'trajectory': {'start': start}, **CASES[case]}
    return closed_loop.run(load_config(ROOT / 'config' / 'paper.yaml', ov))


@pytest.mark.parametrize('start', ['paper', 'smooth'])
@pytest.mark.parametrize('case', sorted(CASES))
def test_closed_loop_equals_the_stored_run(case, start):
    ref = np.load(DATA)
    r = _run(case, start)
    for key in KEYS:
        want = ref[f'{case}_{start}_{key}']
        got = np.asarray(getattr(r, key))
        assert got.shape == want.shape, key
        err = float(np.max(np.abs(got - want)))
        assert err < TOL, (key, err)


if __name__ == '__main__':
    if sys.argv[1:] != ['--write']:
        sys.exit('usage: python tests/control/test_closed_loop_regression.py --write')
    out = {f'{c}_{s}_{k}': np.asarray(getattr(_run(c, s), k)) for c in CASES for s in ('paper', 'smooth')
           for k in KEYS}
    np.savez_compressed(DATA, **out)
    print(f'wrote {DATA} ({len(out)} arrays)')
