"""Reference trajectories of the payload: position, attitude and their derivatives.

Every trajectory has ``at(t) -> Reference`` with analytic derivatives (tests compare each one
with finite differences). The desired attitude is a pure yaw ``R^d = rot_z(psi)`` (roll = pitch
= 0, section 5.1), so the body angular velocity and acceleration are ``[0, 0, psi']`` and
``[0, 0, psi'']``.

* :class:`PaperSine` -- the path of section 5.1, ``x^d(s) = [s, 2.5 sin(0.2 pi s), 0]``.
  ``start='paper'``: ``s = t`` exactly as printed, yaw ``atan2(y', x')`` along the path: at
  ``t = 0`` the reference already moves at 1.86 m/s and is yawed 57.5 degrees while the payload
  rests at the origin with zero yaw. ``start='smooth'``: the same geometric path, entered through
  a C^3 time warp ``s = sigma(t)`` with ``sigma(0) = sigma'(0) = sigma''(0) = 0`` and
  ``sigma' = 1`` from ``blend_time`` on (``sigma' `` is the quintic smoothstep of ``t/blend_time``,
  so after the blend ``sigma(t) = t - blend_time / 2``: the paper's reference delayed by half the
  blend time), and with the yaw blended from ``initial_yaw`` (0, the payload's) to the path's yaw
  by the same quintic smoothstep. Everything stays analytic.
* :class:`Hover` -- constant position and yaw.
* :class:`Line` -- constant velocity from a start point, constant yaw.

Times before 0 are treated as 0 (the reference holds its initial value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import rot_z
from cbf_transport_common.validation import Section


@dataclass
class Reference:
    """Desired payload motion at one time.

    Attributes:
        t: time [s].
        x, v, a, j: position, velocity, acceleration, jerk of the payload's centre of mass
            [m, m/s, m/s^2, m/s^3; world].
        R: desired attitude R_L^d, body -> world (3, 3).
        Omega: desired angular velocity Omega_L^d [rad/s; body of R^d].
        Omega_dot: its derivative [rad/s^2; body of R^d].
        yaw, yaw_rate, yaw_acc: psi, psi', psi'' [rad, rad/s, rad/s^2].
    """

    t: float
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    R: np.ndarray
    Omega: np.ndarray
    Omega_dot: np.ndarray
    yaw: float
    yaw_rate: float
    yaw_acc: float


def _yaw_reference(t: float, x, v, a, j, yaw: float, yaw_rate: float, yaw_acc: float) -> Reference:
    return Reference(t, np.array(x, dtype=float), np.array(v, dtype=float), np.array(a, dtype=float),
                     np.array(j, dtype=float), rot_z(yaw), np.array([0.0, 0.0, yaw_rate]),
                     np.array([0.0, 0.0, yaw_acc]), yaw, yaw_rate, yaw_acc)


def smoothstep5(u: float) -> tuple[float, float, float]:
    """Quintic smoothstep ``6u^5 - 15u^4 + 10u^3`` on [0, 1] (0 before, 1 after) and its first
    two derivatives with respect to ``u``; first and second derivatives vanish at both ends."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0
    u2 = u * u
    return (u2 * u * (10.0 + u * (-15.0 + 6.0 * u)),
            30.0 * u2 * (u - 1.0) ** 2,
            60.0 * u * (2.0 * u - 1.0) * (u - 1.0))


class PaperSine:
    """The path of section 5.1: ``x^d = [speed s, amplitude sin(2 pi frequency s), 0]``.

    Parameters:
        start: ``'paper'`` (``s = t``, as printed) or ``'smooth'`` (time warp and yaw blend over
            ``blend_time``; see the module docstring).
        blend_time: T_b [s] of the smooth start (> 0).
        initial_yaw: the yaw the smooth start blends from [rad] (the payload's initial yaw, 0).
        amplitude, frequency, speed: 2.5 m, 0.1 Hz (0.2 pi rad/s), 1.0 m/s as printed.
    """

    def __init__(self, start: str = 'paper', blend_time: float = 4.0, initial_yaw: float = 0.0,
                 amplitude: float = 2.5, frequency: float = 0.1, speed: float = 1.0):
        if start not in ('paper', 'smooth'):
            raise ValueError(f"start must be 'paper' or 'smooth', got {start!r}")
        if start == 'smooth' and not blend_time > 0.0:
            raise ValueError(f'blend_time must be > 0, got {blend_time}')
        self.start = start
        self.blend_time = float(blend_time)
        self.initial_yaw = float(initial_yaw)
        self.amplitude = float(amplitude)
        self.w = 2.0 * math.pi * float(frequency)
        self.speed = float(speed)

    def _path(self, s: float):
        """Path point and its first three derivatives with respect to the path parameter s
        (tuples of floats)."""
        A, w, c = self.amplitude, self.w, self.speed
        sn, cs = math.sin(w * s), math.cos(w * s)
        return ((c * s, A * sn, 0.0), (c, A * w * cs, 0.0), (0.0, -A * w * w * sn, 0.0),
                (0.0, -A * w ** 3 * cs, 0.0))

    @staticmethod
    def _path_yaw(d1, d2, d3) -> tuple[float, float, float]:
        """psi(s) = atan2(p'_y, p'_x) and its first two derivatives with respect to s."""
        num = d1[0] * d2[1] - d1[1] * d2[0]
        den = d1[0] * d1[0] + d1[1] * d1[1]
        dnum = d1[0] * d3[1] - d1[1] * d3[0]
        dden = 2.0 * (d1[0] * d2[0] + d1[1] * d2[1])
        return (math.atan2(d1[1], d1[0]), num / den, (dnum * den - num * dden) / (den * den))

    def warp(self, t: float) -> tuple[float, float, float, float]:
        """``sigma(t)`` and its first three derivatives (identity for the paper start)."""
        t = max(t, 0.0)
        if self.start == 'paper':
            return t, 1.0, 0.0, 0.0
        T = self.blend_time
        if t >= T:
            return t - 0.5 * T, 1.0, 0.0, 0.0
        u = t / T
        sig = T * u ** 4 * (2.5 + u * (-3.0 + u))
        s0, s1, s2 = smoothstep5(u)
        return sig, s0, s1 / T, s2 / (T * T)

    def at(self, t: float) -> Reference:
        s, s1, s2, s3 = self.warp(t)
        p, d1, d2, d3 = self._path(s)
        v = [d1[k] * s1 for k in range(3)]
        a = [d2[k] * (s1 * s1) + d1[k] * s2 for k in range(3)]
        j = [d3[k] * (s1 ** 3) + d2[k] * (3.0 * s1 * s2) + d1[k] * s3 for k in range(3)]
        py, py1, py2 = self._path_yaw(d1, d2, d3)
        if self.start == 'paper':
            return _yaw_reference(t, p, v, a, j, py, py1, py2)
        w0, w1, w2 = smoothstep5(max(t, 0.0) / self.blend_time)
        w1 /= self.blend_time
        w2 /= self.blend_time ** 2
        dy = py - self.initial_yaw
        yaw = self.initial_yaw + w0 * dy
        rate = w1 * dy + w0 * py1 * s1
        acc = w2 * dy + 2.0 * w1 * py1 * s1 + w0 * (py2 * s1 * s1 + py1 * s2)
        return _yaw_reference(t, p, v, a, j, yaw, rate, acc)


