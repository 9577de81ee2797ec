"""ROS glue shared by every node: QoS profiles, parameters declared from a config schema, and
the Jazzy-style ``main``. With ``executor.py`` the only modules of this package that import rclpy;
they hold no math.
"""

from __future__ import annotations

import os
import time
from typing import Callable

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .graph import GraphParams
from .lifetime import InjectedCrash
from .paramfile import set_dotted
from .steptimes import StepTimes
from .system import SystemParams
from .topics import QosSpec
from .validation import ConfigError, Param, Section


def qos(spec: QosSpec) -> QoSProfile:
    """``topics.QosSpec`` -> ``QoSProfile``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                    else DurabilityPolicy.VOLATILE))


_ROS_TYPE = {'float': Parameter.Type.DOUBLE, 'int': Parameter.Type.INTEGER,
             'bool': Parameter.Type.BOOL, 'str': Parameter.Type.STRING,
             'array': Parameter.Type.DOUBLE_ARRAY, 'strings': Parameter.Type.STRING_ARRAY}


def _descriptor(p: Param) -> ParameterDescriptor:
    desc = p.what or p.key
    if p.choices:
        desc += f'; one of: {", ".join(p.choices)}'
    if p.kind == 'array' and len(p.shape) == 2:
        desc += f'; flattened rows of {p.shape[1]}'
    d = ParameterDescriptor(name=p.key, type=_ROS_TYPE[p.kind].value, description=desc)
    if p.kind == 'float' and p.lo is not None and p.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.lo), to_value=float(p.hi),
                                                     step=0.0)]
    if p.kind == 'int' and p.lo is not None and p.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(p.lo), to_value=int(p.hi), step=0)]
    elif p.kind in ('float', 'int', 'array') and (p.lo is not None or p.hi is not None):
        d.additional_constraints = f'range [{p.lo}, {p.hi}]'
    return d


def _to_ros(p: Param, value):
    if p.kind == 'array':
        return [float(x) for x in np.ravel(value)]
    if p.kind == 'strings':
        return [str(x) for x in value]
    return value


def _from_ros(p: Param, value):
    if p.kind == 'array':
        a = list(value)
        if len(p.shape) == 2:
            if len(a) % p.shape[1]:
                raise ConfigError(f'parameter {p.key}: {len(a)} numbers is not a whole number of '
                                  f'rows of {p.shape[1]}')
            return [a[k:k + p.shape[1]] for k in range(0, len(a), p.shape[1])]
        return a
    if p.kind == 'strings':
        return list(value)
    return value


def declare_config(node: Node, reader: Callable[[Section], object], section: str):
    """Declare the ROS parameters of one config section and build its params object.

    ``reader`` is the section's ``from_section`` (``schema.read`` of its dataclass, or a
    function that calls it). Run on an empty section it shows the schema
    (every key it reads, with kind, default, range and description); each key becomes a ROS
    parameter ``<section>.<key>`` with a descriptor, and the values given to the node
    (``--params-file``) are collected. The reader then runs on those values; keys it reads only
    in the branch they select (``trajectory.type: hover`` reads ``trajectory.position``) are
    declared and collected in turn, until no new key appears; a reader that fails on a value
    not collected yet (a required key read with an empty default) is run again once it is. Defaults, presets and cross-field
    checks therefore apply exactly as in the YAML check. Parameters left unset are finally set
    to the values the reader resolved, so ``ros2 param get`` shows what the node uses, and
    later changes are refused (the values were checked together at start-up).

    Raises ConfigError naming the parameter when a value is rejected.
    """
    where = f'node {node.get_name()} parameters'
    declared: dict[str, Param] = {}
    given: dict = {}
    unset: list[Param] = []
    data: dict = {}
    while True:
        sec = Section(data, where, section)
        try:
            result, failure = reader(sec), None
        except ConfigError as exc:      # e.g. a required key of a branch: collect it, then retry
            result, failure = None, exc
        new = [p for p in sec.trace if p.key not in declared]
        if not new:
            if failure is not None:
                raise failure
            break
        for p in new:
            declared[p.key] = p
            node.declare_parameter(p.key, _ROS_TYPE[p.kind], _descriptor(p))
            try:
                value = node.get_parameter(p.key).value
            except ParameterUninitializedException:
                unset.append(p)
                continue
            set_dotted(given, p.key, _from_ros(p, value))
        data = given.get(section, {}) if section else given
    values = {p.key: p for p in sec.trace}
    to_set = [Parameter(p.key, _ROS_TYPE[p.kind], _to_ros(p, values[p.key].value))
              for p in unset if p.key in values]
    if to_set:
        res = node.set_parameters_atomically(to_set)
        if not res.successful:
            raise ConfigError(f'{where}: could not publish the resolved values: {res.reason}')
    keys = set(declared)

    def _fixed(params):
        from rcl_interfaces.msg import SetParametersResult
        changed = [p.name for p in params if p.name in keys]
        if changed:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(changed)} are fixed at start-up (they were checked together); '
                'change the config file and restart the node'))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(_fixed)
    return result


class CountingPublishers:
    """The node's ledger of deliveries: publishers that count what they publish, and
    subscriptions that count what they take, per topic. ``write`` dumps the published counts
    (``{topic: count}``, so a run can show that the bag holds every message published);
    ``deliveries()`` gives both, for the per-step figures of ``cbf_bench``."""

    def __init__(self, node: Node):
        self.node = node
        self.counts: dict[str, int] = {}
        self.taken: dict[str, int] = {}

    def create(self, msg_type, topic: str, profile: QoSProfile):
        pub = self.node.create_publisher(msg_type, topic, profile)
        name = pub.topic_name
        self.counts.setdefault(name, 0)
        counts = self.counts

        class _Counted:
            def publish(_, msg):
                pub.publish(msg)
                counts[name] += 1

            def __getattr__(_, attr):
                return getattr(pub, attr)

        return _Counted()

    def subscribe(self, msg_type, topic: str, callback, profile: QoSProfile, raw: bool = False):
        """``node.create_subscription`` whose callback counts each message taken."""
        taken = self.taken
        holder: dict = {}

        def counted(msg):
            taken[holder['name']] += 1
            callback(msg)

        sub = self.node.create_subscription(msg_type, topic, counted, profile, raw=raw)
        holder['name'] = sub.topic_name
        taken.setdefault(sub.topic_name, 0)
        return sub

    def deliveries(self) -> dict:
        return {'published': dict(self.counts), 'taken': dict(self.taken)}

    def write(self, folder: str) -> None:
        if not folder:
            return
        import json
        os.makedirs(folder, exist_ok=True)
        fname = self.node.get_fully_qualified_name().strip('/').replace('/', '__') + '.json'
        with open(os.path.join(folder, fname), 'w') as f:
            json.dump(self.counts, f, indent=1, sort_keys=True)

    def write_ledger(self, folder: str, times) -> None:
        """At the node's close: the published counts, and ``times`` (its ``StepTimes``) with
        the deliveries, into the graph's counts folder (``cbf_bench`` reads them)."""
        self.write(folder)
        times.write(folder, self.node.get_fully_qualified_name(), self.deliveries())


