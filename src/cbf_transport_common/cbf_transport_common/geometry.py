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


def rotation_to_quaternion(r: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion ``[x, y, z, w]`` with ``w >= 0`` (Shepperd's method)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    quat = np.array(q)
    quat /= np.linalg.norm(quat)
    return -quat if quat[3] < 0.0 else quat


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[x, y, z, w]`` -> rotation matrix (normalises the input first)."""
    x, y, z, w = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about e3 by ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def roll_pitch_yaw(r: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` [rad] of a rotation matrix (for plots)."""
    return np.array([
        math.atan2(r[2, 1], r[2, 2]),
        -math.asin(max(-1.0, min(1.0, r[2, 0]))),
        math.atan2(r[1, 0], r[0, 0]),
    ])
