"""How large a step the plant and the controllers can take: the fastest motion of the system,
the accuracy of one RK4 step on it, and the stability of a feedback loop sampled with a
zero-order hold. Pure functions of numbers (no rclpy, no numba); the scenario checks
(``cbf_transport_scenario.rules``) refuse a rate beyond them.

Fastest motions [rad/s]:

* a UAV swinging on its taut cable about the payload (the plant's fastest mode near hover):
  ``w_i^2 = (T_i / l_i) (1/m_i + 1/m_L + |rho_i|^2 / J_min)``, with ``T_i`` the hover tension
  (``SystemParams.hover_tensions``) and ``J_min`` the smallest principal moment of J_L: the
  stiffness ``T_i / l_i`` of the cable's sideways restoring force on the reduced mass of UAV and
  attachment point (the payload's translation and its rotation about the axis that moves the
  point most). It bounds the largest frequency of the linearised plant from above, within
  about 10 % (``tests/sim/test_step_limits.py``);
* the pendulum ``sqrt(g / l_min)``;
* a closed loop ``e'' + k_d e' + k_p e = 0``: the largest root magnitude of
  ``s^2 + k_d s + k_p`` (``sqrt(k_p)`` when under-damped).

RK4 on an oscillation ``y' = i w y`` multiplies ``y`` per step by ``R(i w h)``, ``R(z) = 1 + z +
z^2/2 + z^3/6 + z^4/24``; :func:`rk4_error_per_period` is ``|R^(2 pi / (w h)) - 1|``, the error
after one period relative to the amplitude (``~ 2 pi (w h)^4 / 120``; RK4 is unstable beyond
``w h = 2.83``). :data:`RK4_TOLERANCE` of it is allowed.

A loop sampled every ``T`` with the input held (the controllers run once per control period):
the error obeys ``x_{k+1} = (A - B K) x_k`` with ``A = [[1, T], [0, 1]]``, ``B = [T^2/2, T]``,
``K = [k_p, k_d]``; it is stable while the spectral radius :func:`sampled_radius` is below 1
(for ``k_d^2 >= 2 k_p`` up to ``T = 2 / k_d``).
"""

from __future__ import annotations

import math

import numpy as np

#: Largest RK4 error per period of the fastest motion, relative to its amplitude.
RK4_TOLERANCE = 1e-3


def cable_frequencies(system) -> np.ndarray:
    """Estimate (from above) of each UAV's swing frequency on its taut cable (N,) [rad/s]."""
    t = np.maximum(np.asarray(system.hover_tensions(), dtype=float), 0.0)
    length = np.asarray(system.cable_length, dtype=float)
    m = np.asarray(system.uav_mass, dtype=float)
    rho = np.asarray(system.attachment_points, dtype=float)
    j_min = float(np.min(np.linalg.eigvalsh(np.asarray(system.payload_inertia, dtype=float))))
    inv_mass = 1.0 / m + 1.0 / float(system.payload_mass) + np.sum(rho * rho, axis=1) / j_min
    return np.sqrt(t / length * inv_mass)


def pendulum_frequency(system) -> float:
    """``sqrt(g / l_min)`` [rad/s]."""
    return math.sqrt(float(system.gravity) / float(np.min(system.cable_length)))


def loop_frequency(k_p: float, k_d: float) -> float:
    """Largest root magnitude of ``s^2 + k_d s + k_p`` [rad/s]."""
    return float(np.max(np.abs(np.roots([1.0, k_d, k_p]))))


def rk4_error_per_period(wh: float) -> float:
    """Error of RK4 after one period of ``y' = i w y`` with steps ``h`` (``wh = w h``),
    relative to the amplitude."""
    if wh <= 0.0:
        return 0.0
    z = 1j * wh
    r = 1.0 + z + z * z / 2.0 + z ** 3 / 6.0 + z ** 4 / 24.0
    return float(abs(r ** (2.0 * math.pi / wh) - 1.0))


def max_rk4_step(w: float, tolerance: float = RK4_TOLERANCE) -> float:
    """The largest step ``h`` [s] whose :func:`rk4_error_per_period` at ``w`` [rad/s] is within
    ``tolerance`` (bisection on ``w h`` in (0, 2.8))."""
    lo, hi = 0.0, 2.8
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rk4_error_per_period(mid) <= tolerance else (lo, mid)
    return lo / w


def sampled_radius(k_p: float, k_d: float, period: float) -> float:
    """Spectral radius of the loop ``e'' = -k_p e - k_d e'`` sampled every ``period`` [s] with
    the input held."""
    a = np.array([[1.0, period], [0.0, 1.0]])
    b = np.array([[0.5 * period * period], [period]])
    return float(np.max(np.abs(np.linalg.eigvals(a - b @ np.array([[k_p, k_d]])))))


def max_sampling_period(k_p: float, k_d: float) -> float:
    """The longest sampling period [s] that keeps :func:`sampled_radius` below 1."""
    lo, hi = 0.0, 10.0
    if sampled_radius(k_p, k_d, hi) < 1.0:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sampled_radius(k_p, k_d, mid) < 1.0 else (lo, mid)
    return lo
