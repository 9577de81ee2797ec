"""One UAV's node: its cable-direction controller and conic-CBF QP (``uav_controller.py``).

Run once per vehicle in the namespace ``/uav<i>`` with parameter ``uav.index = i``. Takes
``/team/state`` (bridge contract) and its own ``allocator_command`` (or its element of the
team's ``/team/allocator_command``, ``graph.command_layout: team``); publishes ``thrust_command``
(the thrust u_i, its disturbance estimate and CBF flag), and, as telemetry, ``safety_status``
(every ``graph.telemetry_decimation`` steps, only while something subscribes). Wire bytes both
ways (``conversions.py``). Lockstep: the step of stamp t_k runs once both inputs of t_k are in.
Real time: each new team state runs a step with the newest allocator command (a zero-order hold
of the command; the thrust carries the state's stamp); the very first state waits for the first
command.

Stale or bad inputs (the documented safe input, ``UavController.hold``: hold on the current
cable geometry, status QP_SAFE_HOLD, ERROR in the log):

* lockstep: the state of a step is in but its allocator command has not come within
  ``graph.peer_timeout`` wall seconds: the allocator is declared silent and this and every
  following step without a command is answered with the hold input at once (the plant keeps
  stepping); a command that arrives again resumes normal control;
* real time: the newest command was received more than ``graph.peer_timeout`` ago, or none
  has come within ``peer_timeout / 2`` of the first state (until then the first state waits
  for the first command, as in lockstep: the plant starts its clock only once every UAV
  answered; half, so the answer comes before the allocator would declare this UAV silent);
* NaN/inf in any input: ``UavController.step`` sends its safe hold (unchanged).
* a silent plant (no state for ``peer_timeout`` once running) is logged (throttled).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import expected_subscribers, run_ended
from cbf_transport_common.ros import GraphNode, Listened, ReadersMatched, declare_config, qos, spin_node
from cbf_transport_common.schema import Schema, spec
from cbf_transport_common.sync import StepSync
from cbf_transport_common.validation import ConfigError
from cbf_transport_msgs.msg import AllocatorCommand, SafetyStatus, TeamCommand, TeamState, ThrustCommand

from .params import ControllerParams
from .uav_controller import UavController


@dataclass(frozen=True)
class UavKeys(Schema):
    """The ``uav`` section of a UAV node's parameters."""

    index: int = spec(1, lo=1, what="this UAV's 1-based index; its topics are /uav<index>/...")


