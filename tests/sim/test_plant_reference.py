"""The optimised plant reproduces the plant as first written, state by state, to round-off.

The reference ``tests/sim/data/plant_reference.npz`` was recorded with the plant of commit
aa673b8 (the straightforward numpy version, before any speed work; that version reproduces it
bit for bit) by running this module as a script
(``python tests/sim/test_plant_reference.py --record``). Each case is 20 s of the paper's
200 Hz control with 5 RK4 substeps (4000 control periods) under the 5.1 disturbances, closed by
:class:`ThrustLaw`, a deterministic *stabilising* state feedback that tracks a moving, yawing
payload set point, so the cables swing and the payload rotates, while round-off differences are
damped instead of amplified (checked below: a 1e-12 perturbation of the initial state does not
grow). Cases: the paper's N = 3 system from the swinging start of ``sim_cases.swinging_state``,
and an asymmetric N = 4 system (unequal masses and cable lengths) from a similar start.

What is checked, with the tolerance of each check:
- every flat state (x_L, v_L, R, Omega, q_i, omega_i) at every one of the 4001 control stamps,
  the smallest stage tension of every control period and the observed tensions every 10th stamp
  agree with the reference to 1e-10 (max-abs; states are O(1), tensions O(10) N), in the mode
  the kernels run in here (``dynamics.JIT``), and the first 2 s also with the interpreter
  (``CBF_PLANT_JIT=0``, a child process); the slack counters are equal (no slack period);
- the reference is stable to round-off: perturbing the initial state by 1e-12 changes no state by
  more than 1e-10 over the 20 s (so the 1e-10 above is a round-off test, not a tuning);
- compiled and interpreted kernels (numba's ``py_func`` on lists) agree to 1e-13 on random states;
- the projection returns a rotation to 1e-12 (R^T R - I and det R - 1) from matrices 1e-12 .. 1e-6
  off SO(3), agrees with the SVD polar factor (``geometry.project_to_so3``) to 1e-14, and leaves
  |q_i| = 1 and q_i . omega_i = 0 to 1e-14;
- the disturbance models' ``flat_samples`` are bitwise their ``__call__`` values, and a step with
  a plain callable (three ``d(t)`` calls) is bitwise the step with the model itself;
- malformed thrusts or disturbance samples raise ValueError (the kernels do not bounds-check).

Speed is not checked here (a shared machine would make it flaky): ``cbf_bench`` and
``python -m cbf_transport_sim.bench_plant`` measure it.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3, project_to_so3
from cbf_transport_common.system import SystemParams
from cbf_transport_sim import dynamics
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.integrator import RK4Integrator
from cbf_transport_sim.plant import Plant

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim_cases import swinging_state  # noqa: E402

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data', 'plant_reference.npz')
PERIOD_NS = 5_000_000
SUBSTEPS = 5
STEPS = 4000
TENSION_EVERY = 10
TOL = 1e-10
E3 = np.array([0.0, 0.0, 1.0])


# --- the two cases -----------------------------------------------------------------------------
def system_for(n: int) -> SystemParams:
    """N = 3: the paper's system; N = 4: an asymmetric one (masses, lengths, points all differ)."""
    if n == 3:
        return SystemParams()
    return SystemParams(uav_mass=np.array([1.0, 1.1, 0.9, 1.05]),
                        cable_length=np.array([1.0, 0.9, 1.1, 0.95]),
                        attachment_points=np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2],
                                                    [-0.4, -0.3, 0.2], [0.35, -0.3, 0.15]]))


def initial_state(n: int) -> PlantState:
    """N = 3: ``swinging_state()``; N = 4: cables tilted 7-12 degrees and swinging, payload
    moving and spinning, R about 0.4 rad from I."""
    if n == 3:
        return swinging_state()
    tilts = ([0.15, 0.05, 0.0], [-0.1, 0.12, 0.0], [0.05, -0.2, 0.0], [0.12, 0.1, 0.0])
    q = np.array([expm_so3(np.array(a)) @ E3 for a in tilts])
    om = np.array([[0.4, -0.3, 0.2], [-0.2, 0.5, 0.1], [0.3, 0.3, -0.4], [-0.3, -0.2, 0.3]])
    om -= q * np.sum(q * om, axis=1)[:, None]
    return PlantState(np.array([-0.1, 0.2, 0.1]), np.array([0.3, -0.4, 0.2]),
                      expm_so3(np.array([-0.1, 0.15, 0.35])), np.array([-0.4, 0.3, 0.6]), q, om)


