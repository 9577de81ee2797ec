"""Paths of issue 13 (figure8, circle, waypoints, file, time scaling, splice): analytic
derivatives against finite differences, continuity at every join, the minimum-snap optimum,
rest at the ends, and the unwrapped yaw."""

import math
from pathlib import Path

import numpy as np
import pytest

from cbf_transport_control.curves import Circle, Figure8
from cbf_transport_control.path_file import path_from_file
from cbf_transport_control.polynomial_paths import PolynomialPath, _falling, hermite, min_snap, splice, waypoint_times
from cbf_transport_control.reference import TimeScaled, smoothstep7

ROOT = Path(__file__).resolve().parents[2]
LAWNMOWER = ROOT / 'config' / 'paths' / 'lawnmower.csv'
H = 1e-5
WAYPOINTS = [[0, 0, 0], [2, 0, 0], [3, 1.5, 0], [3, 3, 0.5], [1.5, 4, 1], [0, 4, 1]]
YAWS = [0.0, 0.0, 0.8, 1.57, 2.4, 3.14]
QUANTITIES = ('x', 'v', 'a', 'j', 'yaw', 'yaw_rate', 'yaw_acc')


def central(f, t, h=H):
    return (f(t + h) - f(t - h)) / (2.0 * h)


def waypoint_path():
    return PolynomialPath.through(waypoint_times(WAYPOINTS, YAWS, 0.6, 0.5, 2.0), WAYPOINTS, YAWS)


PATHS = {
    'figure8': lambda: Figure8([6.0, 3.0], 16.0),
    'figure8_fixed_climb': lambda: Figure8([4.0, 2.0], 20.0, yaw_mode='fixed', yaw=0.7, height=1.0,
                                           blend_time=3.0, origin=[1.0, -1.0, 0.5]),
    'circle_ccw_climb': lambda: Circle(2.0, 16.0, 'ccw', height=0.5),
    'circle_cw': lambda: Circle(1.5, 12.0, 'cw', initial_yaw=0.3),
    'waypoints': waypoint_path,
    'file': lambda: path_from_file(LAWNMOWER),
    'time_scaled': lambda: TimeScaled(Figure8([6.0, 3.0], 8.0), 1.7),
    'splice': lambda: splice(Figure8([6.0, 3.0], 16.0), Circle(2.0, 16.0, origin=[1.0, 0.5, 0.0]), 7.0, 2.0),
}
TIMES = [0.3, 1.0, 2.6, 3.7, 4.3, 7.1, 7.9, 8.6, 9.5, 12.0, 17.3, 22.9, 25.0, 40.0]


@pytest.mark.parametrize('name', PATHS)
def test_derivatives_match_finite_differences(name):
    traj = PATHS[name]()
    for t in TIMES:
        r = traj.at(t)
        np.testing.assert_allclose(r.v, central(lambda s: traj.at(s).x, t), atol=1e-6, err_msg=f't={t}')
        np.testing.assert_allclose(r.a, central(lambda s: traj.at(s).v, t), atol=1e-6, err_msg=f't={t}')
        np.testing.assert_allclose(r.j, central(lambda s: traj.at(s).a, t), atol=1e-6, err_msg=f't={t}')
        assert r.yaw_rate == pytest.approx(central(lambda s: traj.at(s).yaw, t), abs=1e-6), t
        assert r.yaw_acc == pytest.approx(central(lambda s: traj.at(s).yaw_rate, t), abs=1e-6), t
        Rdot = central(lambda s: traj.at(s).R, t)
        W = r.Omega
        np.testing.assert_allclose(r.R.T @ Rdot, [[0, -W[2], W[1]], [W[2], 0, -W[0]], [-W[1], W[0], 0]], atol=1e-6)
        np.testing.assert_allclose(r.Omega_dot, central(lambda s: traj.at(s).Omega, t), atol=1e-6)
        np.testing.assert_allclose(r.R[2], [0, 0, 1], atol=1e-15)


def joins(name, traj):
    """The times where pieces of the path meet."""
    if name in ('waypoints', 'file'):
        return list(traj.times)
    if name == 'splice':
        return [traj.t_switch, traj.t_switch + traj.duration]
    if name == 'time_scaled':
        return [traj.base.blend_time * traj.factor]
    return [0.0, traj.blend_time]


def values(r):
    return np.concatenate([r.x, r.v, r.a, r.j, [r.yaw, r.yaw_rate, r.yaw_acc]])


@pytest.mark.parametrize('name', PATHS)
def test_continuous_at_every_join(name):
    traj = PATHS[name]()
    for t in joins(name, traj):
        left, right = values(traj.at(t - 1e-9)), values(traj.at(t + 1e-9))
        np.testing.assert_allclose(left, right, atol=1e-6, err_msg=f'{name} at t = {t}')


