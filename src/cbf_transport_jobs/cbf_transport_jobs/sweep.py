"""``cbf_sweep``: the in-process reference run over a grid and/or random samples of config keys,
on Dask distributed, resumable.

    cbf_sweep --config config/paper.yaml --grid trajectory.speed=0.5,1,1.5 \\
              --grid disturbances.scale=0,1,2 --cbf both --seeds 3 --workers 2 --out out/sweep

What it does (the plan itself is ``sweep_plan.py``):

1. resolves every run before anything starts (a bad key, value or range: a named error, exit 2);
2. skips every run whose result is already cached: ``OUT/runs/<key>.json``, one small file per
   run, written atomically by this process as each result arrives, so an interrupted sweep (Ctrl-C,
   a killed worker, a killed client) resumes where it stopped when the same command is run again;
3. runs the rest on a Dask cluster: a LocalCluster (``--workers N`` processes, 1 thread each,
   listening on 127.0.0.1 only, no dashboard) or the scheduler at ``--scheduler ADDRESS``; a
   progress line on stderr (done/total, runs per minute, ETA);
4. writes ``OUT/sweep.parquet`` and ``OUT/sweep.csv`` (one row per run: swept values, seed, CBF,
   outcome flags, every metric of ``ClosedLoopRun.metrics()``), ``OUT/figures/`` (success rate,
   min h, min D, RMS against each swept key, with and without the CBF; heat maps over the first
   two swept keys) and ``OUT/report.json`` (runs, wall time, runs per minute per worker count, the
   mean single-run time as the floor, the cores the workers got); the report is printed and
   appended to ``OUT/reports.jsonl`` (one line per invocation: a resumed sweep keeps the figures
   of every part).

Exit status: 0 when every run has a result, 1 when some failed (errors in the report; rerun to
retry them), 2 for bad options, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario import options

from .sweep_plan import Plan, execute, make_plan, row_of, warm_up

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130


def _say(msg: str) -> None:
    print(f'[sweep] {msg}', file=sys.stderr, flush=True)


# -- cache ------------------------------------------------------------------------------------
def cache_path(out: Path, key: str) -> Path:
    return Path(out) / 'runs' / f'{key}.json'


def read_cached(out: Path, key: str) -> dict | None:
    """The cached result of run ``key``, or None (missing, unreadable or for another key)."""
    p = cache_path(out, key)
    try:
        res = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    return res if isinstance(res, dict) and res.get('key') == key and 'metrics' in res else None


def write_cached(out: Path, result: dict) -> None:
    """Write one result atomically (a temporary file renamed over the target)."""
    p = cache_path(out, result['key'])
    tmp = p.with_suffix(f'.tmp{os.getpid()}')
    tmp.write_text(json.dumps(result, allow_nan=True))
    os.replace(tmp, p)


# -- progress -------------------------------------------------------------------------------------
class Progress:
    """``done/total`` runs, runs per minute and ETA on stderr (a rewritten line on a terminal,
    a line every ``every`` seconds otherwise)."""

    def __init__(self, total: int, cached: int, stream=sys.stderr, every: float = 10.0):
        self.total, self.cached, self.done, self.failed = total, cached, 0, 0
        self.t0 = time.perf_counter()
        self.stream, self.every, self.last = stream, every, -math.inf
        self.tty = hasattr(stream, 'isatty') and stream.isatty()

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.done / el * 60.0 if el > 0 else 0.0
        left = self.total - self.cached - self.done - self.failed
        eta = left / (rate / 60.0) if rate > 0 else math.inf
        eta_s = '?' if math.isinf(eta) else f'{int(eta // 60)}m{int(eta % 60):02d}s'
        return (f'[sweep] {self.cached + self.done + self.failed}/{self.total} runs '
                f'({self.cached} cached, {self.failed} failed), {rate:.1f} runs/min, ETA {eta_s}')

    def update(self, ok: bool = True) -> None:
        if ok:
            self.done += 1
        else:
            self.failed += 1
        now = time.perf_counter()
        if self.tty:
            print('\r' + self.line(), end='', file=self.stream, flush=True)
        elif now - self.last >= self.every:
            self.last = now
            print(self.line(), file=self.stream, flush=True)

    def finish(self) -> None:
        print(('\r' if self.tty else '') + self.line(), file=self.stream, flush=True)


# -- running ------------------------------------------------------------------------------------
@dataclass
class Outcome:
    results: dict = field(default_factory=dict)     # key -> result (cached or new)
    errors: dict = field(default_factory=dict)      # key -> message
    cached: int = 0
    computed: int = 0
    workers: int = 0
    scheduler: str = ''
    startup_s: float = 0.0
    wall_s: float = 0.0
    task_s: list = field(default_factory=list)      # per computed run: wall time [s]
    cpu_s: list = field(default_factory=list)       # per computed run: CPU time [s]


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` processes with 1 thread each. Everything listens on
    127.0.0.1 only: the scheduler, the nannies, the workers, and the scheduler's HTTP server
    (health and metrics routes; no dashboard, bokeh is not installed) on a free port."""
    from distributed import LocalCluster
    return LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, host='127.0.0.1',
                        dashboard_address='127.0.0.1:0', worker_dashboard_address=None,
                        silence_logs=logging.ERROR)


