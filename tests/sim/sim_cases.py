"""Shared cases for the plant tests (a plain module, not a conftest, so that its name is unique):
a swinging/spinning state and a wobbly thrust for the 5.1 system."""

from __future__ import annotations

import numpy as np

from cbf_transport_common.geometry import expm_so3
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.dynamics import PlantState


def swinging_state() -> PlantState:
    """Cables tilted 9-12 degrees and swinging, payload moving and spinning, R about 0.33 rad from I."""
    e3 = np.array([0.0, 0.0, 1.0])
    tilts = ([0.15, 0.05, 0.0], [-0.1, 0.12, 0.0], [0.05, -0.2, 0.0])
    q = np.array([expm_so3(np.array(a)) @ e3 for a in tilts])
    om = np.array([[0.4, -0.3, 0.2], [-0.2, 0.5, 0.1], [0.3, 0.3, -0.4]])
    om -= q * np.sum(q * om, axis=1)[:, None]
    return PlantState(np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.2, -0.1]),
                      expm_so3(np.array([0.1, -0.05, 0.3])), np.array([0.3, -0.2, 0.5]), q, om)


def wobbly_thrust(model: PayloadCableModel, t: float) -> np.ndarray:
    """Hover thrust plus a few newtons of smooth, different wobble on every UAV and axis."""
    k = np.arange(model.n)
    u = model.hover_thrust()
    u[:, 0] += 2.0 * np.sin(1.3 * t + k)
    u[:, 1] += 1.5 * np.cos(0.9 * t + 2.0 * k)
    u[:, 2] += 3.0 * np.sin(2.1 * t + 0.7 * k)
    return u