class UavNode(GraphNode):
    def __init__(self):
        super().__init__('uav_controller')
        self.params = declare_config(self, ControllerParams.from_section, 'controller')
        self.last_stamp = -1                      # stamp of the newest team state [ns]
        self.waited_first = False                 # real time: said once that the first command is awaited
        self.index = i = declare_config(self, UavKeys.from_section, 'uav').index
        if i > self.system.n:
            raise ConfigError(f'node {self.get_fully_qualified_name()}: uav.index {i} > the '
                              f'{self.system.n} UAVs of system.attachment_points')
        self.core = UavController(i, self.system, self.params)
        q = qos(topics.LOCKSTEP)
        self.pub_thrust = self.pubs.create(ThrustCommand, topics.thrust_command(i), q)
        self.pub_safety = self.pubs.create(SafetyStatus, topics.safety_status(i), qos(topics.TELEMETRY))
        self.safety_listened = Listened(self.pub_safety)
        self.pubs.subscribe(TeamState, topics.TEAM_STATE,
                                 lambda m: self._put(m, 'state', self._decode_state), q, raw=True)
        if self.graph.command_layout == 'team':
            # a message without this UAV's element (the allocator no longer commands it) is skipped
            self.pubs.subscribe(TeamCommand, topics.TEAM_COMMAND,
                                lambda m: self._put(m, 'command', lambda d: cv.command_for(d, i)), q, raw=True)
        else:
            self.pubs.subscribe(AllocatorCommand, topics.allocator_command(i),
                                lambda m: self._put(m, 'command', cv.decode_allocator_command), q, raw=True)
        self.lockstep = self.graph.lockstep
        self.sync = StepSync({'state', 'command'} if self.lockstep else {'state'})
        rec = self.graph.record
        self.readers = ReadersMatched(
            self, [(self.pub_thrust, expected_subscribers('thrust_command', self.system.n, rec, self.graph.estimator)),
                   (self.pub_safety, expected_subscribers('safety_status', self.system.n, rec))],
            'the plant and the allocator', self.graph.discovery_timeout)
        self.command = None                 # newest allocator command (real time)
        self.command_rx: float | None = None
        self.first_seen: dict[int, float] = {}   # lockstep: wall time a stamp's state came in
        self.stale = False                  # the allocator is silent: answering with the hold
        self.holds = 0
        self.last_state_rx: float | None = None
        self.first_state_rx: float | None = None
        # retries while waiting for subscribers; on the steady clock: with use_sim_time the ROS
        # clock stands still until the plant steps, which it does only once we have answered
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._try_step, clock=steady)
        self.create_timer(0.05, self._watch, clock=steady)
        self.get_logger().info(f'UAV {i}: variant {self.params.variant}, CBF '
                               f'{"on" if self.params.cbf.enabled else "off"}')

    def _decode_state(self, data: bytes):
        """The team state -> (payload, this UAV's cable, the step k)."""
        team = cv.decode_team_state(data)
        cable = team.cables[self.index - 1]
        if cable.uav_index != self.index:
            raise cv.DecodeError(f'team state element {self.index} is UAV {cable.uav_index}')
        return team.payload, cable, team.step

    def _put(self, data: bytes, slot, convert):
        stamp = cv.stamp_ns_of_bytes(data)
        self.crash.check(stamp)                   # faults.kill: before it is answered
        now = time.monotonic()
        cpu = time.thread_time()
        value = self.decoded(convert, data, f'UAV {self.index}: {slot} message refused')
        if value is None:
            return
        self.times.spent('decode', cpu)
        if slot == 'command':
            self.times.mark('cmd_rx', stamp, now)
            first = self.command is None
            self.command, self.command_rx = value, now
            if self.stale:
                self.stale = False
                self.get_logger().warn(f'UAV {self.index}: allocator commands again (t = {stamp * 1e-9:.3f} s): '
                                       'normal control resumes')
            if not self.lockstep:
                if first:
                    self._try_step()      # the state that waited for this first command
                return
        else:
            self.last_state_rx = now
            self.last_stamp = stamp
            if self.first_state_rx is None:
                self.first_state_rx = now
            if self.lockstep:
                if run_ended(self.graph, stamp):
                    # the run's last state: the allocator does not answer it (the plant will not
                    # step again), so it is not waited on either (a slow shutdown is not a fault)
                    return
                self.first_seen.setdefault(stamp, now)
        self.sync.put(stamp, slot, value)
        self._try_step()

    def _watch(self):
        # steady 20 Hz: in lockstep, a state without its command for peer_timeout -> stale
        now = time.monotonic()
        limit = self.graph.peer_timeout
        if self.lockstep and not self.stale and self.sync.pending and self.readers.matched:
            stamp = min(self.sync.pending)
            d = self.sync.pending[stamp]
            if 'command' not in d and 'state' in d and \
                    now - self.first_seen.get(stamp, now) > limit:
                self.stale = True
                self.get_logger().error(
                    f'UAV {self.index}: no allocator command for t = {stamp * 1e-9:.3f} s within '
                    f'graph.peer_timeout = {limit:g} s: the allocator is silent; sending the safe '
                    'hold (current cable geometry) until it commands again')
                self._try_step()
        if self.last_state_rx is not None and now - self.last_state_rx > limit and not run_ended(self.graph, self.last_stamp):
            self.get_logger().error(f'UAV {self.index}: the plant is silent: no state for '
                                    f'{now - self.last_state_rx:.1f} s (graph.peer_timeout {limit:g} s)',
                                    throttle_duration_sec=5.0)

    def _hold(self, stamp, cable, why):
        self.holds += 1
        self.get_logger().error(f'UAV {self.index}: {why}: safe hold at t = {stamp * 1e-9:.3f} s '
                                f'({self.holds} steps so far)', throttle_duration_sec=2.0)
        return self.core.hold(stamp, cable)

    def _try_step(self):
        if not self.lockstep and self.command is None and self.first_state_rx is not None and \
                time.monotonic() - self.first_state_rx <= 0.5 * self.graph.peer_timeout:
            return          # real time: the first state waits for the first command (as in lockstep)
        while self.sync.pending and self.readers():
            got = self.sync.pop_ready(in_order=self.lockstep)
            if got is None and self.lockstep and self.stale:
                stamp = min(self.sync.pending)
                d = self.sync.pending[stamp]
                if 'state' in d:
                    self.sync.pending.pop(stamp)
                    self.sync.last_done = stamp
                    got = (stamp, d)
            if got is None:
                return
            stamp, d = got
            cpu = time.thread_time()
            self.first_seen.pop(stamp, None)
            payload, cable, step = d['state']
            if self.lockstep:
                if 'command' in d:
                    thrust, safety = self.core.step(payload, cable, d['command'])
                else:
                    thrust, safety = self._hold(stamp, cable, 'allocator silent')
            elif self.command is None:
                # real time, the start: the allocator's first command is on its way (a normal state)
                if not self.waited_first:
                    self.waited_first = True
                    self.get_logger().info(f'UAV {self.index}: waiting for the allocator\'s first command: '
                                           f'holding the cable geometry until it comes (t = {stamp * 1e-9:.3f} s)')
                thrust, safety = self.core.hold(stamp, cable)
            elif time.monotonic() - self.command_rx > self.graph.peer_timeout:
                age = f'newest command {time.monotonic() - self.command_rx:.2f} s old'
                thrust, safety = self._hold(stamp, cable, f'stale allocator command ({age})')
            else:
                cmd = dataclasses.replace(self.command, stamp_ns=stamp)
                thrust, safety = self.core.step(payload, cable, cmd)
            cpu = self.times.spent('math', cpu)
            self.times.mark('thrust_tx', stamp)
            self.pub_thrust.publish(cv.encode_thrust_command(thrust))
            if step % self.graph.telemetry_decimation == 0 and self.safety_listened():
                self.pub_safety.publish(cv.encode_safety_status(safety))
            self.times.spent('publish', cpu)


def main(args=None):
    return spin_node(UavNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
