"""Smoke check of the interface package: two processes exchange every message type.

``cbf_smoke`` starts an echo node in a second process, publishes one message of every type of
``cbf_transport_msgs`` (every field filled with a distinct value, arrays non-empty), waits for
each to come back from the other process, and compares field by field. Exit status 0 when every
type came back intact, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time

import cbf_transport_msgs.msg as M
from cbf_transport_common.domain import local_discovery, reserve_domain_id

TYPES = ['TeamState', 'AllocatorCommand', 'TeamCommand', 'ThrustCommand', 'SafetyStatus',
         'Separations', 'PlantStatus', 'AllocatorStatus', 'PathSegments', 'PathStatus']
IN = '/smoke/in/'
OUT = '/smoke/out/'



def fill(msg, rng: random.Random):
    for name, typ in msg.get_fields_and_field_types().items():
        val = getattr(msg, name)
        if typ in ('double', 'float'):
            setattr(msg, name, rng.uniform(-100, 100))
        elif typ.startswith(('uint', 'int')) and '[' not in typ and '<' not in typ:
            setattr(msg, name, rng.randrange(1, 200))
        elif typ == 'boolean':
            setattr(msg, name, True)
        elif typ == 'string':
            setattr(msg, name, f'smoke-{rng.randrange(10**6)}')
        elif typ.startswith('sequence<uint32'):
            setattr(msg, name, [rng.randrange(1, 9) for _ in range(3)])
        elif typ.startswith('sequence<double'):
            setattr(msg, name, [rng.uniform(-100, 100) for _ in range(rng.randrange(1, 9))])
        elif typ.startswith('sequence<'):
            inner = typ[len('sequence<'):-1].split('/')
            cls = getattr(__import__(f'{inner[0]}.msg', fromlist=[inner[-1]]), inner[-1])
            setattr(msg, name, [fill(cls(), rng) for _ in range(3)])
        elif hasattr(val, 'get_fields_and_field_types'):
            fill(val, rng)
        else:
            raise TypeError(f'smoke: no filler for field {name} of type {typ}')
    return msg


def sample_messages(seed: int = 7) -> dict:
    rng = random.Random(seed)
    return {t: fill(getattr(M, t)(), rng) for t in TYPES}


def echo_main() -> int:
    """The second process: republish every /smoke/in/<Type> on /smoke/out/<Type>."""
    import rclpy
    from rclpy.node import Node

    from cbf_transport_common.ros import qos, spin_node
    from cbf_transport_common.topics import LOCKSTEP

    class Echo(Node):
        def __init__(self):
            super().__init__('smoke_echo')
            self._pubs = {}
            for t in TYPES:
                cls = getattr(M, t)
                self._pubs[t] = self.create_publisher(cls, OUT + t, qos(LOCKSTEP))
                self.create_subscription(cls, IN + t, lambda m, t=t: self._pubs[t].publish(m),
                                         qos(LOCKSTEP))
            self.get_logger().info(f'echoing {len(TYPES)} message types')

    del rclpy
    return spin_node(Echo)


def run(domain_id: int, timeout: float = 30.0) -> dict:
    """Start the echo process, exchange every type, return {type: 'ok' | problem}.

    Both processes use ``domain_id`` and loopback-only discovery.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from cbf_transport_common.ros import isolated_env, qos
    from cbf_transport_common.topics import LOCKSTEP
    env = isolated_env(domain_id)
    child = subprocess.Popen([sys.executable, '-m', 'cbf_transport_bench.message_roundtrip', '--echo'],
                             env=env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node('smoke_talker', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    sent = sample_messages()
    got: dict = {}
    pubs = {}
    try:
        for t in TYPES:
            cls = getattr(M, t)
            pubs[t] = node.create_publisher(cls, IN + t, qos(LOCKSTEP))
            node.create_subscription(cls, OUT + t, lambda m, t=t: got.setdefault(t, m),
                                     qos(LOCKSTEP))
        deadline = time.monotonic() + timeout
        # discovery: wait until the echo process subscribes and publishes on every topic
        while time.monotonic() < deadline and not all(
                pubs[t].get_subscription_count() > 0 and
                node.count_publishers(OUT + t) > 0 for t in TYPES):
            if child.poll() is not None:
                raise RuntimeError(f'the echo process exited with status {child.returncode}')
            ex.spin_once(timeout_sec=0.05)
        # the echo's publisher may not have matched our subscription yet when it echoes (a graph
        # listing is not a matched endpoint): send again what has not come back, every 0.5 s
        resend = 0.0
        while time.monotonic() < deadline and len(got) < len(TYPES):
            if time.monotonic() >= resend:
                resend = time.monotonic() + 0.5
                for t in TYPES:
                    if t not in got:
                        pubs[t].publish(sent[t])
            ex.spin_once(timeout_sec=0.05)
    finally:
        child.terminate()
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {t: ('ok' if got.get(t) == sent[t] else
                'not received' if t not in got else f'fields differ: {got[t]} != {sent[t]}')
            for t in TYPES}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_smoke', description=__doc__.splitlines()[0])
    ap.add_argument('--echo', action='store_true', help='run the echo side (internal)')
    ap.add_argument('--timeout', type=float, default=30.0, help='seconds to wait (default 30)')
    a = ap.parse_args(argv)
    if a.echo:
        return echo_main()
    os.environ.update(local_discovery())
    with reserve_domain_id() as dom:
        print(f'[smoke] ROS_DOMAIN_ID={dom.domain_id} '
              f'ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}')
        result = run(dom.domain_id, a.timeout)
    width = max(map(len, TYPES))
    for t, r in result.items():
        print(f'[smoke] {t:<{width}}  {r}')
    bad = [t for t, r in result.items() if r != 'ok']
    print(f'[smoke] {len(TYPES) - len(bad)}/{len(TYPES)} message types exchanged intact '
          'between two processes')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
