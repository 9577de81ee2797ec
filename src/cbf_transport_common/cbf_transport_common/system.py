"""Physical parameters of the payload-and-cables system (section 5.1 of the paper by default).

Shared by the plant and the controllers: the controllers get their own copy through their
parameters, so a bridge to real vehicles needs nothing from the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .validation import Section


@dataclass(frozen=True)
class SystemParams:
    """Payload, cables and UAVs.

    Attributes (SI units; world frame has e3 up):
        gravity: g [m/s^2].
        payload_mass: m_L [kg].
        payload_inertia: J_L, (3, 3) about the centre of mass [kg m^2; body].
        payload_size: box width x depth x height (3,) [m].
        uav_mass: m_i, (N,) [kg].
        cable_length: l_i, (N,) [m].
        attachment_points: rho_i, (N, 3) [m; body].
        uav_size: s, the UAV's diameter used by the separation D [m].
        uav_thickness: w, the UAV's height used by the separation D [m].
        cone_half_angle: theta_c, half angle of the cone around e3 that holds every cable [rad].
    """

    gravity: float = 9.81
    payload_mass: float = 1.8
    payload_inertia: np.ndarray = field(default_factory=lambda: np.diag([0.078, 0.12, 0.15]))
    payload_size: np.ndarray = field(default_factory=lambda: np.array([0.8, 0.6, 0.4]))
    uav_mass: np.ndarray = field(default_factory=lambda: np.ones(3))
    cable_length: np.ndarray = field(default_factory=lambda: np.ones(3))
    attachment_points: np.ndarray = field(default_factory=lambda: np.array(
        [[0.4, 0.0, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2]]))
    uav_size: float = 0.2
    uav_thickness: float = 0.15
    cone_half_angle: float = math.pi / 16

    @property
    def n(self) -> int:
        """Number of UAVs (and cables)."""
        return len(self.uav_mass)

    def cone_condition(self) -> tuple[bool, float, float]:
        """Eq. (28): ``l tan(theta_c) < (B - s) / 2`` with B the smaller of width and depth.

        Returns ``(holds, max_i l_i tan(theta_c), (B - s) / 2)``.
        """
        lhs = float(np.max(self.cable_length)) * math.tan(self.cone_half_angle)
        rhs = 0.5 * (float(min(self.payload_size[0], self.payload_size[1])) - self.uav_size)
        return lhs < rhs, lhs, rhs

    @classmethod
    def from_section(cls, sec: Section) -> 'SystemParams':
        """Read and check the ``system`` section of a config file."""
        d = cls()
        g = sec.float('gravity', d.gravity, lo=0.0, lo_open=True, what='gravitational acceleration in m/s^2')
        m_l = sec.float('payload_mass', d.payload_mass, lo=0.0, lo_open=True, what="the payload's mass in kg")
        j = sec.array('payload_inertia', np.diag(d.payload_inertia).tolist(),
                      what='diagonal [Jxx, Jyy, Jzz] in kg m^2, or a full symmetric 3 x 3 matrix')
        if j.shape == (3,):
            j = np.diag(j)
        if j.shape != (3, 3):
            raise sec.error('payload_inertia', f'must be 3 numbers (the diagonal) or a 3 x 3 matrix, got shape {j.shape}')
        if not np.allclose(j, j.T) or np.min(np.linalg.eigvalsh(0.5 * (j + j.T))) <= 0.0:
            raise sec.error('payload_inertia', 'must be symmetric positive definite (every principal moment > 0)')
        size = sec.array('payload_size', d.payload_size.tolist(), shape=(3,), lo=0.0, lo_open=True,
                         what='box width, depth, height in m')
        rho = sec.array('attachment_points', d.attachment_points.tolist(), shape=(None, 3),
                        what='one [x, y, z] per UAV, in m, body frame')
        n = rho.shape[0]
        if n < 3:
            raise sec.error('attachment_points', f'needs at least 3 UAVs to control the payload attitude, got {n}')
        m = _per_uav(sec, 'uav_mass', n, d.uav_mass[0], "each UAV's mass in kg")
        l_c = _per_uav(sec, 'cable_length', n, d.cable_length[0], "each cable's length in m")
        s = sec.float('uav_size', d.uav_size, lo=0.0, lo_open=True, what='UAV diameter s in m')
        w = sec.float('uav_thickness', d.uav_thickness, lo=0.0, lo_open=True, what='UAV thickness w in m')
        th = sec.float('cone_half_angle', d.cone_half_angle, lo=0.0, hi=math.pi / 2, lo_open=True,
                       hi_open=True, what='theta_c in rad, e.g. 0.19635 for pi/16')
        if np.linalg.matrix_rank(_wrench_matrix(rho)) < 6:
            raise sec.error('attachment_points', 'the points are collinear: the cables cannot produce '
                                                 'every force and moment on the payload')
        sec.finish()
        return cls(g, m_l, j, size, m, l_c, rho, s, w, th)


def _per_uav(sec: Section, name: str, n: int, default: float, what: str) -> np.ndarray:
    return sec.array(name, [float(default)] * n, shape=(n,), lo=0.0, lo_open=True, what=what,
                     broadcast=n)


def _wrench_matrix(rho: np.ndarray) -> np.ndarray:
    from .geometry import hat
    return np.vstack([np.hstack([np.eye(3)] * len(rho)), np.hstack([hat(r) for r in rho])])
