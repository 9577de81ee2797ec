"""The in-process loop on measurements (``sensors.enabled``), as the graph runs it with the
estimator node (no rclpy).

The plant's exact observation of step k goes to the run's arrays (the metrics are of the truth);
the controllers get the estimator's team state instead (``cbf_transport_estimation.team_step``,
the node's own code): the frames that arrived by t_k, each UAV's status and the thrusts the UAVs
sent for t_{k-1} in, the estimate of t_k out, packed into the row the allocator and the UAVs read
exactly as the nodes pack the message they decode.
"""

from __future__ import annotations

import numpy as np

from cbf_transport_common import observation
from cbf_transport_common.states import ThrustCommand
from cbf_transport_control import uav_kernels as UK


class Measured:
    """See the module docstring; ``enabled`` False: the controllers read the plant's row itself."""

    def __init__(self, cfg, plant, steps: int):
        self.enabled = bool(cfg['sensors'].enabled)
        self.plant = plant
        if not self.enabled:
            return
        from cbf_transport_estimation.team_step import EstimatorStep
        model = cfg.objects.get('controller_system', cfg['system'])
        self.n = n = int(model.n)
        self.L = observation.layout(n)
        self.est = EstimatorStep(model, cfg['estimator'], cfg['initial'].state(model), cfg['initial'].thrust(model))
        self.rows = np.zeros((steps, self.L.size))          # what the controllers read
        self.eps = np.zeros((steps, 2, n))                   # the estimator's eps_q, eps_omega bounds

    def controllers_row(self, k: int, stamp: int, truth_row: np.ndarray, out_prev, stamp_prev: int,
                        answered) -> np.ndarray:
        """The row of step ``k`` the controllers take: the estimate, given this step's frames, the
        UAVs' status in ``truth_row`` and the thrusts ``out_prev`` (N, O_SIZE) of the previous step
        of every UAV ``answered(j, stamp_prev)`` says sent one."""
        if not self.enabled:
            return truth_row
        L, n = self.L, self.n
        status = truth_row[L.STATUS:L.QUAT].astype(int).tolist()
        thrusts = [] if k == 0 else [
            ThrustCommand(int(stamp_prev), j + 1, out_prev[j, UK.O_U:UK.O_U + 3].copy(),
                          out_prev[j, UK.O_D:UK.O_D + 3].copy(), bool(out_prev[j, UK.O_ACTIVE] != 0.0))
            for j in range(n) if answered(j + 1, stamp_prev)]
        team = self.est.step(stamp, k, self.plant.frames_due(), status, thrusts)
        row = observation.pack(team.payload, team.cables, self.rows[k])
        self.eps[k, 0], self.eps[k, 1] = self.est.info['eps_q'], self.est.info['eps_omega']
        return row

    def arrays(self, K: int) -> dict | None:
        """The estimates of the run's K steps by field (``observation.fields``) and the bounds; None
        without sensors."""
        if not self.enabled:
            return None
        out = {k: v.copy() for k, v in observation.fields(self.rows[:K], self.n).items()}
        out['eps_q'], out['eps_omega'] = self.eps[:K, 0].copy(), self.eps[:K, 1].copy()
        return out
