"""``cbf_link_faults``: how much delay and loss on the allocator -> UAV links the controller
tolerates, a grid of real-time runs.

Runs a scenario (the paper's, smooth start) in real time once per (``faults.link_delay``,
``faults.link_drop``) pair of :data:`GRID`, each by the graph (``Launcher``) with its own bag, and
prints a row per run as it ends: min h_i (h_i < 0: a cable left its cone), min D (<= 0: UAVs
touch), the RMS and max payload error after ``run.window_start``, the steps answered with the safe
hold, the plant's missed and late commands, and the run's outcome by the scenario's ``outcome``
thresholds (``metrics.verdict``: ``ok``; ``off path`` when it did not track; ``h<0``; ``D<=0``;
``lost`` when the run was lost or ended early). The first row has no emulated fault: it is what
the graph itself does in real time on this machine. Whether the machine holds the rate is
measured once, before the first run (``launch.preflight``), not before every row.

Each row takes the run's duration in wall time plus about 8 s of start and stop: 13 rows of 10 s
are about 4 minutes. Ctrl-C or SIGTERM stops the run in progress (every node of it) and the grid.
Writes ``link_faults.json`` and ``link_faults.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

#: (link_delay [s], link_drop [fraction]) of each run.
GRID = [(0.0, 0.0), (0.01, 0.0), (0.02, 0.0), (0.05, 0.0), (0.1, 0.0), (0.15, 0.0), (0.2, 0.0),
        (0.0, 0.2), (0.0, 0.5), (0.0, 0.8), (0.0, 0.9), (0.0, 0.95), (0.05, 0.5)]
HEAD = ('| delay [ms] | drop | verdict | min h_i | min D [m] | RMS err [m] | max err [m] | safe holds '
        '| missed / late | ended at [s] |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |')


def overrides(delay: float, drop: float, duration: float | None, rate: float, preflight: bool) -> dict:
    """The scenario overrides of one row: real time at ``rate`` (1 ms RK4 steps), the smooth start,
    the emulated link."""
    over = {'trajectory': {'start': 'smooth'},
            'simulator': {'mode': 'realtime', 'control_rate': rate, 'substeps': max(1, int(round(1000.0 / rate)))},
            'faults': {'link_delay': delay, 'link_drop': drop, 'link_seed': 1, 'peer_timeout': 1.0},
            'launch': {'preflight': 'auto' if preflight else 'off'}}
    if duration is not None:
        over['run'] = {'duration': duration}
    return over


def row_verdict(code: int, ended: float, duration: float, m: dict) -> str:
    """The row's verdict from the launch's exit code, where the plant ended and ``metrics.verdict``."""
    if code != 0 or ended < duration - 1e-6 or m['lost']:
        return 'lost'
    if not m['apart']:
        return 'D<=0'
    if not m['cone_kept']:
        return 'h<0'
    return 'ok' if m['tracked'] else 'off path'


def one(config, out: Path, delay: float, drop: float, duration: float | None, rate: float,
        preflight: bool) -> dict:
    """One real-time run of the grid and its row (``None`` values where the run left no bag)."""
    from cbf_transport_analysis.metrics import flight_metrics
    from cbf_transport_analysis.run_arrays import flight_from_bag
    from cbf_transport_launch.launcher import Launcher
    from cbf_transport_scenario.scenario_file import load_config
    cfg = load_config(config, overrides(delay, drop, duration, rate, preflight))
    code = Launcher(cfg, out, quiet=True, progress_interval=1e9).run()
    row = {'delay_ms': delay * 1e3, 'drop': drop, 'exit': code}
    if not (out / 'bag').exists():
        return dict(row, verdict='lost', ended_s=0.0, min_h=math.nan, min_D=math.nan, rms_err=math.nan,
                    max_err=math.nan, safe_holds=0, missed=None, late=None)
    f = flight_from_bag(out / 'bag')
    m = flight_metrics(f, cfg.run.window_start, cfg['outcome'])
    st = f.extra['plant_status']
    ended = float(f.t[-1] + cfg['simulator'].control_period_ns * 1e-9) if f.steps else 0.0
    return dict(row, verdict=row_verdict(code, ended, cfg.run.duration, m), ended_s=ended, min_h=m['min_h'],
                min_D=m['min_D'], rms_err=m['position_rms'], max_err=m['position_max'],
                safe_holds=int((f.qp_status == 5).sum()), missed=st.get('missing_commands'),
                late=st.get('late_commands'))


def line(r: dict) -> str:
    return (f'| {r["delay_ms"]:g} | {r["drop"]:g} | {r["verdict"]} | {r["min_h"]:.4f} | {r["min_D"]:.3f} | '
            f'{r["rms_err"]:.3f} | {r["max_err"]:.3f} | {r["safe_holds"]} | {r["missed"]} / {r["late"]} | '
            f'{r["ended_s"]:.2f} |')


def main(argv=None) -> int:
    from cbf_transport_common.outputs import prepare_output
    from cbf_transport_common.validation import ConfigError
    from cbf_transport_launch.launcher import EXIT_CONFIG, EXIT_INTERRUPTED
    from cbf_transport_scenario.options import default_config, duration_arg
    ap = argparse.ArgumentParser(prog='cbf_link_faults', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, default=None, help='output folder (default out/link_faults-<time>)')
    ap.add_argument('--config', type=Path, default=None, help='scenario file (default config/paper.yaml)')
    ap.add_argument('--duration', type=duration_arg, default=10.0, help='plant seconds per run (default 10)')
    ap.add_argument('--rate', type=float, default=100.0, help='control rate [Hz] (default 100)')
    a = ap.parse_args(argv)
    out = prepare_output(a.out or Path('out') / time.strftime('link_faults-%Y%m%d-%H%M%S'))
    config = a.config or default_config()
    print(f'[link_faults] {len(GRID)} real-time runs of {a.duration:g} s at {a.rate:g} Hz, about '
          f'{len(GRID) * (a.duration + 8) / 60:.0f} min; output in {out}', flush=True)
    print(HEAD, flush=True)
    rows, lines = [], [HEAD]
    for k, (delay, drop) in enumerate(GRID):
        try:
            r = one(config, out / f'd{int(delay * 1e3)}_p{int(drop * 100)}', delay, drop, a.duration, a.rate,
                    preflight=k == 0)
        except ConfigError as exc:
            print(f'[link_faults] config error: {exc}', file=sys.stderr)
            return EXIT_CONFIG
        if r['exit'] == EXIT_INTERRUPTED:
            print('[link_faults] interrupted: the rows so far are in the output', file=sys.stderr)
            break
        rows.append(r)
        lines.append(line(r))
        print(lines[-1], flush=True)
    (out / 'link_faults.json').write_text(json.dumps(rows, indent=1))
    (out / 'link_faults.md').write_text('\n'.join(lines) + '\n')
    return EXIT_INTERRUPTED if len(rows) < len(GRID) else 0


if __name__ == '__main__':
    sys.exit(main())