@pytest.mark.parametrize('name', ['figure8', 'figure8_fixed_climb', 'circle_ccw_climb', 'circle_cw',
                                  'waypoints', 'file'])
def test_starts_at_rest_where_it_is(name):
    traj = PATHS[name]()
    r = traj.at(0.0)
    np.testing.assert_allclose(np.concatenate([r.v, r.a, r.j, [r.yaw_rate, r.yaw_acc]]), 0.0, atol=1e-12)
    if name.startswith(('figure8', 'circle')):
        np.testing.assert_allclose(r.x, traj.origin, atol=1e-12)
        assert r.yaw == pytest.approx(traj.initial_yaw, abs=1e-12)


@pytest.mark.parametrize('name', ['waypoints', 'file'])
def test_polynomial_paths_pass_every_knot_and_end_at_rest(name):
    traj = PATHS[name]()
    if name == 'waypoints':
        pts, yaws = np.array(WAYPOINTS, float), np.array(YAWS)
    else:
        rows = np.array([[float(v) for v in line.split(',')] for line in LAWNMOWER.read_text().splitlines()
                         if line and line[0].isdigit()])
        pts, yaws = rows[:, 1:4], np.zeros(len(rows))
        np.testing.assert_allclose(traj.times, rows[:, 0])
    for k, t in enumerate(traj.times):
        r = traj.at(t)
        np.testing.assert_allclose(r.x, pts[k], atol=1e-9)
        assert r.yaw == pytest.approx(yaws[k], abs=1e-9)
    for t in (traj.times[-1], traj.times[-1] + 3.0):
        r = traj.at(t)
        np.testing.assert_allclose(np.concatenate([r.v, r.a, r.j, [r.yaw_rate, r.yaw_acc]]), 0.0, atol=1e-9)
        np.testing.assert_allclose(r.x, pts[-1], atol=1e-9)


def _kkt_min_snap(times, y):
    """Minimum snap as a quadratic programme with only C^3 imposed (KKT system): the closed form
    must be its solution (optimality then gives C^6 by itself)."""
    h = np.diff(times)
    M, nc = len(h), 8
    Q = np.zeros((M * nc, M * nc))
    for m in range(M):
        for k in range(4, nc):
            for l in range(4, nc):
                Q[m * nc + k, m * nc + l] = _falling(k, 4) * _falling(l, 4) / (k + l - 7) / h[m] ** 7
    A, b = [], []

    def row():
        return np.zeros(M * nc)

    for m in range(M):
        r0 = row()
        r0[m * nc] = 1.0
        A.append(r0)
        b.append(y[m])
        r1 = row()
        r1[m * nc:(m + 1) * nc] = 1.0
        A.append(r1)
        b.append(y[m + 1])
    for n in range(1, 4):
        r0 = row()
        r0[n] = 1.0
        A.append(r0)
        b.append(0.0)
        r1 = row()
        r1[(M - 1) * nc + n:M * nc] = [_falling(k, n) for k in range(n, nc)]
        A.append(r1)
        b.append(0.0)
    for m in range(M - 1):
        for n in range(1, 4):
            r = row()
            r[m * nc + n:(m + 1) * nc] = [_falling(k, n) / h[m] ** n for k in range(n, nc)]
            r[(m + 1) * nc + n] -= _falling(n, n) / h[m + 1] ** n
            A.append(r)
            b.append(0.0)
    A = np.array(A)
    K = np.block([[2 * Q, A.T], [A, np.zeros((len(A), len(A)))]])
    sol = np.linalg.solve(K, np.concatenate([np.zeros(M * nc), b]))
    return sol[:M * nc].reshape(M, nc), sol[:M * nc] @ Q @ sol[:M * nc]


def test_min_snap_is_the_optimum_and_c6():
    rng = np.random.default_rng(3)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.7, 3.0, 5))])
    y = rng.uniform(-2.0, 2.0, 6)
    c = min_snap(times, y)[:, :, 0]
    ref, cost = _kkt_min_snap(times, y)
    np.testing.assert_allclose(c, ref, rtol=1e-7, atol=1e-9)
    assert cost > 0.0
    # derivatives 4..6 are continuous too (not imposed in the QP above)
    h = np.diff(times)
    for m in range(len(h) - 1):
        for n in range(1, 7):
            left = sum(_falling(k, n) * c[m, k] for k in range(n, 8)) / h[m] ** n
            right = _falling(n, n) * c[m + 1, n] / h[m + 1] ** n
            assert left == pytest.approx(right, rel=1e-7, abs=1e-8), (m, n)


