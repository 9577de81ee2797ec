"""The lean spin loop (``CBF_EXECUTOR=waitset``) delivers what rclpy's executors deliver: every
message in order (a burst taken in one turn), raw or as objects, timers, a subscription created
while spinning, and the node's parameter services (``ros2 param`` of a graph node)."""

import time

import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt32

from cbf_transport_common.domain import reserve_domain_id
from cbf_transport_common.executor import WaitSetExecutor

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _spin_until(ex, cond, timeout, what):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
        ex.spin_once(timeout_sec=0.05)


def test_waitset_executor_delivers_messages_timers_and_services():
    with reserve_domain_id() as dom:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=dom.domain_id)
        try:
            node = rclpy.create_node('lean', context=ctx)
            node.declare_parameter('answer', 42)
            talker = rclpy.create_node('talker', context=ctx)
            got, raw, ticks = [], [], []
            node.create_subscription(UInt32, 'numbers', lambda m: got.append(m.data), QOS)
            node.create_subscription(UInt32, 'numbers', raw.append, QOS, raw=True)
            node.create_timer(0.01, lambda: ticks.append(time.monotonic()))
            pub = talker.create_publisher(UInt32, 'numbers', QOS)
            ex = WaitSetExecutor(context=ctx)
            ex.add_node(node)
            _spin_until(ex, lambda: pub.get_subscription_count() >= 2, 20.0, 'the subscriptions to match')
            for k in range(200):                       # a burst: more than one turn's worth
                pub.publish(UInt32(data=k))
            _spin_until(ex, lambda: len(got) == 200 and len(raw) == 200, 20.0, 'all 200 messages')
            assert got == list(range(200))
            assert all(isinstance(b, bytes) for b in raw)
            _spin_until(ex, lambda: len(ticks) >= 5, 10.0, 'five timer ticks')

            late = []                                  # created while spinning: the wait set is rebuilt
            node.create_subscription(UInt32, 'later', lambda m: late.append(m.data), QOS)
            pub2 = talker.create_publisher(UInt32, 'later', QOS)
            _spin_until(ex, lambda: pub2.get_subscription_count() >= 1, 20.0, 'the new subscription to match')
            pub2.publish(UInt32(data=7))
            _spin_until(ex, lambda: late == [7], 10.0, 'the message on the new subscription')

            # the parameter service of the node is served (by the housekeeping turn)
            cli = talker.create_client(GetParameters, '/lean/get_parameters')
            _spin_until(ex, lambda: cli.service_is_ready(), 20.0, 'the parameter service')
            fut = cli.call_async(GetParameters.Request(names=['answer']))
            other = rclpy.executors.SingleThreadedExecutor(context=ctx)
            other.add_node(talker)
            deadline = time.monotonic() + 20.0
            while not fut.done():
                assert time.monotonic() < deadline, 'no answer from the parameter service'
                ex.spin_once(timeout_sec=0.02)
                other.spin_once(timeout_sec=0.02)
            assert fut.result().values[0].integer_value == 42
        finally:
            rclpy.try_shutdown(context=ctx)
