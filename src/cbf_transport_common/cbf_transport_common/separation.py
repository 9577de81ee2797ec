"""The separation D of section 4.1 for every pair of UAVs.

For UAVs i, j at heights z_i, z_j (centres), with UAV size (diameter) ``s`` and thickness ``w``:

- **kind 0, UAV-UAV** (``|z_i - z_j| < w``: the two discs overlap in height):
  ``D = |x_i,xy - x_j,xy| - s`` (horizontal distance of the centres minus two radii).
- **kind 1, cable-UAV** (``|z_i - z_j| >= w``): let ``h`` be the higher UAV and ``k`` the lower
  one. The cable of ``h`` runs from its attachment point ``a_h = x_L + R rho_h`` up to ``x_h``,
  so it passes the height of the lower UAV's centre (the cable of the lower UAV ends below the
  higher UAV and cannot reach it). ``p`` is the point of the cable of ``h`` at height ``z_k``, and
  ``D = |p_xy - x_k,xy| - s/2`` (one radius: the cable has no thickness). The pair is reported
  as ``(h, k)``: the higher UAV's index first.

Reading and its limits (the paper gives the formula and Fig. 3 only):

- The cable is the straight segment ``a_h -> x_h``; ``p = a_h + tau (x_h - a_h)`` with
  ``tau = (z_k - z(a_h)) / (z_h - z(a_h))`` clamped to ``[0, 1]``. When the lower UAV's centre
  is below the attachment point (``tau < 0``) there is no cable at its height and ``p`` is the
  cable's lower end ``a_h`` (the nearest cable point in height); the clamp to 1 cannot trigger
  because ``z_k < z_h``. A cable hanging downwards from the payload (``z_h < z(a_h)``, not a
  physical state of a taut cable under a hovering UAV) gets the same clamped formula, so ``p``
  is its nearest end in height; a level cable (``z_h == z(a_h)``) has ``p = a_h``.
- Only the height of the lower UAV's **centre** is used: a tilted cable shifts horizontally
  by up to ``(w/2) tan(tilt)`` over the UAV's thickness, which D does not see (1.5 cm at the
  5.1 numbers and the cone angle pi/16).
- The lower UAV's own cable against the higher UAV, each UAV against its own cable, and the
  payload against anything are not checked (the paper's D does not cover them).
- The paper writes ``> w`` for kind 1; equality is put in kind 1 here (measure zero).

Pure numpy; indices are 1-based as in the messages (``cbf_transport_msgs/SeparationPair``).
"""

from __future__ import annotations

import math

import numpy as np

UAV_UAV = 0
CABLE_UAV = 1


