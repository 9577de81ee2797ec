"""Stopping a command stops everything it started: Ctrl-C or SIGTERM to a command typed as the
README types it (``ros2_ws/cbf run NAME ...``), and even SIGKILL to a launcher, leave no process of
the run behind within a few seconds (the launcher stops its nodes in order; a node whose launcher
died gets SIGTERM from the kernel; the sweeps stop their Dask workers)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time

import psutil
import pytest
from rosutil import ROOT, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]
CBF = str(ROOT / 'ros2_ws' / 'cbf')


class Command:
    """``ros2_ws/cbf run ARGS`` in a session of its own (as a terminal runs it), its output collected."""

    def __init__(self, args: list[str], cwd):
        env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
        self.proc = subprocess.Popen([CBF, 'run', *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, start_new_session=True)
        self.lines: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def output(self) -> str:
        return ''.join(self.lines)

    def descendants(self) -> list[psutil.Process]:
        try:
            return psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            return []


def _alive(procs: list[psutil.Process]) -> list[str]:
    left = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                left.append(f'{p.pid} {" ".join(p.cmdline())[:120]}')
        except psutil.NoSuchProcess:
            pass
    return left


def _stop_and_check(cmd: Command, how: str, ready: str, timeout: float = 240.0) -> None:
    wait_for(lambda: ready in cmd.output() or cmd.proc.poll() is not None, timeout, f'"{ready}" in the output')
    assert cmd.proc.poll() is None, cmd.output()[-3000:]
    procs = cmd.descendants()
    assert procs, 'the command started no process'
    if how == 'ctrl-c':                 # a terminal's Ctrl-C: SIGINT to the foreground process group
        os.killpg(cmd.proc.pid, signal.SIGINT)
    elif how == 'sigterm':              # `kill PID`, `timeout`: SIGTERM to the command only
        cmd.proc.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    cmd.proc.wait(timeout=60)
    wait_for(lambda: not _alive(procs), 30, 'every process of the run to end')
    assert time.monotonic() - t0 < 45
    assert not _alive(procs)


@pytest.mark.parametrize('how', ['ctrl-c', 'sigterm'])
def test_a_launch_stops_with_every_node(tmp_path, how):
    cmd = Command(['cbf_launch', '--duration', '60', '--out', str(tmp_path / 'run')], ROOT)
    _stop_and_check(cmd, how, 'progress: t =')
    assert (tmp_path / 'run' / 'bag' / 'metadata.yaml').is_file()      # the recorder closed the bag


def test_a_killed_launcher_takes_its_nodes_with_it(tmp_path):
    cmd = Command(['cbf_launch', '--duration', '60', '--out', str(tmp_path / 'run')], ROOT)
    wait_for(lambda: 'progress: t =' in cmd.output(), 240, 'the run to step')
    procs = cmd.descendants()
    launcher = [p for p in procs if 'cbf_launch' in ' '.join(p.cmdline())]
    assert launcher and len(procs) >= 6, [p.cmdline() for p in procs]
    launcher[0].kill()                  # no clean-up at all: the nodes get SIGTERM from the kernel
    wait_for(lambda: not _alive(procs), 30, 'the nodes of a killed launcher to end')
    cmd.proc.wait(timeout=30)


def test_the_main_job_stops_with_its_runs(tmp_path):
    cmd = Command(['cbf_paper', '--out', str(tmp_path / 'paper')], ROOT)
    _stop_and_check(cmd, 'ctrl-c', 'progress: t =')


@pytest.mark.parametrize('args, ready', [
    (['cbf_sweep', '--grid', 'trajectory.speed=0.5,0.6,0.7,0.8,0.9,1.0,1.1,1.2', '--cbf', 'both', '--workers', '2',
      '--set', 'trajectory.feasibility=warn'], 'runs to compute'),
    (['cbf_collision_study'], 'runs to compute'),
    (['cbf_link_faults', '--duration', '30'], 'started simulator'),
])
def test_the_studies_stop_with_their_workers(tmp_path, args, ready):
    cmd = Command([*args, '--out', str(tmp_path / 'study')], ROOT)
    _stop_and_check(cmd, 'sigterm', ready)
