"""The cone of section 4 as a measure of a run: the barrier ``h_i = q_i . e3 - cos(theta_c)`` of
every cable (no rclpy). ``h_i >= 0`` is cable i inside its cone. This is the one definition the
plant's reports, the in-process loop, the bag analysis, the studies and the 3D view use; the UAV's
own filter evaluates the same expression on what it is told (``SafetyStatus.barrier``, which with
estimated states is the controller's belief, not the truth).

A released cable (``states.RELEASED``: its UAV left the team) has no cone: its h is NaN, and
so is its tension in the run's arrays (``released_mask``), so minima skip it.
"""

from __future__ import annotations

import math

import numpy as np

from .states import RELEASED


def barrier(q, cone_half_angle: float, status=None) -> np.ndarray:
    """``h = q_z - cos(theta_c)`` for cable directions ``q`` (..., 3) [-; world, e3 up]; NaN where
    ``status`` (..., same leading shape) is ``RELEASED``. Returns an array of the leading shape."""
    q = np.asarray(q, dtype=float)
    h = q[..., 2] - math.cos(float(cone_half_angle))
    if status is not None:
        h = np.where(released_mask(status), np.nan, h)
    return h


def released_mask(status) -> np.ndarray:
    """True where a cable's ``status`` is ``RELEASED``."""
    return np.asarray(status) == RELEASED


def attached_only(values, status) -> np.ndarray:
    """``values`` (..., N) as floats with NaN where the cable is released (a released cable's
    tension, 0 in the team state, is no tension of the team)."""
    return np.where(released_mask(status), np.nan, np.asarray(values, dtype=float))
