"""``python -m cbf_transport_jobs.link_fault_grid [--out DIR] [--duration S]``: how much delay and
loss on the allocator -> UAV links the controller tolerates (issue 6, item 6).

Runs the paper scenario (smooth start) in real time once per (link_delay, link_drop) pair of
the grid, each with its own bag, and prints a table: min h_i over every UAV (h_i < 0: a cable
left its cone), min D over every pair (D <= 0: UAVs collide), the RMS and max payload error
after 5 s, the steps answered with the safe hold, the plant's missed and late commands, and a
verdict (``ok``; ``off path`` when the RMS error exceeds 10 cm with the cones and D intact;
``h<0``; ``D<=0``; ``lost`` when the run ended early). The first row has no
emulated fault: it is what the graph itself does in real time on this machine (``--rate``
defaults to 100 Hz, a rate the graph keeps pace with here, so the rows differ only by the
emulated link). Writes ``sweep.json`` and ``sweep.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

GRID = [(0.0, 0.0), (0.01, 0.0), (0.02, 0.0), (0.05, 0.0), (0.1, 0.0), (0.15, 0.0), (0.2, 0.0),
        (0.0, 0.2), (0.0, 0.5), (0.0, 0.8), (0.0, 0.9), (0.0, 0.95), (0.05, 0.5)]
TRACK_RMS = 0.10        # [m] RMS error after 5 s above which the run has lost the path


def one(base: Path, out: Path, delay: float, drop: float, duration: float, rate: float) -> dict:
    from cbf_transport_analysis.run_arrays import flight_from_bag
    from cbf_transport_recording.bag import load_run
    data = yaml.safe_load(base.read_text())
    data['run']['duration'] = duration
    data['trajectory']['start'] = 'smooth'
    data['simulator']['mode'] = 'realtime'
    data['simulator']['control_rate'] = rate
    data['simulator']['substeps'] = max(1, int(round(1000.0 / rate)))      # 1 ms RK4 steps
    data['faults'] = {'link_delay': delay, 'link_drop': drop, 'link_seed': 1, 'peer_timeout': 1.0}
    out.mkdir(parents=True, exist_ok=True)
    cfg = out / 'scenario.yaml'
    cfg.write_text(yaml.safe_dump(data))
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    r = subprocess.run([sys.executable, '-m', 'cbf_transport_launch.launcher', '--config', str(cfg),
                        '--out', str(out / 'run'), '--quiet'], env=env, capture_output=True, text=True)
    run = load_run(out / 'run' / 'bag', topics=['/plant/status'])
    f = flight_from_bag(out / 'run' / 'bag')
    h = float(np.nanmin(f.h))
    holds = int(np.sum(f.qp_status == 5))
    D = float(np.nanmin(f.D))
    ok = np.isfinite(f.position_error)
    err, t = f.position_error[ok], f.t[ok]
    w = err[t >= 5.0] if np.any(t >= 5.0) else err
    st = run['/plant/status']
    ended = float(st['stamp_ns'][-1] * 1e-9) if st.count else 0.0
    rms = float(np.sqrt(np.mean(w ** 2)))
    verdict = 'lost' if r.returncode != 0 or ended < duration - 1e-6 else (
        'D<=0' if D <= 0 else ('h<0' if h < 0 else ('off path' if rms > TRACK_RMS else 'ok')))
    return {'delay_ms': delay * 1e3, 'drop': drop, 'exit': r.returncode, 'ended_s': ended, 'min_h': h, 'min_D': D,
            'rms_err': float(np.sqrt(np.mean(w ** 2))), 'max_err': float(w.max()), 'safe_holds': holds,
            'missed': int(st['missing_commands'][-1]) if st.count else None,
            'late': int(st['late_commands'][-1]) if st.count else None, 'verdict': verdict}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_link_faults', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, default=Path('out') / time.strftime('links-%Y%m%d-%H%M%S'))
    ap.add_argument('--config', type=Path, default=Path('config/paper.yaml'))
    ap.add_argument('--duration', type=float, default=10.0, help='plant seconds per run (default 10)')
    ap.add_argument('--rate', type=float, default=100.0, help='control rate [Hz] (default 100)')
    a = ap.parse_args(argv)
    rows = []
    head = ('| delay [ms] | drop | verdict | min h_i | min D [m] | RMS err [m] | max err [m] | safe holds '
            '| missed / late | ended at [s] |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    lines = [head]
    print(f'link sweep: {len(GRID)} real-time runs of {a.duration:g} s at {a.rate:g} Hz; output in {a.out}', flush=True)
    print(head, flush=True)
    for delay, drop in GRID:
        r = one(a.config, a.out / f'd{int(delay * 1e3)}_p{int(drop * 100)}', delay, drop, a.duration, a.rate)
        rows.append(r)
        line = (f'| {r["delay_ms"]:g} | {r["drop"]:g} | {r["verdict"]} | {r["min_h"]:.4f} | {r["min_D"]:.3f} | '
                f'{r["rms_err"]:.3f} | {r["max_err"]:.3f} | {r["safe_holds"]} | {r["missed"]} / {r["late"]} | '
                f'{r["ended_s"]:.2f} |')
        lines.append(line)
        print(line, flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / 'sweep.json').write_text(json.dumps(rows, indent=1))
    (a.out / 'sweep.md').write_text('\n'.join(lines) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
