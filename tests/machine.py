"""The suite's test workers share one machine: what measures time takes it alone.

``ros2_ws/cbf test`` runs the tests in parallel workers (pytest-xdist, ``-n`` in pytest.ini). A
real-time run (the launcher's preflight measures whether the machine holds the rate) or a timing
check is only right on a machine nothing else loads, so such a test (marked ``realtime``) holds
the machine exclusively, and every other test holds it shared: a readers-writer
lock on a file that the workers of one pytest run share (``fcntl.flock``). A turnstile (a second
lock every taker passes) keeps a waiting exclusive taker from being starved by a stream of shared
ones: once it waits, no new shared taker gets in, and it runs as soon as the tests already running
end.
"""

from __future__ import annotations

import fcntl
import os
import time
from contextlib import contextmanager
from pathlib import Path

_DIR: Path | None = None


def set_dir(path: Path) -> None:
    """Where the lock files live: a folder every worker of this pytest run sees."""
    global _DIR
    path.mkdir(parents=True, exist_ok=True)
    _DIR = path


@contextmanager
def hold(exclusive: bool, what: str = ''):
    """Hold the machine shared (any number of tests at once) or exclusively (this test alone).
    Each hold is a line of ``holds.log`` in the lock folder (:func:`summary`)."""
    if _DIR is None:                # not under pytest's plugin (a module run on its own)
        yield
        return
    gate = os.open(_DIR / 'machine.turnstile', os.O_RDWR | os.O_CREAT, 0o644)
    lock = os.open(_DIR / 'machine.lock', os.O_RDWR | os.O_CREAT, 0o644)
    asked = time.time()
    try:
        fcntl.flock(gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        finally:
            fcntl.flock(gate, fcntl.LOCK_UN)
        got = time.time()
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
            _log(f'{"x" if exclusive else "s"} {asked:.3f} {got:.3f} {time.time():.3f} {what}')
    finally:
        os.close(lock)
        os.close(gate)


def _log(line: str) -> None:
    # one write of one line to a file opened for appending: the lines of the workers do not interleave
    fd = os.open(_DIR / 'holds.log', os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, (line.replace('\n', ' ') + '\n').encode())
    finally:
        os.close(fd)


def summary(folder: Path) -> list[str]:
    """What the lock cost the run, from ``holds.log``: the exclusive holds, and how long the
    takers waited for them (a shared taker waits while an exclusive one runs or waits for the
    tests already running to end)."""
    try:
        rows = [ln.split(' ', 4) for ln in (folder / 'holds.log').read_text().splitlines()]
    except OSError:
        return []
    rows = [(k, float(a), float(g), float(r), w[0] if w else '') for k, a, g, r, *w in rows]
    ex = [r for r in rows if r[0] == 'x']
    if not ex:
        return []
    held = sum(r - g for _, _, g, r, _ in ex)
    longest = max(ex, key=lambda x: x[3] - x[2])
    waits = sorted(((g - a, k, w) for k, a, g, _, w in rows), reverse=True)
    return [f'[machine] {len(ex)} exclusive holds, {held:.0f} s in all (the longest {longest[3] - longest[2]:.0f} s: '
            f'{longest[4][:90]}); takers waited {sum(t for t, _, _ in waits):.0f} s in all, exclusive ones '
            f'{sum(t for t, k, _ in waits if k == "x"):.0f} s',
            *(f'  waited {t:6.1f} s ({"exclusive" if k == "x" else "shared"}): {w[:100]}' for t, k, w in waits[:5])]
