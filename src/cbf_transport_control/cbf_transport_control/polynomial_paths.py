"""Piecewise-polynomial paths: minimum-snap through waypoints, and the smooth switch from one path
to another (:func:`splice`).

Minimum snap (:func:`min_snap`). Given knot times ``t_0 < ... < t_M`` and values ``y_0 .. y_M``
(one column per coordinate: x, y, z, yaw), the path minimising ``integral |y''''(t)|^2 dt``
through every ``y_m`` at ``t_m``, at rest at both ends (first to third derivatives zero), is on
every segment a polynomial of degree 7 (the Euler-Lagrange equation ``y^(8) = 0``), and the
optimality conditions at an interior knot are continuity of derivatives 1 to 6. With the
positions at both ends of every segment these are ``8 M`` linear equations for the ``8 M``
coefficients: the closed form, solved here as one sparse linear system (every coordinate at
once). The tests check it against the KKT solution of the quadratic programme with only the
C^3 conditions imposed. The result is C^6 in every coordinate: position, velocity, acceleration,
jerk, yaw, yaw rate and yaw acceleration are continuous at every waypoint.

Each segment is stored in its normalised time ``tau = (t - t_m) / h_m`` in [0, 1] (``h_m =
t_(m+1) - t_m``), so the n-th time derivative is ``h_m^-n`` times the n-th tau derivative. Before
``t_0`` and after ``t_M`` the path holds its first and last value at rest.

Splice (:func:`splice`). ``splice(current, new, t_switch, duration)`` is ``current`` before
``t_switch``, ``new`` from ``t_switch + duration`` on, and in between the Hermite polynomial that
matches ``current``'s x, v, a, j at ``t_switch`` and ``new``'s at the end of the transition
(degree 7 per axis; the yaw by a degree-5 polynomial matching yaw, yaw rate, yaw acceleration):
continuous in everything the controllers use. ``new`` is evaluated on the same clock.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .reference import Reference, samples_of, yaw_reference

SNAP = 4      # minimise the 4th derivative: degree 2 SNAP - 1 = 7 per segment


def _falling(k: int, n: int) -> float:
    """k (k - 1) ... (k - n + 1): the n-th derivative of tau^k is this times tau^(k-n)."""
    out = 1.0
    for i in range(n):
        out *= k - i
    return out


def min_snap(times, values, r: int = SNAP) -> np.ndarray:
    """Coefficients of the minimum-``r``-th-derivative path through ``values`` at ``times``.

    Parameters:
        times: (M + 1,) strictly increasing knot times [s], M >= 1.
        values: (M + 1, D) values at the knots (D coordinates, minimised independently).
        r: the derivative whose integral of squares is minimised (4: snap, 3: jerk).

    Returns:
        (M, 2 r, D) coefficients ``c[m, k]`` of ``tau^k`` in normalised segment time (see the
        module docstring); derivatives 1 .. r - 1 vanish at both ends, derivatives 1 .. 2 r - 2
        are continuous at every interior knot.
    """
    t = np.asarray(times, dtype=float)
    y = np.asarray(values, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if t.ndim != 1 or len(t) < 2 or y.shape[0] != len(t):
        raise ValueError(f'min_snap: need >= 2 knot times and one value row per time, got '
                         f'{t.shape} times and {y.shape} values')
    h = np.diff(t)
    if not np.all(h > 0.0):
        raise ValueError('min_snap: the knot times must increase strictly')
    M, n_c, D = len(h), 2 * r, y.shape[1]
    rows, cols, vals = [], [], []
    rhs = np.zeros((M * n_c, D))
    eq = 0

    def put(row, col, val):
        rows.append(row)
        cols.append(col)
        vals.append(val)

    for m in range(M):
        base = m * n_c
        put(eq, base, 1.0)                       # y_m at tau = 0
        rhs[eq] = y[m]
        eq += 1
        for k in range(n_c):                     # y_(m+1) at tau = 1
            put(eq, base + k, 1.0)
        rhs[eq] = y[m + 1]
        eq += 1
    for n in range(1, r):                        # at rest at the start ...
        put(eq, n, 1.0)
        eq += 1
    last = (M - 1) * n_c
    for n in range(1, r):                        # ... and at the end
        for k in range(n, n_c):
            put(eq, last + k, _falling(k, n))
        eq += 1
    for m in range(M - 1):                       # continuity of derivatives 1 .. 2r - 2
        ratio = h[m] / h[m + 1]
        for n in range(1, 2 * r - 1):
            for k in range(n, n_c):              # h_m^n d^n/dt^n of segment m at tau = 1 ...
                put(eq, m * n_c + k, _falling(k, n))
            put(eq, (m + 1) * n_c + n, -_falling(n, n) * ratio ** n)   # ... = that of m + 1 at 0
            eq += 1
    A = sp.csc_matrix((vals, (rows, cols)), shape=(eq, M * n_c))
    c = spla.spsolve(A, rhs)
    return np.asarray(c, dtype=float).reshape(M, n_c, D)


def hermite(h: float, start, end) -> np.ndarray:
    """Coefficients (2 r, D) in normalised time tau = (t - t_0) / h of the polynomial of degree
    2 r - 1 with the derivatives ``start`` (r, D) at tau = 0 and ``end`` (r, D) at tau = 1 (row n
    is the n-th time derivative; n = 0 the value)."""
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    r = a.shape[0]
    n_c = 2 * r
    A = np.zeros((n_c, n_c))
    rhs = np.zeros((n_c,) + a.shape[1:])
    for n in range(r):
        A[n, n] = _falling(n, n)
        rhs[n] = a[n] * h ** n
        for k in range(n, n_c):
            A[r + n, k] = _falling(k, n)
        rhs[r + n] = b[n] * h ** n
    return np.linalg.solve(A, rhs)


class PiecewisePolynomial:
    """Polynomial segments in normalised time (coefficients as returned by :func:`min_snap`);
    holds the first / last value at rest outside ``[times[0], times[-1]]``."""

    def __init__(self, times, coeffs):
        self.times = np.asarray(times, dtype=float)
        self.coeffs = np.asarray(coeffs, dtype=float)
        self.h = np.diff(self.times)
        M, n_c, D = self.coeffs.shape
        # _dc[m, n, k] = coefficient of tau^k in the n-th TIME derivative of segment m
        self._dc = np.zeros((M, n_c, n_c, D))
        for n in range(n_c):
            fall = np.array([_falling(k, n) for k in range(n, n_c)])
            self._dc[:, n, :n_c - n] = (fall[None, :, None] * self.coeffs[:, n:]) / self.h[:, None, None] ** n
        self._start = self.coeffs[0, 0].copy()
        self._end = self.coeffs[-1].sum(axis=0)
        self._t = self.times.tolist()

    def segment(self, t: float) -> int:
        """Index of the segment holding t (clipped to the first / last)."""
        m = bisect.bisect_right(self._t, t) - 1
        return min(max(m, 0), len(self.h) - 1)

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """(order + 1, D): the value and its first ``order`` time derivatives at t."""
        if t < self._t[0] or t > self._t[-1]:
            out = np.zeros((order + 1, self.coeffs.shape[2]))
            out[0] = self._start if t < self._t[0] else self._end
            return out
        m = self.segment(t)
        tau = (t - self._t[m]) / self.h[m]
        n_c = self.coeffs.shape[1]
        powers = tau ** np.arange(n_c, dtype=float)
        return np.tensordot(powers, self._dc[m, :order + 1], axes=([0], [1]))

    def derivatives_at(self, ts, order: int) -> np.ndarray:
        """(K, order + 1, D): :meth:`derivatives` at every time of ``ts`` (K,), vectorised."""
        ts = np.asarray(ts, dtype=float)
        M, n_c, D = self.coeffs.shape
        m = np.clip(np.searchsorted(self.times, ts, side='right') - 1, 0, M - 1)
        tau = (ts - self.times[m]) / self.h[m]
        powers = tau[:, None] ** np.arange(n_c, dtype=float)
        out = np.einsum('kc,kncd->knd', powers, self._dc[m, :order + 1])
        before, after = ts < self._t[0], ts > self._t[-1]
        out[before | after] = 0.0
        out[before, 0] = self._start
        out[after, 0] = self._end
        return out


class PolynomialPath:
    """A payload path from piecewise polynomials: position (3 coordinates) and yaw.

    Parameters:
        times: (M + 1,) knot times [s].
        coeffs: (M, 2 r, 4) coefficients of x, y, z [m] and yaw [rad] (e.g. from :func:`min_snap`).
        rows: optional (M + 1,) labels of the knots (the line numbers of a path file), used to
            name where on the path a problem is (:meth:`where`).
    """

    def __init__(self, times, coeffs, rows=None):
        self.poly = PiecewisePolynomial(times, coeffs)
        self.times = self.poly.times
        self.rows = None if rows is None else list(rows)
        self.horizon = float(self.times[-1])

    @classmethod
    def through(cls, times, positions, yaws, rows=None) -> 'PolynomialPath':
        """The minimum-snap path through ``positions`` (M + 1, 3) [m] and ``yaws`` (M + 1,) [rad]
        at ``times`` [s], at rest at both ends."""
        pos = np.asarray(positions, dtype=float)
        yw = np.asarray(yaws, dtype=float).reshape(-1, 1)
        return cls(times, min_snap(times, np.hstack([pos, yw])), rows)

    def at(self, t: float) -> Reference:
        d = self.poly.derivatives(t, 3)
        return yaw_reference(t, d[0, :3], d[1, :3], d[2, :3], d[3, :3], d[0, 3], d[1, 3], d[2, 3])

    def samples(self, ts):
        """Accelerations (K, 3), yaw, yaw rate, yaw acceleration (K,) at ``ts`` (``reference.samples_of``)."""
        d = self.poly.derivatives_at(ts, 2)
        return d[:, 2, :3], d[:, 0, 3], d[:, 1, 3], d[:, 2, 3]

    def where(self, t: float) -> str:
        """'between rows a and b (t = .. to .. s)' (or knots, without row labels) for time t."""
        m = self.poly.segment(t)
        t0, t1 = self.times[m], self.times[m + 1]
        if self.rows is not None:
            return f'between rows {self.rows[m]} and {self.rows[m + 1]} (t = {t0:g} to {t1:g} s)'
        return f'between waypoints {m + 1} and {m + 2} (t = {t0:g} to {t1:g} s)'


def waypoint_times(positions, yaws, speed: float, yaw_rate: float, ramp_time: float,
                   min_segment: float = 0.5) -> np.ndarray:
    """Knot times [s] for waypoints flown at about ``speed`` [m/s]: each segment takes its length
    over ``speed``, or its yaw change over ``yaw_rate`` [rad/s] if longer, at least
    ``min_segment``; the first and last segments get ``ramp_time`` more to start from and come
    to rest. The first time is 0."""
    p = np.asarray(positions, dtype=float)
    y = np.asarray(yaws, dtype=float)
    d = np.linalg.norm(np.diff(p, axis=0), axis=1)
    h = np.maximum(np.maximum(d / speed, np.abs(np.diff(y)) / yaw_rate), min_segment)
    h[0] += ramp_time
    h[-1] += ramp_time
    return np.concatenate([[0.0], np.cumsum(h)])


class Spliced:
    """``current`` before ``t_switch``, a Hermite transition over ``duration``, then ``new``
    (module docstring). After the switch the new path's yaw is shifted by the multiple of 2 pi
    that makes the transition the shortest turn, so the yaw stays continuous as a number too."""

    def __init__(self, current, new, t_switch: float, duration: float):
        if not (duration > 0.0 and math.isfinite(duration)):
            raise ValueError(f'splice: duration must be a finite number of seconds > 0, got {duration}')
        self.current, self.new = current, new
        self.t_switch = float(t_switch)
        self.duration = float(duration)
        t1 = self.t_switch + self.duration
        a, b = current.at(self.t_switch), new.at(t1)
        self.yaw_offset = 2.0 * math.pi * round((a.yaw - b.yaw) / (2.0 * math.pi))
        self._pos = hermite(self.duration, [a.x, a.v, a.a, a.j], [b.x, b.v, b.a, b.j])
        self._yaw = hermite(self.duration, [[a.yaw], [a.yaw_rate], [a.yaw_acc]],
                            [[b.yaw + self.yaw_offset], [b.yaw_rate], [b.yaw_acc]])
        self._pos_poly = PiecewisePolynomial([self.t_switch, t1], self._pos[None])
        self._yaw_poly = PiecewisePolynomial([self.t_switch, t1], self._yaw[None])
        self.horizon = max(t1, float(getattr(new, 'horizon', 0.0)))

    def at(self, t: float) -> Reference:
        if t < self.t_switch:
            return self.current.at(t)
        if t >= self.t_switch + self.duration:
            r = self.new.at(t)
            if self.yaw_offset:
                r = yaw_reference(t, r.x, r.v, r.a, r.j, r.yaw + self.yaw_offset, r.yaw_rate, r.yaw_acc)
            return r
        p = self._pos_poly.derivatives(t, 3)
        y = self._yaw_poly.derivatives(t, 2)
        return yaw_reference(t, p[0], p[1], p[2], p[3], y[0, 0], y[1, 0], y[2, 0])

    def samples(self, ts):
        """As ``reference.samples_of``: the current path, the transition and the new path, each
        sampled vectorised where it can be."""
        ts = np.asarray(ts, dtype=float)
        K = len(ts)
        a, yaw, rate, acc = np.zeros((K, 3)), np.zeros(K), np.zeros(K), np.zeros(K)
        t1 = self.t_switch + self.duration
        before, after = ts < self.t_switch, ts >= t1
        mid = ~(before | after)
        for sel, src in ((before, self.current), (after, self.new)):
            if sel.any():
                a[sel], yaw[sel], rate[sel], acc[sel] = samples_of(src, ts[sel])
        yaw[after] += self.yaw_offset
        if mid.any():
            p = self._pos_poly.derivatives_at(ts[mid], 2)
            y = self._yaw_poly.derivatives_at(ts[mid], 2)
            a[mid], yaw[mid], rate[mid], acc[mid] = p[:, 2], y[:, 0, 0], y[:, 1, 0], y[:, 2, 0]
        return a, yaw, rate, acc


def splice(current, new, t_switch: float, duration: float = 2.0) -> Spliced:
    """The path that follows ``current`` until ``t_switch`` [s] and ``new`` from ``t_switch +
    duration`` on, with a polynomial transition continuous in x, v, a, j, yaw, yaw rate and yaw
    acceleration (see :class:`Spliced`). Check the result with ``path_feasibility.check`` (or
    use ``path_feasibility.feasible_splice``, which lengthens the transition until it passes)."""
    return Spliced(current, new, t_switch, duration)


def polyline_deviation(path: PolynomialPath, positions, dt: float = 0.02) -> tuple[float, float]:
    """The largest distance [m] of the path from the straight segment between the two knots
    around it, and the time [s] where it is: how far a fit swings out between its points (uneven
    times make the minimum-snap fit overshoot)."""
    p = np.asarray(positions, dtype=float)
    worst, t_worst = 0.0, float(path.times[0])
    for t in np.arange(path.times[0], path.times[-1], dt):
        m = path.poly.segment(t)
        a, b = p[m], p[m + 1]
        x = path.poly.derivatives(t, 0)[0, :3]
        ab = b - a
        L2 = float(ab @ ab)
        u = 0.0 if L2 == 0.0 else min(max(float((x - a) @ ab) / L2, 0.0), 1.0)
        d = float(np.linalg.norm(x - a - u * ab))
        if d > worst:
            worst, t_worst = d, float(t)
    return worst, t_worst
