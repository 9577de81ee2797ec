"""``cbf_results``: both variants with and without the CBF on both starts, and the constrained split,
each run by the distributed graph and analysed from its bag (the README's results matrix)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cbf_transport_common.outputs import prepare_output
from cbf_transport_common.validation import ConfigError
from cbf_transport_launch import launcher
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
    a = ap.parse_args(argv)
    out = prepare_output(a.out or Path('out') / time.strftime('results-%Y%m%d-%H%M%S'))
    config = a.config or options.default_config()
    rows = []
    t0 = time.monotonic()
    for k, (variant, split, cbf, start) in enumerate(MATRIX, 1):
        name = f'{variant}_{split}_{"cbf" if cbf else "nocbf"}_{start}'
        over = {'controller': {'variant': variant, 'cbf': {'enabled': cbf}, 'split': {'mode': split}},
                'trajectory': {'start': start}}
        if a.duration:
            over['run'] = {'duration': a.duration}
        try:
            cfg = load_config(config, over)
        except ConfigError as exc:
            print(f'[results] config error: {exc}', file=sys.stderr)
            return launcher.EXIT_CONFIG
        print(f'[results] {k}/{len(MATRIX)}: {name}', flush=True)
        code = launcher.Launcher(cfg, out / name, quiet=True, progress_interval=10.0).run()
        if code != launcher.EXIT_OK:
            print(f'[results] {name} failed (exit {code}); logs in {out / name / "logs"}', file=sys.stderr)
            return code
        f = flight_from_bag(out / name / 'bag')
        m = flight_metrics(f, cfg.run.window_start)
        m.update(variant=variant, split=split, start=start)
        rows.append(m)
    table = metrics_table(rows, first=('variant', 'split', 'cbf', 'start'))
    (out / 'results.md').write_text(table + '\n')
    (out / 'results.json').write_text(json.dumps(rows, indent=2, default=str) + '\n')
    print(table)
    print(f'[results] {len(rows)} runs in {time.monotonic() - t0:.0f} s; table in {out / "results.md"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