class Hover:
    """Hold ``position`` [m; world] with yaw ``yaw`` [rad]."""

    def __init__(self, position=(0.0, 0.0, 0.0), yaw: float = 0.0):
        self.position = np.array(position, dtype=float)
        self.yaw = float(yaw)

    def at(self, t: float) -> Reference:
        z = np.zeros(3)
        return _yaw_reference(t, self.position.copy(), z, z.copy(), z.copy(), self.yaw, 0.0, 0.0)


class Line:
    """Straight line ``x^d = start + velocity t`` (t >= 0) with constant yaw ``yaw`` [rad]."""

    def __init__(self, start=(0.0, 0.0, 0.0), velocity=(0.5, 0.0, 0.0), yaw: float = 0.0):
        self.start = np.array(start, dtype=float)
        self.velocity = np.array(velocity, dtype=float)
        self.yaw = float(yaw)

    def at(self, t: float) -> Reference:
        z = np.zeros(3)
        return _yaw_reference(t, self.start + self.velocity * max(t, 0.0), self.velocity.copy(),
                              z, z.copy(), self.yaw, 0.0, 0.0)


TRAJECTORY_TYPES = ('paper_sine', 'hover', 'line')


def trajectory_from_section(sec: Section):
    """Build a trajectory from the ``scenario.trajectory`` mapping of a config file.

    Keys: ``type`` (paper_sine | hover | line, default paper_sine); for paper_sine ``start``
    (paper | smooth, default paper), ``blend_time`` [s] (4.0), ``initial_yaw`` [rad] (0.0),
    ``speed_scale`` k (1.0; the same path k times faster: ``x^d(k s)`` in place of ``x^d(s)``) and
    ``amplitude`` [m] (2.5);
    for hover ``position`` [m] ([0, 0, 0]) and ``yaw`` [rad] (0.0); for line ``position`` (the
    start point, [0, 0, 0]), ``velocity`` [m/s] ([0.5, 0, 0]) and ``yaw`` [rad] (0.0).
    Unknown keys are rejected.
    """
    kind = sec.str('type', 'paper_sine', choices=TRAJECTORY_TYPES, what='the reference trajectory')
    if kind == 'paper_sine':
        start = sec.str('start', 'paper', choices=('paper', 'smooth'),
                        what="'paper': as printed, from rest into a moving reference; 'smooth': speed and yaw blended in")
        blend = sec.float('blend_time', 4.0, lo=0.0, lo_open=True, what='duration of the smooth start in s')
        yaw0 = sec.float('initial_yaw', 0.0, what='yaw the smooth start blends from, in rad')
        k = sec.float('speed_scale', 1.0, lo=0.0, lo_open=True,
                      what='path aggressiveness: the path run k times faster (speed and frequency x k, '
                           'accelerations x k^2); 1 = the paper')
        amp = sec.float('amplitude', 2.5, lo=0.0, what='lateral amplitude of the sine in m; 2.5 = the paper')
        sec.finish()
        return PaperSine(start=start, blend_time=blend, initial_yaw=yaw0, amplitude=amp,
                         frequency=0.1 * k, speed=k)
    if kind == 'hover':
        pos = sec.array('position', [0.0, 0.0, 0.0], shape=(3,), what='hover point in m, world frame')
        yaw = sec.float('yaw', 0.0, what='yaw in rad')
        sec.finish()
        return Hover(pos, yaw)
    pos = sec.array('position', [0.0, 0.0, 0.0], shape=(3,), what='start point of the line in m, world frame')
    vel = sec.array('velocity', [0.5, 0.0, 0.0], shape=(3,), what='constant velocity in m/s, world frame')
    yaw = sec.float('yaw', 0.0, what='yaw in rad')
    sec.finish()
    return Line(pos, vel, yaw)
