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

import multiprocessing as mp
import os
import signal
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


def _child(run: Run, own_domain: bool, preexec, quiet: bool) -> None:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_DFL)
    preexec()                               # SIGTERM when the batch's process dies
    if own_domain:
        os.environ.pop('ROS_DOMAIN_ID', None)
    run.out.mkdir(parents=True, exist_ok=True)
    fd = os.open(run.out / 'launch.log', os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    sys.stdout = os.fdopen(1, 'w', buffering=1)
    sys.stderr = os.fdopen(2, 'w', buffering=1)
    from .launcher import Launcher
    # its pace is not this machine's pace of one run alone: not remembered for the next run's estimate
    code = Launcher(run.cfg, run.out, quiet=quiet, progress_interval=10.0, keep_pace=not own_domain).run()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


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
    ctx = mp.get_context('fork')            # the parent holds no ROS context; a fork starts in ms
    todo = list(runs)
    running: dict = {}                      # sentinel -> (run, process, t0)
    codes: dict[str, int] = {}
    offsets: dict[str, int] = {}            # run name -> bytes of its launch.log already read
    stop = {'signal': None}

    def on_signal(signum, _frame):
        stop['signal'] = signum
        for _run, proc, _t in running.values():
            if proc.is_alive():
                os.kill(proc.pid, signum)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    t_all = time.monotonic()
    try:
        while todo or running:
            while todo and len(running) < lanes and stop['signal'] is None:
                run = todo.pop(0)
                proc = ctx.Process(target=_child, args=(run, lanes > 1, die_with_parent(signal.SIGTERM), not verbose),
                                   name=run.name)
                proc.start()
                running[proc.sentinel] = (run, proc, time.monotonic())
                print(f'[{tag}] started {run.name} ({len(codes) + len(running)}/{len(runs)}; output in '
                      f'{run.out / "launch.log"})', flush=True)
            if not running:
                break
            ready = wait(list(running), timeout=1.0)
            for run, _proc, _t in running.values():
                _relay(run, offsets, tag, verbose)
            for s in ready:
                run, proc, t0 = running.pop(s)
                proc.join()
                _relay(run, offsets, tag, verbose)
                code = proc.exitcode if proc.exitcode is not None and proc.exitcode >= 0 else EXIT_INTERRUPTED
                codes[run.name] = code
                print(f'[{tag}] {run.name}: exit {code} after {time.monotonic() - t0:.0f} s', flush=True)
                if code != 0 and stop['signal'] is None:
                    print(f'[{tag}] {run.name} failed; the end of {run.out / "launch.log"}:\n'
                          + tail(run.out / 'launch.log'), file=sys.stderr, flush=True)
                    if stop_on_failure:
                        todo.clear()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if stop['signal'] is None:
        print(f'[{tag}] {len(codes)} runs in {time.monotonic() - t_all:.0f} s of wall time, '
              f'{min(lanes, len(runs))} at a time', flush=True)
    return codes
