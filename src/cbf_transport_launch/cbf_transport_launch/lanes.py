"""Several launches side by side: each one a ``Launcher`` in a process of its own, at most
``lanes`` at a time, for the jobs that run a list of independent lockstep runs (``cbf_paper``,
``cbf_results``, ``cbf_compare_plants``).

A lockstep run spends much of its wall time waiting (discovery, a lockstep step's round trip,
the nodes' start-up and shutdown) and holds about 1.2 of the two cores while it steps, so two
at once finish sooner than one after the other; their results do not change (a lockstep run is
deterministic). Each run reserves a ROS domain of its own (a batch started with
``ROS_DOMAIN_ID`` set still gives every run its own: runs of one batch must not hear each
other), writes its launcher's output to ``OUT/launch.log`` and is reported in one line when it
ends. Ctrl-C or SIGTERM stops every run in progress (each stops its nodes) and starts no more.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path

from cbf_transport_common.lifetime import die_with_parent

from .launcher import EXIT_INTERRUPTED

#: the lines of a run's output that the batch passes on, prefixed with the run's name
RELAYED = ('progress:', 'WARN', 'ERROR', 'FATAL', 'FAILED', 'Traceback')


@dataclass
class Run:
    """One launch of a batch: its name (in the progress lines), its checked config, its folder."""

    name: str
    cfg: object
    out: Path


class _Lane:
    """A run's launcher in a child process (``python -m cbf_transport_launch.lanes RUN.pickle``):
    a fresh interpreter, not a fork (a fork of a process with threads can deadlock)."""

    def __init__(self, run: Run, own_domain: bool, quiet: bool):
        self.run, self.t0 = run, time.monotonic()
        run.out.mkdir(parents=True, exist_ok=True)
        spec = run.out / 'launch.pickle'
        spec.write_bytes(pickle.dumps({'cfg': run.cfg, 'out': str(run.out), 'quiet': quiet,
                                       'keep_pace': not own_domain, 'own_domain': own_domain}))
        env = dict(os.environ)
        with open(run.out / 'launch.log', 'wb') as log:
            self.proc = subprocess.Popen([sys.executable, '-u', '-m', 'cbf_transport_launch.lanes', str(spec)],
                                         env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         preexec_fn=die_with_parent(signal.SIGTERM))
        self.pidfd = os.pidfd_open(self.proc.pid)

    def fileno(self) -> int:        # readable when the child has exited (multiprocessing.connection.wait)
        return self.pidfd

    def finish(self) -> int:
        code = self.proc.wait()
        os.close(self.pidfd)
        (self.run.out / 'launch.pickle').unlink(missing_ok=True)
        return code if code >= 0 else EXIT_INTERRUPTED


def _child(spec: Path) -> int:
    job = pickle.loads(spec.read_bytes())
    from cbf_transport_common.validation import ConfigError

    from .launcher import EXIT_CONFIG, Launcher
    try:
        # a run beside others is not this machine's pace of one run alone: not kept for the estimate
        return Launcher(job['cfg'], Path(job['out']), quiet=job['quiet'], progress_interval=10.0,
                        keep_pace=job['keep_pace'], own_domain=job['own_domain']).run()
    except ConfigError as exc:
        print(f'[launch] config error: {exc}', flush=True)
        return EXIT_CONFIG


def _relay(run: Run, offsets: dict, tag: str, verbose: bool) -> None:
    """Print the new complete lines of the run's output that say where it is or what went wrong."""
    try:
        with open(run.out / 'launch.log', 'rb') as f:
            f.seek(offsets.get(run.name, 0))
            chunk = f.read()
    except OSError:
        return
    end = chunk.rfind(b'\n') + 1
    offsets[run.name] = offsets.get(run.name, 0) + end
    for line in chunk[:end].decode(errors='replace').splitlines():
        if verbose or any(w in line for w in RELAYED):
            print(f'[{tag}] {run.name}: {line.removeprefix("[launch] ")}', flush=True)


def tail(path: Path, lines: int = 15) -> str:
    try:
        return ''.join(path.read_text(errors='replace').splitlines(True)[-lines:])
    except OSError:
        return ''


def run_lanes(runs: list[Run], lanes: int = 2, tag: str = 'lanes', stop_on_failure: bool = True,
              verbose: bool = False) -> dict[str, int]:
    """Launch ``runs``, at most ``lanes`` at a time, in list order; the exit code of each run
    that was started, by name. With ``stop_on_failure`` a run that fails starts no more runs
    (those in progress end normally). ``verbose``: pass on every line of the runs' output (each
    node's log too), not only progress, warnings and errors."""
    if lanes < 1:
        raise ValueError(f'lanes = {lanes}: give at least 1')
    todo = list(runs)
    running: list[_Lane] = []
    codes: dict[str, int] = {}
    offsets: dict[str, int] = {}            # run name -> bytes of its launch.log already read
    stop = {'signal': None}

    def on_signal(signum, _frame):
        stop['signal'] = signum
        for lane in running:
            if lane.proc.poll() is None:
                lane.proc.send_signal(signum)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    t_all = time.monotonic()
    try:
        while todo or running:
            while todo and len(running) < lanes and stop['signal'] is None:
                run = todo.pop(0)
                running.append(_Lane(run, lanes > 1, not verbose))
                print(f'[{tag}] started {run.name} ({len(codes) + len(running)}/{len(runs)}; output in '
                      f'{run.out / "launch.log"})', flush=True)
            if not running:
                break
            ended = wait(running, timeout=1.0)
            for lane in running:
                _relay(lane.run, offsets, tag, verbose)
            for lane in ended:
                running.remove(lane)
                code = codes[lane.run.name] = lane.finish()
                print(f'[{tag}] {lane.run.name}: exit {code} after {time.monotonic() - lane.t0:.0f} s', flush=True)
                if code != 0 and stop['signal'] is None:
                    print(f'[{tag}] {lane.run.name} failed; the end of {lane.run.out / "launch.log"}:\n'
                          + tail(lane.run.out / 'launch.log'), file=sys.stderr, flush=True)
                    if stop_on_failure:
                        todo.clear()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if stop['signal'] is None:
        print(f'[{tag}] {len(codes)} runs in {time.monotonic() - t_all:.0f} s of wall time, '
              f'{min(lanes, len(runs))} at a time', flush=True)
    return codes


if __name__ == '__main__':
    sys.exit(_child(Path(sys.argv[1])))
