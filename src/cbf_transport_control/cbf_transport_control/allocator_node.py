"""The allocator node: payload controller and force split (``allocator.py``) on the graph.

Subscribes (bridge contract): ``/payload/state``, ``/uavN/cable_state``; from the UAV nodes:
``/uavN/thrust_command`` (their disturbance estimates) and ``/uavN/safety_status`` (whether a
CBF constraint held a cable: anti-windup). Publishes ``/uavN/allocator_command`` and
``/allocator/status``.

Step k runs once the payload state and every cable state stamped t_k are in and, in lockstep,
every UAV's thrust and safety status of the previous step t_{k-1} (none at the first step); in
real time it uses the newest of those. The node computes in the subscription callback that
completes a step; before its first message it waits until every subscriber of its commands is
matched.
"""

from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import GraphParams, expected_subscribers
from cbf_transport_common.ros import CountingPublishers, declare_config, qos, spin_node
from cbf_transport_common.sync import StepSync
from cbf_transport_common.system import SystemParams
from cbf_transport_msgs.msg import (AllocatorCommand, AllocatorStatus, CableState, PayloadState,
                                    SafetyStatus, ThrustCommand)

from .allocator import Allocator
from .params import ControllerParams
from .trajectories import trajectory_from_section


class AllocatorNode(Node):
    def __init__(self):
        super().__init__('allocator')
        self.system = declare_config(self, SystemParams.from_section, 'system')
        self.params = declare_config(self, ControllerParams.from_section, 'controller')
        self.graph = declare_config(self, GraphParams.from_section, 'graph')
        trajectory = declare_config(self, trajectory_from_section, 'trajectory')
        self.core = Allocator(self.system, self.params, trajectory)
        n = self.n = self.system.n
        q = qos(topics.LOCKSTEP)
        self.pubs = CountingPublishers(self)
        self.pub_cmd = [self.pubs.create(AllocatorCommand, topics.allocator_command(i), q)
                        for i in range(1, n + 1)]
        self.pub_status = self.pubs.create(AllocatorStatus, topics.ALLOCATOR_STATUS, qos(topics.STATUS))
        self.create_subscription(PayloadState, topics.PAYLOAD_STATE,
                                 lambda m: self._put(m, 'payload', cv.payload_state_from_msg), q)
        for i in range(1, n + 1):
            self.create_subscription(CableState, topics.cable_state(i),
                                     lambda m, i=i: self._put(m, ('cable', i), cv.cable_state_from_msg), q)
            self.create_subscription(ThrustCommand, topics.thrust_command(i),
                                     lambda m, i=i: self._feedback(m, ('thrust', i), cv.thrust_command_from_msg), q)
            self.create_subscription(SafetyStatus, topics.safety_status(i),
                                     lambda m, i=i: self._feedback(m, ('safety', i), cv.safety_status_from_msg), q)
        self.sync = StepSync({'payload'} | {('cable', i) for i in range(1, n + 1)})
        self.feedback = StepSync({('thrust', i) for i in range(1, n + 1)} |
                                 {('safety', i) for i in range(1, n + 1)})
        self.latest: dict = {}          # newest feedback per slot (real time)
        self.prev_stamp: int | None = None
        self.prev_feedback: dict | None = None
        self.connected = False
        self.started_wait = time.monotonic()
        # retries while waiting for subscribers; on the steady clock: with use_sim_time the ROS
        # clock stands still until the plant steps, which it does only once we have answered
        self.create_timer(0.05, self._try_step, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'{n} UAVs, variant {self.params.variant}, split '
                               f'{self.params.split.mode}, CBF {"on" if self.params.cbf.enabled else "off"}')

    def _put(self, msg, slot, convert):
        self.sync.put(cv.stamp_ns_of(msg), slot, convert(msg))
        self._try_step()

    def _feedback(self, msg, slot, convert):
        value = convert(msg)
        self.feedback.put(value.stamp_ns, slot, value)
        self.latest[slot] = value
        self._try_step()

    def _ready_to_publish(self) -> bool:
        if self.connected:
            return True
        need = expected_subscribers('allocator_command', self.n, self.graph.record)
        self.connected = all(p.get_subscription_count() >= need for p in self.pub_cmd) and (
            not self.graph.record or self.pub_status.get_subscription_count() >= 1)
        if self.connected:
            self.get_logger().info(f'every UAV subscribed to its command after '
                                   f'{time.monotonic() - self.started_wait:.2f} s')
        elif time.monotonic() - self.started_wait > self.graph.discovery_timeout:
            self.get_logger().error('UAV nodes not subscribed to their commands yet',
                                    throttle_duration_sec=10.0)
        return self.connected

    def _feedback_for_previous(self):
        """The UAVs' thrust and safety of the previous step (lockstep), or the newest (real time)."""
        if self.prev_stamp is None:
            return None, None, True
        if self.graph.lockstep:
            while True:
                got = self.feedback.pop_ready()
                if got is None:
                    return None, None, False
                stamp, fb = got
                if stamp == self.prev_stamp:
                    break
        else:
            fb = self.latest
            if len(fb) < 2 * self.n:
                return None, None, True
        thrusts = [fb[('thrust', i)] for i in range(1, self.n + 1)]
        safety = [fb[('safety', i)] for i in range(1, self.n + 1)]
        return thrusts, safety, True

    def _try_step(self):
        while self.sync.pending and self._ready_to_publish():
            if self.graph.lockstep:
                if self.prev_feedback is None:
                    thrusts, safety, ok = self._feedback_for_previous()
                    if not ok:
                        return
                    self.prev_feedback = (thrusts, safety)
                got = self.sync.pop_ready()
            else:
                got = self.sync.pop_ready(in_order=False)
                self.prev_feedback = self._feedback_for_previous()[:2]
            if got is None:
                return
            stamp, data = got
            thrusts, safety = self.prev_feedback
            self.prev_feedback = None
            cables = [data[('cable', i)] for i in range(1, self.n + 1)]
            commands, status = self.core.step(data['payload'], cables, thrusts, safety)
            for pub, c in zip(self.pub_cmd, commands):
                pub.publish(cv.allocator_command_to_msg(c))
            self.pub_status.publish(cv.allocator_status_to_msg(status))
            self.prev_stamp = stamp

    def close(self):
        self.pubs.write(self.graph.counts_dir)


def main(args=None):
    return spin_node(AllocatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
