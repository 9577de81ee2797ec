"""A lean spin loop on rclpy's wait set (``CBF_EXECUTOR=waitset``).

rclpy's executors build a new wait set, enter a context per entity and wrap every callback in a
task on each turn; the ``EventsExecutor`` runs its queue in C++ but still wraps each delivery.
:class:`WaitSetExecutor` keeps one wait set for the node's subscriptions and timers (rebuilt only
when the node creates or destroys one), takes **every** message waiting on a ready subscription
in one turn (one wait for a burst: the plant's N thrusts, a UAV's state and command) and calls the
callbacks directly. What else a node holds (its parameter services, QoS event handlers, guard
conditions) is left to a ``SingleThreadedExecutor`` of the same node, turned at most every
``housekeeping`` wall seconds with no wait, so ``ros2 param`` and the graph's events still work.

Same contract as rclpy's executors for :func:`ros.spin_node`: ``add_node``, ``spin_once``,
``shutdown``; a callback's exception reaches the caller.
"""

from __future__ import annotations

import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.utilities import get_default_context


class WaitSetExecutor:
    def __init__(self, context=None, housekeeping: float = 0.05):
        self.context = context or get_default_context()
        self.nodes: list = []
        self.rest = SingleThreadedExecutor(context=self.context)
        self.housekeeping = housekeeping
        self._next_rest = 0.0
        self._key = None
        self._ws = None
        self._subs: list = []
        self._timers: list = []

    def add_node(self, node) -> bool:
        if node in self.nodes:
            return False
        self.nodes.append(node)
        self.rest.add_node(node)
        self._key = None
        return True

    def _entities(self) -> None:
        subs = [s for n in self.nodes for s in n._subscriptions]
        timers = [t for n in self.nodes for t in n._timers]
        key = (tuple(map(id, subs)), tuple(map(id, timers)))
        if key == self._key:
            return
        self._key = key
        self._subs = [(s, s.handle, s.handle.pointer, s.msg_type, s.raw) for s in subs]
        self._timers = [(t, t.handle, t.handle.pointer) for t in timers]
        self._ws = _rclpy.WaitSet(len(subs), 0, len(timers), 0, 0, 0, self.context.handle)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        now = time.monotonic()
        if now >= self._next_rest:
            self._next_rest = now + self.housekeeping
            self.rest.spin_once(timeout_sec=0.0)      # services, events: what this loop does not take
        self._entities()
        ws = self._ws
        ws.clear_entities()
        for _, handle, _, _, _ in self._subs:
            ws.add_subscription(handle)
        for _, handle, _ in self._timers:
            ws.add_timer(handle)
        ws.wait(-1 if timeout_sec is None else int(timeout_sec * 1e9))
        if not self.context.ok():
            return
        ready = ws.get_ready_entities('timer')
        if ready:
            for tmr, handle, ptr in self._timers:
                if ptr in ready and handle.is_timer_ready():
                    handle.call_timer()
                    tmr.callback()
        ready = ws.get_ready_entities('subscription')
        if ready:
            for sub, handle, ptr, msg_type, raw in self._subs:
                if ptr in ready:
                    taken = handle.take_message(msg_type, raw)
                    while taken is not None:
                        sub.callback(taken[0])
                        taken = handle.take_message(msg_type, raw)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        return self.rest.shutdown(timeout_sec)
