"""The plant side of the bridge contract (docs/bridge_contract.md) for any plant object.

:class:`PlantNode` serves a plant with the interface of ``plant.Plant`` (``from_params``,
``step(u)``, ``observe()``, ``stamp_ns``, ``t``, ``steps``, ``release(i)``, ``released``,
``last_slack``, ``last_min_tension``, ``slack_steps``, ``min_tension``; optional: ``contact_steps``
(control periods with a contact), ``last_contacts`` (the contacts of the last period, printable),
``contact_summary()`` (a line for ``/plant/status.message``, '' while there was no contact) and
``slack_is_modelled`` (True when a slack cable is a state of the model rather than a failure of
it)): the simulator node is this class with the project's plant; another plant (MuJoCo) or a
bridge written in Python reuses it unchanged. ``sections`` names further config sections the
plant reads (``{'mujoco': MujocoParams.from_section}``): each is declared as ROS parameters and
its params object passed to ``make_plant`` as the keyword of the section's name.

Every control step it publishes one ``/team/state`` (payload, every cable and UAV, and what it
applied of each UAV's last command: its stamp, disturbance estimate and CBF flag); it takes
``/uav<i>/thrust_command``. Both as wire bytes (``conversions.py``). Telemetry, only while
something subscribes and every ``graph.telemetry_decimation`` steps: ``/clock`` and
``/separations``. ``/viz/team_state`` (the same bytes as ``/team/state``, for the live 3D view;
best effort, not counted: nothing records it) every ``round(control_rate / graph.viz_rate)``
steps, only while something subscribes (with ``graph.visualizer`` the first step waits for that
subscriber). ``/plant/status`` every ``simulator.status_period`` of plant time and at once
on a change (its ``state``: WAITING, RUNNING, FINISHED, ALL_LOST, FAILED, STOPPED).

* ``lockstep`` (default): step k+1 is integrated once a thrust stamped t_k has arrived from
  every active UAV (in the callback that completes the set), so results do not depend on CPU
  speed. A UAV whose command for the awaited step has not come within
  ``graph.lockstep_timeout`` wall seconds (``discovery_timeout`` for the first) is lost.
* ``realtime``: once every UAV has answered the state of t = 0 (one lockstep step, so every
  link is proven before the clock runs; at most ``discovery_timeout``), steps on a steady
  wall-clock timer, applying each UAV's newest valid command; counts late and missing commands;
  a UAV whose newest valid command is older than ``simulator.command_timeout`` of plant time is
  lost.

A command that holds NaN/inf, exceeds ``max_thrust`` or names another UAV than its topic is never
applied: it is counted, logged (throttled) and reported in ``/plant/status``; the UAV's last valid
command is held. Rogue publishers on ``/uav<k>/thrust_command`` with k outside 1..N are reported
(a graph scan once a second) and ignored (never subscribed).

A lost UAV is marked in the team state (``status``) and ``/plant/status.stopped_uavs``; then, as
``graph.uav_loss`` says: ``hold`` = its thrust is zero and its mass hangs on its cable; ``drop``
= its cable is released (``plant.release``; status RELEASED, its state frozen); ``hover`` = its
own autopilot carries its weight (``m_i g e3``), the cable stays on.
"""

from __future__ import annotations

import math
import re
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import expected_subscribers
from cbf_transport_common.ros import GraphNode, Listened, declare_config, qos
from cbf_transport_common.separation import team_separations
from cbf_transport_common.states import ACTIVE, STOPPED, TeamState, UavFeedback
from cbf_transport_msgs.msg import Measurements, PlantStatus, Separations, ThrustCommand
from cbf_transport_msgs.msg import TeamState as TeamStateMsg

from .actuators import ActuatorParams
from .disturbances import disturbances_from_section
from .initial import InitialConditions
from .plant import PlantDiverged, PlantParams
from .sensors import SensorParams


