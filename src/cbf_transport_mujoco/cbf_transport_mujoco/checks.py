"""Input checks of the MuJoCo plant and a row-wise cross product (no MuJoCo, no rclpy)."""

from __future__ import annotations

import numpy as np


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (``a`` may be one (3,) vector)."""
    a = np.broadcast_to(a, b.shape)
    out = np.empty_like(b)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def checked_state(state, n: int) -> dict:
    """The fields of a ``PlantState`` as float arrays, checked: shapes, finite, unit ``q_i``
    (1e-6), ``R`` a rotation (1e-6). Raises ValueError naming the field."""
    shapes = {'x': (3,), 'v': (3,), 'R': (3, 3), 'Omega': (3,), 'q': (n, 3), 'omega': (n, 3)}
    vals = {}
    for name, shape in shapes.items():
        a = np.asarray(getattr(state, name), dtype=float)
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise ValueError(f'MujocoPlant: state.{name} must be a finite array of shape {shape}, got {a.shape}')
        vals[name] = a
    if np.any(np.abs(np.linalg.norm(vals['q'], axis=1) - 1.0) > 1e-6):
        raise ValueError('MujocoPlant: every state.q[i] must be a unit vector (to 1e-6)')
    r = vals['R']
    if np.max(np.abs(r.T @ r - np.eye(3))) > 1e-6 or np.linalg.det(r) < 0.0:
        raise ValueError('MujocoPlant: state.R must be a rotation matrix (to 1e-6)')
    return vals


def checked_thrust(u, n: int) -> np.ndarray:
    """``u`` as a finite (N, 3) float array; raises ValueError otherwise."""
    u = np.array(u, dtype=float)
    if u.shape != (n, 3):
        raise ValueError(f'MujocoPlant.step: thrust must have shape ({n}, 3), got {u.shape}')
    if not np.all(np.isfinite(u)):
        raise ValueError(f'MujocoPlant.step: thrust must be finite, got {u.tolist()}')
    return u


def check_counts(control_period_ns, substeps) -> None:
    """The step counts of the constructor: integers > 0 / >= 1."""
    if isinstance(control_period_ns, bool) or not isinstance(control_period_ns, (int, np.integer)) \
            or control_period_ns <= 0:
        raise ValueError(f'MujocoPlant: control_period_ns must be an integer > 0, got {control_period_ns!r}')
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f'MujocoPlant: substeps must be an integer >= 1, got {substeps!r}')
