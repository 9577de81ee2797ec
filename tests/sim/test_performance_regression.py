"""The optimised plant reproduces the plant as first written, state by state, to round-off.

The reference ``tests/sim/data/plant_reference.npz`` was recorded with the plant of commit
aa673b8 (the straightforward numpy version, before any speed work; that version reproduces it
bit for bit) by running this module as a script (``python tests/sim/test_performance_regression.py --record``). Each case is 20 s of the
paper's 200 Hz control with 5 RK4 substeps (4000 control periods) under the 5.1 disturbances,
closed by :func:`thrust_law`, a deterministic *stabilising* state feedback that tracks a moving,
yawing payload set point, so the cables swing and the payload rotates, while round-off
differences are damped instead of amplified (checked below: a 1e-12 perturbation of the initial
state does not grow). Cases: the paper's N = 3 system from the swinging start of
``sim_cases.swinging_state``, and an asymmetric N = 4 system (unequal masses and cable lengths)
from a similar start.

What is checked, with the tolerance of each check:
- every flat state (x_L, v_L, R, Omega, q_i, omega_i) at every one of the 4001 control stamps,
  the smallest stage tension of every control period and the observed tensions every 10th stamp
  agree with the reference to 1e-10 (max-abs; states are O(1), tensions O(10) N);
- the slack counters are equal (no slack period: the law keeps every cable taut);
- the reference is stable to round-off: perturbing the initial state by 1e-12 changes no state by
  more than 1e-10 over the 20 s (so the 1e-10 above is a round-off test, not a tuning);
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3, project_to_so3
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.dynamics import PayloadCableModel, PlantState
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


if __name__ == '__main__':
    if sys.argv[1:] == ['--record']:
        record()
    else:
        print(__doc__)
        print('usage: python tests/sim/test_performance_regression.py --record')
