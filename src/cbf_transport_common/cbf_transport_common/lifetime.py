"""Child processes that never outlive the command that started them (no rclpy; Linux).

Two mechanisms, used by every process the project starts:

* :func:`die_with_parent` -- a ``preexec_fn`` for ``subprocess.Popen``: the kernel sends the child
  ``sig`` (``prctl(PR_SET_PDEATHSIG)``) when the process that started it dies, however it dies
  (SIGKILL included), so no node is left orphaned.
* :func:`InjectedCrash` -- a node's reproducible crash for fault studies (``faults.kill``): the
  node SIGKILLs itself when its input first reaches a plant time, so a lockstep run loses it at
  the same step every time, whatever the machine.
* :func:`call_forwarding` -- run a child in the foreground, in this process's group (so it keeps
  the terminal), pass on SIGTERM and SIGHUP sent to this process and wait for the child to end
  (the ``ros2_ws/cbf run`` wrapper). SIGINT is not passed on: Ctrl-C at a terminal reaches the
  whole foreground group, the child included, and a second SIGINT would interrupt its shutdown.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess

_PR_SET_PDEATHSIG = 1
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):      # not Linux: children only stop when told to
    _prctl = None


def die_with_parent(sig: int = signal.SIGTERM):
    """A ``preexec_fn`` that makes the child receive ``sig`` when its parent dies. If the parent
    is already gone by the time the child runs it, the child stops at once."""
    parent = os.getpid()

    def preexec() -> None:
        if _prctl is not None:
            _prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        if os.getppid() != parent:
            os._exit(128 + int(sig))
    return preexec


FORWARDED = (signal.SIGTERM, signal.SIGHUP)


def call_forwarding(args: list[str], env: dict | None = None) -> int:
    """Run ``args`` to its end, forwarding SIGTERM/SIGHUP to it (see the module docstring); its exit status
    (``128 + signal`` if a signal ended it, as a shell reports it). The child also gets SIGTERM
    if this process is killed outright."""
    proc = subprocess.Popen(args, env=env, preexec_fn=die_with_parent(signal.SIGTERM))

    def forward(signum, _frame):
        try:
            proc.send_signal(signum)
        except ProcessLookupError:
            pass
    old = {s: signal.signal(s, forward) for s in FORWARDED}
    old[signal.SIGINT] = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        code = proc.wait()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return 128 - code if code < 0 else code


class InjectedCrash:
    """``faults.kill`` inside a node: :meth:`check` SIGKILLs this process (no clean-up, as a real
    crash) once a message stamped at or after ``at`` seconds of plant time arrives (``at`` < 0:
    never). The line ``say`` prints first tells the launcher that the death was the injected one."""

    MARK = 'faults.kill: SIGKILL'

    def __init__(self, at: float, say=print):
        self.at_ns = round(at * 1e9) if at >= 0 else None
        self.say = say

    def check(self, stamp_ns: int) -> None:
        if self.at_ns is not None and stamp_ns >= self.at_ns:
            self.say(f'{self.MARK} at plant t = {stamp_ns * 1e-9:.3f} s (the injected crash)')
            import sys
            sys.stdout.flush()
            sys.stderr.flush()
            os.kill(os.getpid(), signal.SIGKILL)
