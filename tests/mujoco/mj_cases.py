"""Shared cases for the MuJoCo plant tests (a plain module with a unique name, not a conftest):
the systems and the side-by-side run live in ``cbf_transport_mujoco.compare``; the swinging
state is here."""

from __future__ import annotations

import numpy as np

from cbf_transport_common.geometry import expm_so3
from cbf_transport_mujoco.compare import PERIOD_NS, RHO4, run_pair, system, taut_thrust
from cbf_transport_sim.dynamics import PlantState

__all__ = ['PERIOD_NS', 'RHO4', 'run_pair', 'swinging', 'system', 'taut_thrust']

E3 = np.array([0.0, 0.0, 1.0])


def swinging(n: int = 3) -> PlantState:
    """Cables tilted 9-12 degrees and swinging, payload moving and spinning, R about 0.33 rad from I."""
    tilts = ([0.15, 0.05, 0.0], [-0.1, 0.12, 0.0], [0.05, -0.2, 0.0], [0.12, 0.1, 0.0])[:n]
    q = np.array([expm_so3(np.array(a)) @ E3 for a in tilts])
    om = np.array([[0.4, -0.3, 0.2], [-0.2, 0.5, 0.1], [0.3, 0.3, -0.4], [-0.3, -0.2, 0.3]])[:n]
    om -= q * np.sum(q * om, axis=1)[:, None]
    return PlantState(np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.2, -0.1]),
                      expm_so3(np.array([0.1, -0.05, 0.3])), np.array([0.3, -0.2, 0.5]), q, om)
