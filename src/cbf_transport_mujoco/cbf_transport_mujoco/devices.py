"""The actuator and sensor side of ``cbf_transport_sim.plant.Plant``'s interface on the MuJoCo plant.

The actuators (``cbf_transport_sim.actuators``, one implementation for both plants) are applied
by ``MujocoPlant.step``; this mixin gives the applied force and the motion capture: the rigid
plant's ``sensors.MocapSensor`` (one implementation for both plants), fed the MuJoCo bodies' poses
at the end of the MuJoCo step nearest each frame instant (with the ``sensors`` section enabled).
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

    def _make_sensor(self, sensors) -> None:
        """The motion capture of the ``sensors`` section (None or disabled: none)."""
        self.sensor = None
        if sensors is not None and sensors.enabled:
            from cbf_transport_sim.sensors import MocapSensor
            if sensors.rate * self.h > 1.0 + 1e-12:
                raise ValueError(f'MujocoPlant: sensors.rate {sensors.rate} Hz exceeds the step rate 1 / h = '
                                 f'{1.0 / self.h:.6g} Hz; lower sensors.rate or raise simulator.substeps')
            self.sensor = MocapSensor(sensors, self.n)
            self._capture_if_due(0)

    def _capture_if_due(self, j: int) -> None:
        """Capture a frame at the end of MuJoCo step ``j`` of the current period when one is due."""
        sensor = self.sensor
        if sensor is None:
            return
        half = 0.5 * self.control_period_ns / self.substeps
        t = self.stamp_ns + int(round(j * self.control_period_ns / self.substeps))
        if not sensor.due(t, half):
            return
        x_l, v_l, r, om = self._payload()
        x, v = self._uavs()
        n = self.n
        rot = np.broadcast_to(np.eye(3), (n + 1, 3, 3)).copy()
        rot[0] = r
        sensor.capture(t, half, np.vstack((x_l[None], x)), rot, np.vstack((v_l[None], v)),
                       np.vstack((om[None], np.zeros((n, 3)))))

    def frames_due(self, t_ns: int | None = None) -> list:
        """The motion-capture frames arrived by ``t_ns`` [ns] (default: now), in capture order."""
        if self.sensor is None:
            return []
        return self.sensor.frames_due(self.stamp_ns if t_ns is None else t_ns)
