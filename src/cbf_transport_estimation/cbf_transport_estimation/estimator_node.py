"""The estimator node: the team state the controllers take, from what a real team measures.

Takes ``/mocap/measurements`` (``Measurements``: motion-capture frames and each UAV's status, from
the plant with ``sensors.enabled`` or from a bridge; docs/bridge_contract.md) and every UAV's
``thrust_command`` (the commands of the prediction: the latency is compensated by the model);
publishes ``/team/state`` (``TeamState``, stamped with the step, exactly what the plant publishes
without sensors: the allocator and the UAV nodes are unchanged) and, while something subscribes,
at ``estimator.odometry_rate`` (plant time), ``/estimator/<body>/odometry`` (``nav_msgs/Odometry``
with covariances, the form robot_localization publishes; the covariances are computed only then). The math is ``team_step.py``; this node converts and publishes.

Step k runs once its measurements and the thrusts of step k-1 of every UAV the measurements
call ACTIVE are in (a lockstep run is deterministic: the same numbers as the in-process loop);
in real time a thrust that has not come within ``graph.peer_timeout`` is not waited for. When
every thrust is in before the measurements, the prediction of step k is made then, while the
plant integrates (``EstimatorStep.ahead``): a step whose measurements bring no frame only
publishes.
Parameters: ``system`` (the controllers' model), ``estimator``, ``initial`` (where the team
starts), ``graph``.
"""

from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import expected_subscribers
from cbf_transport_common.ros import GraphNode, Listened, ReadersMatched, declare_config, qos, spin_node
from cbf_transport_common.states import ACTIVE
from cbf_transport_msgs.msg import Measurements, TeamState, ThrustCommand
from cbf_transport_sim.initial import InitialConditions

from .params import EstimatorParams
from .team_step import EstimatorStep


