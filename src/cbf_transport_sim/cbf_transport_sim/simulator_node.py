"""The simulator node: the plant of ``plant.py`` behind the bridge contract (docs/bridge_contract.md).

Publishes ``/clock``, ``/payload/state``, ``/uavN/cable_state`` and ``/separations`` every
step, ``/plant/status`` every ``simulator.status_period`` of plant time and at once when a UAV
is stopped, a command is refused, a cable goes slack, a rogue publisher shows up or the run
ends; subscribes to ``/uavN/thrust_command``. Two modes:

* ``lockstep`` (default): step k+1 is integrated once a thrust stamped t_k has arrived from
  every active UAV, so results do not depend on CPU speed or scheduling. The step runs in the
  thrust callback that completes the set. A UAV whose command for the awaited step has not
  come within ``command_timeout`` wall seconds is stopped (zero thrust) and the run goes on
  without it; the status says so.
* ``realtime``: once every UAV has answered the state of t = 0 (one lockstep step, so every
  link works before the clock runs; at most ``discovery_timeout``), steps on a steady
  wall-clock timer, holding each UAV's last valid command;
  counts commands that arrive after their step (late) and steps integrated without a fresh
  command (missing); a UAV whose last valid command is older than ``command_timeout`` of plant
  time is stopped.

A command that holds NaN/inf, exceeds ``max_thrust`` or names a UAV that is not configured is
never integrated: it is counted, logged (throttled) and reported in ``/plant/status``; the UAV's
last valid command is held in its place.

Rogue publishers: the node subscribes only to the configured UAVs' thrust topics, so a
``/uav7/thrust_command`` of a 3-UAV run is never taken. Once a second (steady clock) it looks
at the ROS graph; a publisher on a ``/uav<k>/thrust_command`` with k not in 1..N is reported
(ERROR naming the topic and the publishing node, and in ``/plant/status.message`` for the rest
of the run, with the count of such topics) and ignored.

A lost UAV (``/plant/status.stopped_uavs`` lists it), as ``graph.uav_loss`` says: ``hold`` =
its thrust is zero from then on and its mass stays on its cable, hanging from the payload (a
heavy swinging load for the others); ``drop`` = its cable is released from the payload
(``Plant.release``: the payload goes on exactly as a team of the others; the released cable's
state is frozen, its tension reads 0, it leaves ``/separations``); ``hover`` = its own
autopilot's fail-safe carries its own weight (thrust ``m_i g e3``) and its cable stays on.
"""

from __future__ import annotations

import math
import re
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import GraphParams, expected_subscribers
from cbf_transport_common.ros import CountingPublishers, declare_config, qos, spin_node
from cbf_transport_common.separation import separations
from cbf_transport_common.steptimes import StepTimes
from cbf_transport_common.system import SystemParams
from cbf_transport_msgs.msg import PlantStatus, ThrustCommand

from .disturbances import disturbances_from_section
from .initial import InitialConditions
from .plant import Plant, PlantDiverged, PlantParams