def test_hermite_matches_the_end_derivatives():
    a = np.array([[0.1, 1.0], [0.5, -0.2], [0.0, 0.3], [1.0, 0.0]])
    b = np.array([[2.0, -1.0], [0.0, 0.4], [-0.3, 0.0], [0.0, 2.0]])
    h = 1.7
    c = hermite(h, a, b)
    for n in range(4):
        at0 = _falling(n, n) * c[n] / h ** n
        at1 = sum(_falling(k, n) * c[k] for k in range(n, 8)) / h ** n
        np.testing.assert_allclose(at0, a[n], atol=1e-12)
        np.testing.assert_allclose(at1, b[n], atol=1e-12)


def test_smoothstep7_derivatives():
    for u in (0.1, 0.37, 0.5, 0.81):
        s = smoothstep7(u)
        for n in range(3):
            assert s[n + 1] == pytest.approx(central(lambda x: smoothstep7(x)[n], u), abs=1e-7)
    assert smoothstep7(0.0) == (0.0, 0.0, 0.0, 0.0) and smoothstep7(1.0) == (1.0, 0.0, 0.0, 0.0)


def test_along_yaw_is_the_tangent_and_unwrapped():
    for traj in (Figure8([6.0, 3.0], 16.0), Circle(2.0, 16.0), Circle(2.0, 16.0, 'cw')):
        prev = None
        for t in np.arange(traj.blend_time, traj.blend_time + 2.5 * traj.period, 0.05):
            r = traj.at(t)
            heading = math.atan2(r.v[1], r.v[0])
            assert math.cos(r.yaw - heading) == pytest.approx(1.0, abs=1e-9)   # along the velocity
            if prev is not None:
                assert abs(r.yaw - prev) < 0.5                                # no 2 pi jumps
            prev = r.yaw
    c = Circle(2.0, 16.0)
    T = c.blend_time
    assert c.at(T + 2 * c.period).yaw - c.at(T).yaw == pytest.approx(4 * math.pi, abs=1e-9)   # 2 laps
    f = Figure8([6.0, 3.0], 16.0)
    assert f.at(T + f.period).yaw == pytest.approx(f.at(T).yaw, abs=1e-9)   # a figure eight winds 0


def test_curves_shapes():
    f = Figure8([6.0, 3.0], 16.0, height=0.8, origin=[1.0, 2.0, 0.5])
    xs = np.array([f.at(t).x for t in np.linspace(f.blend_time, f.horizon, 400)])
    np.testing.assert_allclose(xs.min(axis=0)[:2], [1.0 - 3.0, 2.0 - 1.5], atol=2e-3)
    np.testing.assert_allclose(xs.max(axis=0)[:2], [1.0 + 3.0, 2.0 + 1.5], atol=2e-3)
    np.testing.assert_allclose(xs[:, 2], 1.3, atol=1e-12)                     # climbed to its height
    c = Circle(2.0, 16.0, 'cw')
    pts = np.array([c.at(t).x for t in np.linspace(c.blend_time, c.horizon, 100)])
    np.testing.assert_allclose(np.linalg.norm(pts[:, :2] - [0.0, -2.0], axis=1), 2.0, atol=1e-12)


def test_time_scaling_slows_the_same_path():
    base = Figure8([6.0, 3.0], 8.0)
    s = TimeScaled(base, 2.0)
    for t in (1.0, 5.0, 13.0):
        r, b = s.at(t), base.at(t / 2.0)
        np.testing.assert_allclose(r.x, b.x)
        np.testing.assert_allclose(r.a, b.a / 4.0)
        assert r.yaw_acc == pytest.approx(b.yaw_acc / 4.0)
    assert s.horizon == pytest.approx(2.0 * base.horizon)
    with pytest.raises(ValueError, match='factor'):
        TimeScaled(base, 0.0)


def test_splice_follows_current_then_new_and_keeps_the_yaw_continuous():
    cur = Circle(2.0, 16.0)                       # its yaw grows past pi
    new = Figure8([6.0, 3.0], 16.0, origin=[0.0, 3.0, 0.0], yaw_mode='fixed', yaw=0.2)
    ts = 14.0
    sp = splice(cur, new, ts, 3.0)
    for t in (2.0, 13.9):
        np.testing.assert_allclose(values(sp.at(t)), values(cur.at(t)))
    for t in (17.0, 25.0):
        r, n = sp.at(t), new.at(t)
        np.testing.assert_allclose(r.x, n.x)
        np.testing.assert_allclose(r.R, n.R, atol=1e-12)
        assert (r.yaw - n.yaw) / (2 * math.pi) == pytest.approx(round((r.yaw - n.yaw) / (2 * math.pi)))
    assert abs(cur.at(ts).yaw - sp.at(ts + 3.0).yaw) <= math.pi + 1e-9    # the short way round
    with pytest.raises(ValueError, match='duration'):
        splice(cur, new, ts, 0.0)
