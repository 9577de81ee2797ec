"""The allocator node: payload controller and force split (``allocator.py``) on the graph.

Subscribes (bridge contract): ``/payload/state``, ``/uavN/cable_state``; from the UAV nodes:
``/uavN/thrust_command`` (their disturbance estimates, and whether their CBF row changed the
input: anti-windup). Publishes ``/uavN/allocator_command`` and
``/allocator/status``.

Step k runs once the payload state and every cable state stamped t_k are in and, in lockstep,
every UAV's thrust command of the previous step t_{k-1} (none at the first step); in
real time it uses the newest of those. The node computes in the subscription callback that
completes a step; before its first message it waits until every subscriber of its commands is
matched.

Faults (``graph`` section):

* A UAV is *lost* when the plant reports it in ``/plant/status.stopped_uavs``, or when the node
  waits on it for ``graph.peer_timeout`` wall seconds (lockstep: its thrust of the
  previous step is missing while the plant has already sent the next step; real time: no
  thrust from it for that long). A lost UAV is dropped from the feedback requirement
  and from the split (``Allocator.set_active``: the split over the remaining UAVs), gets no
  more commands, and is left out of ``AllocatorStatus.active_uavs``; ERROR in the log. With
  fewer than 3 UAVs left the attitude cannot be controlled: every step is SPLIT_DEGRADED (the
  remaining UAVs are asked to hold the payload's weight, vertical) and the log says so.
* A silent plant (no state for ``peer_timeout`` once running) is logged (throttled).
* Real time only: ``graph.link_delay`` / ``graph.link_drop`` emulate a slow / lossy link on
  the commands to the UAVs (a seeded RNG drops, a queue released by a steady 1 ms timer delays).
"""

from __future__ import annotations

import collections
import random
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import GraphParams, expected_subscribers
from cbf_transport_common.ros import CountingPublishers, declare_config, qos, spin_node
from cbf_transport_common.steptimes import StepTimes
from cbf_transport_common.sync import StepSync
from cbf_transport_common.system import SystemParams
from cbf_transport_msgs.msg import (AllocatorCommand, AllocatorStatus, CableState, PayloadState,
                                    PlantStatus, ThrustCommand)

from .allocator import Allocator
from .params import ControllerParams
from .trajectories import trajectory_from_section


