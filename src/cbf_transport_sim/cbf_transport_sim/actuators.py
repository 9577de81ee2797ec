"""The vehicles' actuators: per-axis force limits and a first-order lag of the applied force.

Each UAV i applies ``f_i`` [N; world] instead of its command ``u_i``::

    u_sat = clip(u, force_min, force_max)   (per axis, world frame; no limits: u_sat = u)
    f' = (u_sat - f) / tau_lag              (tau_lag = 0: f = u_sat at once)

With ``u`` held over a control period from ``t0`` the lag is solved exactly,
``f(t) = u_sat + (f(t0) - u_sat) exp(-(t - t0) / tau_lag)``; the plants evaluate it where their
integrators need it (``plant.Plant``: at the RK4 stage times, so the integration keeps its
order; the MuJoCo plant: its exact mean over each MuJoCo step). The controllers do not know the
lag. ``lag: 0`` and no limits is exactly the plant without actuators (the plants then take their
original code path, bit for bit).

No rclpy here. The ``actuators`` section of a config file is :class:`ActuatorParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.schema import Schema, spec, validate
from cbf_transport_common.validation import Section

from .integrator import sample_flat

_LIMITED = {'limits': True}


@dataclass(frozen=True)
class ActuatorParams(Schema):
    """The ``actuators`` section, e.g. ``{lag: 0.03, limits: true, force_max: [20, 20, 45]}``.

    Attributes:
        lag: time constant ``tau_lag`` of the applied force [s] (>= 0; 0 = no lag).
        limits: apply the per-axis force limits below (false: unbounded).
        force_min: smallest applied force per world axis [N] (read with ``limits: true``).
        force_max: largest applied force per world axis [N] (read with ``limits: true``);
            every entry must exceed ``force_min``'s.
    """

    lag: float = spec(0.0, lo=0.0, what='time constant of the applied force in s; 0 = no lag')
    limits: bool = spec(False, what='clip the applied force per world axis to force_min..force_max')
    force_min: np.ndarray = spec([-20.0, -20.0, 0.0], shape=(3,), when=_LIMITED,
                                 what='smallest applied force per world axis [x, y, z] in N')
    force_max: np.ndarray = spec([20.0, 20.0, 45.0], shape=(3,), when=_LIMITED,
                                 what='largest applied force per world axis [x, y, z] in N')

    def __post_init__(self):
        validate(self)       # the checks of a config file, for parameters built in code

    def check(self, sec: Section) -> None:
        """``force_min < force_max`` on every axis (when limited)."""
        if self.limits:
            bad = [k for k in range(3) if not self.force_min[k] < self.force_max[k]]
            if bad:
                axes = ', '.join('xyz'[k] for k in bad)
                raise sec.error('force_max', f'must exceed force_min on every axis; axis {axes}: '
                                f'force_min {self.force_min.tolist()}, force_max {self.force_max.tolist()}; '
                                'raise force_max or lower force_min')

    @property
    def active(self) -> bool:
        """True when the actuators change anything (a lag or limits)."""
        return self.lag > 0.0 or self.limits


class Actuators:
    """The applied forces of ``n`` UAVs under :class:`ActuatorParams` (the lag's state).

    Args:
        params: the ``actuators`` section.
        n: number of UAVs.
        initial: the force applied at the start (N, 3) [N; world] (saturated); default zeros.

    Attributes:
        applied: the force each UAV applies now, (N, 3) [N; world] (a copy).
    """

    def __init__(self, params: ActuatorParams, n: int, initial: np.ndarray | None = None):
        self.params = params
        self.n = int(n)
        self.tau = float(params.lag)
        self._lo = np.asarray(params.force_min, dtype=float) if params.limits else None
        self._hi = np.asarray(params.force_max, dtype=float) if params.limits else None
        f0 = np.zeros((self.n, 3)) if initial is None else np.array(initial, dtype=float).reshape(self.n, 3)
        self._f = self.saturate(f0)

    @property
    def applied(self) -> np.ndarray:
        return self._f.copy()

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """``clip(u, force_min, force_max)`` per axis (a new (N, 3) array; ``u`` itself when
        there are no limits)."""
        if self._lo is None:
            return u
        return np.clip(u, self._lo, self._hi)

    def decay(self, dt: float) -> float:
        """``exp(-dt / tau_lag)`` (0 without a lag)."""
        return math.exp(-dt / self.tau) if self.tau > 0.0 else 0.0

    def force_at(self, u_sat: np.ndarray, dt: float) -> np.ndarray:
        """The applied force ``dt`` s after now with ``u_sat`` held (N, 3) [N]."""
        return u_sat + (self._f - u_sat) * self.decay(dt)

    def mean_force(self, u_sat: np.ndarray, t0: float, t1: float) -> np.ndarray:
        """The exact mean of the applied force over ``[now + t0, now + t1]`` with ``u_sat`` held
        (N, 3) [N] (the impulse over the interval divided by its length; ``t1 > t0 >= 0`` [s])."""
        if self.tau <= 0.0:
            return u_sat.copy()
        w = self.tau * (self.decay(t0) - self.decay(t1)) / (t1 - t0)
        return u_sat + (self._f - u_sat) * w

    def step_means(self, u: np.ndarray, steps: int, h: float) -> np.ndarray:
        """The applied force's exact mean over each of ``steps`` steps of ``h`` s from now with
        the command ``u`` (N, 3) held (saturated here): (steps, N, 3) [N] (for a plant that
        holds a force over each of its own steps, as MuJoCo does)."""
        u_sat = self.saturate(u)
        return np.array([self.mean_force(u_sat, j * h, (j + 1) * h) for j in range(steps)])

    def advance(self, u_sat: np.ndarray, dt: float) -> None:
        """Move the state ``dt`` s on with ``u_sat`` held."""
        self._f = self.force_at(u_sat, dt)


class LaggedDisturbances:
    """A disturbance model for ``RK4Integrator.steps_flat`` that adds the lag's deviation
    ``f(t) - u_sat = (f(t0) - u_sat) exp(-(t - t0) / tau)`` to every UAV's force disturbance at
    every sample time ``t`` (the integrator adds ``u`` and ``Delta_xi`` wherever the thrust
    enters eqs. 1-5, so integrating ``u_sat`` with these samples integrates the lagged force,
    evaluated at the RK4 stage times). ``base``: the plant's disturbances; ``t0`` [s] the period's
    start; ``deviation`` (N, 3) [N] = ``f(t0) - u_sat``; ``tau`` > 0 [s]."""

    def __init__(self, base, t0: float, deviation: np.ndarray, tau: float):
        self.base = base
        self.t0 = float(t0)
        self.deviation = np.asarray(deviation, dtype=float).reshape(-1)
        self.tau = float(tau)
        self.n = self.deviation.size // 3

    def __call__(self, t: float):
        d_xl, d_xi, d_rl = self.base(t)
        return d_xl, np.asarray(d_xi, dtype=float) + self.deviation.reshape(self.n, 3) * math.exp(-(t - self.t0) / self.tau), d_rl

    def flat_samples(self, times) -> np.ndarray:
        """The base model's samples (``integrator.sample_flat``' layout) plus the deviation, as one
        float64 array."""
        k, n = len(times), self.n
        s = np.array(sample_flat(self.base, times), dtype=float).reshape(k, 6 + 3 * n)
        decay = np.exp(-(np.asarray(times, dtype=float) - self.t0) / self.tau)
        s[:, 6:] += decay[:, None] * self.deviation[None, :]
        return s.reshape(-1)