class ThrustLaw:
    """A stabilising state feedback (not the paper's controller; only a test input).

    Payload set point ``x_d(t)`` (a Lissajous curve, ~0.5 m) and yaw ``psi_d(t)`` (+-0.6 rad);
    payload force ``F = m_L (a_d + kp e_x + kd e_v + g e3)`` and body moment
    ``M = -kR e_R - kO Omega`` are split over the attachment points (minimum-norm forces ``f_i``,
    whose directions are the desired cable directions ``q_d,i``). Each UAV pulls its share along
    its cable and steers the cable towards ``q_d,i`` by eq. (3) with
    ``omega_i' = kq q_i x q_d,i - kw omega_i`` (attachment point acceleration taken as the
    commanded one): ``u_i = [(f_i + m_i acc) . q_i + m_i l_i |omega_i|^2] q_i
    + m_i [l_i (kq q_i x q_d,i - kw omega_i) x q_i + acc_perp]``.
    """

    def __init__(self, system: SystemParams):
        self.model = PayloadCableModel(system)
        m = self.model
        rho = m.rho
        # body-frame wrench of forces f_i applied at rho_i: [sum f_i; sum rho_i x f_i]
        w = np.zeros((6, 3 * m.n))
        for i in range(m.n):
            w[:3, 3 * i:3 * i + 3] = np.eye(3)
            r = rho[i]
            w[3:, 3 * i:3 * i + 3] = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        self.split = np.linalg.pinv(w)       # (3N, 6), computed once

    def __call__(self, t: float, s: PlantState) -> np.ndarray:
        m = self.model
        x_d = np.array([0.5 * math.sin(0.5 * t), 0.4 * math.sin(0.8 * t), 0.3 * (1.0 - math.cos(0.3 * t))])
        v_d = np.array([0.25 * math.cos(0.5 * t), 0.32 * math.cos(0.8 * t), 0.09 * math.sin(0.3 * t)])
        a_d = np.array([-0.125 * math.sin(0.5 * t), -0.256 * math.sin(0.8 * t), 0.027 * math.cos(0.3 * t)])
        psi = 0.6 * math.sin(0.35 * t)
        c, sn = math.cos(psi), math.sin(psi)
        r_d = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        acc = a_d + 1.5 * (x_d - s.x) + 2.0 * (v_d - s.v) + m.g * E3
        e = 0.5 * (r_d.T @ s.R - s.R.T @ r_d)
        e_r = np.array([e[2, 1], e[0, 2], e[1, 0]])
        moment = -2.0 * e_r - 1.0 * s.Omega                       # body frame
        wrench = np.concatenate((s.R.T @ (m.m_L * acc), moment))  # body frame
        f = (self.split @ wrench).reshape(m.n, 3) @ s.R.T         # world frame
        q, w = s.q, s.omega
        q_d = f / np.linalg.norm(f, axis=1)[:, None]
        along = np.sum((f + m.m[:, None] * acc) * q, axis=1) + m.m * m.l * np.sum(w * w, axis=1)
        w_dot = 16.0 * np.cross(q, q_d) - 8.0 * w
        acc_perp = acc - q * (q @ acc)[:, None]
        return along[:, None] * q + m.m[:, None] * (m.l[:, None] * np.cross(w_dot, q) + acc_perp)


def run_case(n: int, steps: int = STEPS, perturb: float = 0.0) -> dict[str, np.ndarray]:
    """The closed loop of one case; arrays of every control stamp (``steps + 1`` rows)."""
    system = system_for(n)
    s0 = initial_state(n)
    if perturb:
        s0 = s0.copy()
        s0.x = s0.x + perturb
        s0.Omega = s0.Omega + perturb
        s0.omega = s0.omega + perturb * np.cross(s0.q, E3 + 0.3)   # stays tangent
    law = ThrustLaw(system)
    plant = Plant(system, PaperDisturbances(n), PERIOD_NS, SUBSTEPS, s0)
    y = np.empty((steps + 1, 18 + 6 * n))
    t_min = np.empty(steps)
    tension = []

    def flat(s):
        return np.concatenate((s.x, s.v, s.R.reshape(9), s.Omega, s.q.reshape(-1), s.omega.reshape(-1)))

    s = plant.state
    y[0] = flat(s)
    for k in range(steps):
        if k % TENSION_EVERY == 0:
            tension.append(plant.tensions())
        plant.step(law(plant.t, s))
        s = plant.state
        y[k + 1] = flat(s)
        t_min[k] = plant.last_min_tension
    tension.append(plant.tensions())
    return {'y': y, 't_min': t_min, 'tension': np.array(tension),
            'counters': np.array([plant.steps, plant.slack_steps, plant.stamp_ns], dtype=np.int64)}


