"""One UAV's node: its cable-direction controller and conic-CBF QP (``uav_controller.py``).

Run once per vehicle in the namespace ``/uav<i>`` with parameter ``uav.index = i``. Subscribes
to ``/payload/state`` and its own ``cable_state`` (bridge contract) and ``allocator_command``;
publishes ``thrust_command`` (the thrust u_i and its disturbance estimate) and
``safety_status``. The step of stamp t_k runs once all three inputs of t_k are in.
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
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_msgs.msg import (AllocatorCommand, CableState, PayloadState, SafetyStatus,
                                    ThrustCommand)

from .params import ControllerParams
from .uav_controller import UavController


def read_uav(sec: Section) -> int:
    i = sec.int('index', 1, lo=1, what="this UAV's 1-based index; its topics are /uav<index>/...")
    sec.finish()
    return i


class UavNode(Node):
    def __init__(self):
        super().__init__('uav_controller')
        self.system = declare_config(self, SystemParams.from_section, 'system')
        self.params = declare_config(self, ControllerParams.from_section, 'controller')
        self.graph = declare_config(self, GraphParams.from_section, 'graph')
        self.index = i = declare_config(self, read_uav, 'uav')
        if i > self.system.n:
            raise ConfigError(f'node {self.get_fully_qualified_name()}: uav.index {i} > the '
                              f'{self.system.n} UAVs of system.attachment_points')
        self.core = UavController(i, self.system, self.params)
        q = qos(topics.LOCKSTEP)
        self.pubs = CountingPublishers(self)
        self.pub_thrust = self.pubs.create(ThrustCommand, topics.thrust_command(i), q)
        self.pub_safety = self.pubs.create(SafetyStatus, topics.safety_status(i), q)
        self.create_subscription(PayloadState, topics.PAYLOAD_STATE,
                                 lambda m: self._put(m, 'payload', cv.payload_state_from_msg), q)
        self.create_subscription(CableState, topics.cable_state(i),
                                 lambda m: self._put(m, 'cable', cv.cable_state_from_msg), q)
        self.create_subscription(AllocatorCommand, topics.allocator_command(i),
                                 lambda m: self._put(m, 'command', cv.allocator_command_from_msg), q)
        self.sync = StepSync({'payload', 'cable', 'command'})
        self.connected = False
        self.started_wait = time.monotonic()
        # retries while waiting for subscribers; on the steady clock: with use_sim_time the ROS
        # clock stands still until the plant steps, which it does only once we have answered
        self.create_timer(0.05, self._try_step, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'UAV {i}: variant {self.params.variant}, CBF '
                               f'{"on" if self.params.cbf.enabled else "off"}')

    def _put(self, msg, slot, convert):
        self.sync.put(cv.stamp_ns_of(msg), slot, convert(msg))
        self._try_step()

    def _ready_to_publish(self) -> bool:
        if not self.connected:
            rec = self.graph.record
            self.connected = (
                self.pub_thrust.get_subscription_count() >= expected_subscribers('thrust_command', self.system.n, rec)
                and self.pub_safety.get_subscription_count() >= expected_subscribers('safety_status', self.system.n, rec))
            if self.connected:
                self.get_logger().info(f'plant and allocator subscribed after '
                                       f'{time.monotonic() - self.started_wait:.2f} s')
            elif time.monotonic() - self.started_wait > self.graph.discovery_timeout:
                self.get_logger().error('plant or allocator not subscribed to this UAV yet',
                                        throttle_duration_sec=10.0)
        return self.connected

    def _try_step(self):
        while self.sync.pending and self._ready_to_publish():
            got = self.sync.pop_ready(in_order=self.graph.lockstep)
            if got is None:
                return
            _, d = got
            thrust, safety = self.core.step(d['payload'], d['cable'], d['command'])
            self.pub_thrust.publish(cv.thrust_command_to_msg(thrust))
            self.pub_safety.publish(cv.safety_status_to_msg(safety))

    def close(self):
        self.pubs.write(self.graph.counts_dir)


def main(args=None):
    return spin_node(UavNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
