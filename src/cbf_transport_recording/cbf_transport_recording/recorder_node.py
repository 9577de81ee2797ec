"""Recorder node: every topic of the graph into a crash-safe rosbag2 (``bag.BagWriter``).

Subscribes with ``raw=True`` (the exact CDR bytes on the wire; no conversion here) to every
topic of ``graph_topics(num_uavs, command_layout)`` plus ``extra_topics``, with reliable, volatile QoS and a deep
queue (``queue_depth``), and writes each message stamped with its wall-clock receive time. It
publishes nothing.

Parameters (read-only, checked at start-up):
  ``bag_path`` (string, required; must not exist), ``storage`` (``mcap`` | ``sqlite3``),
  ``flush_interval`` (s, wall clock: the most a SIGKILL can lose; see ``bag.py``),
  ``num_uavs``, ``command_layout`` (``per_uav`` | ``team``), ``extra_topics`` (``['/name:pkg/msg/Type', ...]``), ``queue_depth``,
  ``merge_on_close`` (merge the bag's segments into one file on a clean stop), ``scenario``
  (the checked scenario as JSON, stored in the bag's metadata as ``cbf_transport.scenario`` so
  the bag says what it recorded), ``nice`` (the recorder lowers its own CPU priority by this
  much: on a loaded machine the control loop goes first and the recorder catches up from its
  deep queues).

On SIGINT/SIGTERM (or any shutdown) it closes the bag cleanly, logs the count per topic and
writes ``<bag_path>/counts.json`` (``bag.counts_path``).

    python -m cbf_transport_recording.recorder_node --ros-args -p bag_path:=out/run -p num_uavs:=3
"""

from __future__ import annotations

import importlib
import json
import os
import time

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from cbf_transport_common.ros import qos, spin_node
from cbf_transport_common.steptimes import StepTimes
from cbf_transport_common.topics import CLOCK, COMMAND_LAYOUTS, HISTORY, graph_topics, subscriber_qos
from cbf_transport_common.validation import ConfigError

from . import bag

NODE_NAME = 'recorder'


def _descriptor(name: str, kind: Parameter.Type, text: str, *, lo=None, hi=None,
                ) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, type=kind.value, description=text, read_only=True)
    if kind == Parameter.Type.DOUBLE and lo is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                     step=0.0)]
    if kind == Parameter.Type.INTEGER and lo is not None:
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
    return d


def message_class(msgtype: str):
    """``pkg/msg/Name`` -> the generated Python class (for the subscription's type support)."""
    try:
        pkg, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError) as err:
        raise ConfigError(f'message type {msgtype!r} cannot be imported ({err}); give it as '
                          f'pkg/msg/Name of a package installed in this environment') from None


def parse_extra_topics(items: list[str]) -> dict[str, str]:
    """``['/name:pkg/msg/Type', ...]`` -> ``{'/name': 'pkg/msg/Type'}``."""
    out = {}
    for item in items:
        if not item.strip():
            continue
        topic, sep, msgtype = item.strip().rpartition(':')
        if not sep or not topic.startswith('/') or msgtype.count('/') != 2:
            raise ConfigError(f'recorder parameter extra_topics: {item!r} is not '
                              f'"/topic:pkg/msg/Type"')
        out[topic] = msgtype
    return out


