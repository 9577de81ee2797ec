"""The compiled controller kernels: the interpreted kernels (``CBF_CONTROL_JIT=0``) give the
compiled ones' closed loop; the in-process loop's command check is the plant's; the direct OSQP
calls give the wrapper's solutions; the separations of many steps at once equal the per-step ones."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cbf_transport_common.separation import separation_arrays, separations
from cbf_transport_control import allocator_kernels as AK
from cbf_transport_control import uav_kernels as UK
from cbf_transport_control.jit import JIT
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.qp import CbfQp
from cbf_transport_inprocess import closed_loop as rr
from cbf_transport_scenario.scenario_file import load_config
from cbf_transport_sim.plant import PlantParams

PAPER = Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml'
KEYS = ('x', 'thrust', 'mu_d', 'h')

_INTERPRETED = """
import json, sys
from cbf_transport_inprocess import closed_loop as rr
from cbf_transport_scenario.scenario_file import load_config
from cbf_transport_control.jit import JIT
assert not JIT
r = rr.run(load_config(sys.argv[1], json.loads(sys.argv[2])))
json.dump({k: getattr(r, k).tolist() for k in %r}, sys.stdout)
""" % (KEYS,)


@pytest.mark.skipif(not JIT, reason='the controller kernels are not compiled here (CBF_CONTROL_JIT=0)')
@pytest.mark.parametrize('over', [{}, {'controller': {'split': {'mode': 'constrained'}, 'cbf': {'barrier': 'hocbf',
                                                                                               'bound': 'paper'}}}],
                         ids=['default', 'constrained_hocbf'])
def test_interpreted_kernels_give_the_compiled_closed_loop(over):
    over = {**over, 'run': {'duration': 0.5}}
    env = {**os.environ, 'CBF_CONTROL_JIT': '0'}
    out = subprocess.run([sys.executable, '-c', _INTERPRETED, str(PAPER), json.dumps(over)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    slow = json.loads(out.stdout)
    fast = rr.run(load_config(PAPER, over))
    assert np.any(fast.qp_time > 0.0)                     # the QP path ran in both
    for key in KEYS:
        np.testing.assert_allclose(np.asarray(slow[key]), getattr(fast, key), rtol=0, atol=1e-9, err_msg=key)


def test_the_loop_accepts_the_commands_the_plant_accepts():
    params = PlantParams(max_thrust=50.0)
    rng = np.random.default_rng(4)
    u = np.vstack([rng.normal(scale=40.0, size=(40, 3)), [[np.nan, 0, 0], [np.inf, 0, 0], [30, 40, 0],
                                                           [30, 40, 1e-9], [0, 0, -50.0]]])
    n = len(u)
    out = np.zeros((n, UK.O_SIZE))
    out[:, UK.O_U:UK.O_U + 3] = u
    out[:, UK.O_D:UK.O_D + 3] = rng.normal(size=(n, 3))
    out[:, UK.O_ACTIVE] = rng.integers(0, 2, n)
    held, fb = np.full((n, 3), -1.0), np.zeros((n, AK.F_SIZE))
    offsets = np.array([UK.O_U, UK.O_D, UK.O_ACTIVE, AK.F_VALID, AK.F_D, AK.F_ACTIVE], dtype=np.int64)
    refused = rr._apply_commands(out, n, params.max_thrust, held, fb, offsets)
    ok = np.array([params.thrust_acceptable(row) for row in u])
    assert 0 < refused == int(np.sum(~ok)) < n
    np.testing.assert_array_equal(held[ok], u[ok])
    assert np.all(held[~ok] == -1.0) and np.all(fb[~ok] == 0.0)
    np.testing.assert_array_equal(fb[ok, AK.F_VALID], 1.0)
    np.testing.assert_array_equal(fb[ok, AK.F_D:AK.F_D + 3], out[ok, UK.O_D:UK.O_D + 3])
    np.testing.assert_array_equal(fb[ok, AK.F_ACTIVE], out[ok, UK.O_ACTIVE])


def test_direct_osqp_calls_give_the_wrappers_solutions():
    """CbfQp calls the solver behind osqp.OSQP; the same problems through the public update and
    solve of an identical CbfQp's solver (the calls CbfQp made before) give bitwise the same
    solutions and iteration counts, warm starts included."""
    p = ControllerParams.preset('robust')
    c = p.cbf

    def make():
        return CbfQp(p.qp, relaxation=c.relaxation, weight=c.relaxation_weight, linear=c.relaxation_linear,
                     limits=True)
    qp, ref = make(), make()
    rng = np.random.default_rng(7)
    lo, hi = np.array([-25.0, -25.0, -5.0]), np.array([20.0, 20.0, 45.0])
    solved = 0
    for _ in range(80):
        un, a, b = rng.normal(scale=3.0, size=3), rng.normal(size=3), float(rng.normal())
        if float(a @ un) <= b:
            continue
        res = qp.solve(un, a, b, lo, hi)
        ref._Ax[ref._a_pos] = a
        ref._q[:3] = -2.0 * un
        ref._u[0] = b
        ref._l[1:4], ref._u[1:4] = lo, hi
        ref.solver.update(q=ref._q, l=ref._l, u=ref._u, Ax=ref._Ax)
        r = ref.solver.solve(raise_error=False)
        assert res.iterations == r.info.iter
        np.testing.assert_array_equal(res.u, np.clip(r.x[:3], lo, hi))
        solved += 1
    assert solved > 20


def test_separations_of_a_run_equal_the_per_step_ones():
    r = rr.run(load_config(PAPER, {'run': {'duration': 1.0}}))
    rng = np.random.default_rng(3)
    x = r.uav_position + rng.normal(scale=0.3, size=r.uav_position.shape)   # mix both kinds of pair
    a = x - rng.uniform(0.5, 1.0, size=x.shape) * np.array([0.1, 0.1, 1.0])
    a[::7, 0, 2] = x[::7, 0, 2]                                              # level cables
    D, kind, first, second = separation_arrays(x, a, 0.2, 0.15)
    assert set(np.unique(kind)) == {0, 1}
    for k in range(len(x)):
        want = separations(x[k], a[k], 0.2, 0.15)
        assert [(int(i), int(j), int(q)) for i, j, q in zip(first[k], second[k], kind[k])] == \
            [(i, j, q) for i, j, _, q in want]
        np.testing.assert_allclose(D[k], [d for _, _, d, _ in want], rtol=0, atol=1e-15)
