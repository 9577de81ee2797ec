"""The floor of the graph's layout on this machine, measured between two processes: what one
delivery of the team-state message costs (``cbf_bench`` runs it in the same session as the
graph, so the graph's figures can be read as multiples of it).

* one-way latency: half the median round trip of a TeamState (3 UAVs, the bytes the plant
  publishes) sent as serialised bytes to an echo process that takes it raw and publishes the
  same bytes back;
* CPU per publish: process CPU time of the sender (all its threads, DDS included) per message,
  publishing at 1 kHz to a reader in the other process;
* CPU per take: process CPU time of that reader per message taken (raw), measured by the
  reader itself between its first and last message.

Both processes run the project's executor (``ros.make_executor``) and reliable QoS, depth 1000.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

PING, PONG, SINK = '/bench/ping', '/bench/pong', '/bench/sink'


def sample_team_bytes(n: int = 3) -> bytes:
    """The wire bytes of a team state of ``n`` UAVs hanging at rest."""
    from cbf_transport_common import conversions as cv
    from cbf_transport_common.states import CableState, PayloadState, TeamState, UavFeedback
    z, e3 = np.zeros(3), np.array([0.0, 0.0, 1.0])
    cables = [CableState(0, i, e3, z, 1.0, e3, z, 5.9) for i in range(1, n + 1)]
    fb = [UavFeedback(i, True, 0, z, False) for i in range(1, n + 1)]
    return cv.encode_team_state(TeamState(0, 0, PayloadState(0, z, z, np.eye(3), z), cables, fb))


def echo_main(report: str) -> int:
    """The second process: echo /bench/ping to /bench/pong; count /bench/sink (CPU per take)."""
    import rclpy

    from cbf_transport_common.ros import qos, spin_node
    from cbf_transport_common.topics import LOCKSTEP
    from cbf_transport_msgs.msg import TeamState
    state = {'n': 0, 'cpu0': None, 'cpu1': None}

    def factory():
        node = rclpy.create_node('bench_echo')
        pub = node.create_publisher(TeamState, PONG, qos(LOCKSTEP))
        node.create_subscription(TeamState, PING, pub.publish, qos(LOCKSTEP), raw=True)

        def sink(_):
            c = time.process_time()
            if state['cpu0'] is None:
                state['cpu0'] = c
            state['cpu1'] = c
            state['n'] += 1
        node.create_subscription(TeamState, SINK, sink, qos(LOCKSTEP), raw=True)
        node.close = lambda: open(report, 'w').write(json.dumps(state))
        return node
    return spin_node(factory)


def bench_floor(n: int = 1000) -> dict:
    """Round trip, CPU per publish and per take of the team state (see the module docstring)."""
    import tempfile

    import rclpy

    from cbf_transport_common.ros import make_executor, qos
    from cbf_transport_common.topics import LOCKSTEP
    from cbf_transport_msgs.msg import TeamState
    report = tempfile.mktemp(prefix='cbf_floor_', suffix='.json')
    child = subprocess.Popen([sys.executable, '-m', 'cbf_transport_bench.floor', report])
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_ping', context=ctx)
    ex = make_executor(ctx)
    ex.add_node(node)
    data = sample_team_bytes()
    got: list[float] = []
    pub = node.create_publisher(TeamState, PING, qos(LOCKSTEP))
    sink = node.create_publisher(TeamState, SINK, qos(LOCKSTEP))
    node.create_subscription(TeamState, PONG, lambda m: got.append(time.perf_counter()), qos(LOCKSTEP), raw=True)
    rtt: list[float] = []
    out: dict = {'bytes': len(data)}
    try:
        deadline = time.monotonic() + 30
        while (pub.get_subscription_count() < 1 or sink.get_subscription_count() < 1
               or node.count_publishers(PONG) < 1) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 0.5            # let the echo's own subscription match back
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        for k in range(n + 50):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(data)
            while not got and time.perf_counter() - t0 < 1.0:
                ex.spin_once(timeout_sec=0.01)
            if got and k >= 50:                 # the first 50 warm up
                rtt.append((got[0] - t0) * 1e6)
        c0, t0 = time.process_time(), time.perf_counter()
        for k in range(n):
            sink.publish(data)
            time.sleep(max(0.0, t0 + (k + 1) * 1e-3 - time.perf_counter()))
        out['publish_cpu_us'] = (time.process_time() - c0) / n * 1e6
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        child.send_signal(2)
        child.wait(timeout=20)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    try:
        r = json.loads(open(report).read())
        os.unlink(report)
        out['take_cpu_us'] = (r['cpu1'] - r['cpu0']) / max(r['n'] - 1, 1) * 1e6 if r['n'] > 1 else None
        out['taken'] = r['n']
    except (OSError, ValueError, KeyError, TypeError):
        out['take_cpu_us'], out['taken'] = None, 0
    x = np.asarray(rtt)
    out['roundtrip_us'] = {'median': float(np.median(x)) if len(x) else None,
                           'p99': float(np.percentile(x, 99)) if len(x) else None, 'n': int(len(x))}
    out['one_way_us'] = None if not len(x) else float(np.median(x)) / 2
    return out


if __name__ == '__main__':
    sys.exit(echo_main(sys.argv[1]))
