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


MATRIX = [(v, c, s) for v in ('printed', 'robust') for s in ('paper', 'smooth') for c in (True, False)]


def _outcome(run_dir: Path, metrics: dict) -> str:
    """'ok'; 'lost' when control was lost (a cable at or below the horizontal, h < -cos(theta_c),
    or the payload more than 1 m off its reference); 'diverged' when the plant stopped."""
    from .bag import load_run
    st = load_run(run_dir / 'bag', topics=['/plant/status'])['/plant/status']
    if st.count and int(st['state'][-1]) == STATE_FAILED:
        return f'diverged at t = {st["t"][-1]:.2f} s'
    h = metrics.get('min_barrier_overall')
    e = metrics.get('position_error_max_m')
    if (h is not None and h < -0.9) or (e is not None and e > 1.0):
        return 'lost (cable below horizontal or error > 1 m)'
    return 'ok'


def results_table(rows: list[dict]) -> str:
    """Markdown table of the matrix of runs."""
    def f(v, fmt):
        return '-' if v is None else format(v, fmt)
    head = ('| variant | CBF | start | outcome | min h | min D 1-2 | min D 1-3 | min D 2-3 | '
            'min tension [N] | slack steps | RMS pos. [cm] | max pos. [cm] | CBF active steps |')
    lines = [head, '|' + ' --- |' * (head.count('|') - 1)]
    for r in rows:
        m = r['metrics']
        d = m.get('min_separation_m', {})
        lines.append(
            f"| {r['variant']} | {'on' if r['cbf'] else 'off'} | {r['start']} | {r['outcome']} | "
            f"{f(m.get('min_barrier_overall'), '.4f')} | {f(d.get('1-2'), '.3f')} | {f(d.get('1-3'), '.3f')} | "
            f"{f(d.get('2-3'), '.3f')} | {f(m.get('min_tension_N'), '.2f')} | {m.get('slack_steps', '-')} | "
            f"{f(None if m.get('position_error_rms_m') is None else 100 * m['position_error_rms_m'], '.2f')} | "
            f"{f(None if m.get('position_error_max_m') is None else 100 * m['position_error_max_m'], '.2f')} | "
            f"{m.get('cbf_active_steps', '-')} |")
    return '\n'.join(lines)


def matrix_main(argv=None) -> int:
    """``cbf_results``: both variants, with and without the CBF, on both starts, each run by the
    distributed graph and analysed from its bag; writes ``results.md`` and ``results.json``."""
    import json
    ap = argparse.ArgumentParser(prog='cbf_results', description=matrix_main.__doc__.split(';')[0])
    ap.add_argument('--config', default=None, help='scenario file (default: config/paper.yaml)')
    ap.add_argument('--duration', type=launcher.duration_arg, help='plant seconds of each run')
    ap.add_argument('--out', type=Path, help='output folder (default: out/results-<time>)')
    a = ap.parse_args(argv)
    out = a.out or Path('out') / time.strftime('results-%Y%m%d-%H%M%S')
    config = a.config or launcher.default_config()
    from . import analysis
    rows = []
    t0 = time.monotonic()
    for k, (variant, cbf, start) in enumerate(MATRIX, 1):
        name = f'{variant}_{"cbf" if cbf else "nocbf"}_{start}'
        over = {'controller': {'variant': variant, 'cbf': {'enabled': cbf}}, 'trajectory': {'start': start}}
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
        doc = analysis.analyze([out / name / 'bag'], out / name / 'analysis', [name],
                               cfg.run.window_start, figures=False)
        rows.append({'variant': variant, 'cbf': cbf, 'start': start, 'outcome': _outcome(out / name, doc['runs'][0]),
                     'metrics': doc['runs'][0]})
    table = results_table(rows)
    (out / 'results.md').write_text(table + '\n')
    (out / 'results.json').write_text(json.dumps(rows, indent=2, default=str) + '\n')
    print(table)
    print(f'[results] {len(rows)} runs in {time.monotonic() - t0:.0f} s; table in {out / "results.md"}')
    return 0
