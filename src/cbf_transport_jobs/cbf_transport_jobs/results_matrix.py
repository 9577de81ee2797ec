"""``cbf_results``: both variants with and without the CBF on both starts, and the constrained split,
each run by the distributed graph and analysed from its bag (the README's results matrix)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cbf_transport_common.outputs import prepare_output
from cbf_transport_common.validation import ConfigError
from cbf_transport_launch import lanes, launcher
from cbf_transport_scenario import options
from cbf_transport_scenario.scenario_file import load_config

#: (variant, split mode, CBF, start): both variants with and without the CBF on both starts,
#: and the constrained split (the central safety layer) on the paper start.
MATRIX = ([(v, 'min_norm', c, st) for v in ('printed', 'robust') for st in ('paper', 'smooth') for c in (True, False)]
          + [('robust', 'constrained', c, 'paper') for c in (True, False)])


def main(argv=None) -> int:
    """``cbf_results``: the matrix of runs (:data:`MATRIX`), each by the distributed graph and
    analysed from its bag; writes ``results.md`` and ``results.json``."""
    import json

    from cbf_transport_analysis.metrics import flight_metrics, metrics_table
    from cbf_transport_analysis.run_arrays import flight_from_bag
    ap = argparse.ArgumentParser(prog='cbf_results', description=main.__doc__.split(';')[0])
    options.add_config_option(ap)
    ap.add_argument('--duration', type=options.duration_arg, help='plant seconds of each run')
    ap.add_argument('--out', type=Path, help='output folder (default: out/results-<time>)')
    ap.add_argument('--lanes', type=int, default=2, choices=range(1, 5), metavar='N',
                    help='runs at once (default 2: a lockstep run leaves part of two cores idle; 1-4)')
    a = ap.parse_args(argv)
    out = prepare_output(a.out or Path('out') / time.strftime('results-%Y%m%d-%H%M%S'))
    config = a.config or options.default_config()
    runs = []
    for variant, split, cbf, start in MATRIX:
        name = f'{variant}_{split}_{"cbf" if cbf else "nocbf"}_{start}'
        over = {'controller': {'variant': variant, 'cbf': {'enabled': cbf}, 'split': {'mode': split}},
                'trajectory': {'start': start}}
        if a.duration:
            over['run'] = {'duration': a.duration}
        try:
            runs.append(lanes.Run(name, load_config(config, over), out / name))
        except ConfigError as exc:
            print(f'[results] config error: {exc}', file=sys.stderr)
            return launcher.EXIT_CONFIG
    codes = lanes.run_lanes(runs, a.lanes, tag='results')
    for r in runs:
        if codes.get(r.name, launcher.EXIT_INTERRUPTED) != launcher.EXIT_OK:
            return codes.get(r.name, launcher.EXIT_INTERRUPTED)
    rows = []
    for r, (variant, split, _cbf, start) in zip(runs, MATRIX):
        m = flight_metrics(flight_from_bag(r.out / 'bag'), r.cfg.run.window_start)
        m.update(variant=variant, split=split, start=start)
        rows.append(m)
    table = metrics_table(rows, first=('variant', 'split', 'cbf', 'start'))
    (out / 'results.md').write_text(table + '\n')
    (out / 'results.json').write_text(json.dumps(rows, indent=2, default=str) + '\n')
    print(table)
    print(f'[results] table in {out / "results.md"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