class PlantNode(GraphNode):
    """The contract around ``make_plant(system, params, disturbances, state0, thrust0)``."""

    def __init__(self, name: str, make_plant, what: str = 'the rigid-cable model', sections: dict | None = None):
        super().__init__(name)
        self.params = declare_config(self, PlantParams.from_section, 'simulator')
        n = self.n = self.system.n
        dist = declare_config(self, lambda s: disturbances_from_section(s, n), 'disturbances')
        init = declare_config(self, InitialConditions.from_section, 'initial')
        extra = {sec: declare_config(self, reader, sec) for sec, reader in (sections or {}).items()}
        extra['actuators'] = declare_config(self, ActuatorParams.from_section, 'actuators')
        sensors = declare_config(self, SensorParams.from_section, 'sensors')
        if sensors.enabled:
            extra['sensors'] = sensors
        self.plant = make_plant(self.system, self.params, dist, init.state(self.system),
                                init.thrust(self.system), **extra)
        # with sensors the controllers read the estimator's team state: the plant's own goes to
        # the recorder on /plant/true_state, and the frames to the estimator
        self.sensing = sensors.enabled
        self.what = what
        self.lockstep = self.params.mode == 'lockstep'

        self.pub_team = self.pubs.create(TeamStateMsg, topics.TRUE_STATE if self.sensing else topics.TEAM_STATE,
                                         qos(topics.LOCKSTEP))
        self.pub_meas = self.pubs.create(Measurements, topics.MEASUREMENTS, qos(topics.LOCKSTEP)) if self.sensing else None
        self.pub_clock = self.pubs.create(ClockMsg, topics.CLOCK_TOPIC, qos(topics.CLOCK))
        self.pub_sep = self.pubs.create(Separations, topics.SEPARATIONS, qos(topics.TELEMETRY))
        self.pub_status = self.pubs.create(PlantStatus, topics.PLANT_STATUS, qos(topics.STATUS))
        self.clock_listened, self.sep_listened = Listened(self.pub_clock), Listened(self.pub_sep)
        self.pub_viz = self.create_publisher(TeamStateMsg, topics.VIZ_TEAM_STATE, qos(topics.VIZ))
        self.viz_listened = Listened(self.pub_viz)
        rate = self.graph.viz_rate
        self.viz_every = max(1, round(self.params.control_rate / rate)) if rate > 0 else 0
        self.subs = [self.pubs.subscribe(ThrustCommand, topics.thrust_command(i),
                                         lambda m, i=i: self._on_thrust(i, m), qos(topics.LOCKSTEP), raw=True)
                     for i in range(1, n + 1)]

        self.pending: dict[int, object] = {}              # lockstep: commands for the awaited step
        self.held = np.zeros((n, 3))                      # last valid command of each UAV
        self.feedback = [UavFeedback(i, False, 0, np.zeros(3), False) for i in range(1, n + 1)]
        self.applied = list(self.feedback)                # what the last step applied
        self.stopped: set[int] = set()
        self.rejected = self.late = self.missing = 0
        self.problem = ''
        self.state = PlantStatus.STATE_WAITING
        self.rt_gate = None
        self._status_key = None
        self._wait_since = time.monotonic()

        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.gate = self.create_timer(0.02, self._gate, clock=self.steady)
        self.rogue: dict[str, list[str]] = {}
        self.create_timer(1.0, self._rogue_timer, clock=self.steady)
        self.watchdog = None
        self.get_logger().info(
            f'{n} UAVs, {self.params.mode} at {self.params.control_rate:g} Hz with '
            f'{self.params.substeps} substeps, duration {self.graph.duration or "unlimited"} s; '
            'waiting for the controllers')

    @property
    def finished(self) -> bool:
        return self.state not in (PlantStatus.STATE_WAITING, PlantStatus.STATE_RUNNING)

    # -- start: wait until every subscriber of the first messages is matched -----------------
    def _ready(self) -> bool:
        rec = self.graph.record
        team = (self.pub_team.get_subscription_count() >= (1 if rec else 0)
                and self.pub_meas.get_subscription_count() >= 1 + (1 if rec else 0)) if self.sensing else (
            self.pub_team.get_subscription_count() >= expected_subscribers('team_state', self.n, rec))
        return (team
                and all(s.get_publisher_count() >= 1 for s in self.subs)
                and (not rec or self.pub_status.get_subscription_count() >= 1)
                and (not (self.graph.visualizer and self.viz_every)
                     or self.pub_viz.get_subscription_count() >= 1))

    def _gate(self):
        if self._ready():
            self.gate.cancel()
            self.state = PlantStatus.STATE_RUNNING
            self.get_logger().info('every controller is connected: starting at t = 0')
            self._look_for_rogues()
            self._publish()
            self._wait_since = time.monotonic()
            if self.lockstep:
                self.watchdog = self.create_timer(0.1, self._watch_lockstep, clock=self.steady)
            else:
                self.rt_gate = self.create_timer(0.01, self._start_realtime, clock=self.steady)
        elif time.monotonic() - self._wait_since > self.graph.discovery_timeout:
            self.get_logger().error(
                f'controllers not connected after {self.graph.discovery_timeout:g} s (team state '
                f'subscribers {self.pub_team.get_subscription_count()}, thrust publishers '
                f'{[s.get_publisher_count() for s in self.subs]}); still waiting',
                throttle_duration_sec=10.0)

    def _start_realtime(self):
        answered = all(f.command_valid for f in self.feedback)
        waited = time.monotonic() - self._wait_since
        if not answered and waited <= self.graph.discovery_timeout:
            return
        self.rt_gate.cancel()
        if answered:
            self.get_logger().info(f'every UAV answered t = 0 after {waited:.2f} s: real time starts')
        else:
            silent = [f.uav_index for f in self.feedback if not f.command_valid]
            self.get_logger().error(f'UAV(s) {silent} did not answer t = 0 within discovery_timeout '
                                    f'{self.graph.discovery_timeout:g} s: real time starts without them')
        self.create_timer(self.params.control_period_ns * 1e-9, self._tick_realtime, clock=self.steady)

    def _rogue_timer(self):
        if self._look_for_rogues():
            self._publish_status()          # at once on a change, also after the end of the run

    def _look_for_rogues(self) -> bool:
        """Record every publisher on the thrust topic of a UAV that is not configured (its
        commands are not even subscribed); True when a new one was found."""
        found = False
        for name, _ in self.get_topic_names_and_types():
            m = re.fullmatch(r'/uav(\d+)/thrust_command', name)
            if not m or 1 <= int(m.group(1)) <= self.n or name in self.rogue:
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue
            nodes = sorted({f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in pubs})
            self.rogue[name] = nodes
            found = True
            self.get_logger().error(
                f'rogue publisher(s) {nodes} on {name}: UAV {m.group(1)} is not one of the {self.n} '
                'configured UAVs; its commands are ignored (not subscribed). Stop that node or fix '
                'system.attachment_points')
        return found

    # -- commands ----------------------------------------------------------------------------
    def _reject(self, why: str) -> None:
        self.rejected += 1
        self.problem = f'refused: {why}; holding the last valid command'
        self.get_logger().error(self.problem, throttle_duration_sec=1.0)

    def _on_thrust(self, i: int, data: bytes):
        if self.state != PlantStatus.STATE_RUNNING:
            return
        cpu = time.thread_time()
        try:
            cmd = cv.decode_thrust_command(data)
        except cv.DecodeError as exc:
            self._reject(f'{topics.thrust_command(i)}: {exc}')
            return
        self.times.spent('decode', cpu)
        stamp = cmd.stamp_ns
        self.times.mark(f'thrust_rx_{i}', stamp)
        if i in self.stopped:
            self.late += 1
            self.get_logger().warn(f'UAV {i} is lost: its command for t = {stamp * 1e-9:.3f} s is '
                                   'ignored', throttle_duration_sec=5.0)
            return
        valid = None
        if cmd.uav_index != i:
            self._reject(f'thrust on {topics.thrust_command(i)} names uav_index {cmd.uav_index}')
        elif not self.params.thrust_acceptable(cmd.thrust):
            self._reject(f'UAV {i}: thrust {cmd.thrust.tolist()} is not finite or exceeds '
                         f'max_thrust {self.params.max_thrust:g} N')
        else:
            valid = cmd
        if self.lockstep:
            if stamp != self.plant.stamp_ns:
                self.late += 1
                return
            self.pending[i] = valid
            if valid is not None:
                self.held[i - 1] = valid.thrust
                self.feedback[i - 1] = UavFeedback.of(valid)
            if all(j in self.pending or j in self.stopped for j in range(1, self.n + 1)):
                self._advance()
        else:
            if stamp < self.plant.stamp_ns:
                self.late += 1
            f = self.feedback[i - 1]
            if valid is not None and (not f.command_valid or stamp >= f.command_stamp_ns):
                self.held[i - 1] = valid.thrust
                self.feedback[i - 1] = UavFeedback.of(valid)

    def _watch_lockstep(self):
        waited = time.monotonic() - self._wait_since
        limit = self.graph.lockstep_timeout if self.plant.steps else self.graph.discovery_timeout
        if self.finished or waited <= limit:
            return
        missing = [j for j in range(1, self.n + 1) if j not in self.pending and j not in self.stopped]
        if not missing:
            return
        self._lose(missing, f'sent no command for t = {self.plant.t:.3f} s within {limit:g} s')
        if len(self.stopped) == self.n:
            self._end(PlantStatus.STATE_ALL_LOST,
                      f'plant stopped: every UAV is lost at t = {self.plant.t:.3f} s (none answered '
                      f'within {limit:g} s); if the machine is just slow, raise graph.lockstep_timeout')
            return
        self._advance()

    def _lose(self, uavs, why: str) -> None:
        """Mark ``uavs`` lost and act as ``graph.uav_loss`` says (drop: release their cables)."""
        self.stopped.update(uavs)
        self.problem = f'UAV(s) {sorted(uavs)} {why}: lost ({self.graph.uav_loss})'
        self.get_logger().error(self.problem)
        if self.graph.uav_loss == 'drop':
            for j in uavs:
                if j not in self.plant.released and len(self.plant.released) < self.n - 1:
                    self.plant.release(j)
                    self.get_logger().error(f'UAV {j}: cable released from the payload at t = '
                                            f'{self.plant.t:.3f} s (uav_loss: drop)')

    # -- stepping ------------------------------------------------------------------------------
    def _advance(self):
        u = np.zeros((self.n, 3))
        applied = list(self.applied)
        for j in range(1, self.n + 1):
            if j in self.stopped:
                if self.graph.uav_loss == 'hover':
                    u[j - 1, 2] = self.system.uav_mass[j - 1] * self.system.gravity
                continue
            u[j - 1] = self.held[j - 1]
            applied[j - 1] = self.feedback[j - 1]
        self.pending.clear()
        cpu = time.thread_time()
        try:
            self.plant.step(u)
        except (PlantDiverged, ValueError) as exc:
            self._end(PlantStatus.STATE_FAILED, f'plant stopped: {exc}')
            return
        self.times.spent('math', cpu)
        self.applied = applied
        if self.plant.last_slack:
            verdict = 'lets it go slack' if getattr(self.plant, 'slack_is_modelled', False) else 'does not hold'
            self.get_logger().warn(f'slack cable at t = {self.plant.t:.3f} s (min tension '
                                   f'{self.plant.last_min_tension:.3f} N): {self.what} {verdict}',
                                   throttle_duration_sec=1.0)
        contacts = getattr(self.plant, 'last_contacts', ())
        if contacts:
            self.get_logger().warn(f'contact at t = {self.plant.t:.3f} s: ' + ', '.join(map(str, contacts)),
                                   throttle_duration_sec=1.0)
        self._wait_since = time.monotonic()
        self._publish()
        if self.graph.duration and self.plant.t >= self.graph.duration - 1e-12:
            self.get_logger().info(f'reached the end of the run at t = {self.plant.t:.3f} s '
                                   f'({self.plant.steps} steps, {self.plant.slack_steps} slack)')
            self._end(PlantStatus.STATE_FINISHED, self.problem)

    def _tick_realtime(self):
        if self.finished:
            return
        self.times.tick()
        now = self.plant.stamp_ns
        for j in range(1, self.n + 1):
            f = self.feedback[j - 1]
            if j in self.stopped or not f.command_valid:
                continue
            if f.command_stamp_ns != now:
                self.missing += 1
            age = (now - f.command_stamp_ns) * 1e-9
            if age > self.params.command_timeout:
                self._lose([j], f'last command {age:.3f} s old')
        self._advance()

    def _end(self, state: int, why: str) -> None:
        self.state = state
        self.problem = why
        self._look_for_rogues()             # the final status names every rogue seen by now
        if state in (PlantStatus.STATE_ALL_LOST, PlantStatus.STATE_FAILED):
            self.get_logger().fatal(why)
        self._publish_status()

    def close(self):
        if not self.finished:
            self.state = PlantStatus.STATE_STOPPED
            self._publish_status()
        super().close()

    # -- outputs -------------------------------------------------------------------------------
    def team_state(self) -> TeamState:
        """The team state of the current step (what ``/team/state`` carries)."""
        payload, cables = self.plant.observe()
        for c in cables:
            if c.uav_index in self.stopped and c.status == ACTIVE:
                c.status = STOPPED
        return TeamState(self.plant.stamp_ns, self.plant.steps, payload, cables, self.applied)

    def _publish(self):
        cpu = time.thread_time()
        self._send_step()
        self.times.spent('publish', cpu)

    def _send_step(self):
        self.crash.check(self.plant.stamp_ns)      # faults.kill: before the state of that step goes out
        team = self.team_state()
        stamp = team.stamp_ns
        self.times.mark('state_tx', stamp)
        data = cv.encode_team_state(team)
        if self.sensing:
            self.pub_meas.publish(cv.measurements_msg(stamp, self.plant.frames_due(), [c.status for c in team.cables]))
        self.pub_team.publish(data)
        if self.viz_every and self.plant.steps % self.viz_every == 0 and self.viz_listened():
            self.pub_viz.publish(data)
        if self.plant.steps % self.graph.telemetry_decimation == 0:
            if self.clock_listened():
                self.pub_clock.publish(ClockMsg(clock=cv.time_from_ns(stamp)))
            if self.sep_listened():
                self.pub_sep.publish(cv.encode_separations(stamp, self.separations(team)))
        key = (tuple(sorted(self.stopped)), self.rejected, self.problem, len(self.rogue),
               self.plant.slack_steps, getattr(self.plant, 'contact_steps', 0))
        every = max(1, round(self.params.status_period * self.params.control_rate))
        if key != self._status_key or self.plant.steps % every == 0:
            self._status_key = key
            self._publish_status()

    def separations(self, team: TeamState):
        """D of every pair of the team (``separation.team_separations``: released UAVs have left it)."""
        x = np.array([c.uav_position for c in team.cables])
        anchors = np.array([c.uav_position - c.length * c.direction for c in team.cables])
        index = [c.uav_index for c in team.cables]
        return [(index[a - 1], index[b - 1], d, kind) for a, b, d, kind in team_separations(
            x, anchors, [c.status for c in team.cables], self.system.uav_size, self.system.uav_thickness)]

    def _publish_status(self):
        note = self.problem
        contact = getattr(self.plant, 'contact_summary', None)
        contact = contact() if contact is not None else ''
        if contact:
            note = (note + '; ' if note else '') + contact
        if self.rogue:
            note = (note + '; ' if note else '') + (
                f'ignored rogue thrust publishers on {len(self.rogue)} topic(s): ' + ', '.join(
                    f'{t} ({", ".join(n)})' for t, n in sorted(self.rogue.items())))
        self.pub_status.publish(cv.plant_status_msg(
            self.plant.stamp_ns,
            mode=PlantStatus.MODE_LOCKSTEP if self.lockstep else PlantStatus.MODE_REALTIME,
            state=self.state, steps=self.plant.steps, slack_steps=self.plant.slack_steps,
            contact_steps=int(getattr(self.plant, 'contact_steps', 0)),
            min_tension=self.plant.min_tension if math.isfinite(self.plant.min_tension) else 0.0,
            rejected_commands=self.rejected, late_commands=self.late, missing_commands=self.missing,
            stopped_uavs=sorted(self.stopped), message=note))
