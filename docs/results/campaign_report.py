"""Summary of a campaign's sweep.csv: cone exits, by whether each run's path is within the
feasibility limits, as the scenario's own check judges it (the run's speed and disturbance scale
on config/paper.yaml; a warning "beyond the limits" marks it).

    ros2_ws/cbf run python docs/results/campaign_report.py OUT [OUT ...]
"""
import csv
import math
import sys
from pathlib import Path

from cbf_transport_scenario.scenario_file import load_config

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml'


def f(r, k):
    try:
        return float(r[k])
    except (KeyError, ValueError):
        return math.nan


_beyond: dict = {}


def beyond(r) -> bool:
    key = (r['trajectory.speed'], r['disturbances.scale'])
    if key not in _beyond:
        cfg = load_config(CONFIG, {'trajectory': {'speed': f(r, 'trajectory.speed'), 'feasibility': 'warn'},
                                   'disturbances': {'profile': 'random', 'scale': f(r, 'disturbances.scale')}})
        _beyond[key] = any('beyond the limits' in w for w in getattr(cfg, 'warnings', []))
    return _beyond[key]


rows = [r for d in sys.argv[1:] for r in csv.DictReader(open(Path(d) / 'sweep.csv'))]
print(f'{len(rows)} runs from {", ".join(sys.argv[1:])}')
for name, sel in [('within the limits', lambda r: not beyond(r)), ('beyond the limits', beyond)]:
    rs = [r for r in rows if sel(r)]
    if not rs:
        print(f'{name}: no run')
        continue
    bad = [r for r in rs if f(r, 'min_h') < 0]
    rel = [r for r in rs if f(r, 'relaxed_steps') > 0]
    rms = sorted(f(r, 'position_rms') for r in rs)
    print(f'{name}: {len(rs)} runs (speed {min(f(r, "trajectory.speed") for r in rs):.3f}..'
          f'{max(f(r, "trajectory.speed") for r in rs):.3f}); min h < 0 in {len(bad)}', end='')
    if bad:
        print(f' (worst {min(f(r, "min_h") for r in bad):+.2e})', end='')
    print(f'; relaxed in {len(rel)} runs (median {sorted(f(r, "relaxed_steps") for r in rs)[len(rs) // 2]:.0f}, '
          f'max {max(f(r, "relaxed_steps") for r in rs):.0f} steps); min h overall {min(f(r, "min_h") for r in rs):+.4f}; '
          f'RMS median {rms[len(rms) // 2] * 100:.2f} cm, max {rms[-1] * 100:.1f} cm; min D {min(f(r, "min_D") for r in rs):.3f} m; min tension {min(f(r, "min_tension") for r in rs):.2f} N; '
          f'outcomes {sorted(set(r.get("outcome", "?") for r in rs))}')
    for r in sorted(bad, key=lambda r: f(r, 'min_h'))[:5]:
        print(f'   speed {f(r, "trajectory.speed"):.3f} scale {f(r, "disturbances.scale"):.3f} seed {r["seed"]}: '
              f'min h {f(r, "min_h"):+.2e}, relaxed {r["relaxed_steps"]}, RMS {f(r, "position_rms") * 100:.1f} cm')