def run_plan(plan: Plan, out: Path, workers: int = 2, scheduler: str | None = None,
             progress: bool = True, on_result=None, compute: bool = True) -> Outcome:
    """Compute every run of ``plan`` not cached under ``out`` (see the module docstring).

    ``on_result(result, client)`` is called after each new result is cached (tests use it to kill
    a worker mid-sweep). Ctrl-C stops the cluster and raises KeyboardInterrupt; what finished is
    cached. ``compute=False``: only read the cache (the missing runs are left out)."""
    out = Path(out)
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    oc = Outcome()
    pending = {}
    for r in plan.runs:
        if r.key in oc.results or r.key in pending:
            continue
        c = read_cached(out, r.key)
        if c is not None:
            oc.results[r.key] = c
        else:
            pending[r.key] = r
    oc.cached = len(oc.results)
    total = len(oc.results) + len(pending)
    if not pending:
        _say(f'all {total} runs are cached in {out / "runs"}; nothing to compute')
        return oc
    if not compute:
        _say(f'{len(pending)} of {total} runs are not cached yet; --no-compute: left out')
        return oc
    from distributed import Client, as_completed
    t0 = time.perf_counter()
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout='30s')
        oc.scheduler = scheduler
    else:
        cluster = local_cluster(workers)
        client = Client(cluster)
        oc.scheduler = 'LocalCluster on 127.0.0.1'
    futures = []
    try:
        info = client.scheduler_info(n_workers=-1) if _takes_n_workers(client) else client.scheduler_info()
        oc.workers = sum(w.get('nthreads', 1) for w in info['workers'].values())
        client.run(warm_up)
        oc.startup_s = time.perf_counter() - t0
        _say(f'{len(pending)} of {total} runs to compute ({oc.cached} cached) on {oc.workers} '
             f'worker thread(s), {oc.scheduler}; started in {oc.startup_s:.1f} s')
        prog = Progress(total, oc.cached) if progress else None
        t1 = time.perf_counter()
        data = client.scatter(plan.data, broadcast=True)
        futures = [client.submit(execute, data, plan.config, r.overrides, r.key, r.seed, plan.version,
                                 key=f'cbf-run-{r.key}', pure=False)
                   for r in pending.values()]
        for fut in as_completed(futures):
            key = fut.key[len('cbf-run-'):] if isinstance(fut.key, str) else str(fut.key)
            try:
                res = fut.result()
            except Exception as exc:   # KilledWorker after too many deaths, cancelled, ...
                res = {'key': key, 'error': f'{type(exc).__name__}: {exc}'}
            if 'error' in res:
                oc.errors[res['key']] = res['error']
                if prog:
                    prog.update(ok=False)
                continue
            write_cached(out, res)
            oc.results[res['key']] = res
            oc.computed += 1
            oc.task_s.append(float(res.get('task_s', math.nan)))
            oc.cpu_s.append(float(res.get('cpu_s', math.nan)))
            if prog:
                prog.update()
            if on_result is not None:
                on_result(res, client)
        oc.wall_s = time.perf_counter() - t1
        if prog:
            prog.finish()
    finally:
        for f in futures:
            f.release()
        client.close()
        if cluster is not None:
            cluster.close()
    return oc


