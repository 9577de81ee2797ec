"""The figure of a live switch (issue 13): the reference and the flown payload path around a path
sent during the run, with the switch, the transition and the answers marked.

``python -m cbf_transport_jobs.live_figure [--out docs/figures] [--bag BAG] [--json FILE]``

Without ``--bag`` it runs ``config/live_switch.yaml`` in process (``closed_loop.run(live=...)``)
with the requests of ``LIVE``: each path file is sent at its plant time (as ``cbf_send_path
FILE --relative --at T --after SENT`` does in the graph). With ``--bag`` it draws a graph run
(``cbf_launch --config config/live_switch.yaml`` with those two clients), the answers read from
the bag's ``/allocator/path_status``. Writes ``paths_live.png`` and prints the answers and metrics.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cbf_transport_analysis.figures import pyplot, save
from cbf_transport_common.validation import ConfigError

SCENARIO = 'live_switch.yaml'
#: (sent at plant t [s], path file under config/, switch at plant t [s], relative)
LIVE = ((6.0, 'paths/live_figure8.yaml', 8.0, True), (10.0, 'paths/live_too_fast.yaml', 12.0, True))


def requests(config_dir: Path):
    """The ``(sent at, PathRequest)`` pairs of ``LIVE`` (ids 1, 2, ...)."""
    from cbf_transport_control.live_reference import request_from_path

    from .path_client import read_path
    return [(sent, request_from_path(read_path(config_dir / f), k, round(at * 1e9), 0.0, rel))
            for k, (sent, f, at, rel) in enumerate(LIVE, 1)]


def answers_from_bag(bag_path) -> list:
    from cbf_transport_common import topics as T
    from cbf_transport_common.states import PathAnswer
    from cbf_transport_recording import bag
    run = bag.load_run(bag_path, [T.PATH_STATUS])
    d = run[T.PATH_STATUS]
    if not d.count:
        return []

    def ns(f, k):
        return int(d[f'{f}.sec'][k]) * 1_000_000_000 + int(d[f'{f}.nanosec'][k])
    return [PathAnswer(int(d['stamp_ns'][k]), int(d['id'][k]), bool(d['accepted'][k]), str(d['reason'][k]),
                       ns('switch_time', k), float(d['transition'][k]), ns('path_start_time', k),
                       ns('path_end_time', k), float(d['time_scale'][k])) for k in range(d.count)]


def figure(flight, answers, metrics: dict, out: Path, title: str) -> Path:
    plt = pyplot()
    acc = [a for a in answers if a.accepted]
    rej = [a for a in answers if not a.accepted]
    t, xr, x = flight.t, flight.x_ref, flight.x
    fig = plt.figure(figsize=(13.0, 6.8), layout='constrained')
    gs = fig.add_gridspec(3, 2, width_ratios=[1.1, 1.0])
    ax = fig.add_subplot(gs[:, 0])
    phase = np.zeros(len(t), int)                       # 0 before, 1 transition, 2 on the live path
    for a in acc:
        phase[t >= a.switch_ns * 1e-9] = 1
        phase[t >= a.path_start_ns * 1e-9] = 2
    for k, (label, style) in enumerate((('reference before the switch', dict(color='0.45', ls='--')),
                                        ('transition (allocator)', dict(color='tab:orange', ls='-', lw=2.2)),
                                        ('live path (sent)', dict(color='k', ls='--')))):
        sel = np.flatnonzero(phase == k)
        if sel.size:
            sel = np.arange(max(sel[0] - 1, 0), sel[-1] + 1)
            ax.plot(xr[sel, 0], xr[sel, 1], lw=style.pop('lw', 1.3), label=label, **style)
    ax.plot(x[:, 0], x[:, 1], color='tab:blue', lw=1.3, alpha=0.8, label='flown (payload)')
    ax.plot(x[0, 0], x[0, 1], 'o', color='tab:green', ms=7, label='start')
    for a in acc:
        ks = int(np.searchsorted(t, a.switch_ns * 1e-9))
        kp = int(min(np.searchsorted(t, a.path_start_ns * 1e-9), len(t) - 1))
        ax.plot(*xr[ks, :2], 'D', color='tab:orange', ms=8, label=f'switch, t = {t[ks]:.2f} s')
        ax.plot(*xr[kp, :2], 's', color='k', mfc='none', ms=9, label=f'path start, t = {t[kp]:.2f} s')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set(xlabel='x [m]', ylabel='y [m]', title='top view')
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    a1 = fig.add_subplot(gs[0, 1])
    for i, (c, name) in enumerate((('tab:red', 'x'), ('tab:green', 'y'), ('tab:purple', 'z'))):
        a1.plot(t, xr[:, i], '--', color=c, lw=1.1)
        a1.plot(t, x[:, i], color=c, lw=1.1, alpha=0.8, label=f'{name} (dashed: reference)')
    a1.set_ylabel('position [m]')
    a1.legend(loc='upper left', fontsize=7, ncol=3)
    a2 = fig.add_subplot(gs[1, 1], sharex=a1)
    a2.plot(t, np.linalg.norm(flight.v_ref, axis=1), 'k--', lw=1.1, label='reference')
    a2.plot(t, np.linalg.norm(flight.v, axis=1), color='tab:blue', lw=1.1, label='flown')
    a2.set_ylabel('speed [m/s]')
    a2.legend(loc='upper right', fontsize=7)
    a3 = fig.add_subplot(gs[2, 1], sharex=a1)
    a3.plot(t, 100.0 * flight.position_error, color='tab:purple', lw=1.0)
    a3.set_ylabel('|x_L - x_L^d| [cm]')
    a3.set_xlabel('plant time t [s]')
    for a_ in (a1, a2, a3):
        a_.grid(alpha=0.3)
        for a in acc:
            a_.axvspan(a.switch_ns * 1e-9, a.path_start_ns * 1e-9, color='tab:orange', alpha=0.15, lw=0)
            a_.axvline(a.switch_ns * 1e-9, color='tab:orange', lw=1.0)
            a_.axvline(a.path_end_ns * 1e-9, color='k', lw=0.8, ls=':')
        for a in rej:
            a_.axvline(a.stamp_ns * 1e-9, color='tab:red', lw=0.8, ls='-.')
    for a in rej:
        a3.annotate(f'path {a.id} rejected', (a.stamp_ns * 1e-9, a3.get_ylim()[1]), xytext=(3, -10),
                    textcoords='offset points', fontsize=7, color='tab:red')
    lines = [title, f'RMS error {100 * metrics["position_rms"]:.2f} cm after {metrics["window_start"]:g} s '
             f'(max {100 * metrics["position_max"]:.2f} cm), min h {metrics["min_h"]:+.4f}, min D {metrics["min_D"]:.2f} m',
             '; '.join([f'path {a.id} accepted: switch at {a.switch_ns * 1e-9:g} s, transition {a.transition:g} s'
                        for a in acc] + [f'path {a.id} rejected: {a.reason.split(" exceeds")[0].split(": ", 1)[-1]} ...'
                                         for a in rej])]
    fig.suptitle('\n'.join(lines), fontsize=10)
    return save(fig, out / 'paths_live.png', dpi=100)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_live_figure', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, default=Path('docs/figures'), help='folder of the PNG')
    ap.add_argument('--config-dir', type=Path, default=None, help='the config folder (default: the repository\'s)')
    ap.add_argument('--bag', type=Path, help='draw this bag of a graph run instead of running in process')
    ap.add_argument('--json', type=Path, help='write the answers and metrics here')
    a = ap.parse_args(argv)
    from cbf_transport_analysis.metrics import flight_metrics
    from cbf_transport_inprocess import closed_loop as rr
    config_dir = a.config_dir
    if config_dir is None:
        from cbf_transport_scenario.options import default_config
        config_dir = default_config().parent
    try:
        cfg = rr.load(config_dir / SCENARIO)
        if a.bag:
            from cbf_transport_analysis.run_arrays import flight_from_bag
            flight, answers, what = flight_from_bag(a.bag), answers_from_bag(a.bag), f'graph run ({a.bag})'
        else:
            res = rr.run(cfg, live=requests(config_dir))
            flight, answers, what = res, res.path_answers, 'in process'
    except ConfigError as exc:
        print(f'[live_figure] config error: {exc}', file=sys.stderr)
        return 2
    m = flight_metrics(flight, cfg.run.window_start)
    a.out.mkdir(parents=True, exist_ok=True)
    png = figure(flight, answers, m, a.out, f'live switch: config/{SCENARIO}, {what}, default controller, '
                                             'disturbances on')
    for ans in answers:
        print(f'[live_figure] path {ans.id}: {"accepted" if ans.accepted else "REJECTED"}: {ans}')
    keep = ('position_rms', 'position_max', 'min_h', 'min_D', 'min_tension', 'slack_steps', 'cbf_active_steps')
    print(json.dumps({k: m[k] for k in keep}))
    print(f'[live_figure] {png}')
    if a.json:
        a.json.write_text(json.dumps({'metrics': {k: m[k] for k in keep},
                                      'answers': [vars(x) for x in answers]}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