class EstimatorNode(GraphNode):
    def __init__(self):
        super().__init__('estimator')
        self.params = declare_config(self, EstimatorParams.from_section, 'estimator')
        init = declare_config(self, InitialConditions.from_section, 'initial')
        self.n = n = self.system.n
        self.core = EstimatorStep(self.system, self.params, init.state(self.system), init.thrust(self.system))
        q = qos(topics.LOCKSTEP)
        self.pub_team = self.pubs.create(TeamState, topics.TEAM_STATE, q)
        from nav_msgs.msg import Odometry
        self.odom_type = Odometry
        self.pub_odom = {b: self.create_publisher(Odometry, topics.odometry(b), qos(topics.TELEMETRY))
                         for b in ['payload'] + [f'uav{i}' for i in range(1, n + 1)]}
        self.odom_listened = {b: Listened(p) for b, p in self.pub_odom.items()}
        rate = self.params.odometry_rate
        self.odom_period_ns = round(1e9 / rate) if rate > 0.0 else 0
        self.odom_slot = None                       # the last period (or step) odometry went out in
        self.pubs.subscribe(Measurements, topics.MEASUREMENTS, self._on_measurements, q)
        for i in range(1, n + 1):
            self.pubs.subscribe(ThrustCommand, topics.thrust_command(i), self._on_thrust, q, raw=True)
        self.pending: list = []                     # measurements not yet stepped, oldest first
        self.thrusts: dict[int, dict] = {}          # stamp -> {uav index: ThrustCommand}
        self.step_k = 0
        self.last_stamp = None
        self.stamp_before = None                    # the stamp of the step before the last
        self.ahead_for = None                       # the last stamp whose thrusts ahead() took
        self.waiting_since = None
        self.readers = ReadersMatched(
            self, [(self.pub_team, expected_subscribers('team_state', n, self.graph.record))], 'the controllers',
            self.graph.discovery_timeout)
        self.create_timer(0.01, self._retry, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'{n} UAVs; frames from {topics.MEASUREMENTS}, the team state on {topics.TEAM_STATE}')

    def _on_thrust(self, data: bytes):
        cpu = time.thread_time()
        th = self.decoded(cv.decode_thrust_command, data, 'thrust command refused')
        if th is None:
            return
        self.times.spent('decode', cpu)
        self.thrusts.setdefault(th.stamp_ns, {})[th.uav_index] = th
        self._run()
        self._ahead()

    def _ahead(self):
        """Once every UAV's thrust of the last step is in and the next measurements are not,
        predict the next step's state now, while the plant integrates (``EstimatorStep.ahead``;
        the next stamp taken one period, as between the last two, after the last), unless that
        step is likely to bring a frame (``EstimatorStep.frame_due``)."""
        prev, before = self.last_stamp, self.stamp_before
        if self.pending or prev is None or before is None or self.ahead_for == prev:
            return
        got = self.thrusts.get(prev, {})
        if len(got) < self.n:
            return
        self.ahead_for = prev
        if self.core.frame_due(2 * prev - before):      # it would be redone after the frame's fusion
            return
        cpu = time.thread_time()
        self.core.ahead(2 * prev - before, [got[i] for i in sorted(got)])
        self.times.spent('math', cpu)

    def _on_measurements(self, msg: Measurements):
        cpu = time.thread_time()
        try:
            stamp, frames, status = cv.measurements_of(msg)
        except cv.DecodeError as exc:
            self.get_logger().error(f'{topics.MEASUREMENTS}: {exc}; frames dropped', throttle_duration_sec=1.0)
            stamp, frames, status = cv.ns_from_time(msg.header.stamp), [], list(msg.uav_status)
        self.times.spent('decode', cpu)
        self.crash.check(stamp)
        self.times.mark('state_rx', stamp)
        self.pending.append((stamp, frames, status))
        self._run()

    def _retry(self):
        self._run()

    def _run(self):
        while self.pending and self.readers():
            stamp, frames, status = self.pending[0]
            prev = self.last_stamp
            got = self.thrusts.get(prev, {}) if prev is not None else {}
            need = {i + 1 for i, s in enumerate(status) if s == ACTIVE} if prev is not None else set()
            if not need <= set(got):
                now = time.monotonic()
                self.waiting_since = self.waiting_since or now
                if self.graph.lockstep or now - self.waiting_since <= self.graph.peer_timeout:
                    return
            self.pending.pop(0)
            self.waiting_since = None
            cpu = time.thread_time()
            team = self.core.step(stamp, self.step_k, frames, status, [got[i] for i in sorted(got)])
            for s in [s for s in self.thrusts if prev is None or s <= prev]:
                del self.thrusts[s]
            self.last_stamp, self.stamp_before = stamp, prev
            self.step_k += 1
            cpu = self.times.spent('math', cpu)
            self.times.mark('cmd_tx', stamp)
            self.pub_team.publish(cv.encode_team_state(team))
            self._odometry(team)
            self.times.spent('publish', cpu)

    def _odometry(self, team):
        info = self.core.info
        slot = team.stamp_ns // self.odom_period_ns if self.odom_period_ns else team.step
        if slot == self.odom_slot or not any(listened() for listened in self.odom_listened.values()):
            return
        self.odom_slot = slot
        import numpy as np
        p = team.payload
        cov = np.zeros((6, 6))
        cov[:3, :3], cov[3:, 3:] = info['cov_x_L'], info['cov_R_L']
        tw = np.zeros((6, 6))
        tw[:3, :3], tw[3:, 3:] = info['cov_v_L'], info['cov_Omega_L']
        if self.odom_listened['payload']():
            self.pub_odom['payload'].publish(cv.odometry_msg(self.odom_type(), team.stamp_ns, 'payload', p.position,
                                                             p.orientation, p.velocity, p.angular_velocity, cov, tw))
        for i, c in enumerate(team.cables):
            b = f'uav{i + 1}'
            if self.odom_listened[b]():
                cp = np.zeros((6, 6))
                cp[:3, :3] = info['cov_uav_position'][i]
                self.pub_odom[b].publish(cv.odometry_msg(self.odom_type(), team.stamp_ns, b, c.uav_position,
                                                         (0.0, 0.0, 0.0, 1.0), c.uav_velocity, (0.0, 0.0, 0.0),
                                                         cp, np.zeros((6, 6))))

    def close(self):
        c = self.core
        self.get_logger().info(f'{self.step_k} steps; predicted ahead of their measurements: {c.ahead_used} used, '
                               f'{c.ahead_wasted} redone after a frame')
        super().close()


def main(args=None):
    return spin_node(EstimatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
