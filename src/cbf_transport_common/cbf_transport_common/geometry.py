"""Geometry on SO(3) and S^2 used by the plant and the controllers.

Conventions (see docs of the paper notes): ``hat(y) @ z == cross(y, z)``; ``hat(q) @ hat(q) ==
outer(q, q) - I`` for a unit ``q``, so ``-hat(q) @ hat(q) @ v`` is the part of ``v``
perpendicular to ``q``. Rotation matrices map body to world. Quaternions are ``[x, y, z, w]``
(the order of ``geometry_msgs/Quaternion``).

Everything here is plain numpy, no rclpy.
"""

from __future__ import annotations

import math

import numpy as np

E3 = np.array([0.0, 0.0, 1.0])


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector: ``hat(v) @ z == np.cross(v, z)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def vee(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` (reads the skew part of ``m``)."""
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def perp(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Part of ``v`` perpendicular to the unit vector ``q``: ``(I - q q^T) v = -hat(q)^2 v``."""
    return v - q * float(q @ v)


def par(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Part of ``v`` along the unit vector ``q``: ``q q^T v``."""
    return q * float(q @ v)


def expm_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: the rotation ``exp(hat(w))``."""
    th = math.sqrt(float(w @ w))
    k = hat(w)
    if th < 1e-8:
        return np.eye(3) + k + 0.5 * (k @ k)
    return np.eye(3) + (math.sin(th) / th) * k + ((1.0 - math.cos(th)) / (th * th)) * (k @ k)


def project_to_so3(r: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (polar decomposition via SVD), det = +1."""
    u, _, vt = np.linalg.svd(r)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def _nonzero(s: float) -> float:
    """``s``, or NaN for 0: a degenerate input gives NaN entries, as numpy's 0/0, not an exception."""
    return s if s != 0.0 else math.nan


def quaternion_of(r) -> tuple[float, float, float, float]:
    """:func:`rotation_to_quaternion` of the 9 entries ``r`` (row-major floats), as 4 floats.

    Scalar arithmetic on Python floats (numpy's fixed cost per call on 3 x 3 matrices dominated;
    the norm is the sequential sum of squares, as ``np.linalg.norm`` computes it)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = _nonzero(math.sqrt(tr + 1.0) * 2.0)
        x, y, z, w = (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s
    elif r00 > r11 and r00 > r22:
        s = _nonzero(math.sqrt(1.0 + r00 - r11 - r22) * 2.0)
        x, y, z, w = 0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s
    elif r11 > r22:
        s = _nonzero(math.sqrt(1.0 + r11 - r00 - r22) * 2.0)
        x, y, z, w = (r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s
    else:
        s = _nonzero(math.sqrt(1.0 + r22 - r00 - r11) * 2.0)
        x, y, z, w = (r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s
    nq = _nonzero(math.sqrt(x * x + y * y + z * z + w * w))
    x, y, z, w = x / nq, y / nq, z / nq, w / nq
    return (-x, -y, -z, -w) if w < 0.0 else (x, y, z, w)


def rotation_to_quaternion(r: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion ``[x, y, z, w]`` with ``w >= 0`` (Shepperd's method)."""
    return np.array(quaternion_of(np.asarray(r, dtype=float).ravel().tolist()))


def rotation_entries(x: float, y: float, z: float, w: float) -> tuple[float, ...]:
    """:func:`quaternion_to_rotation` of the floats ``x, y, z, w``, as its 9 entries (row-major)."""
    nq = _nonzero(math.sqrt(x * x + y * y + z * z + w * w))
    x, y, z, w = x / nq, y / nq, z / nq, w / nq
    return (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[x, y, z, w]`` -> rotation matrix (normalises the input first; scalar
    arithmetic as in :func:`quaternion_of`)."""
    return np.array(rotation_entries(*np.asarray(quat, dtype=float).reshape(4).tolist())).reshape(3, 3)


def rot_z_rows(yaw: float) -> tuple[float, ...]:
    """The entries of :func:`rot_z` (row-major, 9 floats)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about e3 by ``yaw`` [rad]."""
    return np.array(rot_z_rows(yaw)).reshape(3, 3)


def roll_pitch_yaw(r: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` [rad] of a rotation matrix (for plots)."""
    return np.array([
        math.atan2(r[2, 1], r[2, 2]),
        -math.asin(max(-1.0, min(1.0, r[2, 0]))),
        math.atan2(r[1, 0], r[0, 0]),
    ])
