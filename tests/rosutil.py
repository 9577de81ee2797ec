"""Helpers for tests that start ROS: isolation, waiting on conditions, child processes.

Every ROS test gets a domain id of its own (``reserve_domain_id``) and loopback-only discovery;
it waits on conditions with timeouts (``wait_for``), never on fixed sleeps; child processes are
killed in ``finally`` even when the test fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from cbf_transport_common.domain import reserve_domain_id

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


def wait_for(predicate, timeout: float, what: str = 'condition', interval: float = 0.01):
    """Poll ``predicate`` until it returns a truthy value; raise TimeoutError naming ``what``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(interval)


class RosTestContext:
    """An rclpy context on a reserved domain, with an executor spinning in a thread."""

    def __init__(self, domain_id: int):
        self.domain_id = domain_id
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self.nodes = []

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def node(self, name: str, **kw):
        node = rclpy.create_node(name, context=self.context, **kw)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def close(self):
        self._stop = True
        self._thread.join(timeout=5)
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


class Child:
    """A child process in the test's ROS domain; output goes to a log file that tests can read."""

    def __init__(self, args, env, log_path: Path, name: str):
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self.proc = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
                self.proc.wait(timeout=timeout)
            except (subprocess.TimeoutExpired, ProcessLookupError):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait(timeout=timeout)
        self._log.close()
        return self.proc.returncode


@contextmanager
def ros_domain():
    """Reserve a domain id for the duration of a test; yields a RosTestContext."""
    with reserve_domain_id(env={}) as res:
        ctx = RosTestContext(res.domain_id)
        try:
            yield ctx
        finally:
            ctx.close()


def python_child(ctx: RosTestContext, tmp_path: Path, name: str, *args: str) -> Child:
    """Run ``python args...`` as a child in the test's domain."""
    return Child([sys.executable, *args], ctx.env, tmp_path / f'{name}.log', name)
