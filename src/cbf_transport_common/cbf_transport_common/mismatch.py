"""Model mismatch: the controllers' physical parameters off the plant's by given fractions.

The ``mismatch`` section of a scenario file (all fractions default 0: no mismatch)::

    mismatch:
      payload_mass: 0.1        # m_L off by 10 %
      payload_inertia: 0.2     # each principal moment of J_L off by 20 %
      cable_length: 0.05       # each l_i off by 5 %
      uav_mass: 0.1            # each m_i off by 10 %
      attachment_points: 0.1   # each rho_i moved by 10 % of |rho_i|
      mode: sign               # sign (every entry off by exactly +-fraction) | uniform
      scale: 1.0               # multiplies every fraction (one knob for a sweep)
      seed: 0

The plant keeps the true ``system``; the allocator and the UAV controllers get
:meth:`ModelMismatch.apply` of it. For a scalar entry ``p`` (``m_L``, each ``m_i``, each ``l_i``,
each principal moment of ``J_L``) the controllers use ``p (1 + f s)``, ``f`` = ``scale`` x the
entry's fraction (at most 0.9), with ``s`` drawn per entry:
``mode: sign`` takes ``s = +-1`` (so every entry is off by exactly the fraction, in a random
direction), ``mode: uniform`` takes ``s`` uniform in ``[-1, 1]``. The inertia becomes
``S J_L S`` with ``S = diag(sqrt(1 + f s_k))`` (symmetric positive definite; for a diagonal
``J_L`` each principal moment is scaled). Each attachment point moves by ``f |rho_i| |s_i| e_i``
along a random unit vector ``e_i`` (``|s_i| = 1`` in ``sign`` mode) [m; body].

Determinism: every draw comes from ``numpy.random.default_rng([seed, 3])`` in a fixed order
(payload mass, 3 inertia factors, N cable lengths, N UAV masses, N point directions, N point
magnitudes) whatever fractions are zero, and both modes use the same draws (``sign`` their
signs), so changing one fraction or the mode never changes the other entries' directions.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .schema import Schema, spec
from .system import SystemParams
from .validation import Section

FRACTIONS = ('payload_mass', 'payload_inertia', 'cable_length', 'uav_mass', 'attachment_points')
MODES = ('sign', 'uniform')
MAX_FRACTION = 0.9
_FRACTION = dict(lo=0.0, hi=MAX_FRACTION)


@dataclass(frozen=True)
class ModelMismatch(Schema):
    """Fractions by which the controllers' model is off the plant's (see the module docstring)."""

    payload_mass: float = spec(0.0, **_FRACTION, what="fraction by which the controllers' m_L is off"
                               ', e.g. 0.1 for 10 %')
    payload_inertia: float = spec(0.0, **_FRACTION, what="fraction by which each principal moment "
                                  "of the controllers' J_L is off, e.g. 0.1 for 10 %")
    cable_length: float = spec(0.0, **_FRACTION, what="fraction by which each of the controllers' "
                               "l_i is off, e.g. 0.1 for 10 %")
    uav_mass: float = spec(0.0, **_FRACTION, what="fraction by which each of the controllers' m_i "
                           "is off, e.g. 0.1 for 10 %")
    attachment_points: float = spec(0.0, **_FRACTION, what="each of the controllers' rho_i moved by "
                                    "this fraction of |rho_i|, e.g. 0.1 for 10 %")
    mode: str = spec('sign', choices=MODES, what='sign: every entry off by exactly the fraction; '
                     'uniform: up to it')
    seed: int = spec(0, lo=0, what='seed of the directions of the errors')
    scale: float = spec(1.0, lo=0.0, what='multiplies every fraction; 1 = as given')

    def check(self, sec: Section) -> None:
        """Every fraction times ``scale`` at most MAX_FRACTION."""
        for k in FRACTIONS:
            v = getattr(self, k)
            if v * self.scale > MAX_FRACTION:
                raise sec.error('scale', f'{k} x scale = {v:g} x {self.scale:g} = {v * self.scale:g} '
                                         f'exceeds {MAX_FRACTION}: lower the scale or the fraction')

    def fraction(self, name: str) -> float:
        """The fraction ``name`` (one of FRACTIONS) times ``scale``."""
        return float(getattr(self, name)) * self.scale

    @property
    def active(self) -> bool:
        """Some fraction times ``scale`` is non-zero."""
        return any(self.fraction(k) != 0.0 for k in FRACTIONS)

    def factors(self, n: int) -> dict:
        """The draws for ``n`` UAVs: ``s`` per scalar entry in [-1, 1] (signs in ``sign`` mode)
        and unit vectors ``e`` (n, 3) of the attachment points."""
        rng = np.random.default_rng([int(self.seed), 3])
        u_m = rng.uniform(-1.0, 1.0)
        u_j = rng.uniform(-1.0, 1.0, size=3)
        u_l = rng.uniform(-1.0, 1.0, size=n)
        u_u = rng.uniform(-1.0, 1.0, size=n)
        e = rng.normal(size=(n, 3))
        e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
        u_r = rng.uniform(0.0, 1.0, size=n)
        if self.mode == 'sign':
            u_m, u_j, u_l, u_u, u_r = (np.sign(u_m), np.sign(u_j), np.sign(u_l), np.sign(u_u),
                                       np.ones(n))
        return {'payload_mass': float(u_m), 'payload_inertia': u_j, 'cable_length': u_l,
                'uav_mass': u_u, 'attachment_points': (e, u_r)}

    def apply(self, system: SystemParams) -> SystemParams:
        """The controllers' copy of ``system`` (``system`` itself when nothing is off)."""
        if not self.active:
            return system
        n = system.n
        s = self.factors(n)
        f = {k: self.fraction(k) for k in FRACTIONS}
        S = np.diag(np.sqrt(1.0 + f['payload_inertia'] * s['payload_inertia']))
        J = S @ np.asarray(system.payload_inertia, dtype=float) @ S
        e, mag = s['attachment_points']
        rho = np.asarray(system.attachment_points, dtype=float)
        rho = rho + (f['attachment_points'] * np.linalg.norm(rho, axis=1) * mag)[:, None] * e
        return dataclasses.replace(
            system,
            payload_mass=float(system.payload_mass) * (1.0 + f['payload_mass'] * s['payload_mass']),
            payload_inertia=0.5 * (J + J.T),
            uav_mass=np.asarray(system.uav_mass, dtype=float) * (1.0 + f['uav_mass'] * s['uav_mass']),
            cable_length=np.asarray(system.cable_length, dtype=float) * (1.0 + f['cable_length'] * s['cable_length']),
            attachment_points=rho)


def system_section(system: SystemParams) -> dict:
    """``system`` as a ``system`` config section (what ``SystemParams.from_section`` reads back:
    the inertia as its diagonal when it is diagonal, else the full matrix)."""
    J = np.asarray(system.payload_inertia, dtype=float)
    return {
        'gravity': float(system.gravity), 'payload_mass': float(system.payload_mass),
        'payload_inertia': (np.diag(J).tolist() if np.count_nonzero(J - np.diag(np.diag(J))) == 0
                            else J.tolist()),
        'payload_size': np.asarray(system.payload_size, dtype=float).tolist(),
        'uav_mass': np.asarray(system.uav_mass, dtype=float).tolist(),
        'cable_length': np.asarray(system.cable_length, dtype=float).tolist(),
        'attachment_points': np.asarray(system.attachment_points, dtype=float).tolist(),
        'uav_size': float(system.uav_size), 'uav_thickness': float(system.uav_thickness),
        'cone_half_angle': float(system.cone_half_angle),
    }
