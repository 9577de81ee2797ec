"""The suite's machine lock (tests/machine.py): shared holders run together, an exclusive holder
runs alone. Each case uses a lock folder of its own (not the suite's, which this test holds)."""

import subprocess
import sys
import time
from pathlib import Path

import pytest

HOLDER = '''
import sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
import machine
machine.set_dir(Path({lockdir!r}))
log = Path({log!r})
log.write_text('waiting\\n')
with machine.hold(exclusive={exclusive!r}):
    log.write_text(f'in {{time.monotonic()}}\\n')
    while {hold!r} and not Path({release!r}).exists():
        time.sleep(0.01)
    log.write_text(log.read_text() + f'out {{time.monotonic()}}\\n')
'''


def _holder(tmp_path: Path, name: str, exclusive: bool, hold: bool):
    log = tmp_path / f'{name}.log'
    code = HOLDER.format(tests=str(Path(__file__).parents[1]), lockdir=str(tmp_path / 'locks'), log=str(log),
                         exclusive=exclusive, hold=hold, release=str(tmp_path / 'release'))
    return subprocess.Popen([sys.executable, '-c', code]), log


def _wait(what: str, condition, timeout: float = 20.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
        time.sleep(0.01)


def _times(log: Path) -> dict:
    return {k: float(v) for k, v in (line.split() for line in log.read_text().splitlines() if ' ' in line)}


def _blocked_on_a_lock(pid: int) -> bool:
    """The kernel lists the process as waiting for a file lock (a '->' line of /proc/locks)."""
    return any(line.split()[5] == str(pid) for line in Path('/proc/locks').read_text().splitlines()
               if '->' in line and len(line.split()) > 5)


@pytest.fixture
def children():
    procs = []
    yield procs
    for p in procs:             # a failed case leaves no holder behind
        if p.poll() is None:
            p.kill()
            p.wait()


def test_an_exclusive_holder_keeps_a_shared_taker_out_until_it_lets_go(tmp_path, children):
    a, a_log = _holder(tmp_path, 'a', exclusive=True, hold=True)
    children.append(a)
    _wait('the exclusive holder to be in', lambda: a_log.exists() and a_log.read_text().startswith('in'))
    b, b_log = _holder(tmp_path, 'b', exclusive=False, hold=False)
    children.append(b)
    _wait('the shared taker to wait on the lock',
          lambda: _blocked_on_a_lock(b.pid) or b_log.exists() and b_log.read_text().startswith('in'))
    (tmp_path / 'release').touch()
    assert a.wait(20) == 0 and b.wait(20) == 0
    assert _times(b_log)['in'] >= _times(a_log)['out'], 'the shared taker got in while the exclusive one held'


def test_shared_holders_run_together(tmp_path):
    a, a_log = _holder(tmp_path, 'a', exclusive=False, hold=True)
    _wait('the first shared holder to be in', lambda: a_log.exists() and a_log.read_text().startswith('in'))
    b, b_log = _holder(tmp_path, 'b', exclusive=False, hold=False)
    try:
        _wait('the second shared holder to get in beside the first',
              lambda: b_log.exists() and 'out' in b_log.read_text())
    finally:
        (tmp_path / 'release').touch()
        assert a.wait(20) == 0 and b.wait(20) == 0
    assert _times(b_log)['in'] < _times(a_log)['out']


def test_the_summary_names_the_exclusive_holds_and_the_waits_for_them(tmp_path):
    import machine
    folder = tmp_path / 'locks'
    (folder).mkdir()
    (folder / 'holds.log').write_text('s 100.000 100.000 130.000 tests/a.py::test_long\n'
                                      'x 110.000 130.000 150.000 tests/b.py::test_realtime\n'
                                      's 120.000 150.000 151.000 tests/c.py::test_short\n')
    first, *waits = machine.summary(folder)
    assert first.startswith('[machine] 1 exclusive holds, 20 s in all (the longest 20 s: tests/b.py::test_realtime)')
    assert 'takers waited 50 s in all, exclusive ones 20 s' in first
    assert waits[0].split() == ['waited', '30.0', 's', '(shared):', 'tests/c.py::test_short']
    (folder / 'holds.log').write_text('s 1.0 1.0 2.0 tests/a.py::test_x\n')
    assert machine.summary(folder) == []          # nothing held exclusively: nothing to say
