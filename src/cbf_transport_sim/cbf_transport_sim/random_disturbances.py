"""Seeded random disturbances (``disturbances.profile: random``): biases, sums of sines, gusts.

Same interface as ``disturbances.py``: ``d(t) -> (d_xL (3,), d_xi (N, 3), d_RL (3,))`` (payload
force [N; world], force on each UAV [N; world], payload moment [N m; body]) and
``flat_samples(times)`` in the integrator's layout ``[d_xL, d_RL, d_x1, ..., d_xN]`` per time.

Every component ``c`` of every channel (payload force, payload moment, each UAV's force: each UAV
gets its own profile) is, before ``scale``::

    d_c(t) = b_c + sum_k a_ck sin(w_ck t + phi_ck)                       k = 1 .. sines

with ``|b_c| + sum_k |a_ck| = B / sqrt(3)`` exactly (random split of that budget between the bias
and the sines, random sign of the bias), ``w_ck`` uniform in ``[frequency_min, frequency_max]``
[rad/s] and ``phi_ck`` uniform in ``[0, 2 pi)``; so ``|d(t)| <= B`` at every time, ``B`` being
``payload_force``, ``payload_moment`` or ``uav_force`` for the channel.

Gusts (forces only, on the payload and on every UAV, one direction each): arrivals form a Poisson
process of ``gust_rate`` per second; gust j lasts ``T_j`` uniform in ``[gust_duration_min,
gust_duration_max]`` [s], blows along a random unit vector ``e_j`` and peaks at ``g_j = m_j
gust_force`` on the payload and ``m_j gust_uav_force`` on each UAV, ``m_j`` uniform in
``[0.5, 1]``; its shape is the smooth pulse ``sin^2(pi (t - t_j) / T_j)`` on ``[t_j, t_j + T_j]``
(zero outside, C^1). Overlapping gusts add.

Everything is multiplied by ``scale``. A UAV's force stays within ``scale (uav_force +
gust_uav_force)`` while gusts do not overlap (:meth:`RandomDisturbances.uav_bound`).

Determinism: the sines come from ``numpy.random.default_rng([seed, 1])``, the gusts from
``default_rng([seed, 2])`` drawn gust after gust, extended on demand as later times are asked for;
so the profile is a pure function of ``seed`` and the keys, whatever the order of the calls.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.schema import Schema, spec
from cbf_transport_common.validation import Section

_SQRT3 = math.sqrt(3.0)


class RandomDisturbances:
    """A seeded random profile (see the module docstring); ``n`` UAVs."""

    def __init__(self, n: int = 3, seed: int = 0, scale: float = 1.0, payload_force: float = 0.8,
                 payload_moment: float = 0.6, uav_force: float = 0.35, sines: int = 3,
                 frequency_min: float = 0.5, frequency_max: float = 3.0, gust_rate: float = 0.1,
                 gust_force: float = 1.0, gust_uav_force: float = 0.15, gust_duration_min: float = 0.5,
                 gust_duration_max: float = 2.0):
        if n < 1:
            raise ValueError(f'RandomDisturbances: need n >= 1 UAVs, got {n}')
        if not (0.0 <= frequency_min <= frequency_max and math.isfinite(frequency_max)):
            raise ValueError(f'RandomDisturbances: need 0 <= frequency_min <= frequency_max, got '
                             f'{frequency_min}, {frequency_max}')
        if not (0.0 < gust_duration_min <= gust_duration_max):
            raise ValueError(f'RandomDisturbances: need 0 < gust_duration_min <= gust_duration_max, got '
                             f'{gust_duration_min}, {gust_duration_max}')
        self.n = int(n)
        self.seed = int(seed)
        self.scale = float(scale)
        self.gust_rate = float(gust_rate)
        self.gust_force = float(gust_force)
        self.gust_uav_force = float(gust_uav_force)
        self.uav_force = float(uav_force)
        self._dur = (float(gust_duration_min), float(gust_duration_max))
        # channels in the integrator's layout: d_xL (3), d_RL (3), d_x1 .. d_xN (3 each)
        bounds = np.array([payload_force] * 3 + [payload_moment] * 3 + [uav_force] * (3 * self.n)) / _SQRT3
        c, k = len(bounds), int(sines)
        rng = np.random.default_rng([self.seed, 1])
        w = rng.uniform(0.0, 1.0, size=(c, k + 1))
        w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
        sign = np.where(rng.uniform(size=c) < 0.5, -1.0, 1.0)
        self._bias = sign * w[:, 0] * bounds
        self._amp = w[:, 1:] * bounds[:, None]
        self._w = rng.uniform(frequency_min, frequency_max, size=(c, k))
        self._phi = rng.uniform(0.0, 2.0 * math.pi, size=(c, k))
        # gusts: start, duration, payload peak vector (3), UAV peak vector (3)
        self._gust_rng = np.random.default_rng([self.seed, 2])
        self._gusts = np.zeros((0, 8))
        self._gust_horizon = 0.0          # every gust starting before this is in _gusts

    def _extend_gusts(self, t_max: float) -> None:
        if self.gust_rate <= 0.0:
            return
        rows = []
        t = self._gusts[-1, 0] if len(self._gusts) else 0.0
        while t <= t_max:
            r = self._gust_rng
            t += r.exponential(1.0 / self.gust_rate)
            dur = r.uniform(*self._dur)
            e = r.normal(size=3)
            e /= max(float(np.linalg.norm(e)), 1e-12)
            m = r.uniform(0.5, 1.0)
            rows.append([t, dur, *(m * self.gust_force * e), *(m * self.gust_uav_force * e)])
        if rows:
            self._gusts = np.vstack([self._gusts, np.array(rows)])
        self._gust_horizon = max(self._gust_horizon, t_max)

    def gusts(self, t_end: float) -> np.ndarray:
        """The gusts starting before ``t_end``: rows ``[t_j, T_j, payload peak (3), UAV peak (3)]``
        (before ``scale``)."""
        self._extend_gusts(t_end)
        return self._gusts[self._gusts[:, 0] < t_end].copy()

    def _samples(self, times) -> np.ndarray:
        """(len(times), 6 + 3N) samples, scaled."""
        t = np.asarray(times, dtype=float).reshape(-1)
        out = self._bias + np.sum(self._amp * np.sin(t[:, None, None] * self._w + self._phi), axis=2)
        if self.gust_rate > 0.0 and t.size:
            t_max = float(np.max(t))
            if t_max >= self._gust_horizon:
                self._extend_gusts(t_max + 10.0)
            g = self._gusts
            if len(g):
                u = (t[:, None] - g[:, 0]) / g[:, 1]
                pulse = np.where((u > 0.0) & (u < 1.0), np.sin(math.pi * np.clip(u, 0.0, 1.0)) ** 2, 0.0)
                out[:, 0:3] += pulse @ g[:, 2:5]
                out[:, 6:] += np.tile(pulse @ g[:, 5:8], self.n)
        return out * self.scale

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = self._samples((t,))[0]
        return s[0:3].copy(), s[6:].reshape(self.n, 3).copy(), s[3:6].copy()

    def flat_samples(self, times) -> list[float]:
        """The samples at ``times`` one after the other, each flat as ``[Delta_xL, Delta_RL,
        Delta_x1, ..., Delta_xN]`` (6 + 3N Python floats), the same numbers as :meth:`__call__`."""
        return self._samples(times).ravel().tolist()

    def uav_bound(self) -> float:
        """``scale (uav_force + gust_uav_force)``: no UAV's force exceeds it while gusts do not
        overlap (compare ``controller.cbf.delta``)."""
        return abs(self.scale) * (self.uav_force + self.gust_uav_force)

    def __repr__(self) -> str:
        return f'RandomDisturbances(n={self.n}, seed={self.seed}, scale={self.scale})'


_D = {k: p.default for k, p in inspect.signature(RandomDisturbances).parameters.items()}


@dataclass(frozen=True)
class RandomSettings(Schema):
    """The keys of ``profile: random`` in the ``disturbances`` section (see the module docstring
    for their meaning); the defaults give about the paper's magnitudes."""

    seed: int = spec(0, lo=0, what='seed of the random profile; each seed gives its own profile')
    payload_force: float = spec(_D['payload_force'], lo=0.0, what=(
        'bound of the payload force from biases and sines, in N'))
    payload_moment: float = spec(_D['payload_moment'], lo=0.0, what=(
        'bound of the payload moment from biases and sines, in N m'))
    uav_force: float = spec(_D['uav_force'], lo=0.0, what="bound of each UAV's force from biases and sines, in N")
    sines: int = spec(_D['sines'], lo=0, hi=32, what='sines per component')
    frequency_min: float = spec(_D['frequency_min'], lo=0.0, what='lowest sine frequency in rad/s')
    frequency_max: float = spec(_D['frequency_max'], lo=0.0, what='highest sine frequency in rad/s')
    gust_rate: float = spec(_D['gust_rate'], lo=0.0, what='gusts per second (0: none)')
    gust_force: float = spec(_D['gust_force'], lo=0.0, what='largest peak force of a gust on the payload, in N')
    gust_uav_force: float = spec(_D['gust_uav_force'], lo=0.0, what='largest peak force of a gust on each UAV, in N')
    gust_duration_min: float = spec(_D['gust_duration_min'], lo=0.0, lo_open=True, what='shortest gust in s')
    gust_duration_max: float = spec(_D['gust_duration_max'], lo=0.0, lo_open=True, what='longest gust in s')

    def check(self, sec: Section) -> None:
        if self.frequency_max < self.frequency_min:
            raise sec.error('frequency_max', f'must be >= frequency_min ({self.frequency_min}), got '
                                             f'{self.frequency_max}')
        if self.gust_duration_max < self.gust_duration_min:
            raise sec.error('gust_duration_max', f'must be >= gust_duration_min ({self.gust_duration_min}), '
                                                 f'got {self.gust_duration_max}')

    def build(self, n: int, scale: float) -> RandomDisturbances:
        """The profile for ``n`` UAVs, times ``scale``."""
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return RandomDisturbances(n, scale=scale, **kw)
