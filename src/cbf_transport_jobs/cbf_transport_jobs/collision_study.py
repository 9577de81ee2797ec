"""``cbf_collision_study``: how aggressive must the paper's scenario be before the team collides
without the CBF, and what the CBF does there.

Three one-parameter studies of the default controller on ``config/paper.yaml`` (paper start,
disturbances on), each run with and without the CBF, in process (``closed_loop``):

* ``trajectory.speed`` k: the paper's path flown k times faster (its lateral acceleration grows
  as k^2);
* ``trajectory.amplitude`` A of the sine [m];
* ``disturbances.scale``: every disturbance of section 5.1 multiplied.

Only the path and the disturbances change; no gain is touched. For each run: min D over all
pairs (< 0 is a collision), min h_i (< 0: a cable left its cone), RMS position error after
``run.window_start``. The runs are three one-key sweeps run as ``cbf_sweep`` runs them (the same
plan, cache and Dask workers: ``sweep.run_plan``; an interrupted study resumes from
``--out/runs``). Writes ``collision_study.json``, ``collision_study.md`` (a table) and
``collision_study.png`` into ``--out``; ``--workers`` worker processes (``--scheduler`` a cluster).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

from cbf_transport_analysis.figures import pyplot, save
from cbf_transport_analysis.metrics import markdown_table
from cbf_transport_scenario import options

STUDIES = {
    'speed': ('trajectory', 'speed', 'path speed k (the paper path flown k times faster)',
              [1.0, 1.25, 1.5, 1.75, 2.0, 2.125, 2.25, 2.375, 2.5]),
    'amplitude': ('trajectory', 'amplitude', 'sine amplitude A [m]',
                  [2.5, 3.5, 4.5, 5.5, 6.0, 6.5, 7.0, 7.5]),
    'disturbance': ('disturbances', 'scale', 'disturbance scale',
                    [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0]),
}


def plan(config: str, names: list[str], duration: float | None):
    """One sweep plan (``sweep_plan.make_plan``) holding the runs of every study of ``names``,
    each a one-key grid with the CBF on and off, beyond the path limits on purpose."""
    from .sweep_plan import make_plan
    plans = [make_plan(config, grid=[f'{STUDIES[n][0]}.{STUDIES[n][1]}=' + ','.join(f'{v:g}' for v in STUDIES[n][3])],
                       cbf='both', duration=duration, sets={'trajectory': {'feasibility': 'warn'}})
             for n in names]
    runs = [r for p in plans for r in p.runs]
    return dataclasses.replace(plans[0], runs=runs, keys=sorted({k for p in plans for k in p.keys}))


def run_study(config: str, names: list[str], duration: float | None, out: Path, workers: int = 2,
              scheduler: str | None = None) -> list[dict]:
    """The rows of the studies ``names``: one per run, with its swept key and value."""
    from .sweep import run_plan
    p = plan(config, names, duration)
    oc = run_plan(p, out, workers=workers, scheduler=scheduler)
    if oc.errors:
        raise RuntimeError(f'{len(oc.errors)} runs failed: {next(iter(oc.errors.values()))}')
    rows = []
    for r in p.runs:
        (key, value), = r.values.items()
        m = oc.results[r.key]['metrics']
        rows.append({'key': key, 'value': value, 'cbf': r.cbf, 'diverged': m['diverged'],
                     'end_time': m['end_time'], 'min_D': m['min_D'], 'min_h': m['min_h'],
                     'position_rms': m['position_rms'], 'slack_steps': m['slack_steps'],
                     'cbf_active_steps': m['cbf_active_steps'], 'min_D_per_pair': m['min_D_per_pair']})
    return rows


def _cm(x: float) -> str:
    return 'lost' if not math.isfinite(x) or x > 1.0 else f'{100 * x:.1f}'


def table(rows: list[dict]) -> str:
    """Markdown: one line per (key, value), with and without the CBF side by side."""
    cells = []
    by = {(r['key'], r['value'], r['cbf']): r for r in rows}
    for key, value in dict.fromkeys((r['key'], r['value']) for r in rows):
        on, off = by[(key, value, True)], by[(key, value, False)]

        def d(r):
            s = f'{r["min_D"]:+.3f}'
            return f'**{s}**' if r['min_D'] < 0 else s
        cells.append([key, f'{value:g}', f'{d(on)} / {d(off)}', f'{on["min_h"]:+.4f} / {off["min_h"]:+.4f}',
                      f'{_cm(on["position_rms"])} / {_cm(off["position_rms"])}'])
    return markdown_table(['parameter', 'value', 'min D with / without CBF [m]', 'min h with / without',
                           'RMS after 5 s with / without [cm]'], cells)


def figure(rows: list[dict], names: list[str], out: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(3, len(names), figsize=(4.6 * len(names), 8.4), squeeze=False,
                             layout='constrained', sharey='row')
    fig.suptitle('Default controller, paper start: how aggressive before the UAVs collide?', fontsize=13)
    for c, n in enumerate(names):
        section, key, label, _ = STUDIES[n]
        for cbf, style in ((True, dict(color='tab:blue', marker='o', label='with CBF')),
                           (False, dict(color='tab:red', marker='s', ls='--', label='without CBF'))):
            rs = sorted((r for r in rows if r['key'] == f'{section}.{key}' and r['cbf'] == cbf),
                        key=lambda r: r['value'])
            x = [r['value'] for r in rs]
            axes[0, c].plot(x, [r['min_D'] for r in rs], **style)
            axes[1, c].plot(x, [r['min_h'] for r in rs], **style)
            axes[2, c].plot(x, [100 * min(r['position_rms'], 10.0) if math.isfinite(r['position_rms'])
                                else 1000.0 for r in rs], **style)
        for r, ylabel in enumerate(('min D over all pairs [m]', 'min h_i', 'RMS error after 5 s [cm]')):
            axes[r, c].set_ylabel(ylabel)
            axes[r, c].grid(alpha=0.3)
        axes[2, c].set_yscale('log')
        axes[2, c].set_xlabel(label)
    for r, zero in ((0, 'collision below'), (1, 'cone left below')):   # after autoscaling every column
        lo, hi = axes[r, 0].get_ylim()
        for ax in axes[r]:
            ax.axhline(0.0, color='k', lw=1, ls=':')
            ax.axhspan(min(lo, -0.02), 0.0, color='tab:red', alpha=0.08, lw=0, label=zero)
        axes[r, 0].set_ylim(min(lo, -0.02), hi)
    for ax in axes[0]:
        ax.legend(fontsize=8)
    return save(fig, out / 'collision_study.png', dpi=100)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_collision_study', description=__doc__.split('\n\n')[0])
    options.add_config_option(ap)
    ap.add_argument('--study', action='append', choices=sorted(STUDIES),
                    help='which studies to run (repeatable; default: all)')
    ap.add_argument('--duration', type=float, help='plant seconds per run (default: the config)')
    ap.add_argument('--workers', type=int, default=2, help='Dask worker processes (default 2)')
    ap.add_argument('--scheduler', default=None, metavar='ADDRESS', help='use the Dask scheduler at ADDRESS')
    ap.add_argument('--out', type=Path, default=Path('out/collision_study'), help='output folder')
    a = ap.parse_args(argv)
    if a.workers < 1:
        ap.error(f'--workers must be >= 1, got {a.workers}')
    config = a.config
    if config is None:
        from cbf_transport_scenario.options import default_config
        config = str(default_config())
    names = a.study or list(STUDIES)
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    import signal

    from cbf_transport_common.validation import ConfigError

    from .sweep import _interrupt
    signal.signal(signal.SIGTERM, _interrupt)       # SIGTERM stops the workers as Ctrl-C does
    try:
        rows = run_study(config, names, a.duration, a.out, a.workers, a.scheduler)
    except ConfigError as exc:
        print(f'[collision] config error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('[collision] interrupted: the runs so far are cached in', a.out / 'runs', file=sys.stderr)
        return 130
    (a.out / 'collision_study.json').write_text(json.dumps(rows, indent=1))
    md = table(rows)
    (a.out / 'collision_study.md').write_text(md + '\n')
    fig = figure(rows, names, a.out)
    print(md)
    print(f'[collision] {len(rows)} runs in {time.monotonic() - t0:.0f} s; {fig}, '
          f'{a.out / "collision_study.md"}', file=sys.stderr)
    first = {}
    for r in sorted(rows, key=lambda r: (r['key'], r['value'])):
        if not r['cbf'] and r['min_D'] < 0 and r['key'] not in first:
            first[r['key']] = r['value']
    for k, v in first.items():
        print(f'[collision] without the CBF the first collision is at {k} = {v:g}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