class GraphNode(Node):
    """What every node of the control graph holds alike: the ``system`` and ``graph`` sections
    declared as parameters, the injected crash of ``faults.kill`` (``crash``), the ledger of
    deliveries (``pubs``) and the per-step event times (``times``); :meth:`close`, called by
    :func:`spin_node` at the end, writes the last two for ``cbf_bench``."""

    def __init__(self, name: str, **kw):
        super().__init__(name, **kw)
        self.system = declare_config(self, SystemParams.from_section, 'system')
        self.graph = declare_config(self, GraphParams.from_section, 'graph')
        self.crash = InjectedCrash(self.graph.kill_at, self.get_logger().info)
        self.pubs = CountingPublishers(self)
        self.times = StepTimes()

    def decoded(self, decode, data, what: str, consequence: str = 'message dropped'):
        """``decode(data)``, or None when the bytes are not the message (``DecodeError``): then
        an ERROR (at most one a second) names ``what`` was refused, why, and the ``consequence``."""
        from .conversions import DecodeError
        try:
            return decode(data)
        except DecodeError as exc:
            self.get_logger().error(f'{what}: {exc}; {consequence}', throttle_duration_sec=1.0)
            return None

    def close(self) -> None:
        self.pubs.write_ledger(self.graph.counts_dir, self.times)


class ReadersMatched:
    """Whether a node's publishers have the readers the graph expects, checked before its first
    message goes out: ``needs`` is ``[(publisher, readers), ...]``, ``who`` names the readers
    for the log (``'the plant and the allocator'``). Logs one INFO line when they are matched
    and, past ``timeout`` wall seconds, an ERROR every 10 s while they are not. Once matched,
    stays so (a call is then one attribute test)."""

    def __init__(self, node: Node, needs: list, who: str, timeout: float):
        self.node, self.needs, self.who, self.timeout = node, needs, who, timeout
        self.since = time.monotonic()
        self.matched = False

    def __call__(self) -> bool:
        if self.matched:
            return True
        self.matched = all(pub.get_subscription_count() >= readers for pub, readers in self.needs)
        waited = time.monotonic() - self.since
        if self.matched:
            self.node.get_logger().info(f'{self.who} subscribed after {waited:.2f} s')
        elif waited > self.timeout:
            self.node.get_logger().error(f'{self.who} not subscribed after {waited:.0f} s; still waiting',
                                         throttle_duration_sec=10.0)
        return self.matched


