"""``cbf_paper``: the main job -- the paper's scenario (section 5.1) end to end.

Runs the distributed node graph twice on the same config and gains, with the conic CBF and
without it (only ``controller.cbf.enabled`` differs), records both runs with their 3D scene
(the visualiser, ``--viz``), and turns the bags into the paper's figures, a table of metrics and
an animation of both flights side by side (``flight.gif``), all in one output folder named at
the end with its main files.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cbf_transport_common.outputs import prepare_output
from cbf_transport_common.paramfile import merge
from cbf_transport_common.validation import ConfigError
from cbf_transport_launch import lanes, launcher
from cbf_transport_scenario import options
from cbf_transport_scenario.scenario_file import load_config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_paper', description=__doc__.split('\n\n')[0])
    options.add_run_options(ap)
    ap.add_argument('--out', type=Path, help='output folder (default: out/paper-<time>)')
    ap.add_argument('--quiet', action='store_true', default=True,
                    help='stream only warnings and errors of the nodes (default)')
    ap.add_argument('--verbose', dest='quiet', action='store_false', help='stream every node log line')
    ap.add_argument('--lanes', type=int, default=2, choices=(1, 2), metavar='N',
                    help='runs at once (default 2, both runs side by side; 1: one after the other)')
    ap.add_argument('--no-animation', action='store_true', help='skip flight.gif (the 3D scene is still recorded)')
    a = ap.parse_args(argv)
    if a.no_cbf:
        ap.error('cbf_paper always runs both with and without the CBF; use cbf_launch --no-cbf for one run')
    out = prepare_output(a.out or Path('out') / time.strftime('paper-%Y%m%d-%H%M%S'))
    config = a.config or options.default_config()
    runs = []
    t0 = time.monotonic()
    for name, cbf in (('cbf', True), ('no_cbf', False)):
        a.no_cbf = not cbf
        try:
            cfg = load_config(config, merge(options.build_overrides(a), {'launch': {'visualizer': True}}))
        except ConfigError as exc:
            print(f'[paper] config error: {exc}', file=sys.stderr)
            return launcher.EXIT_CONFIG
        print(f'[paper] run "{name}": {cfg.path}, variant {cfg["controller"].variant}, CBF '
              f'{"on" if cbf else "off"}, {cfg.run.duration:g} s of plant time', flush=True)
        runs.append(lanes.Run(name, cfg, out / name))
    codes = lanes.run_lanes(runs, a.lanes, tag='paper', verbose=not a.quiet)
    for r in runs:
        code = codes.get(r.name, launcher.EXIT_INTERRUPTED)
        if code != launcher.EXIT_OK:
            print(f'[paper] run "{r.name}" failed (exit {code}); its logs are in {r.out / "logs"}',
                  file=sys.stderr)
            return code
    bags = {r.name: r.out / 'bag' for r in runs}
    from cbf_transport_analysis import analyze as analysis
    code = analysis.main([str(bags['cbf']), str(bags['no_cbf']), '--labels', 'with CBF', 'without CBF',
                          '--out', str(out / 'analysis'), '--window-start', str(cfg.run.window_start)])
    gif = out / 'flight.gif'
    if not a.no_animation and code == 0:
        from cbf_transport_viz import animate
        print('[paper] the animation of both flights (the recorded 3D scene), side by side:', flush=True)
        code = animate.main([str(bags['cbf']), str(bags['no_cbf']), '--out', str(gif), '--fps', '10', '--speed', '2',
                             '--width', '640', '--labels', 'with the CBF', 'without the CBF'])
    print(f'[paper] done in {time.monotonic() - t0:.0f} s of wall time. Everything is in {out.resolve()}:')
    print(f'[paper]   bags:      {bags["cbf"]}  {bags["no_cbf"]}')
    print(f'[paper]   figures:   {out / "analysis"}/*.png')
    print(f'[paper]   metrics:   {out / "analysis" / "metrics.json"} (table: {out / "analysis" / "metrics.md"})')
    if gif.exists():
        print(f'[paper]   animation: {gif}')
    return code


if __name__ == '__main__':
    sys.exit(main())
