"""The suite's test workers share one machine: what measures time takes it alone.

``ros2_ws/cbf test`` runs the tests in parallel workers (pytest-xdist, ``-n`` in pytest.ini). A
real-time run (the launcher's preflight measures whether the machine holds the rate), a benchmark
or a timing check is only right on a machine nothing else loads, so such a test (marked
``realtime``) holds the machine exclusively, and every other test holds it shared: a readers-writer
lock on a file that the workers of one pytest run share (``fcntl.flock``). A turnstile (a second
lock every taker passes) keeps a waiting exclusive taker from being starved by a stream of shared
ones: once it waits, no new shared taker gets in, and it runs as soon as the tests already running
end.
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

_DIR: Path | None = None


def set_dir(path: Path) -> None:
    """Where the lock files live: a folder every worker of this pytest run sees."""
    global _DIR
    path.mkdir(parents=True, exist_ok=True)
    _DIR = path


@contextmanager
def hold(exclusive: bool):
    """Hold the machine shared (any number of tests at once) or exclusively (this test alone)."""
    if _DIR is None:                # not under pytest's plugin (a module run on its own)
        yield
        return
    gate = os.open(_DIR / 'machine.turnstile', os.O_RDWR | os.O_CREAT, 0o644)
    lock = os.open(_DIR / 'machine.lock', os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        finally:
            fcntl.flock(gate, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    finally:
        os.close(lock)
        os.close(gate)
