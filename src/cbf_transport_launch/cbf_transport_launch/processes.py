"""The processes of a launch (no rclpy): where a node's program is, one managed child process
per node (its log streamed with a ``[node]`` prefix), and whether this machine lets the
launcher raise the control loop's CPU priority."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from dataclasses import dataclass, field
from pathlib import Path

from cbf_transport_common.lifetime import die_with_parent
from cbf_transport_common.validation import ConfigError


def _say(msg: str) -> None:
    print(f'[launch] {msg}', flush=True)


def describe_exit(code: int | None) -> str:
    if code is None:
        return 'still running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit status {code}'


def program(spec) -> list[str]:
    """The command line of a ``NodeSpec``: its ``command``, or the workspace executable."""
    return list(spec.command) if spec.command else [find_executable(spec.package, spec.executable)]


def find_executable(package: str, executable: str) -> str:
    """``lib/<package>/<executable>`` of the sourced workspace, found as ``ros2 run`` finds it
    (``cbf_transport_common.commands``)."""
    from cbf_transport_common.commands import CommandNotFound, resolve
    try:
        return resolve(executable, package).path
    except CommandNotFound as exc:
        raise ConfigError(f'launch: {exc}\n(fix launch.*.package / launch.*.executable, or build the '
                          f'workspace: ros2_ws/setup.sh)') from None


@dataclass
class ManagedNode:
    name: str
    cmd: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    thread: threading.Thread | None = None
    expected_exit: bool = False
    lines: list[str] = field(default_factory=list)

    def start(self, env: dict, quiet: bool, zygote=None) -> None:
        """Start the node: forked by ``zygote`` (a :class:`~.zygote.Zygote`) when it can fork this
        command in this environment, otherwise its program on its own."""
        self.log = open(self.log_path, 'w')
        # its own session (Ctrl-C reaches the launcher, which stops the nodes in order), and
        # SIGTERM from the kernel if the launcher dies without stopping it
        if zygote is not None and zygote.can_fork(self.cmd, env):
            self.proc = zygote.spawn(self.cmd)
        else:
            self.proc = subprocess.Popen(self.cmd, env=env, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         start_new_session=True, text=True, bufsize=1,
                                         preexec_fn=die_with_parent(signal.SIGTERM))
        self.thread = threading.Thread(target=self._pump, args=(quiet,), daemon=True)
        self.thread.start()

    def _pump(self, quiet: bool) -> None:
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            self.lines.append(line)
            del self.lines[:-50]
            if not quiet or any(w in line for w in ('WARN', 'ERROR', 'FATAL', 'Traceback')):
                print(f'[{self.name}] {line}', end='', flush=True)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def signal(self, sig) -> None:
        if self.alive():
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def finish(self) -> None:
        if self.thread is not None:
            self.thread.join(timeout=5)
        if self.proc is not None and self.proc.stdout is not None and not (self.thread and self.thread.is_alive()):
            self.proc.stdout.close()
        if getattr(self, 'log', None):
            self.log.close()


#: Nice values of the control loop in real time (the plant above the controllers; the recorder
#: lowers its own to +10). Not SCHED_FIFO: with it a DDS or executor thread that polls starves
#: the others of its process and a lockstep step never completes (seen here).
RT_NICE = {'simulator': -15, 'allocator': -10, 'uav': -10}


def raised_priority_allowed() -> bool:
    """Whether this process may start children with a negative nice value (CAP_SYS_NICE)."""
    try:
        return subprocess.run(['nice', '-n', '-1', 'true'], capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
