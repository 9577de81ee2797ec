"""``cbf_paper``: the main job -- the paper's scenario (section 5.1) end to end.

Runs the distributed node graph twice on the same config and gains, with the conic CBF and
without it (only ``controller.cbf.enabled`` differs), records both runs, and turns the bags into
the paper's figures and a table of metrics, all in one output folder named at the end.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cbf_transport_common.validation import ConfigError

from . import launcher
from .config import load_config

STATE_FAILED = 4    # cbf_transport_msgs/PlantStatus.STATE_FAILED (bags are read without the workspace)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_paper', description=__doc__.split('\n\n')[0])
    launcher.add_run_options(ap)
    ap.add_argument('--out', type=Path, help='output folder (default: out/paper-<time>)')
    ap.add_argument('--quiet', action='store_true', default=True,
                    help='stream only warnings and errors of the nodes (default)')
    ap.add_argument('--verbose', dest='quiet', action='store_false', help='stream every node log line')
    a = ap.parse_args(argv)
    if a.no_cbf:
        ap.error('cbf_paper always runs both with and without the CBF; use cbf_launch --no-cbf for one run')
    out = a.out or Path('out') / time.strftime('paper-%Y%m%d-%H%M%S')
    config = a.config or launcher.default_config()
    runs = {'cbf': True, 'no_cbf': False}
    t0 = time.monotonic()
    bags = {}
    for name, cbf in runs.items():
        a.no_cbf = not cbf
        try:
            cfg = load_config(config, launcher.build_overrides(a))
        except ConfigError as exc:
            print(f'[paper] config error: {exc}', file=sys.stderr)
            return launcher.EXIT_CONFIG
        print(f'[paper] run "{name}": {cfg.path}, variant {cfg["controller"].variant}, CBF '
              f'{"on" if cbf else "off"}, {cfg.run.duration:g} s of plant time', flush=True)
        code = launcher.Launcher(cfg, out / name, quiet=a.quiet).run()
        if code != launcher.EXIT_OK:
            print(f'[paper] run "{name}" failed (exit {code}); its logs are in {out / name / "logs"}',
                  file=sys.stderr)
            return code
        bags[name] = out / name / 'bag'
    from . import analysis
    code = analysis.main([str(bags['cbf']), str(bags['no_cbf']), '--labels', 'with CBF', 'without CBF',
                          '--out', str(out / 'analysis'), '--window-start', str(cfg.run.window_start)])
    print(f'[paper] done in {time.monotonic() - t0:.0f} s of wall time. Everything is in {out.resolve()}:')
    print(f'[paper]   bags:     {bags["cbf"]}  {bags["no_cbf"]}')
    print(f'[paper]   figures:  {out / "analysis"}/*.png')
    print(f'[paper]   metrics:  {out / "analysis" / "metrics.json"}')
    return code


if __name__ == '__main__':
    sys.exit(main())


#: (variant, split mode, CBF, start): both variants with and without the CBF on both starts,
#: and the constrained split (the central safety layer) on the paper start.
MATRIX = ([(v, 'min_norm', c, st) for v in ('printed', 'robust') for st in ('paper', 'smooth') for c in (True, False)]
          + [('robust', 'constrained', c, 'paper') for c in (True, False)])


def matrix_main(argv=None) -> int:
    """``cbf_results``: the matrix of runs (:data:`MATRIX`), each by the distributed graph and
    analysed from its bag; writes ``results.md`` and ``results.json``."""
    import json

    from .flight import flight_from_bag
    from .metrics import flight_metrics, metrics_table
    ap = argparse.ArgumentParser(prog='cbf_results', description=matrix_main.__doc__.split(';')[0])
    ap.add_argument('--config', default=None, help='scenario file (default: config/paper.yaml)')
    ap.add_argument('--duration', type=launcher.duration_arg, help='plant seconds of each run')
    ap.add_argument('--out', type=Path, help='output folder (default: out/results-<time>)')
    a = ap.parse_args(argv)
    out = a.out or Path('out') / time.strftime('results-%Y%m%d-%H%M%S')
    config = a.config or launcher.default_config()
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
        m.update(variant=variant, split=split, start=start,
                 diverged=f.extra['plant_status'].get('state') == STATE_FAILED)
        rows.append(m)
    table = metrics_table(rows, first=('variant', 'split', 'cbf', 'start'))
    (out / 'results.md').write_text(table + '\n')
    (out / 'results.json').write_text(json.dumps(rows, indent=2, default=str) + '\n')
    print(table)
    print(f'[results] {len(rows)} runs in {time.monotonic() - t0:.0f} s; table in {out / "results.md"}')
    return 0