# --- storage: lossless and small -----------------------------------------------------------------
# float64 trajectories barely deflate (5 %); their bit patterns, read as int64 and differenced
# three times along time (wrapping integer arithmetic, exactly invertible), then split into byte
# planes, deflate to ~55 %: 1.5 MB instead of 2.6 MB for the two cases, bit for bit.
def _encode(a: np.ndarray) -> np.ndarray:
    d = np.ascontiguousarray(a, dtype=np.float64).view(np.int64)
    for _ in range(3):
        d = np.concatenate((d[:1], np.diff(d, axis=0)))
    return np.ascontiguousarray(np.moveaxis(d.view(np.uint8).reshape(a.shape + (8,)), -1, 0))


def _decode(planes: np.ndarray) -> np.ndarray:
    d = np.ascontiguousarray(np.moveaxis(planes, 0, -1)).view(np.int64).reshape(planes.shape[1:])
    for _ in range(3):
        d = np.cumsum(d, axis=0)
    return d.view(np.float64)


def record(path: str = DATA) -> None:
    out = {}
    for n in (3, 4):
        for key, val in run_case(n).items():
            out[f'n{n}_{key}'] = val if val.dtype == np.int64 else _encode(val)
            if val.dtype != np.int64:
                assert np.array_equal(_decode(out[f'n{n}_{key}']), val)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savez_compressed(path, **out)
    print(f'wrote {path} ({os.path.getsize(path) / 1e6:.2f} MB)')


def load_reference(path: str = DATA) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: (z[k] if k.endswith('counters') else _decode(z[k])) for k in z.files}


# --- tests -------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def reference():
    return load_reference()


@pytest.mark.parametrize('n', [3, 4])
def test_reproduces_the_reference_trajectory(reference, n):
    """Every state at every control stamp, every period's min stage tension and the observed
    tensions every 10th stamp: 1e-10 max-abs. Slack counters equal."""
    got = run_case(n)
    ref = {k: reference[f'n{n}_{k}'] for k in ('y', 't_min', 'tension', 'counters')}
    dev = {k: float(np.max(np.abs(got[k] - ref[k]))) for k in ('y', 't_min', 'tension')}
    print(f'N = {n}: max-abs deviation from the reference {dev}')
    assert np.array_equal(got['counters'], ref['counters'])
    assert ref['counters'][1] == 0 and np.min(ref['t_min']) > 0.0     # taut throughout
    assert dev['y'] < TOL and dev['t_min'] < TOL and dev['tension'] < TOL
    # the motion is not trivial: the payload travelled and yawed, the cables swung
    y = ref['y']
    assert np.ptp(y[:, 0]) > 0.5 and np.max(np.abs(y[:, 15:18])) > 0.3
    q_z = y[:, 18:18 + 3 * n].reshape(-1, n, 3)[:, :, 2]
    assert np.degrees(np.arccos(np.min(q_z))) > 5.0


@pytest.mark.slow
@pytest.mark.parametrize('n', [3, 4])
def test_reference_is_stable_to_round_off(reference, n):
    """A 1e-12 perturbation of the initial state moves no state by more than 1e-10 in 20 s."""
    got = run_case(n, perturb=1e-12)
    dev = float(np.max(np.abs(got['y'] - reference[f'n{n}_y'])))
    print(f'N = {n}: 1e-12 initial perturbation -> max-abs deviation {dev:.3e}')
    assert dev < 1e-10



