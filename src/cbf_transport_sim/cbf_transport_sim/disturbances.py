"""Disturbances acting on the plant: the profile of section 5.1, a seeded random one
(``random_disturbances.py``), or none.

A disturbance model is a callable ``d(t) -> (d_xL (3,), d_xi (N, 3), d_RL (3,))``:

- ``d_xL``: force on the payload [N; world],
- ``d_xi``: force on UAV i, one row per UAV [N; world],
- ``d_RL``: moment on the payload [N m; **body** frame]. Table 1 of the paper says "in Sigma_w",
  but eq. (2) adds it to the body-frame moment balance; the paper notes settle on the body frame.

Section 5.1 (t in s)::

    Delta_xL = [0.3 + 0.25 sin(1.8 t), 0.2 + 0.2 cos(2.2 t), 0.2 - 0.2 sin(1.9 t)]
    Delta_xi = [0.25 + 0.15 sin(2.1 t), 0.2 - 0.1 cos(1.8 t), 0.1 + 0.1 sin(2.3 t)]   (every UAV)
    Delta_RL = [0.3 + 0.2 cos(1.9 t), 0.15 + 0.15 sin(1.2 t), -0.1 - 0.05 sin(1.6 t)]

each multiplied by ``scale`` (1 = the paper's). The returned arrays are fresh on every call.

Both models also offer ``flat_samples(times)``: the same values for several times at once, flat,
in the layout the integrator uses (``RK4Integrator.step_flat`` asks for the three stage times of
a step in one call when a model has it, and calls ``d(t)`` three times otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.schema import Schema, section, spec
from cbf_transport_common.validation import Section

from .random_disturbances import RandomSettings


class ZeroDisturbances:
    """No disturbance at all (``d(t)`` returns zeros)."""

    def __init__(self, n: int = 3):
        if n < 1:
            raise ValueError(f'ZeroDisturbances: need n >= 1 UAVs, got {n}')
        self.n = int(n)
        self.scale = 0.0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.zeros(3), np.zeros((self.n, 3)), np.zeros(3)

    def flat_samples(self, times) -> list[float]:
        """Zeros in the layout of :meth:`PaperDisturbances.flat_samples`."""
        return [0.0] * (len(times) * (6 + 3 * self.n))

    def __repr__(self) -> str:
        return f'ZeroDisturbances(n={self.n})'


class PaperDisturbances:
    """The disturbances of section 5.1, times ``scale`` (the same ``Delta_xi`` on every UAV)."""

    def __init__(self, n: int = 3, scale: float = 1.0):
        if n < 1:
            raise ValueError(f'PaperDisturbances: need n >= 1 UAVs, got {n}')
        if not math.isfinite(scale):
            raise ValueError(f'PaperDisturbances: scale must be finite, got {scale}')
        self.n = int(n)
        self.scale = float(scale)

    def values(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """``(Delta_xL, Delta_xi (one UAV's), Delta_RL)`` at ``t`` as lists of 3 Python floats."""
        sin, cos = math.sin, math.cos
        d_xl = [0.3 + 0.25 * sin(1.8 * t), 0.2 + 0.2 * cos(2.2 * t), 0.2 - 0.2 * sin(1.9 * t)]
        d_i = [0.25 + 0.15 * sin(2.1 * t), 0.2 - 0.1 * cos(1.8 * t), 0.1 + 0.1 * sin(2.3 * t)]
        d_rl = [0.3 + 0.2 * cos(1.9 * t), 0.15 + 0.15 * sin(1.2 * t), -0.1 - 0.05 * sin(1.6 * t)]
        c = self.scale
        if c != 1.0:
            return [c * v for v in d_xl], [c * v for v in d_i], [c * v for v in d_rl]
        return d_xl, d_i, d_rl

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d_xl, d_i, d_rl = self.values(t)
        return np.array(d_xl), np.array([d_i] * self.n), np.array(d_rl)

    def flat_samples(self, times) -> list[float]:
        """The samples at ``times`` one after the other, each flat as ``[Delta_xL, Delta_RL,
        Delta_x1, ..., Delta_xN]`` (6 + 3N Python floats): the integrator's layout, the same
        numbers as :meth:`__call__` (the RK4 step asks for its three stage times at once)."""
        out = []
        for t in times:
            d_xl, d_i, d_rl = self.values(t)
            out += d_xl
            out += d_rl
            out += d_i * self.n
        return out

    def uav_bound(self, t_end: float | None = None) -> float:
        """``max |Delta_xi(t)|`` over ``0 <= t <= t_end`` on a 0.5 ms grid.

        The three frequencies 2.1, 1.8, 2.3 rad/s are multiples of 0.1 rad/s, so the profile
        repeats every 2 pi / 0.1 = 62.8 s; ``t_end=None`` takes that whole period, i.e. the bound
        for all time: 0.5243 (times ``scale``). The paper's "max |Delta_xi| ~ 0.48" is the maximum
        over its first 10 s (0.4827); over 20 s it is 0.49999999 (at t = 5 pi), and from
        t ~ 36 s on it exceeds the paper's delta = 0.5.
        """
        t_end = 2.0 * math.pi / 0.1 if t_end is None else float(t_end)
        t = np.linspace(0.0, t_end, int(t_end * 2000) + 1)
        d = np.stack([0.25 + 0.15 * np.sin(2.1 * t), 0.2 - 0.1 * np.cos(1.8 * t), 0.1 + 0.1 * np.sin(2.3 * t)])
        return abs(self.scale) * float(np.max(np.linalg.norm(d, axis=0)))

    def __repr__(self) -> str:
        return f'PaperDisturbances(n={self.n}, scale={self.scale})'


PROFILES = ('paper', 'random', 'zero')


@dataclass(frozen=True)
class DisturbanceSettings(Schema):
    """The ``disturbances`` section, e.g. ``{enabled: true, profile: paper, scale: 1.0}``.

    ``enabled`` false gives :class:`ZeroDisturbances` whatever the rest says; ``profile``:
    ``paper`` (section 5.1), ``random`` (also reads the keys of
    ``random_disturbances.RandomSettings``, in this section) or ``zero``; ``scale`` >= 0
    multiplies every disturbance.
    """

    enabled: bool = spec(True, what='false switches every disturbance off')
    profile: str = spec('paper', choices=PROFILES, what=(
        'paper = section 5.1 of the paper, random = seeded sines and gusts, zero = none'))
    scale: float = spec(1.0, lo=0.0, what='multiplies every disturbance; 1.0 = the paper')
    random: RandomSettings = section(RandomSettings, inline=True, when={'profile': 'random'})

    def build(self, n: int = 3):
        """The disturbance model for ``n`` UAVs."""
        if not self.enabled or self.profile == 'zero' or self.scale == 0.0:
            return ZeroDisturbances(n)
        if self.profile == 'random':
            return self.random.build(n, self.scale)
        return PaperDisturbances(n, self.scale)


def disturbances_from_section(sec: Section, n: int = 3):
    """The disturbance model of a ``disturbances`` config section (:class:`DisturbanceSettings`)
    for ``n`` UAVs. Unknown keys are rejected."""
    return DisturbanceSettings.from_section(sec).build(n)
