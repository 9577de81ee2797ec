"""How close each cable comes to every other UAV: the cable-UAV check that MuJoCo cannot make.

A MuJoCo tendon has no collision geometry, so in the model a cable passes through a UAV. This
module measures it instead: cable i is the straight segment from its attachment point
``a_i = x_L + R_L rho_i`` to UAV i's centre ``x_i`` (a slack cable is drawn straight too: the
real one sags, which this does not see), UAV j a solid upright cylinder of diameter ``s`` and
height ``w`` centred at ``x_j`` (the MuJoCo UAV bodies only translate). For every ordered pair
``(i, j)``, ``j != i``, it returns the smallest **signed distance** from the segment to the
cylinder: > 0 apart [m], < 0 the cable is inside the cylinder by that depth. A UAV's own cable
ends at its centre and is not checked against it; cables are not checked against the payload
(they start on its surface).

The signed distance of a point to a convex body is a convex function of the point, so along
the segment it is convex in the segment parameter: it is minimised on a grid of ``GRID`` points,
then on a second grid of ``GRID`` points around the best one. The minimum found is within
``|segment| / (GRID - 1)^2`` of the true one (the distance is 1-Lipschitz; about 1 mm for a 1 m
cable and ``GRID`` = 33). Pure numpy, no MuJoCo.
"""

from __future__ import annotations

import numpy as np

GRID = 33


def cylinder_signed_distance(p: np.ndarray, centre: np.ndarray, radius: float, half_height: float) -> np.ndarray:
    """Signed distance from points ``p`` (..., 3) to upright solid cylinders centred at ``centre``
    (..., 3, broadcast against ``p``) [m]: > 0 outside, < 0 inside (minus the depth)."""
    d = p - centre
    dr = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2) - radius
    dz = np.abs(d[..., 2]) - half_height
    outside = np.sqrt(np.maximum(dr, 0.0) ** 2 + np.maximum(dz, 0.0) ** 2)
    return outside + np.minimum(np.maximum(dr, dz), 0.0)


def _check(attachment_points, uav_positions):
    a = np.asarray(attachment_points, dtype=float)
    x = np.asarray(uav_positions, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or x.shape != a.shape:
        raise ValueError(f'cable-UAV proximity: attachment_points and uav_positions must both be (N, 3); '
                         f'got {a.shape} and {x.shape}')
    return a, x


def segment_cylinder_distance(a: np.ndarray, b: np.ndarray, centre: np.ndarray, radius: float,
                              half_height: float) -> np.ndarray:
    """Smallest signed distance from segments ``a -> b`` (P, 3) to upright cylinders centred at
    ``centre`` (P, 3) [m], one per row (two grids, see the module docstring)."""
    seg = b - a
    t = np.linspace(0.0, 1.0, GRID)
    pts = a[:, None, :] + t[None, :, None] * seg[:, None, :]          # (P, G, 3)
    sd = cylinder_signed_distance(pts, centre[:, None, :], radius, half_height)
    k = np.argmin(sd, axis=1)
    step = 1.0 / (GRID - 1)
    lo = np.clip(t[k] - step, 0.0, 1.0)
    hi = np.clip(t[k] + step, 0.0, 1.0)
    tf = lo[:, None] + (hi - lo)[:, None] * t[None, :]                # (P, G) finer grid per row
    pts = a[:, None, :] + tf[..., None] * seg[:, None, :]
    return np.min(cylinder_signed_distance(pts, centre[:, None, :], radius, half_height), axis=1)


def cable_uav_distances(attachment_points: np.ndarray, uav_positions: np.ndarray, uav_size: float,
                        uav_thickness: float) -> np.ndarray:
    """Signed distance of cable i to UAV j for every pair (see the module docstring).

    Args:
        attachment_points: a_i (N, 3) [m; world], the lower cable ends.
        uav_positions: x_i (N, 3) [m; world], the UAV centres (the upper cable ends).
        uav_size: s, the UAV diameter [m].
        uav_thickness: w, the UAV height [m].

    Returns:
        (N, N) array: entry ``[i, j]`` is the signed distance from cable i to UAV j [m]
        (< 0: cable i is inside UAV j); the diagonal is ``+inf`` (not checked).
    """
    a, x = _check(attachment_points, uav_positions)
    n = a.shape[0]
    ci, uj = np.nonzero(~np.eye(n, dtype=bool))
    out = np.full((n, n), np.inf)
    out[ci, uj] = segment_cylinder_distance(a[ci], x[ci], x[uj], 0.5 * float(uav_size), 0.5 * float(uav_thickness))
    return out


def cable_uav_penetrations(attachment_points: np.ndarray, uav_positions: np.ndarray, uav_size: float,
                           uav_thickness: float) -> list[tuple[int, int, float]]:
    """The pairs whose cable is inside a UAV: ``[(i, j, depth), ...]``, i the cable's UAV and j
    the UAV it passes through (0-based), ``depth`` = minus the signed distance [m] (> 0).

    The same numbers as :func:`cable_uav_distances`, computed only for the pairs whose UAV centre
    is within the cylinder's bounding sphere (radius ``hypot(s, w) / 2``) of the segment: the
    others cannot touch (a cheap test; in ordinary flight no pair passes it). Arguments as there.
    """
    a, x = _check(attachment_points, uav_positions)
    n = a.shape[0]
    r, hh = 0.5 * float(uav_size), 0.5 * float(uav_thickness)
    seg = x - a                                                       # cable i, (N, 3)
    rel = x[None, :, :] - a[:, None, :]                               # UAV j from a_i, (N, N, 3)
    ss = np.maximum((seg * seg).sum(axis=1), 1e-300)
    tau = np.clip((rel * seg[:, None, :]).sum(axis=2) / ss[:, None], 0.0, 1.0)
    off = rel - tau[..., None] * seg[:, None, :]                      # UAV j from cable i's nearest point
    near = (off * off).sum(axis=2) < r * r + hh * hh
    near.flat[::n + 1] = False
    if not near.any():
        return []
    ci, uj = np.nonzero(near)
    sd = segment_cylinder_distance(a[ci], x[ci], x[uj], r, hh)
    return [(int(i), int(j), float(-s)) for i, j, s in zip(ci, uj, sd) if s < 0.0]
