"""One step of the estimator, as the estimator node and the in-process loop both run it (no rclpy):
the frames and the thrusts of a control step in, the team state the controllers take out.

Step k (stamp t_k), once the step's measurements (``Measurements``: the frames that arrived up to
t_k and each UAV's status) and the thrusts the UAVs sent for t_{k-1} are in:

1. each thrust becomes a command of the prediction (held from its stamp) and the UAV's feedback
   in the team state (its disturbance estimate and CBF flag, as the plant echoes them);
2. each frame is fused (``TeamEstimator.add_frame``);
3. the team is predicted to t_k (``TeamEstimator.estimate``: the latency compensated) and given
   each UAV's status, as a ``states.TeamState`` stamped t_k.

Before the first frame arrives the estimate starts from the scenario's initial state
(:func:`prior_frame`, fused as a frame captured at t = 0: a team is set up where it is known to
be), so the controllers have a state from the first step on.
"""

from __future__ import annotations

import numpy as np

from cbf_transport_common.geometry import rotation_to_quaternion
from cbf_transport_common.states import MocapFrame, TeamState, UavFeedback, body_names
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.cable_model import PayloadCableModel

from .params import EstimatorParams
from .team_estimator import TeamEstimator


def prior_frame(system: SystemParams, state) -> MocapFrame:
    """The poses of the plant state ``state`` (``dynamics.PlantState``; the scenario's initial
    state) as a frame captured at t = 0."""
    model = PayloadCableModel(system)
    xi = model.uav_positions(state)
    n = model.n
    pos = np.vstack([np.asarray(state.x, dtype=float)[None, :], xi])
    quat = np.array([rotation_to_quaternion(np.asarray(state.R, dtype=float))] + [[0.0, 0.0, 0.0, 1.0]] * n)
    return MocapFrame(0, body_names(n), pos, quat)


class EstimatorStep:
    """The estimator's step (module docstring) for ``system`` (the model the estimator uses: the
    controllers' ``system``) from ``initial_state`` (``dynamics.PlantState`` at t = 0)."""

    def __init__(self, system: SystemParams, params: EstimatorParams, initial_state, initial_thrust=None):
        self.n = int(system.n)
        self.core = TeamEstimator(system, params, initial_thrust)
        self.core.add_frame(prior_frame(system, initial_state))
        self.feedback = [UavFeedback(i, False, 0, np.zeros(3), False) for i in range(1, self.n + 1)]
        self.info: dict = {}

    def step(self, stamp_ns: int, k: int, frames, uav_status, thrusts) -> TeamState:
        """The team state of step ``k`` at ``stamp_ns`` from this step's ``frames``
        (``states.MocapFrame``, capture order), ``uav_status`` (N) and ``thrusts`` (the
        ``states.ThrustCommand`` s of the previous step that came in)."""
        if thrusts:
            stamp = thrusts[0].stamp_ns
            u = self.core.commands.at(stamp).copy()       # the others keep their last command
            for th in thrusts:
                u[th.uav_index - 1] = np.asarray(th.thrust, dtype=float)
                self.feedback[th.uav_index - 1] = UavFeedback.of(th)
            self.core.add_command(stamp, u)
        for f in frames:
            self.core.add_frame(f)
        payload, cables, info = self.core.estimate(stamp_ns)
        for c, st in zip(cables, uav_status):
            c.status = int(st)
            if st:
                c.slack = False
        self.info = info
        return TeamState(int(stamp_ns), int(k), payload, cables, list(self.feedback))
