"""Visualiser node: the live 3D scene of the team as ``visualization_msgs/MarkerArray``.

Takes ``/viz/team_state`` (the plant's decimated copy of the team state, ``graph.viz_rate``;
best effort, depth 1: a busy visualiser drops frames and never holds the control loop back)
and publishes, for every team state, ``/viz/markers`` (frame ``world``: ``live_scene.LiveScene``,
wire bytes from ``marker_cdr``) and ``/viz/separations`` (D of every pair, the plottable twin of
the scene's D labels). The reference path is the ``trajectory`` section built exactly as the
allocator builds it, sampled once over ``graph.duration``.

It works only while it is watched: with ``graph.record`` it subscribes to the team states only
once the recorder is subscribed to both its topics (and with ``graph.visualizer`` the plant waits
for that subscription: the bag holds the scene from t = 0, and everything it published), else it
publishes only while something subscribes or a Foxglove client is connected (``visualizer.foxglove_port``: a WebSocket server
on 127.0.0.1, ``foxglove_live``). Unwatched, it only keeps the path flown.

Parameters: the ``system``, ``trajectory``, ``controller``, ``graph`` and ``visualizer``
(``live_scene.VisualizerParams``) sections, as the launcher writes them.
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import GraphParams
from cbf_transport_common.ros import CountingPublishers, Listened, declare_config, qos, spin_node
from cbf_transport_common.steptimes import StepTimes
from cbf_transport_common.system import SystemParams
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.trajectories import trajectory_from_section
from cbf_transport_msgs.msg import Separations
from cbf_transport_msgs.msg import TeamState as TeamStateMsg

from . import markers as mk
from .live_scene import LiveScene, VisualizerParams, sample_path
from .marker_cdr import marker_array_bytes

NODE_NAME = 'visualizer'


class VisualizerNode(Node):
    def __init__(self, **kw):
        super().__init__(NODE_NAME, **kw)
        self.system = declare_config(self, SystemParams.from_section, 'system')
        ctrl = declare_config(self, ControllerParams.from_section, 'controller')
        self.graph = declare_config(self, GraphParams.from_section, 'graph')
        traj = declare_config(self, lambda s: trajectory_from_section(s, self.system, ctrl),
                              'trajectory')
        self.params = declare_config(self, VisualizerParams.from_section, 'visualizer')
        p = self.params
        self.scene = LiveScene(self.system, sample_path(traj, self.graph.duration),
                               mk.MarkerStyle(d_show=p.d_show), refresh_period=p.refresh_period,
                               chunk_points=p.chunk_points)
        self.pubs = CountingPublishers(self)
        self.pub_markers = self.pubs.create(MarkerArray, topics.VIZ_MARKERS, qos(topics.TELEMETRY))
        self.pub_sep = self.pubs.create(Separations, topics.VIZ_SEPARATIONS, qos(topics.TELEMETRY))
        self.markers_listened, self.sep_listened = Listened(self.pub_markers), Listened(self.pub_sep)
        self.recorder_ready = False
        self.times = StepTimes()
        self.frames = 0
        self.fox = None
        if p.foxglove_port:
            from .foxglove_live import FoxgloveLive  # noqa: PLC0415
            self.fox = FoxgloveLive(p.foxglove_port)
            self.get_logger().info(f'Foxglove: open ws://127.0.0.1:{self.fox.port} (Open connection '
                                   '-> Foxglove WebSocket) with docs/foxglove_layout.json')
        self.sub = None
        if self.graph.record:        # subscribe once the recorder takes what it will publish
            self.gate = self.create_timer(0.02, self._subscribe_when_recorded,
                                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._subscribe()
        self.get_logger().info(
            f'scene of {self.system.n} UAVs from {topics.VIZ_TEAM_STATE} (plant sends '
            f'{self.graph.viz_rate:g} Hz of plant time) to {topics.VIZ_MARKERS} and '
            f'{topics.VIZ_SEPARATIONS}' + (' (recorded)' if self.graph.record else ''))

    def _subscribe(self) -> None:
        self.sub = self.create_subscription(TeamStateMsg, topics.VIZ_TEAM_STATE, self._on_team,
                                            qos(topics.VIZ), raw=True)

    def _subscribe_when_recorded(self) -> None:
        if self._recording():
            self.gate.cancel()
            self._subscribe()

    def _recording(self) -> bool:
        """With a recorder in the graph: whether it is subscribed to both outputs (latched)."""
        if self.graph.record and not self.recorder_ready:
            self.recorder_ready = (self.pub_markers.get_subscription_count() >= 1
                                   and self.pub_sep.get_subscription_count() >= 1)
        return self.recorder_ready

    def _on_team(self, data: bytes) -> None:
        try:
            team = cv.decode_team_state(data)
        except cv.DecodeError as exc:
            self.get_logger().error(f'{topics.VIZ_TEAM_STATE}: {exc}', throttle_duration_sec=5.0)
            return
        if len(team.cables) != self.system.n:
            self.get_logger().error(f'{topics.VIZ_TEAM_STATE} has {len(team.cables)} UAVs, the '
                                    f'system parameters {self.system.n}: give the visualiser the '
                                    'scenario of the run', throttle_duration_sec=5.0)
            return
        recording = self._recording()
        markers_out = recording or self.markers_listened()
        sep_out = recording or self.sep_listened()
        fox = self.fox is not None and self.fox.watched()
        if not (markers_out or sep_out or fox):
            self.scene.track(team)
            self.times.mark('team_rx', team.stamp_ns)
            return
        frame = self.scene.frame(team)
        stamp = team.stamp_ns
        if markers_out or fox:
            blob = marker_array_bytes(frame)
            if markers_out:
                self.pub_markers.publish(blob)
            if fox:
                self.fox.log(topics.VIZ_MARKERS, blob)
        if sep_out or fox:
            sep = cv.encode_separations(stamp, self.scene.last_step.separations)
            if sep_out:
                self.pub_sep.publish(sep)
            if fox:
                self.fox.log(topics.VIZ_SEPARATIONS, sep)
        self.frames += 1
        self.times.mark('team_rx', stamp)

    def activity(self) -> int:
        return self.frames

    def close(self) -> None:
        self.pubs.write(self.graph.counts_dir)
        self.times.write(self.graph.counts_dir, self.get_fully_qualified_name())
        if self.fox is not None:
            self.fox.close()


def main(args=None) -> int:
    return spin_node(VisualizerNode, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