class RecorderNode(Node):
    def __init__(self, **kw):
        super().__init__(NODE_NAME, **kw)
        P = Parameter.Type
        self.declare_parameter('bag_path', P.STRING, _descriptor(
            'bag_path', P.STRING, 'directory of the rosbag2 to write (must not exist)'))
        self.declare_parameter('storage', 'mcap', _descriptor(
            'storage', P.STRING, 'bag storage; one of: mcap, sqlite3'))
        self.declare_parameter('flush_interval', bag.DEFAULT_FLUSH_INTERVAL, _descriptor(
            'flush_interval', P.DOUBLE, 'wall-clock seconds between bag flushes: the most a '
            'SIGKILL can lose', lo=0.05, hi=3600.0))
        self.declare_parameter('num_uavs', 3, _descriptor(
            'num_uavs', P.INTEGER, 'number of UAVs: records graph_topics(num_uavs)', lo=1, hi=64))
        self.declare_parameter('command_layout', 'per_uav', _descriptor(
            'command_layout', P.STRING, "layout of the allocator's commands (graph.command_layout): "
            'per_uav or team; records graph_topics(num_uavs, command_layout)'))
        self.declare_parameter('extra_topics', P.STRING_ARRAY, _descriptor(
            'extra_topics', P.STRING_ARRAY, 'more topics to record, as "/topic:pkg/msg/Type"'))
        self.declare_parameter('queue_depth', HISTORY, _descriptor(
            'queue_depth', P.INTEGER, 'subscription queue depth (reliable, keep last)',
            lo=1, hi=100000))
        self.declare_parameter('merge_on_close', True, _descriptor(
            'merge_on_close', P.BOOL, 'merge the segments into one file on a clean stop'))
        self.declare_parameter('scenario', '', _descriptor(
            'scenario', P.STRING, 'the scenario as JSON, stored in the bag metadata'))
        self.declare_parameter('counts_dir', '', _descriptor(
            'counts_dir', P.STRING, 'folder for timing/recorder.json: CPU and messages taken (empty: none)'))
        self.declare_parameter('nice', 10, _descriptor(
            'nice', P.INTEGER, 'lower the recorder\'s CPU priority by this much (0 = unchanged)',
            lo=0, hi=19))

        path = self.get_parameter('bag_path').get_parameter_value().string_value \
            if self._is_set('bag_path') else ''
        if not path:
            raise ConfigError('recorder parameter bag_path is required: '
                              '--ros-args -p bag_path:=<new directory>')
        storage = self.get_parameter('storage').value
        if storage not in bag.STORAGES:
            raise ConfigError(f'recorder parameter storage={storage!r}: use one of '
                              f'{", ".join(bag.STORAGES)}')
        extra = self.get_parameter('extra_topics').value if self._is_set('extra_topics') else []
        layout = str(self.get_parameter('command_layout').value)
        if layout not in COMMAND_LAYOUTS:
            raise ConfigError(f'recorder parameter command_layout={layout!r}: use one of '
                              f'{", ".join(COMMAND_LAYOUTS)}')
        self.topics = dict(graph_topics(int(self.get_parameter('num_uavs').value), layout))
        self.topics.update(parse_extra_topics(list(extra)))
        classes = {t: message_class(m) for t, m in self.topics.items()}
        flush = float(self.get_parameter('flush_interval').value)
        depth = int(self.get_parameter('queue_depth').value)
        scenario = str(self.get_parameter('scenario').value)
        custom = {}
        if scenario:
            try:
                json.loads(scenario)
            except ValueError as exc:
                raise ConfigError(f'recorder parameter scenario is not JSON ({exc}); pass the '
                                  'scenario as json.dumps(...) or leave it empty') from None
            custom['cbf_transport.scenario'] = scenario
        nice = int(self.get_parameter('nice').value)
        if nice:
            os.nice(nice)
        try:
            self.bag = bag.BagWriter(path, storage=storage, flush_interval=flush, custom_data=custom,
                                     merge_on_close=bool(self.get_parameter('merge_on_close').value))
            for topic, msgtype in self.topics.items():
                self.bag.add_topic(topic, msgtype)
        except bag.BagError as err:
            raise ConfigError(f'recorder: {err}') from None
        self.path = self.bag.path
        self.counts_dir = str(self.get_parameter('counts_dir').value)
        self.times = StepTimes()
        self._closed = False
        self._t0 = time.monotonic()
        depth = max(depth, CLOCK.depth)
        self._subs = [
            self.create_subscription(classes[t], t, self._writer_for(t), qos(subscriber_qos(t, depth)), raw=True)
            for t in self.topics]
        # flushes also happen when no message arrives; a steady clock, whatever use_sim_time says
        self._timer = self.create_timer(max(flush / 2, 0.02), self.bag.maybe_flush,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'recording {len(self.topics)} topics to {self.path} ({storage}, flush every '
            f'{flush:g} s, queue depth {depth})')

    def _is_set(self, name: str) -> bool:
        try:
            _ = self.get_parameter(name).value
        except ParameterUninitializedException:
            return False
        return self.get_parameter(name).type_ != Parameter.Type.NOT_SET

    def _writer_for(self, topic: str):
        write = self.bag.write
        touch = self.times.touch

        def callback(data: bytes) -> None:
            write(topic, data)
            touch()
        return callback

    def activity(self) -> int:
        """Messages written so far (``spin_node`` drains until this stops moving)."""
        return sum(self.bag.counts.values())

    def close(self) -> None:
        """Close the bag cleanly, log and write the counts (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for s in self._subs:
            self.destroy_subscription(s)
        self.destroy_timer(self._timer)
        t = time.monotonic()
        self.bag.close()
        counts = self.bag.counts
        summary = {
            'bag': str(self.path),
            'storage': self.bag.storage,
            'flush_interval': self.bag.flush_interval,
            'clean_close': True,
            'recording_s': round(t - self._t0, 3),
            'close_s': round(time.monotonic() - t, 3),
            'total': sum(counts.values()),
            'counts': counts,
        }
        bag.counts_path(self.path).write_text(json.dumps(summary, indent=2) + '\n')
        self.times.write(self.counts_dir, NODE_NAME, {'published': {}, 'taken': counts})
        # after an external shutdown the node's rosout publisher is gone: log without it
        log = rclpy.logging.get_logger('cbf_recorder')
        width = max(map(len, counts), default=0)
        lines = '\n'.join(f'  {topic:<{width}}  {n:>8}' for topic, n in counts.items())
        log.info(f'bag {self.path} closed: {summary["total"]} messages in '
                 f'{summary["recording_s"]:.1f} s\n{lines}')


def main(args=None) -> int:
    # on SIGINT/SIGTERM keep taking what peers already sent, then close (nothing is lost)
    return spin_node(RecorderNode, args=args, drain=True)


if __name__ == '__main__':
    raise SystemExit(main())
