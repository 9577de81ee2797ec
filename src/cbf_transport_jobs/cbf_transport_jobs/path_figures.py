"""Figures of the path types (issue 13): the reference and the flown path of in-process runs.

``python -m cbf_transport_jobs.path_figures --out docs/figures [--json FILE] [--only figure8]``
runs each example scenario (``config/figure8.yaml``, ``circle.yaml``, ``waypoints.yaml``,
``path_file.yaml``: the default controller, disturbances of section 5.1 on) with the in-process
reference run for its ``run.duration`` and writes ``paths_<type>.png``: the top view (x-y) of the
reference and of the flown payload path with the waypoints / rows, and z, yaw and the position
error against time; it prints a table of the metrics and of how much of each feasibility limit
the path uses (``path_feasibility.peak_usage``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from cbf_transport_analysis.figures import pyplot, save
from cbf_transport_analysis.metrics import markdown_table
from cbf_transport_common.validation import ConfigError

EXAMPLES = {'figure8': 'figure8.yaml', 'circle': 'circle.yaml', 'waypoints': 'waypoints.yaml',
            'file': 'path_file.yaml'}


def _yaw(R: np.ndarray) -> np.ndarray:
    return np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))


def _knots(cfg) -> np.ndarray | None:
    """The points the path was fitted through (waypoints, file rows), if any."""
    from cbf_transport_control.reference import TimeScaled
    traj = cfg['trajectory']
    base = traj.base if isinstance(traj, TimeScaled) else traj
    if hasattr(base, 'times') and hasattr(base, 'poly'):
        return np.array([base.at(t).x for t in base.times])
    return None


def figure(kind: str, cfg, res, usage: dict, metrics: dict, out: Path) -> Path:
    plt = pyplot()
    fig = plt.figure(figsize=(13.0, 6.6), layout='constrained')
    gs = fig.add_gridspec(3, 2, width_ratios=[1.15, 1.0])
    ax = fig.add_subplot(gs[:, 0])
    ax.plot(res.x_ref[:, 0], res.x_ref[:, 1], 'k--', lw=1.3, label='reference')
    ax.plot(res.x[:, 0], res.x[:, 1], color='tab:blue', lw=1.4, alpha=0.85, label='flown (payload)')
    ax.plot(res.x[0, 0], res.x[0, 1], 'o', color='tab:green', ms=7, label='start')
    knots = _knots(cfg)
    if knots is not None:
        ax.plot(knots[:, 0], knots[:, 1], 's', mfc='none', color='tab:red', ms=8,
                label='waypoints' if kind == 'waypoints' else 'file rows')
        for k, p in enumerate(knots):
            ax.annotate(str(k + 1), p[:2], textcoords='offset points', xytext=(6, 4), fontsize=8, color='tab:red')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize=9)
    ax.set_title('top view', fontsize=11)
    t = res.t
    a1 = fig.add_subplot(gs[0, 1])
    a1.plot(t, res.x_ref[:, 2], 'k--', lw=1.2, label='reference')
    a1.plot(t, res.x[:, 2], color='tab:blue', lw=1.2, label='flown')
    a1.set_ylabel('z [m]')
    a2 = fig.add_subplot(gs[1, 1], sharex=a1)
    a2.plot(t, np.degrees(_yaw(res.R_ref)), 'k--', lw=1.2, label='reference')
    a2.plot(t, np.degrees(_yaw(res.R)), color='tab:blue', lw=1.2, label='flown')
    a2.set_ylabel('yaw [deg]')
    a3 = fig.add_subplot(gs[2, 1], sharex=a1)
    a3.plot(t, 100.0 * res.position_error, color='tab:purple', lw=1.1)
    ws = metrics['window_start']
    if ws > t[0]:
        a3.axvspan(t[0], ws, color='0.9', lw=0, label='start (not in the RMS)')
        a3.legend(loc='upper right', fontsize=8)
    a3.set_ylabel('|x_L - x_L^d| [cm]')
    a3.set_xlabel('time t [s]')
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    a1.legend(loc='best', fontsize=8)
    h = usage['horizontal acceleration']
    c = usage['cable tilt']
    name = Path(cfg.path)
    name = f'{name.parent.name}/{name.name}' if name.parent.name else name.name
    fig.suptitle(
        f'{kind}: {name} ({cfg.system.n} UAVs, default controller, disturbances on) -- '
        f'RMS error {100 * metrics["position_rms"]:.2f} cm after {ws:g} s, min h {metrics["min_h"]:+.4f}, '
        f'min D {metrics["min_D"]:.2f} m\npath uses |a_xy| {h.value:.2f} of {h.limit:.2f} m/s^2, '
        f'cable tilt {c.value:.1f} of {c.limit:.1f} deg (feasibility limits)', fontsize=11)
    return save(fig, out / f'paths_{kind}.png', dpi=100)


def run_one(kind: str, config_dir: Path, out: Path) -> dict:
    from cbf_transport_control.path_feasibility import FeasibilityLimits, peak_usage
    from cbf_transport_inprocess import closed_loop as rr
    cfg = rr.load(config_dir / EXAMPLES[kind])
    res = rr.run(cfg)
    m = res.metrics(cfg.run.window_start)
    usage = peak_usage(cfg['trajectory'], FeasibilityLimits.from_params(cfg.system, cfg['controller']))
    png = figure(kind, cfg, res, usage, m, out)
    keep = ('position_rms', 'position_max', 'attitude_rms_deg', 'min_h', 'min_D', 'min_tension',
            'slack_steps', 'cbf_active_steps', 'diverged', 'window_start', 'end_time', 'wall_time_s')
    row = {'type': kind, 'config': f'{config_dir.name}/{EXAMPLES[kind]}', 'figure': str(png), **{k: m[k] for k in keep},
           'usage': {k: {'what': v.what, 'value': v.value, 'limit': v.limit, 'unit': v.unit, 't': v.t}
                     for k, v in usage.items()}}
    return row


def table(rows: list[dict]) -> str:
    head = ['type', 'RMS [cm]', 'max [cm]', 'window from [s]', 'min h', 'min D [m]', 'slack steps',
            'CBF active steps', '|a_xy| used [m/s^2]', 'cable tilt used [deg]']
    cells = []
    for r in rows:
        h, c = r['usage']['horizontal acceleration'], r['usage']['cable tilt']
        cells.append([
            r['type'], f"{100 * r['position_rms']:.2f}", f"{100 * r['position_max']:.2f}",
            f"{r['window_start']:g}", f"{r['min_h']:+.4f}", f"{r['min_D']:.3f}", str(r['slack_steps']),
            str(r['cbf_active_steps']), f"{h['value']:.2f} / {h['limit']:.2f}",
            f"{c['value']:.1f} / {c['limit']:.1f}"])
    return markdown_table(head, cells)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_path_figures', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, default=Path('docs/figures'), help='folder of the PNGs')
    ap.add_argument('--config-dir', type=Path, default=None, help='folder of the example scenarios '
                                                                  '(default: config/ of the repository)')
    ap.add_argument('--only', choices=sorted(EXAMPLES), action='append', help='one type (repeatable)')
    ap.add_argument('--json', type=Path, help='write the metrics here')
    a = ap.parse_args(argv)
    config_dir = a.config_dir
    if config_dir is None:
        from cbf_transport_scenario.options import default_config
        config_dir = default_config().parent
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    try:
        for kind in a.only or list(EXAMPLES):
            print(f'[path_figures] {kind}: {config_dir / EXAMPLES[kind]}', file=sys.stderr, flush=True)
            rows.append(run_one(kind, config_dir, a.out))
            print(f'[path_figures]   {rows[-1]["figure"]} ({rows[-1]["wall_time_s"]:.1f} s of wall time)',
                  file=sys.stderr, flush=True)
    except ConfigError as exc:
        print(f'[path_figures] config error: {exc}', file=sys.stderr)
        return 2
    print(table(rows))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=1, default=lambda x: None if isinstance(x, float) and math.isnan(x) else x))
    return 1 if any(r['diverged'] for r in rows) else 0


if __name__ == '__main__':
    sys.exit(main())