def _takes_n_workers(client) -> bool:
    import inspect
    return 'n_workers' in inspect.signature(client.scheduler_info).parameters


# -- tables and report ------------------------------------------------------------------------------
def table(plan: Plan, oc: Outcome):
    """The rows of every run with a result, in plan order (a pandas DataFrame)."""
    import pandas as pd
    rows = [row_of(r, oc.results[r.key]) for r in plan.runs if r.key in oc.results]
    return pd.DataFrame(rows)


def write_table(df, out: Path) -> list[Path]:
    out = Path(out)
    paths = [out / 'sweep.parquet', out / 'sweep.csv']
    df.to_parquet(paths[0], index=False)
    df.to_csv(paths[1], index=False)
    return paths


def report(plan: Plan, oc: Outcome) -> dict:
    """Counts, wall time, runs per minute (per worker), and the floor: the mean single-run time;
    ``cores_used``: the runs' CPU time over the sweep's wall time (what the workers got of the
    machine: below the worker count when other processes take the cores)."""
    ts = [t for t in oc.task_s if not math.isnan(t)]
    cs = [c for c in oc.cpu_s if not math.isnan(c)]
    mean = sum(ts) / len(ts) if ts else math.nan
    rate = oc.computed / oc.wall_s * 60.0 if oc.wall_s > 0 else math.nan
    ideal = 60.0 * oc.workers / mean if ts and oc.workers else math.nan
    return {
        'config': plan.config, 'code_version': plan.version, 'runs': len(plan.runs),
        'unique_runs': len({r.key for r in plan.runs}), 'cached': oc.cached, 'computed': oc.computed,
        'failed': len(oc.errors), 'workers': oc.workers, 'scheduler': oc.scheduler,
        'startup_s': oc.startup_s, 'wall_s': oc.wall_s, 'runs_per_min': rate,
        'runs_per_min_per_worker': rate / oc.workers if oc.workers else math.nan,
        'run_mean_s': mean, 'run_min_s': min(ts) if ts else math.nan, 'run_max_s': max(ts) if ts else math.nan,
        'run_cpu_mean_s': sum(cs) / len(cs) if cs else math.nan,
        'cores_used': sum(cs) / oc.wall_s if cs and oc.wall_s > 0 else math.nan,
        'ideal_runs_per_min': ideal, 'efficiency': rate / ideal if ideal and not math.isnan(ideal) else math.nan,
        'duration_s': plan.duration, 'errors': {k: v[-2000:] for k, v in oc.errors.items()},
    }


def report_text(rep: dict) -> str:
    lines = [f"runs {rep['runs']} ({rep['unique_runs']} distinct): {rep['computed']} computed, "
             f"{rep['cached']} cached, {rep['failed']} failed; {rep['duration_s']:g} s of plant time each"]
    if rep['computed']:
        lines.append(f"{rep['workers']} worker(s) ({rep['scheduler']}): wall time {rep['wall_s']:.1f} s "
                     f"(+ {rep['startup_s']:.1f} s start-up), {rep['runs_per_min']:.1f} runs/min, "
                     f"{rep['runs_per_min_per_worker']:.1f} runs/min per worker")
        lines.append(f"floor: one run takes {rep['run_mean_s']:.2f} s on a worker (min {rep['run_min_s']:.2f}, "
                     f"max {rep['run_max_s']:.2f}); {rep['workers']} busy workers would make "
                     f"{rep['ideal_runs_per_min']:.1f} runs/min: efficiency {rep['efficiency']:.2f}")
        lines.append(f"CPU: {rep['run_cpu_mean_s']:.2f} s per run; the workers used {rep['cores_used']:.2f} "
                     f"core(s) of the machine on average (of {os.cpu_count()})")
    for k, v in list(rep['errors'].items())[:5]:
        lines.append(f'FAILED {k}: {v.strip().splitlines()[-1] if v.strip() else v}')
    return '\n'.join('[sweep] ' + ln for ln in lines)