class Listened:
    """``listened()``: whether anything subscribes to ``pub`` (telemetry is sent only then). The
    count is looked up at most every ``refresh`` wall seconds (a graph query costs far more
    than this check)."""

    def __init__(self, pub, refresh: float = 0.5):
        self.pub = pub
        self.refresh = refresh
        self._t = -1e9
        self._count = 0

    def __call__(self) -> bool:
        now = time.monotonic()
        if now - self._t > self.refresh:
            self._count = self.pub.get_subscription_count()
            self._t = now
        return self._count > 0


def isolated_env(domain_id: int | None = None, base: dict | None = None) -> dict:
    """An environment for a process that starts ROS: loopback discovery and a domain id."""
    from .domain import local_discovery
    env = local_discovery(base)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 90 + 10))
    return env


EXECUTORS = ('events', 'waitset', 'single')


def make_executor(context=None):
    """The executor every node spins in, by ``CBF_EXECUTOR``: ``events`` (default) rclpy's
    EventsExecutor, ``waitset`` the lean loop of :mod:`executor`, ``single`` the
    SingleThreadedExecutor (``cbf_bench --executors`` measures them side by side)."""
    kind = os.environ.get('CBF_EXECUTOR', 'events')
    if kind not in EXECUTORS:
        raise ConfigError(f'CBF_EXECUTOR={kind!r}: expected one of {", ".join(EXECUTORS)} (unset: events)')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'waitset':
        from .executor import WaitSetExecutor
        return WaitSetExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


#: Seconds a stopping node waits for its readers to acknowledge what it published last.
ACK_WAIT = 8.0


def spin_node(node_factory: Callable[[], Node], args=None, drain: bool = False,
              quiet_period: float = 0.5, max_drain: float = 15.0) -> int:
    """The Jazzy ``main``: init, spin, clean shutdown on Ctrl-C or external shutdown.

    SIGINT/SIGTERM set a flag that the loop checks between callbacks, so a callback is never
    cut in half (rclpy's own handler would raise inside it and log a FATAL at every stop).
    ``drain=True`` (the recorder): the node then keeps taking messages until
    ``node.activity()`` (a counter of messages handled) has not moved for ``quiet_period``
    seconds (at most ``max_drain``), so messages already sent by peers that stopped a moment
    earlier are not lost; then ``node.close()`` runs.

    A ConfigError while building the node is logged as one clear line and exits with 2.
    """
    import signal as _signal

    from rclpy.signals import SignalHandlerOptions
    stop = {'requested': False}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (_signal.SIGINT, _signal.SIGTERM):
        _signal.signal(sig, lambda *_: stop.__setitem__('requested', True))
    node = None
    code = 0
    try:
        node = node_factory()
        executor = make_executor()
        executor.add_node(node)
        last_count, last_change, drain_start = None, 0.0, None
        # EventsExecutor.spin() does not return on Ctrl-C in rclpy 7.1 (it hangs); spin_once does
        while rclpy.ok(context=node.context):
            try:
                executor.spin_once(timeout_sec=0.05 if stop['requested'] else 0.2)
            except Exception:
                if rclpy.ok(context=node.context):
                    raise
                break      # a callback interrupted by shutdown (Ctrl-C / SIGTERM): not an error
            if stop['requested'] and not drain:
                break
            if stop['requested']:
                now = time.monotonic()
                count = node.activity()
                if drain_start is None:
                    drain_start, last_count, last_change = now, count, now
                elif count != last_count:
                    last_count, last_change = count, now
                if now - last_change >= quiet_period or now - drain_start >= max_drain:
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as exc:
        rclpy.logging.get_logger('config').fatal(str(exc))
        code = 2
    finally:
        if node is not None:
            # what was published last (e.g. the final status) must reach the recorder, which may
            # lag (it runs at a lower priority): wait until every reliable reader has
            # acknowledged it before exiting (within the launcher's SIGINT-to-SIGKILL time)
            from rclpy.duration import Duration
            for pub in list(node.publishers):
                try:
                    pub.wait_for_all_acked(Duration(seconds=ACK_WAIT))
                except Exception:  # noqa: BLE001 - best effort at shutdown
                    pass
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
