"""One step of the estimator, as the estimator node and the in-process loop both run it (no rclpy):
the frames and the thrusts of a control step in, the team state the controllers take out.

Step k (stamp t_k), once the step's measurements (``Measurements``: the frames that arrived up to
t_k and each UAV's status) and the thrusts the UAVs sent for t_{k-1} are in:

1. each thrust becomes a command of the prediction (held from its stamp) and the UAV's feedback
   in the team state (its disturbance estimate and CBF flag, as the plant echoes them);
2. each frame is fused (``TeamEstimator.add_frame``);
3. the team is predicted to t_k (``TeamEstimator.estimate``: the latency compensated) and given
   each UAV's status, as a ``states.TeamState`` stamped t_k.

Steps 1 and 3 need only the thrusts when no frame comes: :meth:`EstimatorStep.ahead` does them as
soon as the thrusts are in, and a step without a frame then returns that estimate (the same
numbers): the node's step waits on the frames' fusion only when there are frames. Whether a step
will bring a frame is foreseen from the frames' period and delay (:class:`FrameClock`); a wrong
guess costs time, never a number.

Before the first frame arrives the estimate starts from the scenario's initial state
(:func:`prior_frame`, fused as a frame captured at t = 0: a team is set up where it is known to
be), so the controllers have a state from the first step on.
"""

from __future__ import annotations

from collections import deque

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


class FrameClock:
    """When the next frame will come, from the frames seen: their capture period (the median of
    the last ``keep`` gaps between captures, so a lost frame does not count) and their delay (from
    capture to the stamp of the step that brought them; the smallest of the last ``keep``)."""

    def __init__(self, keep: int = 16):
        self.gaps: deque = deque(maxlen=keep)
        self.delays: deque = deque(maxlen=keep)
        self.last: int | None = None

    def seen(self, stamp_ns: int, capture_ns: int) -> None:
        """A frame captured at ``capture_ns`` came with the step stamped ``stamp_ns`` [ns]."""
        if self.last is not None and capture_ns > self.last:
            self.gaps.append(capture_ns - self.last)
        self.delays.append(stamp_ns - capture_ns)
        self.last = capture_ns if self.last is None else max(self.last, capture_ns)

    def due(self, stamp_ns: int) -> bool:
        """True if the step stamped ``stamp_ns`` likely brings a frame (False until three gaps are
        known)."""
        if len(self.gaps) < 3:
            return False
        period = sorted(self.gaps)[len(self.gaps) // 2]
        return stamp_ns - (self.last + period) >= min(self.delays)


class EstimatorStep:
    """The estimator's step (module docstring) for ``system`` (the model the estimator uses: the
    controllers' ``system``) from ``initial_state`` (``dynamics.PlantState`` at t = 0)."""

    def __init__(self, system: SystemParams, params: EstimatorParams, initial_state, initial_thrust=None):
        self.n = int(system.n)
        self.core = TeamEstimator(system, params, initial_thrust)
        self.core.add_frame(prior_frame(system, initial_state))
        self.feedback = [UavFeedback(i, False, 0, np.zeros(3), False) for i in range(1, self.n + 1)]
        self.info: dict = {}
        self._ahead = None           # (stamp_ns, command, estimate) of :meth:`ahead`
        self.ahead_used = 0          # steps that returned the estimate :meth:`ahead` made
        self.ahead_wasted = 0        # steps that brought a frame after :meth:`ahead`
        self.clock = FrameClock()    # when the next frame comes (:meth:`frame_due`)

    def frame_due(self, stamp_ns: int) -> bool:
        """True if the step stamped ``stamp_ns`` likely brings a frame (``FrameClock``): a node
        then does not predict it ahead (the prediction would be redone after the frame's fusion)."""
        return self.clock.due(int(stamp_ns))

    def _commands(self, thrusts) -> np.ndarray | None:
        """Step 1 of the module docstring: the thrusts as the command of their stamp (the UAVs
        not among them keep their last command); returns that command (N, 3), None without
        thrusts. Giving the same thrusts twice changes nothing."""
        if not thrusts:
            return None
        stamp = thrusts[0].stamp_ns
        u = self.core.commands.at(stamp).copy()       # the others keep their last command
        for th in thrusts:
            u[th.uav_index - 1] = np.asarray(th.thrust, dtype=float)
            self.feedback[th.uav_index - 1] = UavFeedback.of(th)
        self.core.add_command(stamp, u)
        return u

    def ahead(self, stamp_ns: int, thrusts) -> None:
        """Predict the team to ``stamp_ns`` now, from the previous step's ``thrusts`` (all a step
        of that stamp will be given), before the step's measurements are in: if they bring no
        frame, :meth:`step` returns this estimate (the same numbers it would compute; a node
        calls this while the plant integrates, off the critical path)."""
        u = self._commands(thrusts)
        self._ahead = (int(stamp_ns), u, self.core.estimate(stamp_ns))

    def step(self, stamp_ns: int, k: int, frames, uav_status, thrusts) -> TeamState:
        """The team state of step ``k`` at ``stamp_ns`` from this step's ``frames``
        (``states.MocapFrame``, capture order), ``uav_status`` (N) and ``thrusts`` (the
        ``states.ThrustCommand`` s of the previous step that came in)."""
        u = self._commands(thrusts)
        ahead, self._ahead = self._ahead, None
        for f in frames:
            self.core.add_frame(f)
            self.clock.seen(int(stamp_ns), int(f.capture_ns))
        self.ahead_wasted += bool(frames and ahead is not None)
        if (not frames and ahead is not None and ahead[0] == int(stamp_ns)
                and (ahead[1] is None) == (u is None) and (u is None or np.array_equal(ahead[1], u))):
            payload, cables, info = ahead[2]
            self.ahead_used += 1
        else:
            payload, cables, info = self.core.estimate(stamp_ns)
        for c, st in zip(cables, uav_status):
            c.status = int(st)
            if st:
                c.slack = False
        self.info = info
        return TeamState(int(stamp_ns), int(k), payload, cables, list(self.feedback))