class SimulatorNode(Node):
    def __init__(self):
        super().__init__('simulator')
        self.system = declare_config(self, SystemParams.from_section, 'system')
        self.params = declare_config(self, PlantParams.from_section, 'simulator')
        self.graph = declare_config(self, GraphParams.from_section, 'graph')
        n = self.system.n
        dist = declare_config(self, lambda s: disturbances_from_section(s, n), 'disturbances')
        init = declare_config(self, InitialConditions.from_section, 'initial')
        self.plant = Plant.from_params(self.system, self.params, dist, init.state(self.system),
                                       init.thrust(self.system))
        self.n = n
        self.lockstep = self.params.mode == 'lockstep'

        q_state, q_status = qos(topics.LOCKSTEP), qos(topics.STATUS)
        self.pubs = CountingPublishers(self)
        self.pub_clock = self.pubs.create(ClockMsg, topics.CLOCK_TOPIC, qos(topics.CLOCK))
        self.pub_payload = self.pubs.create(cv.PayloadState, topics.PAYLOAD_STATE, q_state)
        self.pub_cables = [self.pubs.create(cv.CableState, topics.cable_state(i), q_state)
                           for i in range(1, n + 1)]
        self.pub_sep = self.pubs.create(cv.Separations, topics.SEPARATIONS, q_status)
        self.pub_status = self.pubs.create(PlantStatus, topics.PLANT_STATUS, q_status)
        self.subs = [self.create_subscription(ThrustCommand, topics.thrust_command(i),
                                              lambda m, i=i: self._on_thrust(i, m), q_state)
                     for i in range(1, n + 1)]

        # command bookkeeping
        self.pending: dict[int, np.ndarray] = {}          # lockstep: commands for the awaited step
        self.held = np.zeros((n, 3))                      # last valid command of each UAV
        self.held_stamp = np.full(n, -1, dtype=np.int64)  # its stamp [ns]
        self.stopped: set[int] = set()
        self.rejected = self.late = self.missing = 0
        self.problem = ''
        self.times = StepTimes()          # per-step event times (cbf_bench's hop latencies)
        self.rt_gate = None               # real time: waits for every UAV's answer to t = 0
        self._status_key = None          # what /plant/status said last (changes go out at once)
        self.finished = False
        self.started = False
        self._wait_since = time.monotonic()

        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.gate = self.create_timer(0.02, self._gate, clock=self.steady)
        self.rogue: dict[str, list[str]] = {}
        self.create_timer(1.0, self._look_for_rogues, clock=self.steady)
        self.watchdog = None
        self.get_logger().info(
            f'{n} UAVs, {self.params.mode} at {self.params.control_rate:g} Hz with '
            f'{self.params.substeps} RK4 substeps, duration '
            f'{self.graph.duration or "unlimited"} s; waiting for the controllers')

    # -- start: wait until every subscriber of the first messages is matched -----------------
    def _ready(self) -> bool:
        rec = self.graph.record
        return (self.pub_payload.get_subscription_count() >= expected_subscribers('payload_state', self.n, rec)
                and all(p.get_subscription_count() >= expected_subscribers('cable_state', self.n, rec)
                        for p in self.pub_cables)
                and all(s.get_publisher_count() >= 1 for s in self.subs)
                and (not rec or self.pub_status.get_subscription_count() >= 1))

    def _gate(self):
        if self._ready():
            self.gate.cancel()
            self.started = True
            self.get_logger().info('every controller is connected: starting at t = 0')
            self._publish()
            self._wait_since = time.monotonic()
            if self.lockstep:
                self.watchdog = self.create_timer(0.1, self._watch_lockstep, clock=self.steady)
            else:
                # real time starts with one step in lockstep: the clock runs only once every
                # UAV has answered the state of t = 0 (so every link is proven first; a UAV
                # that has not will not get its allocator command for a while)
                self.rt_gate = self.create_timer(0.01, self._start_realtime, clock=self.steady)
        elif time.monotonic() - self._wait_since > self.graph.discovery_timeout:
            self.get_logger().error(
                f'controllers not connected after {self.graph.discovery_timeout:g} s '
                f'(payload subscribers {self.pub_payload.get_subscription_count()}, thrust publishers '
                f'{[s.get_publisher_count() for s in self.subs]}); still waiting',
                throttle_duration_sec=10.0)

    def _start_realtime(self):
        answered = all(self.held_stamp[j] >= 0 for j in range(self.n))
        waited = time.monotonic() - self._wait_since
        if not answered and waited <= self.graph.discovery_timeout:
            return
        self.rt_gate.cancel()
        if answered:
            self.get_logger().info(f'every UAV answered t = 0 after {waited:.2f} s: real time starts')
        else:
            silent = [j + 1 for j in range(self.n) if self.held_stamp[j] < 0]
            self.get_logger().error(f'UAV(s) {silent} did not answer t = 0 within discovery_timeout '
                                    f'{self.graph.discovery_timeout:g} s: real time starts without them')
        self.create_timer(self.params.control_period_ns * 1e-9, self._tick_realtime, clock=self.steady)

    def _look_for_rogues(self):
        for name, _ in self.get_topic_names_and_types():
            m = re.fullmatch(r'/uav(\d+)/thrust_command', name)
            if not m or 1 <= int(m.group(1)) <= self.n or name in self.rogue:
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue
            nodes = sorted({f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in pubs})
            self.rogue[name] = nodes
            self.get_logger().error(
                f'rogue publisher(s) {nodes} on {name}: UAV {m.group(1)} is not one of the {self.n} '
                'configured UAVs; its commands are ignored (not subscribed). Stop that node or fix '
                'system.attachment_points')

    # -- commands ----------------------------------------------------------------------------
    def _valid(self, i: int, msg: ThrustCommand) -> np.ndarray | None:
        u = cv.arr(msg.thrust)
        if msg.uav_index != i:
            return self._reject(f'thrust on {topics.thrust_command(i)} names uav_index {msg.uav_index}')
        if not self.params.thrust_acceptable(u):
            return self._reject(f'UAV {i}: thrust {u.tolist()} is not finite or exceeds '
                                f'max_thrust {self.params.max_thrust:g} N')
        return u

    def _reject(self, why: str):
        self.rejected += 1
        self.problem = f'refused: {why}; holding the last valid command'
        self.get_logger().error(self.problem, throttle_duration_sec=1.0)
        return None

    def _on_thrust(self, i: int, msg: ThrustCommand):
        if not self.started or self.finished:
            return
        stamp = cv.stamp_ns_of(msg)
        self.times.mark(f'thrust_rx_{i}', stamp)
        u = self._valid(i, msg)
        if i in self.stopped and self.lockstep:
            self.late += 1
            self.get_logger().warn(f'UAV {i} is stopped (it was lost): its command for '
                                   f't = {stamp * 1e-9:.3f} s is ignored', throttle_duration_sec=5.0)
            return
        if self.lockstep:
            if stamp != self.plant.stamp_ns:
                self.late += 1
                return
            self.pending[i] = self.held[i - 1] if u is None else u
            if u is not None:
                self.held[i - 1], self.held_stamp[i - 1] = u, stamp
            if all(j in self.pending or j in self.stopped for j in range(1, self.n + 1)):
                self._advance()
        else:
            if stamp < self.plant.stamp_ns:
                self.late += 1
            if u is not None and stamp >= self.held_stamp[i - 1]:
                self.held[i - 1], self.held_stamp[i - 1] = u, stamp
                if i not in self.plant.released:        # a released cable stays released
                    self.stopped.discard(i)

    def _watch_lockstep(self):
        waited = time.monotonic() - self._wait_since
        # the first answer may wait for the controllers' own discovery (discovery_timeout)
        limit = self.graph.lockstep_timeout if self.plant.steps else self.graph.discovery_timeout
        if self.finished or waited <= limit:
            return
        missing = [j for j in range(1, self.n + 1) if j not in self.pending and j not in self.stopped]
        if not missing:
            return
        self._stop(missing)
        self.problem = (f'UAV(s) {missing} sent no command for t = {self.plant.t:.3f} s within '
                        f'{limit:g} s: stopped (zero thrust) for the rest of the run')
        self.get_logger().error(self.problem)
        if len(self.stopped) == self.n:
            # nobody is left to answer: stepping on would only integrate a falling team, and
            # waiting would hang the run; end it, loudly
            self.problem = (f'plant stopped: every UAV is lost at t = {self.plant.t:.3f} s '
                            f'(none answered within {limit:g} s); if the machine is just slow, '
                            f'raise graph.lockstep_timeout')
            self.get_logger().fatal(self.problem)
            self.finished = True
            self._publish_status()
            return
        self._advance()

    def _stop(self, uavs) -> None:
        """Stop the lost UAVs as ``graph.uav_loss`` says (drop: release their cables)."""
        self.stopped.update(uavs)
        if self.graph.uav_loss == 'drop':
            for j in uavs:
                if j not in self.plant.released and len(self.plant.released) < self.n - 1:
                    self.plant.release(j)
                    self.get_logger().error(f'UAV {j}: cable released from the payload at t = '
                                            f'{self.plant.t:.3f} s (uav_loss: drop)')

    # -- stepping ------------------------------------------------------------------------------
    def _thrusts(self) -> np.ndarray:
        u = np.zeros((self.n, 3))
        for j in range(1, self.n + 1):
            if j in self.stopped:
                if self.graph.uav_loss == 'hover':
                    u[j - 1, 2] = self.system.uav_mass[j - 1] * self.system.gravity
                continue
            u[j - 1] = self.pending.get(j, self.held[j - 1]) if self.lockstep else self.held[j - 1]
        return u

    def _advance(self):
        u = self._thrusts()
        self.pending.clear()
        try:
            self.plant.step(u)
        except (PlantDiverged, ValueError) as exc:
            self.problem = f'plant stopped: {exc}'
            self.get_logger().fatal(self.problem)
            self.finished = True
            self._publish_status()
            return
        if self.plant.last_slack:
            self.get_logger().warn(f'slack cable at t = {self.plant.t:.3f} s (min tension '
                                   f'{self.plant.last_min_tension:.3f} N): the rigid-cable model '
                                   'does not hold', throttle_duration_sec=1.0)
        self._wait_since = time.monotonic()
        self._publish()
        if self.graph.duration and self.plant.t >= self.graph.duration - 1e-12:
            self.finished = True
            self.get_logger().info(f'reached the end of the run at t = {self.plant.t:.3f} s '
                                   f'({self.plant.steps} steps, {self.plant.slack_steps} slack)')
            self._publish_status()

    def _tick_realtime(self):
        if self.finished:
            return
        self.times.tick()
        for j in range(1, self.n + 1):
            if j in self.stopped:
                continue
            if self.held_stamp[j - 1] != self.plant.stamp_ns:
                self.missing += 1
            age = (self.plant.stamp_ns - self.held_stamp[j - 1]) * 1e-9
            if self.held_stamp[j - 1] >= 0 and age > self.params.command_timeout:
                self._stop([j])
                self.problem = f'UAV {j}: last command {age:.3f} s old: stopped ({self.graph.uav_loss})'
                self.get_logger().error(self.problem)
        self._advance()

    def close(self):
        self.pubs.write(self.graph.counts_dir)
        self.times.write(self.graph.counts_dir, self.get_fully_qualified_name())

    # -- outputs -------------------------------------------------------------------------------
    def _publish(self):
        payload, cables = self.plant.observe()
        stamp = self.plant.stamp_ns
        self.times.mark('state_tx', stamp)
        self.pub_clock.publish(ClockMsg(clock=cv.time_from_ns(stamp)))
        self.pub_payload.publish(cv.payload_state_to_msg(payload))
        for pub, c in zip(self.pub_cables, cables):
            pub.publish(cv.cable_state_to_msg(c))
        keep = [i for i in range(self.n) if i + 1 not in self.plant.released]
        pairs = separations(np.array([cables[i].uav_position for i in keep]),
                            self.plant.attachment_points_world()[keep], self.system.uav_size,
                            self.system.uav_thickness)
        if len(keep) < self.n:           # released UAVs have left: pairs among the others only
            pairs = [(keep[a - 1] + 1, keep[b - 1] + 1, d, kind) for a, b, d, kind in pairs]
        self.pub_sep.publish(cv.separations_to_msg(stamp, pairs))
        # /plant/status: every status_period of plant time, and at once when something changed
        key = (tuple(sorted(self.stopped)), self.rejected, self.problem, len(self.rogue),
               self.plant.slack_steps)
        every = max(1, round(self.params.status_period * self.params.control_rate))
        if key != self._status_key or self.plant.steps % every == 0:
            self._status_key = key
            self._publish_status()

    def _publish_status(self):
        m = PlantStatus()
        m.header.stamp = cv.time_from_ns(self.plant.stamp_ns)
        m.header.frame_id = cv.WORLD
        m.mode = PlantStatus.MODE_LOCKSTEP if self.lockstep else PlantStatus.MODE_REALTIME
        m.steps = self.plant.steps
        m.slack_steps = self.plant.slack_steps
        m.min_tension = self.plant.min_tension if math.isfinite(self.plant.min_tension) else 0.0
        m.rejected_commands, m.late_commands, m.missing_commands = self.rejected, self.late, self.missing
        m.stopped_uavs = sorted(self.stopped)
        note = self.problem
        if self.rogue:
            note = (note + '; ' if note else '') + (
                f'ignored rogue thrust publishers on {len(self.rogue)} topic(s): ' + ', '.join(
                    f'{t} ({", ".join(n)})' for t, n in sorted(self.rogue.items())))
        m.message = ('finished: ' if self.finished else '') + note
        self.pub_status.publish(m)


def main(args=None):
    return spin_node(SimulatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