class AllocatorNode(Node):
    def __init__(self):
        super().__init__('allocator')
        self.system = declare_config(self, SystemParams.from_section, 'system')
        self.params = declare_config(self, ControllerParams.from_section, 'controller')
        self.graph = declare_config(self, GraphParams.from_section, 'graph')
        trajectory = declare_config(
            self, lambda sec: trajectory_from_section(sec, self.system, self.params), 'trajectory')
        if getattr(trajectory, 'feasibility_note', None):
            self.get_logger().warning(trajectory.feasibility_note)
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
        self.sync = StepSync({'payload'} | {('cable', i) for i in range(1, n + 1)})
        self.times = StepTimes()          # per-step event times (cbf_bench's hop latencies)
        self.feedback = StepSync({('thrust', i) for i in range(1, n + 1)})
        self.latest: dict = {}          # newest feedback per slot (real time)
        self.prev_stamp: int | None = None
        self.prev_feedback: dict | None = None
        self.connected = False
        self.started_wait = time.monotonic()
        # fault handling
        self.active = list(range(1, n + 1))
        self.lost: dict[int, str] = {}
        now = time.monotonic()
        self.last_rx = {i: now for i in range(1, n + 1)}     # wall time of the newest feedback
        self.last_state_rx: float | None = None
        self.blocked_since: float | None = None               # lockstep: waiting on feedback
        self.create_subscription(PlantStatus, topics.PLANT_STATUS, self._on_plant_status,
                                 qos(topics.STATUS))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.rt_link = not self.graph.lockstep and (self.graph.link_delay > 0 or self.graph.link_drop > 0)
        self.rng = random.Random(self.graph.link_seed)
        self.link_queue: collections.deque = collections.deque()
        self.link_dropped = self.link_delayed = 0
        if self.rt_link:
            self.create_timer(0.001, self._release, clock=steady)
            self.get_logger().warn(f'emulated link to the UAVs: delay {self.graph.link_delay * 1e3:g} ms, '
                                   f'drop {self.graph.link_drop:.0%} (seed {self.graph.link_seed})')
        # retries while waiting for subscribers; on the steady clock: with use_sim_time the ROS
        # clock stands still until the plant steps, which it does only once we have answered
        self.create_timer(0.05, self._try_step, clock=steady)
        self.create_timer(0.1, self._watch, clock=steady)
        self.get_logger().info(f'{n} UAVs, variant {self.params.variant}, split '
                               f'{self.params.split.mode}, CBF {"on" if self.params.cbf.enabled else "off"}')

    def _put(self, msg, slot, convert):
        self.last_state_rx = time.monotonic()
        stamp = cv.stamp_ns_of(msg)
        self.times.mark_last('state_rx', stamp)
        if self.graph.duration and stamp >= round(self.graph.duration * 1e9):
            # the final state of the run: the plant will not step again, so it is not answered
            # (every run then ends with the same messages, whatever the shutdown timing)
            return
        self.sync.put(stamp, slot, convert(msg))
        self._try_step()

    def _feedback(self, msg, slot, convert):
        if slot[1] in self.lost:
            return
        value = convert(msg)
        self.last_rx[slot[1]] = time.monotonic()
        self.feedback.put(value.stamp_ns, slot, value)
        self.latest[slot] = value
        self._try_step()

    # -- faults --------------------------------------------------------------------------------
    def _on_plant_status(self, m: PlantStatus):
        gone = [int(j) for j in m.stopped_uavs if int(j) not in self.lost and 1 <= int(j) <= self.n]
        if gone:
            self._lose(gone, f'the plant stopped them ({m.message})')
            self._try_step()

    def _lose(self, uavs, why: str) -> None:
        for j in uavs:
            self.lost[j] = why
        self.active = [i for i in range(1, self.n + 1) if i not in self.lost]
        self.feedback.set_slots({('thrust', i) for i in self.active})
        for j in uavs:
            self.latest.pop(('thrust', j), None)
        ok = self.core.set_active(self.active)
        t = (self.prev_stamp or 0) * 1e-9
        self.get_logger().error(f'UAV(s) {sorted(uavs)} lost at t = {t:.3f} s: {why}; the split now uses '
                                f'UAVs {self.active}')
        if not ok:
            self.get_logger().error(
                f'only {len(self.active)} UAV(s) left ({self.active}): the payload attitude is '
                'uncontrollable with fewer than 3 cables; failing safe: SPLIT_DEGRADED, the remaining '
                'UAVs hold the payload weight (vertical). Land the system; it cannot track.')

    def _watch(self):
        # steady 10 Hz: silent UAVs (peer_timeout) and a silent plant
        if self.prev_stamp is None:
            return
        now = time.monotonic()
        limit = self.graph.peer_timeout
        if self.graph.lockstep:
            missing = self.feedback.missing() if self.sync.pending else set()
            if not missing:
                self.blocked_since = None
            elif self.blocked_since is None:
                self.blocked_since = now
            elif now - self.blocked_since > limit:
                silent = sorted({j for _, j in missing} - set(self.lost))
                if silent:
                    self._lose(silent, f'no thrust command for t = {self.prev_stamp * 1e-9:.3f} s '
                                       f'within graph.peer_timeout = {limit:g} s')
                    self.blocked_since = None
                    self._try_step()
        else:
            silent = [j for j in self.active if now - self.last_rx[j] > limit]
            if silent:
                self._lose(silent, f'no thrust command for more than graph.peer_timeout = {limit:g} s')
        if self.last_state_rx is not None and now - self.last_state_rx > limit:
            self.get_logger().error(f'the plant is silent: no state for {now - self.last_state_rx:.1f} s '
                                    f'(graph.peer_timeout {limit:g} s); nothing to compute',
                                    throttle_duration_sec=5.0)

    def _send(self, pub, msg):
        if not self.rt_link:
            pub.publish(msg)
            return
        if self.graph.link_drop > 0 and self.rng.random() < self.graph.link_drop:
            self.link_dropped += 1
            return
        if self.graph.link_delay > 0:
            self.link_delayed += 1
            self.link_queue.append((time.monotonic() + self.graph.link_delay, pub, msg))
        else:
            pub.publish(msg)

    def _release(self):
        now = time.monotonic()
        q = self.link_queue
        while q and q[0][0] <= now:
            _, pub, msg = q.popleft()
            pub.publish(msg)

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
        """The UAVs' thrust commands of the previous step (lockstep), or the newest (real time)."""
        if self.prev_stamp is None:
            return None, True
        if self.graph.lockstep:
            while True:
                got = self.feedback.pop_ready()
                if got is None:
                    return None, False
                stamp, fb = got
                if stamp == self.prev_stamp:
                    break
        else:
            fb = self.latest
            if any(('thrust', i) not in fb for i in self.active):
                return None, True
        return [fb[('thrust', i)] for i in self.active if ('thrust', i) in fb], True

    def _try_step(self):
        while self.sync.pending and self._ready_to_publish():
            if self.graph.lockstep:
                if self.prev_feedback is None:
                    thrusts, ok = self._feedback_for_previous()
                    if not ok:
                        return
                    self.prev_feedback = (thrusts,)
                got = self.sync.pop_ready()
            else:
                got = self.sync.pop_ready(in_order=False)
                self.prev_feedback = (self._feedback_for_previous()[0],)
            if got is None:
                return
            stamp, data = got
            if self.prev_stamp is None:       # silence is counted from the first step on
                self.last_rx = {i: time.monotonic() for i in self.last_rx}
            thrusts, = self.prev_feedback
            self.prev_feedback = None
            cables = [data[('cable', i)] for i in range(1, self.n + 1)]
            commands, status = self.core.step(data['payload'], cables, thrusts)
            self.times.mark('cmd_tx', stamp)
            for c in commands:
                self._send(self.pub_cmd[c.uav_index - 1], cv.allocator_command_to_msg(c))
            self.pub_status.publish(cv.allocator_status_to_msg(status))
            if status.split_status == status.SPLIT_DEGRADED:
                self.get_logger().error(f'SPLIT_DEGRADED at t = {stamp * 1e-9:.3f} s: UAVs {self.active} '
                                        'hold the payload weight; the attitude is not controlled',
                                        throttle_duration_sec=2.0)
            self.prev_stamp = stamp

    def close(self):
        if self.rt_link:
            self.get_logger().info(f'emulated link: {self.link_dropped} commands dropped, '
                                   f'{self.link_delayed} delayed, {len(self.link_queue)} still queued')
        self.pubs.write(self.graph.counts_dir)
        self.times.write(self.graph.counts_dir, self.get_fully_qualified_name())


def main(args=None):
    return spin_node(AllocatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
