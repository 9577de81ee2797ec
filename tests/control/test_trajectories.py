"""Reference trajectories: analytic derivatives against finite differences, the printed start,
the smooth start's blend, and the config reader."""

import math

import numpy as np
import pytest

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_control.trajectories import Hover, Line, PaperSine, trajectory_from_section

H = 1e-5


def central(f, t, h=H):
    return (f(t + h) - f(t - h)) / (2.0 * h)


TRAJECTORIES = [PaperSine('paper'), PaperSine('smooth', blend_time=4.0), PaperSine('smooth', blend_time=2.5),
                Hover([1.0, -2.0, 0.5], 0.3), Line([0.0, 1.0, 0.0], [0.5, -0.2, 0.1], -0.4)]
TIMES = [0.3, 1.0, 1.9, 2.6, 3.7, 4.3, 7.1, 12.0]


@pytest.mark.parametrize('traj', TRAJECTORIES, ids=['paper', 'smooth4', 'smooth2.5', 'hover', 'line'])
@pytest.mark.parametrize('t', TIMES)
def test_derivatives_match_finite_differences(traj, t):
    r = traj.at(t)
    np.testing.assert_allclose(r.v, central(lambda s: traj.at(s).x, t), atol=1e-7)
    np.testing.assert_allclose(r.a, central(lambda s: traj.at(s).v, t), atol=1e-7)
    np.testing.assert_allclose(r.j, central(lambda s: traj.at(s).a, t), atol=1e-7)
    assert r.yaw_rate == pytest.approx(central(lambda s: traj.at(s).yaw, t), abs=1e-7)
    assert r.yaw_acc == pytest.approx(central(lambda s: traj.at(s).yaw_rate, t), abs=1e-7)
    # the body angular velocity is R^T R' and its derivative Omega'
    Rdot = central(lambda s: traj.at(s).R, t)
    np.testing.assert_allclose(r.R.T @ Rdot, np.array([[0, -r.Omega[2], r.Omega[1]], [r.Omega[2], 0, -r.Omega[0]],
                                                        [-r.Omega[1], r.Omega[0], 0]]), atol=1e-7)
    np.testing.assert_allclose(r.Omega_dot, central(lambda s: traj.at(s).Omega, t), atol=1e-7)
    np.testing.assert_allclose(r.R.T @ r.R, np.eye(3), atol=1e-12)


def test_paper_start_is_as_printed():
    traj = PaperSine('paper')
    for t in (0.0, 1.3, 7.7):
        r = traj.at(t)
        np.testing.assert_allclose(r.x, [t, 2.5 * math.sin(0.2 * math.pi * t), 0.0], atol=1e-15)
        assert r.yaw == pytest.approx(math.atan2(2.5 * 0.2 * math.pi * math.cos(0.2 * math.pi * t), 1.0))
        np.testing.assert_allclose(r.R[2], [0, 0, 1])
    r0 = traj.at(0.0)
    assert np.linalg.norm(r0.v) == pytest.approx(1.862, abs=1e-3)       # 1.86 m/s at t = 0
    assert math.degrees(r0.yaw) == pytest.approx(57.5, abs=0.1)        # yawed 57 degrees


def test_smooth_start_blends_speed_and_yaw_in():
    T = 4.0
    traj, paper = PaperSine('smooth', blend_time=T), PaperSine('paper')
    r0 = traj.at(0.0)
    np.testing.assert_allclose([*r0.x, *r0.v, *r0.a, r0.yaw, r0.yaw_rate, r0.yaw_acc], 0.0, atol=1e-15)
    for t in (T, T + 0.7, 11.3):     # after the blend: the paper's reference delayed by T / 2
        r, p = traj.at(t), paper.at(t - T / 2)
        for a, b in ((r.x, p.x), (r.v, p.v), (r.a, p.a), (r.j, p.j), (r.R, p.R), (r.Omega, p.Omega),
                     (r.Omega_dot, p.Omega_dot)):
            np.testing.assert_allclose(a, b, atol=1e-12)
    # continuity of every derivative at the end of the blend
    for name in ('x', 'v', 'a', 'j', 'Omega', 'Omega_dot'):
        np.testing.assert_allclose(getattr(traj.at(T - 1e-9), name), getattr(traj.at(T + 1e-9), name), atol=1e-7)


def test_config_reader():
    # (a 3 s blend asks a cable for more than the allocation cone: refused, see test_paths.py)
    t = trajectory_from_section(Section({'type': 'paper_sine', 'start': 'smooth', 'blend_time': 5.0}, 'f.yaml', 'trajectory'))
    assert isinstance(t, PaperSine) and t.start == 'smooth' and t.blend_time == 5.0
    assert isinstance(trajectory_from_section(Section({}, 'f.yaml', 'trajectory')), PaperSine)
    h = trajectory_from_section(Section({'type': 'hover', 'position': [0, 0, 1], 'yaw': 0.5}, 'f.yaml', 'trajectory'))
    np.testing.assert_allclose(h.at(3.0).x, [0, 0, 1])
    ln = trajectory_from_section(Section({'type': 'line', 'velocity': [1, 0, 0]}, 'f.yaml', 'trajectory'))
    np.testing.assert_allclose(ln.at(2.0).x, [2, 0, 0])
    with pytest.raises(ConfigError, match='trajectory: unknown key'):
        trajectory_from_section(Section({'type': 'hover', 'blend_time': 3.0}, 'f.yaml', 'trajectory'))
    with pytest.raises(ConfigError, match='f.yaml: trajectory.start'):
        trajectory_from_section(Section({'start': 'sudden'}, 'f.yaml', 'trajectory'))
