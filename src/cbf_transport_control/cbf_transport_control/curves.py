"""Closed curves for the payload: a figure eight and a circle, entered smoothly from rest.

A curve is a periodic shape ``c(s)`` in the horizontal plane with ``c(0) = 0`` (period P in the
path parameter s [s]). The reference is::

    x^d(t) = origin + c(sigma(t)) + height * S7(t / T_b) e3

* ``sigma`` is the smooth start's time warp (``reference.smooth_start_warp``, the same as the
  paper path's ``start: smooth``): the reference starts at ``origin`` at rest and reaches the
  curve's own speed at ``T_b`` = ``blend_time``, after which it runs the curve delayed by T_b / 2;
* ``height`` [m] is the curve's height above ``origin``, climbed during the blend by the septic
  smoothstep S7 (velocity, acceleration and jerk continuous, zero at both ends of the climb);
* yaw ``along``: the direction of the curve's tangent ``atan2(c'_y, c'_x)`` (in s, so it is
  defined at rest too), unwrapped (a continuous number, growing by 2 pi per lap on a circle);
  ``fixed``: the constant ``yaw``. Either is blended in from ``initial_yaw`` (the payload's
  initial yaw) over T_b by the quintic smoothstep, as on the paper path.

Everything is analytic: x, v, a, jerk, yaw, yaw rate and yaw acceleration are continuous (the
tests compare each with finite differences). After the blend the motion repeats with period P, so
``horizon = T_b + P``.
"""

from __future__ import annotations

import math

import numpy as np

from .reference import Reference, blend_yaw, smooth_start_warp, smoothstep7, tangent_yaw, yaw_reference

YAW_MODES = ('along', 'fixed')


class ClosedCurve:
    """Base class; a subclass gives ``shape(s) -> (c, c', c'', c''')`` (each a 3-tuple in s).

    Parameters:
        period: P [s] of one lap (> 0).
        origin: start point [m; world] (3,).
        height: climb above ``origin`` during the blend [m].
        yaw_mode: ``along`` or ``fixed``.
        yaw: the yaw of ``fixed`` [rad].
        initial_yaw: the yaw the blend starts from [rad].
        blend_time: T_b [s] (> 0).
    """

    def __init__(self, period: float, origin=(0.0, 0.0, 0.0), height: float = 0.0,
                 yaw_mode: str = 'along', yaw: float = 0.0, initial_yaw: float = 0.0,
                 blend_time: float = 4.0):
        if not period > 0.0:
            raise ValueError(f'period must be > 0 s, got {period}')
        if not blend_time > 0.0:
            raise ValueError(f'blend_time must be > 0 s, got {blend_time}')
        if yaw_mode not in YAW_MODES:
            raise ValueError(f"yaw_mode must be one of {YAW_MODES}, got {yaw_mode!r}")
        self.period = float(period)
        self.w = 2.0 * math.pi / self.period
        self.origin = np.array(origin, dtype=float)
        self.height = float(height)
        self.yaw_mode = yaw_mode
        self.yaw = float(yaw)
        self.initial_yaw = float(initial_yaw)
        self.blend_time = float(blend_time)
        self.horizon = self.blend_time + self.period
        if yaw_mode == 'along':
            self._unwrap_table()

    def shape(self, s: float):
        raise NotImplementedError

    def _unwrap_table(self, n: int = 2048) -> None:
        """The unwrapped tangent angle on a grid over one lap, and its gain per lap (a multiple
        of 2 pi): the reference that picks the branch of atan2 at any s."""
        s = np.linspace(0.0, self.period, n + 1)
        raw = np.array([math.atan2(self.shape(x)[1][1], self.shape(x)[1][0]) for x in s])
        self._grid = s
        self._table = np.unwrap(raw)
        self._winding = 2.0 * math.pi * round((self._table[-1] - self._table[0]) / (2.0 * math.pi))

    def _path_yaw(self, s: float, d1, d2, d3) -> tuple[float, float, float]:
        if self.yaw_mode == 'fixed':
            return self.yaw, 0.0, 0.0
        psi, p1, p2 = tangent_yaw(d1, d2, d3)
        laps = math.floor(s / self.period)
        ref = float(np.interp(s - laps * self.period, self._grid, self._table)) + laps * self._winding
        psi += 2.0 * math.pi * round((ref - psi) / (2.0 * math.pi))
        return psi, p1, p2

    def at(self, t: float) -> Reference:
        T = self.blend_time
        s, s1, s2, s3 = smooth_start_warp(t, T)
        c, d1, d2, d3 = self.shape(s)
        h0, h1, h2, h3 = smoothstep7(max(t, 0.0) / T)
        H = self.height
        x = [self.origin[k] + c[k] for k in range(3)]
        x[2] += H * h0
        v = [d1[k] * s1 for k in range(3)]
        v[2] += H * h1 / T
        a = [d2[k] * (s1 * s1) + d1[k] * s2 for k in range(3)]
        a[2] += H * h2 / (T * T)
        j = [d3[k] * (s1 ** 3) + d2[k] * (3.0 * s1 * s2) + d1[k] * s3 for k in range(3)]
        j[2] += H * h3 / (T * T * T)
        yaw, rate, acc = blend_yaw(t, T, self.initial_yaw, self._path_yaw(s, d1, d2, d3), s1, s2)
        return yaw_reference(t, x, v, a, j, yaw, rate, acc)


