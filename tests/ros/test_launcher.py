"""The launcher's failure paths: each gives a clear error, leaves no orphan process, and a bag
that still opens with everything recorded up to the failure."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rosutil import CONFIG, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def start_launcher(tmp_path, *args, config: dict | None = None):
    cfg = tmp_path / 'scenario.yaml'
    cfg.write_text(yaml.safe_dump({'base': str(CONFIG / 'paper.yaml'), **(config or {})}))
    log = open(tmp_path / 'launcher.log', 'w')
    proc = subprocess.Popen([sys.executable, '-u', '-m', 'cbf_transport_launch.launcher', '--config', str(cfg),
                             '--out', str(tmp_path / 'out'), '--quiet', *args],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    return proc, tmp_path / 'launcher.log'


def pids_of(log_text: str) -> dict:
    return {m.group(1): int(m.group(2)) for m in re.finditer(r'started (\S+) \(pid (\d+)[,)]', log_text)}


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead too
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


def finish(proc, timeout=120) -> int:
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise


def assert_bag_opens(bag: Path) -> dict:
    from rosbags.highlevel import AnyReader
    counts = {}
    with AnyReader([bag]) as reader:
        for conn, _, _ in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def test_node_crashing_at_start(tmp_path):
    crash = [sys.executable, '-c', 'import sys; print("allocator: cannot start", flush=True); sys.exit(3)']
    proc, log = start_launcher(tmp_path, config={'launch': {'allocator': {'command': crash}}})
    code = finish(proc)
    text = log.read_text()
    assert code == 1, text
    assert 'node allocator died at start-up (exit status 3)' in text
    assert 'allocator: cannot start' in text           # its last lines are shown
    pids = pids_of(text)
    assert 'recorder' in pids and 'allocator' in pids
    assert not [n for n, p in pids.items() if alive(p)], 'orphan processes left'
    # every node starts at once: the recorder may not have opened its bag before the crash ended
    # the run (nothing was published, nothing lost); a bag it did open is closed and opens
    if (tmp_path / 'out' / 'bag').exists():
        assert_bag_opens(tmp_path / 'out' / 'bag')


def test_node_killed_mid_run(tmp_path):
    proc, log = start_launcher(tmp_path, '--duration', '60')
    try:
        wait_for(lambda: re.search(r'progress: t = +([0-9.]+)', log.read_text())
                 and float(re.findall(r'progress: t = +([0-9.]+)', log.read_text())[-1]) > 0.2,
                 timeout=180, what='the run to make progress')
        victim = pids_of(log.read_text())['uav2']
        os.kill(victim, signal.SIGKILL)
        code = finish(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = log.read_text()
    assert code == 1, text
    assert 'node uav2 died (killed by SIGKILL)' in text
    pids = pids_of(text)
    assert not [n for n, p in pids.items() if alive(p)], 'orphan processes left'
    counts = assert_bag_opens(tmp_path / 'out' / 'bag')
    # every step the plant published before the failure is in the bag
    steps = counts['/team/state']
    assert steps > 20
    for i in (1, 3):       # every answered state: one command per state but the one in flight
        assert steps - 1 <= counts[f'/uav{i}/thrust_command'] <= steps


def test_ctrl_c_stops_everything_and_keeps_the_bag(tmp_path):
    proc, log = start_launcher(tmp_path, '--duration', '60')
    try:
        wait_for(lambda: 'progress: t =' in log.read_text(), timeout=180, what='progress')
        os.killpg(proc.pid, signal.SIGINT)
        code = finish(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = log.read_text()
    assert code == 130, text
    assert 'SIGINT: stopping every node' in text
    pids = pids_of(text)
    assert len(pids) == 6 and not [n for n, p in pids.items() if alive(p)]
    counts = assert_bag_opens(tmp_path / 'out' / 'bag')
    assert counts['/team/state'] > 0
