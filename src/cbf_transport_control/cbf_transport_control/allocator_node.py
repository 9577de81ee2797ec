"""The allocator node: payload controller and force split (``allocator.py``) on the graph.

Takes ``/team/state`` only (bridge contract: the payload, every cable, and what the plant applied
of each UAV's last command -- its disturbance estimate and CBF flag); publishes the commands of a
step on ``/uav<i>/allocator_command``, one message per UAV (``graph.command_layout: per_uav``), or
all in one ``TeamCommand`` on ``/team/allocator_command`` (``team``); and, as telemetry, ``/allocator/status`` (every
``graph.telemetry_decimation`` steps, only while something subscribes). Wire bytes both ways
(``conversions.py``). Each team state is one step, computed in its callback; before the first
command the node waits until every UAV (and the recorder, when there is one) has subscribed.

Live reference (``live_reference.py``): a path sent on ``/allocator/path`` (``PathSegments``) is
decided between two steps, at the last step computed (``Allocator.replace_reference``), and
answered on ``/allocator/path_status`` (``PathStatus``: accepted with the switch time, or
rejected with the reason; reliable, transient local). The subscription takes a message only
when a client sends one: nothing more per step.

Faults (``graph`` section):

* A UAV the plant marks lost in the team state (``status`` STOPPED or RELEASED) is dropped from
  the split (``Allocator.step`` re-splits over the remaining UAVs) and gets no more commands;
  ERROR in the log. With fewer than 3 UAVs left the attitude cannot be controlled: every step is
  SPLIT_DEGRADED (the remaining UAVs are asked to hold the payload's weight) and the log says so.
* A silent plant (no state for ``peer_timeout`` once running) is logged (throttled).
* Real time only: ``graph.link_delay`` / ``graph.link_drop`` emulate a slow / lossy link on the
  commands to the UAVs (a seeded RNG drops, a queue released by a steady 1 ms timer delays; in
  the team layout one message carries every UAV's command, so a drop or delay takes all).
"""

from __future__ import annotations

import collections
import random
import time

from rclpy.clock import Clock, ClockType

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import expected_subscribers, run_ended
from cbf_transport_common.ros import GraphNode, Listened, ReadersMatched, declare_config, qos, spin_node
from cbf_transport_msgs.msg import AllocatorCommand, AllocatorStatus, PathSegments, PathStatus, TeamCommand, TeamState

from .allocator import Allocator
from .params import ControllerParams
from .trajectories import trajectory_from_section