class Figure8(ClosedCurve):
    """A figure eight (lemniscate of Gerono) of ``size = [L_x, L_y]`` [m]::

        c(s) = [L_x / 2 sin(w s), L_y / 2 sin(2 w s), 0],   w = 2 pi / period

    It starts at its crossing point (``origin``) heading ``atan2(2 L_y, L_x)``, runs the lobe
    at +x clockwise, then the lobe at -x counter-clockwise. Peak accelerations on the curve:
    ``L_x w^2 / 2`` along x and ``2 L_y w^2`` along y."""

    def __init__(self, size=(4.0, 2.0), period: float = 20.0, **kw):
        self.size = np.array(size, dtype=float)
        if self.size.shape != (2,) or not np.all(self.size > 0.0):
            raise ValueError(f'size must be two lengths > 0 m, got {size}')
        self.A, self.B = 0.5 * float(self.size[0]), 0.5 * float(self.size[1])
        super().__init__(period, **kw)

    def shape(self, s: float):
        w, A, B = self.w, self.A, self.B
        sn, cs = math.sin(w * s), math.cos(w * s)
        sn2, cs2 = math.sin(2.0 * w * s), math.cos(2.0 * w * s)
        return ((A * sn, B * sn2, 0.0), (A * w * cs, 2.0 * B * w * cs2, 0.0),
                (-A * w * w * sn, -4.0 * B * w * w * sn2, 0.0),
                (-A * w ** 3 * cs, -8.0 * B * w ** 3 * cs2, 0.0))


class Circle(ClosedCurve):
    """A circle of ``radius`` [m] through ``origin``, leaving it along +x, counter-clockwise
    (``direction: ccw``, centre at origin + [0, r, 0]) or clockwise (``cw``, centre at
    origin - [0, r, 0])::

        c(s) = [r sin(w s), +-r (1 - cos(w s)), 0]

    Centripetal acceleration on the circle: ``r w^2``."""

    def __init__(self, radius: float = 1.5, period: float = 20.0, direction: str = 'ccw', **kw):
        if not radius > 0.0:
            raise ValueError(f'radius must be > 0 m, got {radius}')
        if direction not in ('ccw', 'cw'):
            raise ValueError(f"direction must be 'ccw' or 'cw', got {direction!r}")
        self.radius = float(radius)
        self.direction = direction
        self.sign = 1.0 if direction == 'ccw' else -1.0
        super().__init__(period, **kw)

    def shape(self, s: float):
        w, r, g = self.w, self.radius, self.sign
        sn, cs = math.sin(w * s), math.cos(w * s)
        return ((r * sn, g * r * (1.0 - cs), 0.0), (r * w * cs, g * r * w * sn, 0.0),
                (-r * w * w * sn, g * r * w * w * cs, 0.0), (-r * w ** 3 * cs, -g * r * w ** 3 * sn, 0.0))
