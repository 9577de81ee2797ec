"""``cbf_analyze BAG [BAG ...] [--labels L ...] [--out DIR] [--window-start 5]``: figures and
metrics of recorded runs (no rclpy).

Each bag becomes a :class:`flight.Flight` (``flight_from_bag``), is measured by
``metrics.flight_metrics`` (definitions there) and drawn by ``figures.make_figures``. Writes the
PNG figures, ``metrics.json`` and ``metrics.md`` (the table) into ``DIR`` (default ``<parent of the first bag>/analysis``) and
prints the table (``metrics.metrics_table``). The bag's own facts go into ``metrics.json`` too:
messages per topic, whether the recorder closed it cleanly, the wall time it covers, and the
plant's last status.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from cbf_transport_recording import bag as bagmod

from .figures import make_figures
from .metrics import flight_metrics, metrics_table
from .run_arrays import Flight, flight_from_bag

DEFAULT_WINDOW = 5.0


def _json_safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


def bag_metrics(f: Flight, window_start: float = DEFAULT_WINDOW) -> dict[str, Any]:
    """:func:`metrics.flight_metrics` plus what the bag says about the run."""
    m = flight_metrics(f, window_start)
    x = f.extra
    wall = x.get('wall_s', 0.0)
    m.update({'bag': f.source, 'wall_duration_s': wall,
              'real_time_factor': m['covered_time'] / wall if wall > 0 else None,
              'message_counts': x.get('counts', {}), 'clean_close': x.get('clean_close'),
              'bag_problems': x.get('problems', []), 'plant_status_last': x.get('plant_status', {})})
    return m


def analyze(bags: list[Path | str], out: Path | str | None = None, labels: list[str] | None = None,
            window_start: float = DEFAULT_WINDOW, figures: bool = True,
            scenario: dict | None = None) -> dict[str, Any]:
    """Load ``bags``, write figures and ``metrics.json`` into ``out``; returns the JSON dict."""
    if not bags:
        raise ValueError('give at least one bag')
    if labels and len(labels) != len(bags):
        raise ValueError(f'{len(labels)} labels for {len(bags)} bags')
    flights = [flight_from_bag(b, scenario=scenario) for b in bags]
    for k, f in enumerate(flights):
        f.label = labels[k] if labels else (f'{"with" if f.cbf else "without"} CBF'
                                             if len({g.cbf for g in flights}) == len(flights) else f.label)
    outdir = Path(out) if out is not None else Path(bags[0]).resolve().parent / 'analysis'
    outdir.mkdir(parents=True, exist_ok=True)
    results = [bag_metrics(f, window_start) for f in flights]
    doc = {'window_start_s': window_start, 'runs': _json_safe(results)}
    sc = flights[0].extra.get('scenario') or {}
    theta = sc.get('system', {}).get('cone_half_angle')
    files = make_figures(flights, outdir, window_start, theta) if figures else []
    doc['figures'] = [str(f) for f in files]
    (outdir / 'metrics.json').write_text(json.dumps(doc, indent=2) + '\n')
    doc['out'] = str(outdir)
    doc['table'] = metrics_table(results)
    (outdir / 'metrics.md').write_text(doc['table'] + '\n')
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_analyze', description='Figures (paper figs. 5-10, cable '
                                 'angles, tensions) and metrics of one or more recorded runs.')
    ap.add_argument('bags', nargs='+', type=Path, help='bag directories written by the recorder')
    ap.add_argument('--labels', nargs='+', metavar='TEXT',
                    help='labels of the bags, in order (default: with/without CBF, from the bag)')
    ap.add_argument('--out', type=Path, help='output folder (default: <first bag>/../analysis)')
    ap.add_argument('--window-start', type=float, default=DEFAULT_WINDOW, metavar='SECONDS',
                    help='RMS/max errors use t >= this (default %(default)s s)')
    ap.add_argument('--config', type=Path, help='the scenario file of a bag that does not carry '
                    'its scenario in its metadata (recorded by another tool)')
    ap.add_argument('--no-figures', action='store_true', help='metrics only')
    a = ap.parse_args(argv)
    if not math.isfinite(a.window_start) or a.window_start < 0:
        ap.error(f'--window-start must be a non-negative number of seconds, got {a.window_start}')
    try:
        scenario = None
        if a.config is not None:
            from cbf_transport_scenario.scenario_file import load_config
            scenario = load_config(a.config).data
        doc = analyze(a.bags, a.out, a.labels, a.window_start, figures=not a.no_figures, scenario=scenario)
    except (bagmod.BagError, ValueError) as err:
        print(f'cbf_analyze: error: {err}', file=sys.stderr)
        return 1
    print(doc['table'])
    for r in doc['runs']:
        for p in r['bag_problems']:
            print(f'warning: {r["bag"]}: {p}', file=sys.stderr)
    print(f'\nmetrics: {Path(doc["out"]) / "metrics.json"}')
    for f in doc['figures']:
        print(f'figure:  {f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
