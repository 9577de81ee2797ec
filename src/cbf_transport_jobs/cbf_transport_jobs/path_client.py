"""``cbf_send_path``: send the allocator a new payload path during a run and print its answer.

    cbf_send_path PATH [--at T | --in DT] [--after T0] [--transition S] [--relative] [--id N]
    cbf_send_path --status ID

``PATH`` is a YAML file whose ``path`` mapping has the keys of a ``trajectory`` section of type
``waypoints`` or ``file`` (e.g. ``config/paths/live_figure8.yaml``), or a CSV of ``t, x, y,
z[, yaw]`` rows (as ``trajectory.type: file``). The path is fitted as in a config file (minimum
snap, at rest at both ends) and sent as polynomial segments (``cbf_transport_msgs/PathSegments``
on ``/allocator/path``; times relative to its first point). The client checks nothing the
allocator checks: the allocator is the judge (feasibility, continuity, timing), and its answer
(``PathStatus`` on ``/allocator/path_status``) is printed: accepted with the switch time and the
transition, or rejected with the reason (the allocator then keeps its current path).

When: ``--at T`` switches at plant time T s (deterministic in lockstep: the first step stamped
>= T leaves the current path); ``--in DT`` at DT s of plant time after the latest
``/plant/status``; neither: as soon as possible. ``--after T0`` first waits until the plant time
reaches T0 (to send "during the run"). ``--status ID`` prints the answer to an earlier request
(the answers are transient local).

The client must run in the graph's ROS domain: give the launcher and the client the same
``ROS_DOMAIN_ID``. Exit status: 0 accepted, 1 rejected, 2 bad input, 3 no answer in time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.states import PathAnswer, PathRequest
from cbf_transport_common.validation import ConfigError, Section

EXIT_ACCEPTED, EXIT_REJECTED, EXIT_INPUT, EXIT_TIMEOUT = 0, 1, 2, 3


def _say(msg: str) -> None:
    print(f'[send_path] {msg}', flush=True)


def read_path(name: str | Path):
    """The ``PolynomialPath`` of a path file (YAML ``path`` mapping or CSV); ConfigError names the
    file, the key or row, and the fix."""
    from cbf_transport_control.polynomial_paths import PolynomialPath
    from cbf_transport_control.reference import TimeScaled
    from cbf_transport_control.trajectories import trajectory_from_section
    p = Path(name)
    if p.suffix.lower() == '.csv':
        data = {'type': 'file', 'file': str(p.resolve())}
        sec = Section(data, str(p), 'path')
    else:
        from cbf_transport_scenario.scenario_file import load_yaml
        top = load_yaml(p)
        if not isinstance(top, dict) or not isinstance(top.get('path'), dict):
            raise ConfigError(f'{p}: needs a mapping `path:` with the keys of a trajectory of type waypoints or '
                              'file (see config/paths/live_figure8.yaml), or give a CSV of t, x, y, z[, yaw] rows')
        data = dict(top['path'])
        sec = Section(data, str(p), 'path')
    kind = data.get('type', 'waypoints')
    if kind not in ('waypoints', 'file'):
        raise ConfigError(f'{p}: path.type: {kind!r}: a live path is sent as polynomial segments; give '
                          'waypoints or file (a figure eight as waypoints: config/paths/live_figure8.yaml)')
    data['type'] = kind
    data.setdefault('feasibility', 'warn')     # the allocator decides; the client only fits
    path = trajectory_from_section(sec)
    if isinstance(path, TimeScaled):           # feasibility: time_scale in the file
        base = path.base
        path = PolynomialPath(base.times * path.factor, base.poly.coeffs)
    return path


class PathClient:
    """Send :class:`PathRequest` s and collect the answers, on an rclpy ``node``."""

    def __init__(self, node):
        from cbf_transport_common.ros import qos
        from cbf_transport_msgs.msg import PathSegments, PathStatus, PlantStatus
        self.node = node
        self.pub = node.create_publisher(PathSegments, topics.PATH, qos(topics.PATH_QOS))
        self.answers: dict[int, PathAnswer] = {}
        self.plant_t: float | None = None
        node.create_subscription(PathStatus, topics.PATH_STATUS, self._on_answer, qos(topics.STATUS))
        node.create_subscription(PlantStatus, topics.PLANT_STATUS, self._on_plant, qos(topics.STATUS))

    def _on_answer(self, m) -> None:
        a = cv.path_answer_of(m)
        self.answers[a.id] = a

    def _on_plant(self, m) -> None:
        # the topic is transient local: a late subscriber first gets the history, oldest first,
        # and may get it interleaved with the live statuses; the plant's time is the newest stamp
        t = cv.stamp_ns_of(m) * 1e-9
        self.plant_t = t if self.plant_t is None else max(self.plant_t, t)

    def allocator_listening(self) -> bool:
        """The allocator (not only the recorder) subscribes to the path topic, and this client's
        publisher is matched with every subscription seen."""
        subs = self.node.get_subscriptions_info_by_topic(topics.PATH)
        return any(i.node_name == 'allocator' for i in subs) and self.pub.get_subscription_count() >= len(subs)

    def send(self, request: PathRequest) -> None:
        self.answers.pop(int(request.id), None)          # an older answer to the same id is stale
        self.pub.publish(cv.path_segments_msg(request, 0 if self.plant_t is None else round(self.plant_t * 1e9)))


def describe(a: PathAnswer) -> str:
    if not a.accepted:
        return f'path {a.id} REJECTED at plant t = {a.stamp_ns * 1e-9:.3f} s: {a.reason}'
    scale = f', flown {a.time_scale:g} times slower' if a.time_scale != 1.0 else ''
    return (f'path {a.id} ACCEPTED: switch at plant t = {a.switch_ns * 1e-9:.3f} s, transition {a.transition:g} s, '
            f'on the path from t = {a.path_start_ns * 1e-9:.3f} to {a.path_end_ns * 1e-9:.3f} s{scale}'
            + (f' ({a.reason})' if a.reason else ''))


def _spin_until(ex, pred, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        ex.spin_once(timeout_sec=0.05)
    return bool(pred())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_send_path', description=__doc__.split('\n\n')[0])
    ap.add_argument('path', nargs='?', help='YAML file with a `path:` mapping (waypoints or file), or a CSV')
    when = ap.add_mutually_exclusive_group()
    when.add_argument('--at', type=float, metavar='T', help='switch at plant time T [s] (deterministic)')
    when.add_argument('--in', dest='in_', type=float, metavar='DT', help='switch DT plant seconds from now')
    ap.add_argument('--after', type=float, metavar='T0', help='wait until the plant time reaches T0 [s] first')
    ap.add_argument('--transition', type=float, default=0.0, help='transition length [s] (0: the shortest feasible)')
    ap.add_argument('--relative', action='store_true', help='positions relative to the reference at the switch')
    ap.add_argument('--id', type=int, default=None, help='request id (default: from the clock)')
    ap.add_argument('--timeout', type=float, default=60.0, help='wall seconds to wait for each step')
    ap.add_argument('--status', type=int, metavar='ID', help='print the answer to request ID and exit')
    a = ap.parse_args(argv)
    if a.status is None and not a.path:
        ap.error('give a PATH file (or --status ID)')
    req = None
    if a.status is None:
        try:
            path = read_path(a.path)
        except ConfigError as exc:
            _say(f'bad path: {exc}')
            return EXIT_INPUT
        from cbf_transport_control.live_reference import request_from_path
        rid = a.id if a.id is not None else int(time.time() * 1000) % 2 ** 31
        req = request_from_path(path, rid, round(a.at * 1e9) if a.at is not None else 0, a.transition, a.relative)
        _say(f'{a.path}: {len(req.segments)} segments, {path.horizon - path.times[0]:.2f} s; id {rid}')
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('path_client', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    client = PathClient(node)
    try:
        if a.status is not None:
            if not _spin_until(ex, lambda: a.status in client.answers, min(a.timeout, 5.0)):
                _say(f'no answer to request {a.status} on {topics.PATH_STATUS}')
                return EXIT_TIMEOUT
            _say(describe(client.answers[a.status]))
            return EXIT_ACCEPTED if client.answers[a.status].accepted else EXIT_REJECTED
        if not _spin_until(ex, client.allocator_listening, a.timeout):
            _say(f'no allocator subscribes to {topics.PATH} after {a.timeout:g} s: is the graph running in this '
                 'ROS_DOMAIN_ID (give the launcher and this client the same one)?')
            return EXIT_TIMEOUT
        if a.after is not None or a.in_ is not None:
            t0 = a.after if a.after is not None else 0.0
            if not _spin_until(ex, lambda: client.plant_t is not None and client.plant_t >= t0, a.timeout):
                _say(f'the plant time did not reach {t0:g} s within {a.timeout:g} s (no {topics.PLANT_STATUS}?)')
                return EXIT_TIMEOUT
        if a.in_ is not None:
            req.start_ns = round((client.plant_t + a.in_) * 1e9)
        client.send(req)
        at = 'as soon as possible' if req.start_ns == 0 else f'at t = {req.start_ns * 1e-9:.3f} s'
        now = '' if client.plant_t is None else f' at plant t = {client.plant_t:.2f} s'
        _say(f'sent{now}; switch {at}')
        if not _spin_until(ex, lambda: req.id in client.answers, a.timeout):
            _say(f'no answer on {topics.PATH_STATUS} within {a.timeout:g} s')
            return EXIT_TIMEOUT
        ans = client.answers[req.id]
        _say(describe(ans))
        return EXIT_ACCEPTED if ans.accepted else EXIT_REJECTED
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


if __name__ == '__main__':
    sys.exit(main())
