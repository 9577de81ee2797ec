"""The desired payload motion at one time (:class:`Reference`) and the pieces every path is built
from: blending functions, the smooth start's time warp, the yaw along a path's tangent, and the
time scaling of any path.

A *trajectory* is any object with ``at(t) -> Reference`` (t [s], plant time) and ``horizon``
[s]: the time after which its derivatives repeat (a closed curve) or hold (a path that has
ended), so that checking ``[0, horizon]`` checks the whole path (``path_feasibility.py``).
The desired attitude is a pure yaw ``R^d = rot_z(psi)`` (roll = pitch = 0, section 5.1), so the
body angular velocity and acceleration are ``[0, 0, psi']`` and ``[0, 0, psi'']``.

What the controllers use (``payload_controller.py``): ``x, v, a`` and ``R, Omega, Omega_dot``
(that is, ``yaw, yaw_rate, yaw_acc``); ``j`` (jerk) is given by every path as well and is
continuous on every path of this package.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import rot_z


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


def yaw_reference(t: float, x, v, a, j, yaw: float, yaw_rate: float, yaw_acc: float) -> Reference:
    """A :class:`Reference` with the pure-yaw attitude ``rot_z(yaw)`` (arrays copied to float)."""
    return Reference(t, np.array(x, dtype=float), np.array(v, dtype=float), np.array(a, dtype=float),
                     np.array(j, dtype=float), rot_z(yaw), np.array([0.0, 0.0, yaw_rate]),
                     np.array([0.0, 0.0, yaw_acc]), yaw, yaw_rate, yaw_acc)


def pack_reference(r: Reference, out: np.ndarray) -> None:
    """``x, v, a, R`` (row-major), ``Omega, Omega_dot`` of ``r`` into ``out`` (24,): the reference as
    the allocator's kernels read it (``allocator_kernels.R_*``)."""
    np.concatenate((r.x, r.v, r.a, np.ravel(r.R), r.Omega, r.Omega_dot), out=out)


def reference_into(traj, t: float, out: np.ndarray) -> None:
    """:func:`pack_reference` of ``traj.at(t)``, by ``traj.at_into(t, out)`` when the trajectory
    has it (the same numbers without building the Reference)."""
    at_into = getattr(traj, 'at_into', None)
    if at_into is not None:
        at_into(t, out)
    else:
        pack_reference(traj.at(t), out)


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


def smoothstep7(u: float) -> tuple[float, float, float, float]:
    """Septic smoothstep ``35u^4 - 84u^5 + 70u^6 - 20u^7`` on [0, 1] (0 before, 1 after) and its
    first three derivatives with respect to ``u``; derivatives 1-3 vanish at both ends (a climb
    with it has continuous velocity, acceleration and jerk)."""
    if u <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    w = 1.0 - u
    return (u ** 4 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u))),
            140.0 * (u * w) ** 3,
            420.0 * (u * w) ** 2 * (1.0 - 2.0 * u),
            840.0 * u * w * (1.0 + u * (-5.0 + 5.0 * u)))


def smooth_start_warp(t: float, blend_time: float) -> tuple[float, float, float, float]:
    """The smooth start's time warp ``s = sigma(t)`` and its first three derivatives.

    ``sigma' `` is the quintic smoothstep of ``t / T`` (T = ``blend_time`` > 0), so
    ``sigma(0) = sigma'(0) = sigma''(0) = sigma'''(0) = 0``, ``sigma' = 1`` from T on, and after
    the blend ``sigma(t) = t - T / 2`` (the path delayed by half the blend). A path ``p(s)``
    entered through it starts at rest with continuous velocity, acceleration and jerk.
    Times before 0 are treated as 0.
    """
    t = max(t, 0.0)
    T = blend_time
    if t >= T:
        return t - 0.5 * T, 1.0, 0.0, 0.0
    u = t / T
    sig = T * u ** 4 * (2.5 + u * (-3.0 + u))
    s0, s1, s2 = smoothstep5(u)
    return sig, s0, s1 / T, s2 / (T * T)