class AllocatorNode(GraphNode):
    def __init__(self):
        super().__init__('allocator')
        self.params = declare_config(self, ControllerParams.from_section, 'controller')
        self.last_stamp = -1                      # stamp of the newest team state [ns]
        trajectory = declare_config(
            self, lambda sec: trajectory_from_section(sec, self.system, self.params), 'trajectory')
        if getattr(trajectory, 'feasibility_note', None):
            self.get_logger().warning(trajectory.feasibility_note)
        self.core = Allocator(self.system, self.params, trajectory)
        n = self.n = self.system.n
        self.team_layout = self.graph.command_layout == 'team'
        if self.team_layout:
            self.pub_cmd = [self.pubs.create(TeamCommand, topics.TEAM_COMMAND, qos(topics.LOCKSTEP))]
        else:
            self.pub_cmd = [self.pubs.create(AllocatorCommand, topics.allocator_command(i), qos(topics.LOCKSTEP))
                            for i in range(1, n + 1)]
        self.pub_status = self.pubs.create(AllocatorStatus, topics.ALLOCATOR_STATUS, qos(topics.TELEMETRY))
        self.status_listened = Listened(self.pub_status)
        self.pubs.subscribe(TeamState, topics.TEAM_STATE, self._on_team, qos(topics.LOCKSTEP), raw=True)
        self.pub_path_status = self.pubs.create(PathStatus, topics.PATH_STATUS, qos(topics.STATUS))
        self.pubs.subscribe(PathSegments, topics.PATH, self._on_path, qos(topics.PATH_QOS))
        self.readers = ReadersMatched(
            self, [(p, expected_subscribers('team_command' if self.team_layout else 'allocator_command', n,
                                            self.graph.record)) for p in self.pub_cmd]
            + ([(self.pub_status, 1)] if self.graph.record else []), 'every UAV', self.graph.discovery_timeout)
        self.waiting: bytes | None = None      # a team state that came before the subscriptions
        self.last_state_rx: float | None = None
        self.active = list(range(1, n + 1))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.rt_link = not self.graph.lockstep and (self.graph.link_delay > 0 or self.graph.link_drop > 0)
        self.rng = random.Random(self.graph.link_seed)
        self.link_queue: collections.deque = collections.deque()
        self.link_dropped = self.link_delayed = 0
        if self.rt_link:
            self.create_timer(0.001, self._release, clock=steady)
            self.get_logger().warn(f'emulated link to the UAVs: delay {self.graph.link_delay * 1e3:g} ms, '
                                   f'drop {self.graph.link_drop:.0%} (seed {self.graph.link_seed})')
        self.create_timer(0.05, self._retry, clock=steady)
        self.create_timer(0.1, self._watch, clock=steady)
        self.get_logger().info(f'{n} UAVs, variant {self.params.variant}, split '
                               f'{self.params.split.mode}, CBF {"on" if self.params.cbf.enabled else "off"}')

    def _on_team(self, data: bytes):
        now = time.monotonic()
        self.last_state_rx = now
        stamp = cv.stamp_ns_of_bytes(data)
        self.crash.check(stamp)                   # faults.kill: before it is answered
        self.last_stamp = stamp
        self.times.mark('state_rx', stamp, now)
        if self.graph.duration and stamp >= round(self.graph.duration * 1e9):
            # the final state of the run: the plant will not step again, so it is not answered
            # (every run then ends with the same messages, whatever the shutdown timing)
            return
        if not self.readers():
            self.waiting = data
            return
        self._step(data)

    def _on_path(self, msg: PathSegments):
        answer = self.core.replace_reference(cv.path_request_of(msg))
        self.pub_path_status.publish(cv.path_status_msg(answer))
        if answer.accepted:
            self.get_logger().info(
                f'path {answer.id} accepted: switch at t = {answer.switch_ns * 1e-9:.3f} s, on the path from '
                f't = {answer.path_start_ns * 1e-9:.3f} to {answer.path_end_ns * 1e-9:.3f} s; {answer.reason}')
        else:
            self.get_logger().warning(f'path {answer.id} rejected: {answer.reason}')

    def _retry(self):
        if self.waiting is not None and self.readers():
            data, self.waiting = self.waiting, None
            self._step(data)

    def _step(self, data: bytes):
        cpu = time.thread_time()
        team = self.decoded(cv.decode_team_state, data, topics.TEAM_STATE, 'step skipped')
        if team is None:
            return
        cpu = self.times.spent('decode', cpu)
        commands, status = self.core.step(team)
        cpu = self.times.spent('math', cpu)
        self.times.mark('cmd_tx', team.stamp_ns)
        if self.team_layout:
            self._send(self.pub_cmd[0], cv.encode_team_command(team.stamp_ns, commands))
        else:
            for c in commands:
                self._send(self.pub_cmd[c.uav_index - 1], cv.encode_allocator_command(c))
        if team.step % self.graph.telemetry_decimation == 0 and self.status_listened():
            self.pub_status.publish(cv.encode_allocator_status(status))
        self.times.spent('publish', cpu)
        if self.core.active != self.active:
            gone = sorted(set(self.active) - set(self.core.active))
            self.active = list(self.core.active)
            self.get_logger().error(f'UAV(s) {gone} lost at t = {team.t:.3f} s (the plant says so): '
                                    f'the split now uses UAVs {self.active}')
            if len(self.active) < 3:
                self.get_logger().error(
                    f'only {len(self.active)} UAV(s) left ({self.active}): the payload attitude is '
                    'uncontrollable with fewer than 3 cables; failing safe: SPLIT_DEGRADED, the '
                    'remaining UAVs hold the payload weight (vertical). Land the system; it cannot track.')
        if status.split_status == status.SPLIT_DEGRADED:
            self.get_logger().error(f'SPLIT_DEGRADED at t = {team.t:.3f} s: UAVs {self.active} '
                                    'hold the payload weight; the attitude is not controlled',
                                    throttle_duration_sec=2.0)

    def _watch(self):
        now = time.monotonic()
        limit = self.graph.peer_timeout
        if self.last_state_rx is not None and now - self.last_state_rx > limit and not run_ended(self.graph, self.last_stamp):
            self.get_logger().error(f'the plant is silent: no state for {now - self.last_state_rx:.1f} s '
                                    f'(graph.peer_timeout {limit:g} s); nothing to compute',
                                    throttle_duration_sec=5.0)

    def _send(self, pub, data: bytes):
        if not self.rt_link:
            pub.publish(data)
            return
        if self.graph.link_drop > 0 and self.rng.random() < self.graph.link_drop:
            self.link_dropped += 1
            return
        if self.graph.link_delay > 0:
            self.link_delayed += 1
            self.link_queue.append((time.monotonic() + self.graph.link_delay, pub, data))
        else:
            pub.publish(data)

    def _release(self):
        now = time.monotonic()
        q = self.link_queue
        while q and q[0][0] <= now:
            _, pub, data = q.popleft()
            pub.publish(data)

    def close(self):
        if self.rt_link:
            self.get_logger().info(f'emulated link: {self.link_dropped} commands dropped, '
                                   f'{self.link_delayed} delayed, {len(self.link_queue)} still queued')
        super().close()


def main(args=None):
    return spin_node(AllocatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