def _child_run(n: int, steps: int) -> dict:
    """``run_case`` in a child process with the interpreted kernels (``CBF_PLANT_JIT=0``)."""
    code = (f'import json, sys; sys.path.insert(0, {os.path.dirname(os.path.abspath(__file__))!r}); '
            f'import test_plant_reference as t; from cbf_transport_sim import dynamics; '
            f'r = t.run_case({n}, steps={steps}); '
            f'print(json.dumps({{"jit": dynamics.JIT, "y": r["y"].tolist(), "t_min": r["t_min"].tolist()}}))')
    env = dict(os.environ, CBF_PLANT_JIT='0')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize('n', [3, 4])
def test_interpreted_kernels_reproduce_the_reference(reference, n):
    """The first 2 s (400 periods) with ``CBF_PLANT_JIT=0``: 1e-10 from the reference."""
    got = _child_run(n, 400)
    assert got['jit'] is False
    dev = float(np.max(np.abs(np.array(got['y']) - reference[f'n{n}_y'][:401])))
    dev_t = float(np.max(np.abs(np.array(got['t_min']) - reference[f'n{n}_t_min'][:400])))
    print(f'N = {n}, interpreted: max-abs deviation from the reference {dev:.3e} (min tension {dev_t:.3e})')
    assert dev < TOL and dev_t < TOL


def _random_flat_state(rng, n: int, off: float = 0.0) -> np.ndarray:
    """A flat state with random attitude, rates and cable directions; R, q ``off`` off the manifold."""
    R = expm_so3(rng.normal(size=3)) @ (np.eye(3) + off * rng.normal(size=(3, 3)))
    q = rng.normal(size=(n, 3))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[:, 2] = np.abs(q[:, 2]) + 0.5
    q /= np.linalg.norm(q, axis=1)[:, None] / (1.0 + off)
    w = rng.normal(size=(n, 3))
    return np.concatenate((rng.normal(size=3), rng.normal(size=3), R.reshape(9), rng.normal(size=3),
                           q.reshape(-1), w.reshape(-1)))


@pytest.mark.skipif(not dynamics.JIT, reason='numba is not installed or CBF_PLANT_JIT=0')
@pytest.mark.parametrize('n', [3, 4])
def test_compiled_and_interpreted_kernels_agree(n):
    """``_derivative`` and ``_project`` compiled (arrays) vs their ``py_func`` (lists): 1e-13."""
    rng = np.random.default_rng(5)
    model = PayloadCableModel(system_for(n))
    P = model._P
    worst = 0.0
    for _ in range(20):
        y = _random_flat_state(rng, n, off=1e-7)
        u = rng.normal(scale=5.0, size=3 * n) + 15.0
        d = rng.normal(size=6 + 3 * n)
        dy_c, t_c = np.zeros(18 + 6 * n), np.zeros(n)
        dy_p, t_p = [0.0] * (18 + 6 * n), [0.0] * n
        dynamics._derivative(y, u, d, 0, P, n, dy_c, t_c)
        dynamics._derivative.py_func(y.tolist(), u.tolist(), d.tolist(), 0, P.tolist(), n, dy_p, t_p)
        yc, yp = y.copy(), y.tolist()
        dynamics._project(yc, n)
        dynamics._project.py_func(yp, n)
        worst = max(worst, float(np.max(np.abs(dy_c - dy_p))), float(np.max(np.abs(t_c - t_p))),
                    float(np.max(np.abs(yc - yp))))
    print(f'N = {n}: compiled vs interpreted kernels, max-abs difference {worst:.3e}')
    assert worst < 1e-13


