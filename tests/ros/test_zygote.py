"""Nodes forked from a zygote (``cbf_transport_launch.zygote``, ``launch.start: fork``): a child
is set up as a fresh process (argv, environment, working folder, session, output), its end is
reported as ``Popen`` reports one, it dies with the zygote, what cannot be forked is said, and
a launch whose nodes are forked flies exactly as one whose nodes are exec'd."""

import os
import signal
import sys
import textwrap
import time

import numpy as np
import pytest
from rosutil import CONFIG

from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_launch.lanes import Run, run_lanes
from cbf_transport_launch.processes import find_executable
from cbf_transport_launch.zygote import Zygote
from cbf_transport_scenario.scenario_file import load_config


def script(tmp_path, name: str, body: str, interpreter: str = sys.executable):
    p = tmp_path / name
    p.write_text(f'#!{interpreter}\n' + textwrap.dedent(body))
    p.chmod(0o755)
    return str(p)


def alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def wait_for(pred, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
        time.sleep(0.02)


@pytest.fixture
def env():
    return dict(os.environ, ZYGOTE_TEST='seen')


def test_a_child_is_set_up_as_a_fresh_process(tmp_path, env):
    prog = script(tmp_path, 'child.py', '''
        import os, sys
        print('argv', sys.argv[1:])
        print('env', os.environ['ZYGOTE_TEST'], 'cwd', os.getcwd())
        print('own session', os.getsid(0) == os.getpid(), 'nice', os.nice(0))
        print('name', open('/proc/self/comm').read().strip())
        print('on stderr too', file=sys.stderr)
        sys.exit(3)
    ''')
    work = tmp_path / 'work'
    work.mkdir()
    with Zygote([prog], env) as z:
        assert z.can_fork([prog, 'a'], env) and z.can_fork(['nice', '-n', '5', prog], env)
        p = z.spawn(['nice', '-n', '5', prog, 'a', 'b c'], cwd=str(work))
        out = p.stdout.read()
        assert p.wait(30) == 3 and p.poll() == 3
    assert "argv ['a', 'b c']" in out
    assert f'env seen cwd {work}' in out
    base = os.nice(0)
    assert f'own session True nice {base + 5}' in out
    assert 'on stderr too' in out
    assert 'name child.py' in out              # as ps and pgrep show it


def test_a_death_by_signal_is_reported_as_popen_reports_it(tmp_path, env):
    prog = script(tmp_path, 'sleeper.py', '''
        import time
        print('ready', flush=True)
        time.sleep(120)
    ''')
    with Zygote([prog], env) as z:
        term, intr = z.spawn([prog]), z.spawn([prog])
        assert term.stdout.readline() == 'ready\n' and intr.stdout.readline() == 'ready\n'
        assert term.poll() is None
        os.killpg(term.pid, signal.SIGTERM)
        os.killpg(intr.pid, signal.SIGINT)       # KeyboardInterrupt, then death by SIGINT
        assert term.wait(30) == -signal.SIGTERM
        assert intr.wait(30) == -signal.SIGINT
        assert 'KeyboardInterrupt' in intr.stdout.read()


def test_the_children_die_with_the_zygote(tmp_path, env):
    prog = script(tmp_path, 'sleeper.py', '''
        import time
        print('ready', flush=True)
        time.sleep(120)
    ''')
    z = Zygote([prog], env)
    p = z.spawn([prog])
    assert p.stdout.readline() == 'ready\n'
    z.proc.kill()
    assert p.wait(30) == -signal.SIGKILL
    wait_for(lambda: not alive(p.pid), 30, 'the child to be gone')
    z.close()


def test_what_it_cannot_fork_is_said(tmp_path, env):
    other = script(tmp_path, 'other.py', 'print(1)\n', interpreter='/usr/bin/python3-not-this-one')
    with Zygote([], env) as z:
        assert not z.can_fork(['/bin/sleep', '1'], env)            # not a Python script
        assert not z.can_fork([other], env)                        # another interpreter
        mine = script(tmp_path, 'mine.py', 'print(1)\n')
        assert z.can_fork([mine], env)
        assert not z.can_fork([mine], dict(env, ZYGOTE_TEST='other'))   # the modules saw another environment


def test_a_console_script_runs_its_entry_point(env):
    prog = find_executable('cbf_transport_launch', 'cbf_launch')
    with Zygote([prog], env) as z:
        p = z.spawn([prog, '--help'])
        out = p.stdout.read()
        assert p.wait(60) == 0, out
    assert out.startswith('usage: cbf_launch'), out[:500]


@pytest.mark.ros
@pytest.mark.slow
def test_forked_nodes_fly_as_execd_nodes_do(tmp_path):
    runs = [Run(start, load_config(CONFIG / 'paper.yaml', {'run': {'duration': 0.5, 'window_start': 0.0},
                                                           'launch': {'start': start}}), tmp_path / start)
            for start in ('fork', 'exec')]
    assert run_lanes(runs, lanes=1) == {'fork': 0, 'exec': 0}
    logs = {r.name: (r.out / 'launch.log').read_text() for r in runs}
    assert logs['fork'].count(', forked): ') == 6 and ', exec): ' not in logs['fork'], logs['fork']
    assert logs['exec'].count(', exec): ') == 6 and ', forked): ' not in logs['exec'], logs['exec']
    ff, fe = flight_from_bag(tmp_path / 'fork' / 'bag'), flight_from_bag(tmp_path / 'exec' / 'bag')
    assert ff.steps == fe.steps == 100
    np.testing.assert_array_equal(ff.x, fe.x)
    np.testing.assert_array_equal(ff.q, fe.q)