def tangent_yaw(d1, d2, d3) -> tuple[float, float, float]:
    """``psi(s) = atan2(p'_y, p'_x)`` and its first two derivatives with respect to the path
    parameter s, from the path's first three derivatives ``d1, d2, d3`` (sequences of 3)."""
    num = d1[0] * d2[1] - d1[1] * d2[0]
    den = d1[0] * d1[0] + d1[1] * d1[1]
    dnum = d1[0] * d3[1] - d1[1] * d3[0]
    dden = 2.0 * (d1[0] * d2[0] + d1[1] * d2[1])
    return (math.atan2(d1[1], d1[0]), num / den, (dnum * den - num * dden) / (den * den))


def blend_yaw(t: float, blend_time: float, initial_yaw: float, path_yaw: tuple[float, float, float],
              s1: float, s2: float) -> tuple[float, float, float]:
    """Yaw blended from ``initial_yaw`` to the path's yaw by the quintic smoothstep of
    ``t / blend_time``: ``psi = psi_0 + w(t) (psi_p(s(t)) - psi_0)``, with its first two time
    derivatives. ``path_yaw`` is ``psi_p`` and its first two derivatives in s; ``s1, s2`` are
    ``s'(t), s''(t)``."""
    py, py1, py2 = path_yaw
    w0, w1, w2 = smoothstep5(max(t, 0.0) / blend_time)
    w1 /= blend_time
    w2 /= blend_time ** 2
    dy = py - initial_yaw
    yaw = initial_yaw + w0 * dy
    rate = w1 * dy + w0 * py1 * s1
    acc = w2 * dy + 2.0 * w1 * py1 * s1 + w0 * (py2 * s1 * s1 + py1 * s2)
    return yaw, rate, acc


def samples_of(traj, ts) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the feasibility check uses of ``traj`` at the times ``ts`` (K,): accelerations (K, 3)
    [m/s^2; world], yaw, yaw rate and yaw acceleration (K,) [rad, rad/s, rad/s^2]. Vectorised when
    the trajectory has ``samples(ts)`` (the polynomial paths), else one ``at(t)`` per time."""
    ts = np.asarray(ts, dtype=float)
    if hasattr(traj, 'samples'):
        return traj.samples(ts)
    refs = [traj.at(float(t)) for t in ts]
    return (np.array([r.a for r in refs]).reshape(len(ts), 3), np.array([r.yaw for r in refs]),
            np.array([r.yaw_rate for r in refs]), np.array([r.yaw_acc for r in refs]))


class TimeScaled:
    """Any trajectory flown ``factor`` times slower: ``x_s(t) = x(t / k)`` (k = ``factor`` >= 1
    slows it), so velocities scale by 1/k, accelerations by 1/k^2, jerk by 1/k^3, the yaw rate
    by 1/k and the yaw acceleration by 1/k^2. The geometric path is unchanged."""

    def __init__(self, base, factor: float):
        if not (factor > 0.0 and math.isfinite(factor)):
            raise ValueError(f'TimeScaled: factor must be a finite number > 0, got {factor}')
        self.base = base
        self.factor = float(factor)
        self.horizon = float(getattr(base, 'horizon', 0.0)) * self.factor

    def at(self, t: float) -> Reference:
        k = self.factor
        r = self.base.at(t / k)
        k2 = k * k
        return Reference(t, r.x, r.v / k, r.a / k2, r.j / (k2 * k), r.R, r.Omega / k,
                         r.Omega_dot / k2, r.yaw, r.yaw_rate / k, r.yaw_acc / k2)

    def samples(self, ts):
        """As :func:`samples_of`, on the slower clock."""
        k = self.factor
        a, yaw, rate, acc = samples_of(self.base, np.asarray(ts, dtype=float) / k)
        return a / (k * k), yaw, rate / k, acc / (k * k)