def separation_arrays(uav_positions: np.ndarray, attachment_points_world: np.ndarray, s: float,
                      w: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """D for every unordered pair of UAVs (section 4.1), vectorised over any leading axes.

    Args:
        uav_positions: x_i (..., N, 3) [m; world, e3 up].
        attachment_points_world: the lower cable ends ``x_L + R_L rho_i`` (..., N, 3) [m; world].
        s: UAV size (diameter) [m].
        w: UAV thickness [m].

    Returns:
        ``(D, kind, first, second)``, each (..., P) with P = N (N - 1) / 2 pairs in the order
        (1,2), (1,3), ..., (N-1,N): D [m] (< 0 is a collision), the kind (:data:`UAV_UAV` or
        :data:`CABLE_UAV`) and the pair's 1-based indices as :func:`separations` reports them.
    """
    x = np.asarray(uav_positions, dtype=float)
    a = np.asarray(attachment_points_world, dtype=float)
    if x.ndim < 2 or x.shape[-1] != 3 or a.shape != x.shape:
        raise ValueError(f'separations: uav_positions and attachment_points_world must both be (N, 3); '
                         f'got {x.shape} and {a.shape}')
    iu, ju = np.triu_indices(x.shape[-2], 1)
    xi, xj = x[..., iu, :], x[..., ju, :]
    dz = xi[..., 2] - xj[..., 2]
    uav_uav = np.abs(dz) < w
    d_uu = np.hypot(xi[..., 0] - xj[..., 0], xi[..., 1] - xj[..., 1]) - s
    up = dz > 0.0                                   # i is the higher UAV
    hi = np.where(up, iu, ju)
    lo = np.where(up, ju, iu)
    x_hi = np.take_along_axis(x, _index(hi, x), axis=-2)
    x_lo = np.take_along_axis(x, _index(lo, x), axis=-2)
    p = cable_points_at_height(np.take_along_axis(a, _index(hi, a), axis=-2), x_hi, x_lo[..., 2])
    d_cu = np.hypot(p[..., 0] - x_lo[..., 0], p[..., 1] - x_lo[..., 1]) - 0.5 * s
    D = np.where(uav_uav, d_uu, d_cu)
    kind = np.where(uav_uav, UAV_UAV, CABLE_UAV)
    first = np.where(uav_uav, iu, hi) + 1
    second = np.where(uav_uav, ju, lo) + 1
    return D, kind, first, second


def team_separation_arrays(uav_positions: np.ndarray, attachment_points_world: np.ndarray, status,
                           s: float, w: float) -> tuple[np.ndarray, np.ndarray]:
    """D of every pair of the **team** (:func:`separation_arrays`, pairs (1,2), (1,3), ...), the one
    definition every report of a run uses: a UAV whose cable is released (``status`` RELEASED,
    (..., N)) has left the team, so its pairs are NaN with kind -1. Returns ``(D, kind)``, (..., P)."""
    from .states import RELEASED
    D, kind, _, _ = separation_arrays(uav_positions, attachment_points_world, s, w)
    st = np.asarray(status)
    iu, ju = np.triu_indices(st.shape[-1], 1)
    gone = (st[..., iu] == RELEASED) | (st[..., ju] == RELEASED)
    return np.where(gone, np.nan, D), np.where(gone, -1, kind)


def team_separations(uav_positions: np.ndarray, attachment_points_world: np.ndarray, status, s: float,
                     w: float) -> list[tuple[int, int, float, int]]:
    """:func:`separations` of one step without the pairs of a released UAV (:func:`team_separation_arrays`)."""
    from .states import RELEASED
    gone = {k + 1 for k, st in enumerate(status) if int(st) == RELEASED}
    return [p for p in separations(uav_positions, attachment_points_world, s, w)
            if p[0] not in gone and p[1] not in gone]


def _index(pairs: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Indices (P,) or (..., P) broadcast for ``take_along_axis`` on ``like`` (..., N, 3)."""
    return np.broadcast_to(pairs[..., None], like.shape[:-2] + (pairs.shape[-1], 3))


def separations(uav_positions: np.ndarray, attachment_points_world: np.ndarray, s: float,
                w: float) -> list[tuple[int, int, float, int]]:
    """D for every unordered pair of UAVs at one step (:func:`separation_arrays`).

    Args:
        uav_positions: x_i (N, 3) [m; world, e3 up].
        attachment_points_world: the lower cable ends ``x_L + R_L rho_i`` (N, 3) [m; world].
        s: UAV size (diameter) [m].
        w: UAV thickness [m].

    Returns:
        One ``(i, j, D, kind)`` per pair in the order (1,2), (1,3), ..., (N-1,N) of the
        sorted indices; ``i, j`` are 1-based; for kind 1 (:data:`CABLE_UAV`) ``i`` is the
        higher UAV (so ``i > j`` may happen); for kind 0 (:data:`UAV_UAV`) ``i < j``.
        ``D < 0`` is a collision.
    """
    x = np.asarray(uav_positions, dtype=float)
    a = np.asarray(attachment_points_world, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or a.shape != x.shape:
        raise ValueError(f'separations: uav_positions and attachment_points_world must both be (N, 3); '
                         f'got {x.shape} and {a.shape}')
    D, kind, first, second = separation_arrays(x, a, s, w)
    return list(zip(first.tolist(), second.tolist(), D.tolist(), kind.tolist()))


def cable_points_at_height(bottom: np.ndarray, top: np.ndarray, z) -> np.ndarray:
    """The points of the straight cables ``bottom -> top`` (..., 3) at the heights ``z`` (...),
    clamped to the cable (the end nearer in height when ``z`` is outside the cable's height
    range; ``bottom`` for a level cable)."""
    bottom = np.asarray(bottom, dtype=float)
    top = np.asarray(top, dtype=float)
    dz = top[..., 2] - bottom[..., 2]
    level = dz == 0.0
    with np.errstate(divide='ignore', invalid='ignore'):
        tau = (np.asarray(z, dtype=float) - bottom[..., 2]) / np.where(level, 1.0, dz)
    tau = np.where(tau > 0.0, tau, 0.0)
    tau = np.where(tau < 1.0, tau, 1.0)
    p = bottom + tau[..., None] * (top - bottom)
    return np.where(level[..., None], bottom, p)


def cable_point_at_height(bottom: np.ndarray, top: np.ndarray, z: float) -> np.ndarray:
    """:func:`cable_points_at_height` of one cable (3,) at one height."""
    return cable_points_at_height(bottom, top, float(z))


def min_separation(pairs: list[tuple[int, int, float, int]]) -> float:
    """Smallest D of a :func:`separations` result (+inf for no pairs)."""
    return min((p[2] for p in pairs), default=math.inf)