def _interrupt(signum, _frame):
    raise KeyboardInterrupt(f'signal {signum}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_sweep', description=__doc__.split('\n\n')[0])
    options.add_config_option(ap)
    ap.add_argument('--grid', action='append', default=[], metavar='KEY=v1,v2,...',
                    help='a grid axis, e.g. trajectory.speed=0.5,1,1.5 (repeatable: product)')
    ap.add_argument('--sample', action='append', default=[], metavar='KEY=DIST',
                    help='a sampled key: uniform(a,b), loguniform(a,b) or choice(v1,v2,...) (repeatable)')
    ap.add_argument('--samples', type=int, default=0, help='random points of the --sample keys')
    ap.add_argument('--sample-seed', type=int, default=0, help='seed of the random points (default 0)')
    ap.add_argument('--seeds', type=int, default=1, help='seeds per point (random disturbances / mismatch)')
    ap.add_argument('--seed-start', type=int, default=0, help='first seed (default 0)')
    ap.add_argument('--cbf', default='both', help='on, off or both (default both)')
    ap.add_argument('--duration', type=float, default=None, help='plant seconds per run (default: the config)')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='override a config value for every run (repeatable)')
    ap.add_argument('--out', type=Path, required=True, help='output folder (runs/ cache, table, figures)')
    ap.add_argument('--workers', type=int, default=None, help='LocalCluster worker processes (default 2)')
    ap.add_argument('--scheduler', default=None, metavar='ADDRESS',
                    help='use the Dask scheduler at ADDRESS (e.g. tcp://127.0.0.1:8786) instead')
    ap.add_argument('--window-start', type=float, default=None,
                    help='errors (RMS, max) are taken after this plant time [s] (default: the config)')
    ap.add_argument('--no-figures', action='store_true', help='skip the figures')
    ap.add_argument('--no-compute', action='store_true',
                    help='compute nothing: table and figures of the runs cached so far')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    a = ap.parse_args(argv)
    from cbf_transport_scenario.scenario_file import parse_set
    if a.config is None:
        from cbf_transport_scenario.options import default_config
        a.config = default_config()
    try:
        if a.scheduler and a.workers is not None:
            raise ConfigError('--workers starts a LocalCluster, --scheduler uses another: give one')
        workers = 2 if a.workers is None else a.workers
        if workers < 1:
            raise ConfigError(f'--workers {workers}: need at least 1')
        plan = make_plan(a.config, a.grid, a.sample, a.samples, a.seeds, a.seed_start, a.cbf, a.duration,
                         a.sample_seed, parse_set(a.set), a.window_start)
    except ConfigError as exc:
        _say(f'error: {exc}')
        return EXIT_CONFIG
    _say(f'{len(plan.runs)} runs planned ({plan.config}, swept: {", ".join(plan.keys) or "nothing"}, '
         f'seeds {plan.seeds_used[0]}..{plan.seeds_used[-1]}, CBF {a.cbf}); code version {plan.version}')
    for note in plan.notes:
        _say(f'note: {note}')
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        oc = run_plan(plan, a.out, workers=workers, scheduler=a.scheduler, progress=not a.quiet,
                      compute=not a.no_compute)
    except KeyboardInterrupt:
        done = sum(1 for r in {r.key for r in plan.runs} if read_cached(a.out, r) is not None)
        _say(f'interrupted: {done} of {len({r.key for r in plan.runs})} runs are cached in {a.out / "runs"}; '
             'run the same command again to compute the rest')
        return EXIT_INTERRUPTED
    rep = report(plan, oc)
    rep['finished'] = time.strftime('%Y-%m-%d %H:%M:%S')
    (a.out / 'report.json').write_text(json.dumps(rep, indent=2))
    with open(a.out / 'reports.jsonl', 'a') as f:   # every invocation's report, oldest first
        f.write(json.dumps(rep) + '\n')
    print(report_text(rep), file=sys.stderr, flush=True)
    df = table(plan, oc)
    if len(df):
        for p in write_table(df, a.out):
            _say(f'table: {p} ({len(df)} rows)')
        if not a.no_figures:
            from .sweep_figures import write_figures
            for p in write_figures(df, plan.keys, a.out / 'figures'):
                _say(f'figure: {p}')
    return EXIT_FAILED if oc.errors else EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
