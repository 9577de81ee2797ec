"""Physical parameters of the payload-and-cables system (section 5.1 of the paper by default).

Shared by the plant and the controllers: the controllers get their own copy through their
parameters, so a bridge to real vehicles needs nothing from the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .schema import Schema, spec
from .validation import Section


def _inertia(j: np.ndarray) -> np.ndarray:
    """The diagonal [Jxx, Jyy, Jzz] or the full 3 x 3 matrix, as the matrix."""
    if j.shape == (3,):
        return np.diag(j)
    if j.shape != (3, 3):
        raise ValueError(f'must be 3 numbers (the diagonal) or a 3 x 3 matrix, got shape {j.shape}')
    return j


@dataclass(frozen=True)
class SystemParams(Schema):
    """Payload, cables and UAVs.

    Attributes (SI units; world frame has e3 up):
        gravity: g [m/s^2].
        payload_mass: m_L [kg].
        payload_inertia: J_L, (3, 3) about the centre of mass [kg m^2; body] (in a file: the
            diagonal, or the full matrix).
        payload_size: box width x depth x height (3,) [m].
        uav_mass: m_i, (N,) [kg] (in a file: one number for every UAV, or a list).
        cable_length: l_i, (N,) [m] (likewise).
        attachment_points: rho_i, (N, 3) [m; body]; N >= 3, not collinear.
        uav_size: s, the UAV's diameter used by the separation D [m].
        uav_thickness: w, the UAV's height used by the separation D [m].
        cone_half_angle: theta_c, half angle of the cone around e3 that holds every cable [rad].
    """

    gravity: float = spec(9.81, lo=0.0, lo_open=True, what='gravitational acceleration in m/s^2')
    payload_mass: float = spec(1.8, lo=0.0, lo_open=True, what="the payload's mass in kg")
    payload_inertia: np.ndarray = spec([0.078, 0.12, 0.15], convert=_inertia, what=(
        'diagonal [Jxx, Jyy, Jzz] in kg m^2, or a full symmetric 3 x 3 matrix'))
    payload_size: np.ndarray = spec([0.8, 0.6, 0.4], shape=(3,), lo=0.0, lo_open=True,
                                    what='box width, depth, height in m')
    uav_mass: np.ndarray = spec(1.0, per='attachment_points', lo=0.0, lo_open=True,
                                what="each UAV's mass in kg", factory=lambda: np.ones(3))
    cable_length: np.ndarray = spec(1.0, per='attachment_points', lo=0.0, lo_open=True,
                                    what="each cable's length in m", factory=lambda: np.ones(3))
    attachment_points: np.ndarray = spec([[0.4, 0.0, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2]],
                                         shape=(None, 3),
                                         what='one [x, y, z] per UAV, in m, body frame')
    uav_size: float = spec(0.2, lo=0.0, lo_open=True, what='UAV diameter s in m')
    uav_thickness: float = spec(0.15, lo=0.0, lo_open=True, what='UAV thickness w in m')
    cone_half_angle: float = spec(math.pi / 16, lo=0.0, hi=math.pi / 2, lo_open=True, hi_open=True,
                                  what='theta_c in rad, e.g. 0.19635 for pi/16')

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

    def hover_tensions(self) -> np.ndarray:
        """Static tensions T (N,) [N] that hold the payload level at rest under vertical cables:
        ``sum T_i = m_L g`` and ``sum rho_i x (T_i e3) = 0`` (minimum-norm solution, R = I)."""
        rho = np.asarray(self.attachment_points, dtype=float)
        a = np.vstack([np.ones(len(rho)), rho[:, 1], -rho[:, 0]])
        rhs = np.array([self.payload_mass * self.gravity, 0.0, 0.0])
        return np.linalg.lstsq(a, rhs, rcond=None)[0]

    def check(self, sec: Section) -> None:
        """The rules across the keys of the ``system`` section."""
        j = np.asarray(self.payload_inertia, dtype=float)
        if not np.allclose(j, j.T) or np.min(np.linalg.eigvalsh(0.5 * (j + j.T))) <= 0.0:
            raise sec.error('payload_inertia', 'must be symmetric positive definite (every principal moment > 0)')
        rho = np.asarray(self.attachment_points, dtype=float)
        if len(rho) < 3:
            raise sec.error('attachment_points', f'needs at least 3 UAVs to control the payload '
                                                 f'attitude, got {len(rho)}')
        if np.linalg.matrix_rank(_wrench_matrix(rho)) < 6:
            raise sec.error('attachment_points', 'the points are collinear: the cables cannot produce '
                                                 'every force and moment on the payload')
        gap = _largest_angle_gap(rho[:, :2])
        if gap >= math.pi - 1e-9:
            raise sec.error('attachment_points', (
                "the payload's centre of mass (the body frame's origin) is not inside the polygon "
                f'of the points seen from above (they leave a gap of {math.degrees(gap):.0f} degrees '
                'around it): hanging level, some cable would have to push; place the points '
                'around the centre of mass'))


def _largest_angle_gap(xy: np.ndarray) -> float:
    """The largest angle [rad] between neighbouring directions from the origin to the points
    ``xy`` (M, 2): below pi exactly when the origin is strictly inside their convex hull (a
    point at the origin counts as all around it)."""
    r = np.linalg.norm(xy, axis=1)
    if np.any(r < 1e-12):
        return 0.0
    a = np.sort(np.arctan2(xy[:, 1], xy[:, 0]))
    gaps = np.diff(np.concatenate([a, [a[0] + 2.0 * math.pi]]))
    return float(np.max(gaps))


def _wrench_matrix(rho: np.ndarray) -> np.ndarray:
    from .geometry import hat
    return np.vstack([np.hstack([np.eye(3)] * len(rho)), np.hstack([hat(r) for r in rho])])
