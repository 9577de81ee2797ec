"""``cbf_viz_bench``: what the live 3D view costs the control loop, on this machine.

``cbf_viz_bench [--config FILE] [--rate 200] [--duration 10] [--repeats 3] [--record]
[--json PATH]``

The same scenario is launched in lockstep ``2 x repeats`` times, alternately without and with
the visualiser (``launch.visualizer``; ABAB..., so a drift of the machine's load hits both
alike). From each run it takes the launcher's own figures (``steptimes.pace``): the real-time
factor and the CPU per control step of every node (all threads of the process, between its
first and last step). It prints, per variant, the median and the spread (min..max) over the
repeats, and the differences with the visualiser minus without: the real-time factor and the
plant's CPU per step are the control loop's cost; the visualiser's own CPU is what it takes from
the other processes of a small machine. Graph alone, nobody watches the scene, so the
visualiser only keeps the path flown (its idle cost); with ``--record`` the recorder subscribes
to ``/viz/*`` and every frame is built, published and recorded (its working cost).

It also times, in this process, one frame of the visualiser (decode the team state, build the
scene with ``live_scene.LiveScene``, write the MarkerArray bytes with ``marker_cdr``) and, for
comparison, the same scene built as rclpy message objects and serialised.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cbf_transport_launch import launcher
from cbf_transport_scenario import options
from cbf_transport_scenario.scenario_file import load_config

NODES = ('simulator', 'allocator', 'uav1', 'visualizer')


def run_once(config, out: Path, rate: float, duration: float, viz: bool, record: bool) -> dict:
    """One lockstep launch; its real-time factor and CPU per control step per node [us]."""
    from cbf_transport_common.steptimes import load_timing, pace  # noqa: PLC0415
    cfg = load_config(config, {'run': {'duration': duration, 'record': record},
                               'simulator': {'control_rate': float(rate), 'mode': 'lockstep'},
                               'launch': {'visualizer': viz}})
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'launcher.log', 'w') as log, contextlib.redirect_stdout(log):
        code = launcher.Launcher(cfg, out, quiet=True, progress_interval=1e9).run()
    if code != 0:
        raise RuntimeError(f'run {"with" if viz else "without"} the visualiser failed (exit {code}): '
                           + (out / 'launcher.log').read_text()[-2000:])
    p = pace(load_timing(out / 'counts'))
    cpu = {k.replace('__uav_controller', ''): v for k, v in p['cpu_us'].items()}
    frames = 0
    if viz:
        frames = json.loads((out / 'counts' / 'visualizer.json').read_text()).get('/viz/markers', 0)
    return {'rtf': p['rtf'], 'steps': p['steps'], 'cpu_us': cpu, 'frames': frames}


def frame_cost(config, repeats: int = 300) -> dict:
    """Median microseconds of one visualiser frame, and of the same scene as message objects."""
    from cbf_transport_common import conversions as cv  # noqa: PLC0415
    from cbf_transport_common.states import TeamState, UavFeedback  # noqa: PLC0415
    from cbf_transport_sim.plant import Plant  # noqa: PLC0415
    from cbf_transport_viz.live_scene import LiveScene, sample_path  # noqa: PLC0415
    from cbf_transport_viz.marker_cdr import marker_array_bytes  # noqa: PLC0415

    cfg = load_config(config)
    system = cfg.system
    plant = Plant.from_params(system, cfg['simulator'], cfg['disturbances'],
                              cfg['initial'].state(system), cfg['initial'].thrust(system))
    payload, cables = plant.observe()
    fb = [UavFeedback(i + 1, False, 0, np.zeros(3), False) for i in range(system.n)]
    scene = LiveScene(system, sample_path(cfg['trajectory'], cfg.run.duration))
    ours, objects = [], []
    for k in range(repeats):
        data = cv.encode_team_state(TeamState(k * 33_000_000, k, payload, cables, fb))
        t0 = time.perf_counter()
        frame = scene.frame(cv.decode_team_state(data))
        marker_array_bytes(frame)
        ours.append(time.perf_counter() - t0)
    try:
        from rclpy.serialization import serialize_message  # noqa: PLC0415

        from cbf_transport_viz.marker_msgs import to_marker_array  # noqa: PLC0415
        for _ in range(max(20, repeats // 10)):
            t0 = time.perf_counter()
            serialize_message(to_marker_array(frame))
            objects.append(time.perf_counter() - t0)
    except ImportError:
        pass
    return {'frame_us': float(np.median(ours) * 1e6), 'markers': len(frame),
            'bytes': len(marker_array_bytes(frame)),
            'message_objects_us': float(np.median(objects) * 1e6) if objects else None}


def _spread(v) -> dict:
    v = [x for x in v if x is not None]
    return {'median': float(np.median(v)), 'min': float(min(v)), 'max': float(max(v)), 'runs': v} \
        if v else {'median': None, 'min': None, 'max': None, 'runs': []}


def summarize(runs: list[dict]) -> dict:
    names = sorted({k for r in runs for k in r['cpu_us']})
    return {'rtf': _spread([r['rtf'] for r in runs]),
            'cpu_us': {k: _spread([r['cpu_us'].get(k) for r in runs]) for k in names},
            'frames': _spread([r['frames'] for r in runs])}


def report(doc: dict) -> str:
    a, b = doc['without'], doc['with']

    def cell(d, fmt):
        if d is None or d['median'] is None:
            return '-'
        return f'{d["median"]:{fmt}} ({d["min"]:{fmt}}..{d["max"]:{fmt}})'

    lines = [f'lockstep {doc["rate"]:g} Hz, {doc["duration"]:g} s, {doc["repeats"]} repeats each, '
             f'{"recording" if doc["record"] else "graph alone"}; median (min..max)',
             f'{"":32s}{"without visualiser":>26s}{"with visualiser":>26s}{"difference":>12s}']

    def row(name, da, db, fmt, unit=''):
        diff = '-' if da is None or db is None or da['median'] is None or db['median'] is None \
            else f'{db["median"] - da["median"]:+{fmt}}'
        lines.append(f'{name:32s}{cell(da, fmt):>26s}{cell(db, fmt):>26s}{diff:>12s}{unit}')

    row('real-time factor [x]', a['rtf'], b['rtf'], '.3f')
    for k in NODES:
        if k in a['cpu_us'] or k in b['cpu_us']:
            row(f'CPU per step, {k} [us]', a['cpu_us'].get(k), b['cpu_us'].get(k), '.0f')
    lines.append(f'frames published by the visualiser: {cell(b["frames"], ".0f")}')
    fc = doc.get('frame_cost')
    if fc:
        obj = f', as rclpy message objects + serialize {fc["message_objects_us"]:.0f} us' \
            if fc.get('message_objects_us') else ''
        lines.append(f'one frame in process: {fc["frame_us"]:.0f} us ({fc["markers"]} markers, '
                     f'{fc["bytes"]} bytes){obj}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_viz_bench', description=__doc__.split('\n\n')[0])
    options.add_config_option(ap)
    ap.add_argument('--rate', type=float, default=200.0, help='control rate [Hz]')
    ap.add_argument('--duration', type=float, default=10.0, help='plant seconds per run')
    ap.add_argument('--repeats', type=int, default=3, help='runs per variant')
    ap.add_argument('--record', action='store_true', help='record the runs (the markers too)')
    ap.add_argument('--json', type=Path, help='write the figures here')
    a = ap.parse_args(argv)
    config = a.config or options.default_config()
    doc = {'rate': a.rate, 'duration': a.duration, 'repeats': a.repeats, 'record': a.record}
    runs = {False: [], True: []}
    with tempfile.TemporaryDirectory(prefix='cbf_viz_bench_') as tmp:
        for k in range(a.repeats):
            for viz in (False, True):
                out = Path(tmp) / f'{"viz" if viz else "plain"}{k}'
                r = run_once(config, out, a.rate, a.duration, viz, a.record)
                runs[viz].append(r)
                print(f'[viz_bench] run {k + 1}/{a.repeats} {"with" if viz else "without"} the '
                      f'visualiser: {r["rtf"]:.3f}x real time, plant {r["cpu_us"].get("simulator", 0):.0f} '
                      f'us CPU per step', file=sys.stderr, flush=True)
    doc['without'], doc['with'] = summarize(runs[False]), summarize(runs[True])
    doc['frame_cost'] = frame_cost(config)
    print(report(doc))
    if a.json:
        a.json.write_text(json.dumps(doc, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