@pytest.mark.parametrize('off', [1e-12, 1e-10, 1e-9, 1e-8, 1e-6])
def test_projection_gives_a_rotation(off):
    """From R, q ``off`` off SO(3) x S^2 (and omega not tangent): R^T R = I and det R = 1 to 1e-12
    (in fact ~2e-16), R equal to the SVD polar factor to 1e-14, |q_i| = 1 and q_i . omega_i = 0
    to 1e-14 (|omega_i| ~ 2), x, v, Omega untouched."""
    rng = np.random.default_rng(7)
    n = 3
    integ = RK4Integrator(PayloadCableModel(system_for(n)))
    worst_orth = worst_polar = worst_q = 0.0
    for _ in range(50):
        y = _random_flat_state(rng, n, off)
        before = y.copy()
        R0 = y[6:15].reshape(3, 3).copy()
        assert np.max(np.abs(R0.T @ R0 - np.eye(3))) > 0.1 * off
        integ.project_flat(y)
        R = y[6:15].reshape(3, 3)
        q, w = y[18:27].reshape(3, 3), y[27:36].reshape(3, 3)
        worst_orth = max(worst_orth, float(np.max(np.abs(R.T @ R - np.eye(3)))), abs(float(np.linalg.det(R)) - 1.0))
        worst_polar = max(worst_polar, float(np.max(np.abs(R - project_to_so3(R0)))))
        worst_q = max(worst_q, float(np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0))),
                      float(np.max(np.abs(np.sum(q * w, axis=1)))))
        assert np.array_equal(y[:6], before[:6]) and np.array_equal(y[15:18], before[15:18])
    print(f'off {off:g}: orthogonality {worst_orth:.1e}, vs SVD {worst_polar:.1e}, cables {worst_q:.1e}')
    assert worst_orth < 1e-12 and worst_polar < 1e-14 and worst_q < 1e-14


@pytest.mark.parametrize('n', [3, 4])
def test_flat_samples_are_the_call_values(n):
    """``flat_samples(times)`` is bitwise ``[d_xL, d_RL, d_x1..d_xN]`` of ``d(t)`` for every t."""
    for dist in (PaperDisturbances(n), PaperDisturbances(n, scale=0.37), ZeroDisturbances(n)):
        times = [0.0, 0.0005, 1.2345, 17.0001, 62.9]
        flat = np.array(dist.flat_samples(times)).reshape(len(times), 6 + 3 * n)
        for t, row in zip(times, flat):
            d_xl, d_xi, d_rl = dist(t)
            assert np.array_equal(row, np.concatenate((d_xl, d_rl, d_xi.reshape(-1))))


def test_plain_callable_disturbances_give_the_same_step():
    """A step with a plain function (three d(t) calls) is bitwise the step with the model."""
    integ = RK4Integrator(PayloadCableModel(system_for(3)))
    dist = PaperDisturbances(3, scale=1.3)
    y = integ.pack(swinging_state())
    u = integ.model.hover_thrust() + 1.0
    a, ta = integ.step_flat(y, u, dist, 0.7, 1e-3)
    b, tb = integ.step_flat(y, u, lambda t: dist(t), 0.7, 1e-3)
    assert np.array_equal(a, b) and ta == tb


def test_malformed_inputs_are_refused():
    integ = RK4Integrator(PayloadCableModel(system_for(3)))
    y = integ.pack(swinging_state())
    u = integ.model.hover_thrust()
    with pytest.raises(ValueError, match='step_flat'):
        integ.step_flat(y, u[:2], PaperDisturbances(3), 0.0, 1e-3)
    with pytest.raises(ValueError, match='step_flat'):
        integ.step_flat(y, u, PaperDisturbances(4), 0.0, 1e-3)
    with pytest.raises(ValueError, match='step_flat'):
        integ.step_flat(y[:-3], u, PaperDisturbances(3), 0.0, 1e-3)
    s = swinging_state()
    for args in [(u[:2], *PaperDisturbances(3)(0.0)), (u, *PaperDisturbances(4)(0.0))]:
        with pytest.raises(ValueError, match='accelerations'):
            integ.model.accelerations(s, *args)
    with pytest.raises(ValueError, match='accelerations'):
        integ.model.accelerations(PlantState(*[np.zeros(3)] * 2, np.eye(3), np.zeros(3), np.zeros((4, 3)),
                                             np.zeros((4, 3))), u, *PaperDisturbances(3)(0.0))
    with pytest.raises(ValueError, match='derivative'):
        integ.derivative(y, u[:2], PaperDisturbances(3)(0.0))
    with pytest.raises(ValueError, match='project_flat'):
        integ.project_flat(y[:-1])
    bad = swinging_state()
    bad.q, bad.omega = bad.q[:2], bad.omega[:2]
    with pytest.raises(ValueError, match='N = 3'):
        integ.model.uav_velocities(bad)


if __name__ == '__main__':
    if sys.argv[1:] == ['--record']:
        record()
    else:
        print(__doc__)
        print('usage: python tests/sim/test_plant_reference.py --record')
