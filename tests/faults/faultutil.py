"""Helpers of the fault tests: run the launcher as a child process and read its bag."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import yaml
from rosutil import CONFIG


def scenario(tmp_path: Path, base: str = 'paper.yaml', **sections) -> Path:
    """A scenario file: ``config/<base>`` with ``sections`` merged in (one level deep)."""
    data = yaml.safe_load((CONFIG / base).read_text())
    for sec, values in sections.items():
        if isinstance(values, dict) and isinstance(data.get(sec), dict):
            data[sec].update(values)
        else:
            data[sec] = values
    path = tmp_path / f'scenario_{len(list(tmp_path.glob("scenario_*")))}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def launch(tmp_path: Path, cfg: Path, *args: str, out: str = 'out', prefix=(), env=None,
           timeout: float = 180.0):
    """Run ``cbf_launch`` to the end; returns (exit code, log text, output folder)."""
    out_dir = tmp_path / out
    log = tmp_path / f'{out}.log'
    base = dict(os.environ if env is None else env)
    base.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with open(log, 'w') as f:
        proc = subprocess.Popen([*prefix, sys.executable, '-u', '-m', 'cbf_transport_launch.launcher',
                                 '--config', str(cfg), '--out', str(out_dir), '--quiet', *args],
                                stdout=f, stderr=subprocess.STDOUT, start_new_session=True, env=base)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
            raise AssertionError(f'launcher did not finish in {timeout} s:\n' + log.read_text()[-3000:]) from None
    return code, log.read_text(), out_dir
