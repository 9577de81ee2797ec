"""The team observation of one step as one flat float64 row: what the plant's messages of t_k
carry (the payload state and every cable state) plus the attachment points, in one buffer that
the compiled controller kernels read and the in-process run records row by row.

Layout for N UAVs (offsets in :class:`Layout`; units and frames as in ``states.py``)::

    x_L 0:3, v_L 3:6, R_L 6:15 (row-major, decoded from the quaternion as a receiver of the
    message decodes it), Omega_L 15:18 [body], q_i 18 + 3i, omega_i 18 + 3N + 3i
    (up to here the plant's flat state, ``integrator.py``), then (3N each) the attachment points
    x_L + R_L rho_i, the UAV positions x_i and the UAV velocities v_i [world], then (N each) the
    tensions [N], slack (0/1), status (``states.ACTIVE``, ``STOPPED``, ``RELEASED``), and the
    orientation quaternion [x, y, z, w] (4).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .states import CableState, PayloadState


class Layout:
    """Offsets of the observation of ``n`` UAVs (see the module docstring); ``STATE`` is the size of
    the state part (the plant's flat state layout), ``size`` of the whole row."""

    __slots__ = ('n', 'X', 'V', 'R', 'OMEGA', 'Q', 'W', 'STATE', 'ATT', 'XI', 'VI', 'TENSION', 'SLACK',
                 'STATUS', 'QUAT', 'size')

    def __init__(self, n: int):
        self.n = n
        self.X, self.V, self.R, self.OMEGA, self.Q = 0, 3, 6, 15, 18
        self.W = 18 + 3 * n
        self.STATE = self.ATT = 18 + 6 * n
        self.XI = 18 + 9 * n
        self.VI = 18 + 12 * n
        self.TENSION = 18 + 15 * n
        self.SLACK = 18 + 16 * n
        self.STATUS = 18 + 17 * n
        self.QUAT = 18 + 18 * n
        self.size = 22 + 18 * n


@lru_cache(maxsize=None)
def layout(n: int) -> Layout:
    """The :class:`Layout` of ``n`` UAVs."""
    if n < 1:
        raise ValueError(f'observation.layout: need n >= 1 UAVs, got {n}')
    return Layout(int(n))


def pack(payload: PayloadState, cables: list[CableState], out: np.ndarray,
         attachment_points: np.ndarray | None = None) -> np.ndarray:
    """Write the states of one step into ``out`` (a row of ``layout(len(cables)).size``); the
    attachment points are taken from ``attachment_points`` (N, 3) if given, else left as they
    are (the cable states do not carry them). Returns ``out``."""
    n = len(cables)
    L = layout(n)
    if out.shape != (L.size,):
        raise ValueError(f'observation.pack: need a row of {L.size} entries for {n} UAVs, got {out.shape}')
    np.concatenate([payload.position, payload.velocity, np.ravel(payload.rotation), payload.angular_velocity]
                   + [c.direction for c in cables] + [c.angular_velocity for c in cables], out=out[:L.STATE])
    if attachment_points is not None:
        out[L.ATT:L.XI] = np.ravel(attachment_points)
    np.concatenate([c.uav_position for c in cables] + [c.uav_velocity for c in cables], out=out[L.XI:L.TENSION])
    out[L.TENSION:L.SLACK] = [c.tension for c in cables]
    out[L.SLACK:L.STATUS] = [bool(c.slack) for c in cables]
    out[L.STATUS:L.QUAT] = [c.status for c in cables]
    out[L.QUAT:L.size] = payload.orientation
    return out


def fields(rows: np.ndarray, n: int) -> dict[str, np.ndarray]:
    """Views of recorded rows (K, size) by field: ``x``, ``v`` (K, 3), ``R`` (K, 3, 3), ``Omega``
    (K, 3), ``q``, ``omega``, ``attachment_points``, ``uav_position``, ``uav_velocity`` (K, N, 3),
    ``tension``, ``slack``, ``status`` (K, N), ``orientation`` (K, 4)."""
    L = layout(n)
    K = rows.shape[0]

    def vec(a, b):
        return rows[:, a:b].reshape(K, n, 3)
    return {'x': rows[:, 0:3], 'v': rows[:, 3:6], 'R': rows[:, 6:15].reshape(K, 3, 3), 'Omega': rows[:, 15:18],
            'q': vec(L.Q, L.W), 'omega': vec(L.W, L.STATE), 'attachment_points': vec(L.ATT, L.XI),
            'uav_position': vec(L.XI, L.VI), 'uav_velocity': vec(L.VI, L.TENSION),
            'tension': rows[:, L.TENSION:L.SLACK], 'slack': rows[:, L.SLACK:L.STATUS] != 0.0,
            'status': rows[:, L.STATUS:L.QUAT].astype(int), 'orientation': rows[:, L.QUAT:L.size]}
