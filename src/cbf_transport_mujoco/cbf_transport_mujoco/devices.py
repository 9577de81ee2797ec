"""The actuator and sensor side of ``cbf_transport_sim.plant.Plant``'s interface on the MuJoCo plant.

The actuators (``cbf_transport_sim.actuators``, one implementation for both plants) are applied
by ``MujocoPlant.step``; this mixin gives the applied force and the sensor hooks. Motion capture
is the rigid plant's only for now: :attr:`sensor` is None and :meth:`frames_due` hands nothing.
"""

from __future__ import annotations

import numpy as np


class PlantDevices:
    """Mixin of ``MujocoPlant``: ``applied_force``, ``sensor``, ``frames_due`` (as on ``Plant``)."""

    sensor = None

    @property
    def applied_force(self) -> np.ndarray:
        """The force (N, 3) [N; world] each UAV applies now (the actuators' state, or the last
        command without actuators)."""
        return self.last_thrust.copy()

    def frames_due(self, t_ns: int | None = None) -> list:
        """Motion-capture frames arrived by ``t_ns``: none (no sensor on this plant yet)."""
        return []
