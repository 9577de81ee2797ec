"""Initial conditions of a run: the ``initial`` section of a config file.

The paper (section 5.1) starts from rest at the origin with R_L = I and every cable vertical;
its ``x_i(0) = 0`` is meaningless (the UAV positions follow from x_L, R_L and q_i), so only the
payload pose is configurable here and the cables start vertical and at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import rot_z
from cbf_transport_common.schema import Schema, spec
from cbf_transport_common.system import SystemParams

from .dynamics import PlantState
from .plant import initial_state_hanging


@dataclass(frozen=True)
class InitialConditions(Schema):
    """``position`` x_L(0) [m; world] and ``yaw`` of R_L(0) [rad]; cables vertical, at rest."""

    position: np.ndarray = spec([0.0, 0.0, 0.0], shape=(3,), what='payload position x_L(0) in m, world frame')
    yaw: float = spec(0.0, lo=-np.pi, hi=np.pi, what='payload yaw at t = 0 in rad')

    def state(self, system: SystemParams) -> PlantState:
        return initial_state_hanging(system, self.position, rot_z(self.yaw))

    def thrust(self, system: SystemParams) -> np.ndarray:
        """The thrust (N, 3) holding the initial state still: the UAVs hover with the payload
        hanging from vertical cables (the paper starts from rest). The plant reports the
        tensions of the first step under it, instead of those of a team in free fall."""
        from .cable_model import PayloadCableModel
        return PayloadCableModel(system).hover_thrust()
