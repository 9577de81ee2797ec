"""``cbf_bench``: where the time goes, on this machine, for the scenario of section 5.1.

Prints a table and writes JSON (``--json PATH``):

1. **In-process reference run** (``reference_run``, no ROS): wall time and real-time factor
   of the 20 s scenario at 200 Hz; cost per control step of the plant, the allocator and one
   UAV controller (median, p99, microseconds).
2. **Distributed graph in lockstep** at 100, 200, 500 and 1000 Hz (RK4 step 1 ms at 1000 Hz,
   the same 1 ms step split into 10/5/2 substeps below): real-time factor, and the latency of
   each hop (plant -> allocator -> UAV -> plant), median and p99, measured at the recorder as
   the time between receiving the step's state, its allocator command, its thrust, and the
   next state (receipt times of one observer; each hop includes the node's compute).
3. **Graph in real-time mode** at 200 and 500 Hz: missed and late commands (the plant's
   counters) and control-loop jitter (deviation of the /clock receipt intervals from the
   period at the recorder), median and p99.
4. **The floor**: round trip of an empty message (std_msgs/Empty) between two processes,
   measured in the same run; every hop is also shown as a ratio to half of it.

Every figure is the median over ``--repeats`` runs, with the spread (min..max) shown.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import launcher
from .config import load_config

RATES = (100, 200, 500, 1000)
SUBSTEPS = {100: 10, 200: 5, 500: 2, 1000: 1}

TARGETS = {
    'inprocess_rtf': ('in-process real-time factor at 200 Hz', '>=', 50.0),
    'lockstep_rtf_200': ('graph lockstep real-time factor at 200 Hz', '>=', 2.0),
    'lockstep_rtf_500': ('graph lockstep real-time factor at 500 Hz', '>=', 1.0),
    'hop_ratio': ('worst hop median / one-way floor', '<=', 1.5),
    'rt500_missed': ('real time 500 Hz: missed commands', '<=', 0),
    'rt500_jitter_p99_ms': ('real time 500 Hz: jitter p99 [ms]', '<', 1.0),
    'uav_step_p99_us': ('UAV control step incl. QP, p99 [us]', '<', 200.0),
}


def stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {'median': None, 'p99': None, 'n': 0}
    return {'median': float(np.median(x)), 'p99': float(np.percentile(x, 99)), 'n': int(len(x))}


def spread(values) -> dict:
    v = [x for x in values if x is not None]
    if not v:
        return {'median': None, 'min': None, 'max': None, 'runs': []}
    return {'median': float(np.median(v)), 'min': float(min(v)), 'max': float(max(v)), 'runs': v}


# -- 1. in process --------------------------------------------------------------------------------
def bench_inprocess(config, duration: float) -> dict:
    from cbf_transport_sim.plant import Plant
    from . import reference_run
    cfg = load_config(config, {'run': {'duration': duration}})
    plant_times: list[float] = []
    orig = Plant.step

    def timed(self, u):
        t0 = time.perf_counter()
        orig(self, u)
        plant_times.append(time.perf_counter() - t0)

    Plant.step = timed
    try:
        t0 = time.perf_counter()
        res = reference_run.run(cfg)
        wall = time.perf_counter() - t0
    finally:
        Plant.step = orig
    return {'wall_s': wall, 'rtf': duration / wall,
            'plant_us': stats(np.array(plant_times) * 1e6),
            'allocator_us': stats(res.allocator_time * 1e6),
            'uav_us': stats(res.uav_time.ravel() * 1e6),
            'qp_us': stats(res.qp_time[res.qp_time > 0] * 1e6)}


# -- 2./3. the graph --------------------------------------------------------------------------------
def run_graph(config, out: Path, rate: int, duration: float, mode: str) -> dict:
    over = {'run': {'duration': duration, 'record': True},
            'simulator': {'control_rate': float(rate), 'substeps': SUBSTEPS[rate], 'mode': mode}}
    cfg = load_config(config, over)
    t0 = time.monotonic()
    launch = launcher.Launcher(cfg, out, quiet=True, progress_interval=1e9)
    code = launch.run()
    if code != 0 and (mode != 'realtime' or not (out / 'bag').exists()):
        raise RuntimeError(f'graph run at {rate} Hz ({mode}) failed with exit {code}; logs in {out}/logs')
    # real time: a graph that cannot keep pace loses its UAVs (their commands come too late)
    # and the run ends early -- that is a measurement, reported as such
    from .bag import load_run
    n = cfg.system.n
    topics = ['/payload/state', '/clock', '/plant/status'] + \
        [f'/uav{i}/allocator_command' for i in range(1, n + 1)] + \
        [f'/uav{i}/thrust_command' for i in range(1, n + 1)]
    run = load_run(out / 'bag', topics=topics)
    st = run['/plant/status']
    res = {'wall_s': time.monotonic() - t0, 'exit': code, 'failure': launch.failure,
           'ended_at_s': float(st['t'][-1]) if st.count else None}
    state = run['/payload/state']
    t_state = dict(zip(state['stamp_ns'].tolist(), state['log_time_ns'].tolist()))
    stamps = sorted(t_state)
    # the run's pace: plant seconds over the wall time between the first and last state
    wall = (t_state[stamps[-1]] - t_state[stamps[0]]) * 1e-9
    res['rtf'] = (stamps[-1] - stamps[0]) * 1e-9 / wall if wall > 0 else None
    res['missed'] = int(st['missing_commands'][-1]) if st.count else None
    res['late'] = int(st['late_commands'][-1]) if st.count else None
    res['rejected'] = int(st['rejected_commands'][-1]) if st.count else None

    def last_of(prefix):
        per = {}
        for i in range(1, n + 1):
            d = run[f'/uav{i}/{prefix}']
            for s, lt in zip(d['stamp_ns'].tolist(), d['log_time_ns'].tolist()):
                per[s] = max(per.get(s, 0), lt)
        return per

    cmd, thr = last_of('allocator_command'), last_of('thrust_command')
    hops = {'plant_to_allocator': [], 'allocator_to_uav': [], 'uav_to_plant': []}
    period = stamps[1] - stamps[0] if len(stamps) > 1 else 0
    for s in stamps[:-1]:
        if s in cmd and s in thr and s + period in t_state:
            hops['plant_to_allocator'].append((cmd[s] - t_state[s]) * 1e-3)
            hops['allocator_to_uav'].append((thr[s] - cmd[s]) * 1e-3)
            hops['uav_to_plant'].append((t_state[s + period] - thr[s]) * 1e-3)
    res['hops_us'] = {k: stats(v) for k, v in hops.items()}
    clock = np.diff(np.asarray(run['/clock']['log_time_ns'], dtype=float)) * 1e-6   # ms
    res['jitter_ms'] = stats(np.abs(clock - 1e3 / rate))
    return res


# -- 4. the floor ------------------------------------------------------------------------------------
def echo_main() -> int:
    import rclpy
    from std_msgs.msg import Empty
    from cbf_transport_common.ros import qos, spin_node
    from cbf_transport_common.topics import LOCKSTEP

    def factory():
        node = rclpy.create_node('bench_echo')
        pub = node.create_publisher(Empty, '/bench/pong', qos(LOCKSTEP))
        node.create_subscription(Empty, '/bench/ping', lambda m: pub.publish(m), qos(LOCKSTEP))
        return node
    return spin_node(factory)


def bench_floor(n: int = 2000) -> dict:
    import rclpy
    from std_msgs.msg import Empty
    from cbf_transport_common.ros import make_executor, qos
    from cbf_transport_common.topics import LOCKSTEP
    child = subprocess.Popen([sys.executable, '-m', 'cbf_transport_bringup.bench', '--echo'])
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_ping', context=ctx)
    ex = make_executor() if os.environ.get('CBF_EXECUTOR', 'events') != 'events' else None
    from rclpy.experimental import EventsExecutor
    ex = ex or EventsExecutor(context=ctx)
    ex.add_node(node)
    got = []
    pub = node.create_publisher(Empty, '/bench/ping', qos(LOCKSTEP))
    node.create_subscription(Empty, '/bench/pong', lambda m: got.append(time.perf_counter()), qos(LOCKSTEP))
    rtt = []
    try:
        deadline = time.monotonic() + 30
        while (pub.get_subscription_count() < 1 or node.count_publishers('/bench/pong') < 1) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.5)   # let the echo's own subscription match back
        for k in range(n + 50):
            got.clear()
            t0 = time.perf_counter()
            pub.publish(Empty())
            while not got and time.perf_counter() - t0 < 1.0:
                ex.spin_once(timeout_sec=0.01)
            if got and k >= 50:          # the first 50 warm up
                rtt.append((got[0] - t0) * 1e6)
    finally:
        child.terminate()
        child.wait(timeout=10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return {'roundtrip_us': stats(rtt)}


# -- report --------------------------------------------------------------------------------------------
def _f(v, fmt='.1f'):
    return '-' if v is None else format(v, fmt)


def report(doc: dict) -> str:
    lines = []
    ip = doc['inprocess']
    lines.append('In-process reference run (20 s scenario, 200 Hz)')
    lines.append(f"  wall time {_f(ip['wall_s']['median'], '.2f')} s (runs {_f(ip['wall_s']['min'], '.2f')}.."
                 f"{_f(ip['wall_s']['max'], '.2f')}), real-time factor {_f(ip['rtf']['median'])}x")
    for k in ('plant_us', 'allocator_us', 'uav_us', 'qp_us'):
        lines.append(f"  {k[:-3]:<10} per step: median {_f(ip[k]['median']['median'])} us, "
                     f"p99 {_f(ip[k]['p99']['median'])} us")
    floor = doc['floor']['roundtrip_us']
    one_way = None if floor['median']['median'] is None else floor['median']['median'] / 2
    lines.append(f"Floor: empty-message round trip between two processes: median "
                 f"{_f(floor['median']['median'])} us (runs {_f(floor['median']['min'])}.."
                 f"{_f(floor['median']['max'])}), p99 {_f(floor['p99']['median'])} us; one way ~{_f(one_way)} us")
    lines.append('Graph in lockstep')
    lines.append(f"  {'rate':>6} {'RTF':>7} {'spread':>13}   " + '   '.join(
        f'{h:>26}' for h in ('plant->allocator med/p99', 'allocator->UAV med/p99', 'UAV->plant med/p99')))
    for rate, r in doc['lockstep'].items():
        cells = []
        for h in ('plant_to_allocator', 'allocator_to_uav', 'uav_to_plant'):
            m, p = r['hops_us'][h]['median']['median'], r['hops_us'][h]['p99']['median']
            ratio = '' if (m is None or not one_way) else f' ({m / one_way:.1f}x)'
            cells.append(f'{_f(m, ".0f")}/{_f(p, ".0f")} us{ratio}'.rjust(26))
        lines.append(f"  {rate:>4}Hz {_f(r['rtf']['median'], '.2f'):>7} "
                     f"{_f(r['rtf']['min'], '.2f') + '..' + _f(r['rtf']['max'], '.2f'):>13}   " + '   '.join(cells))
    lines.append('Graph in real time')
    for rate, r in doc['realtime'].items():
        ended = r['ended_at_s']['median']
        early = '' if not r['failures'] else f" -- ended early at t = {_f(ended, '.2f')} s: {r['failures'][0][:120]}"
        lines.append(f"  {rate:>4}Hz for {doc['realtime_duration']:g} s{early}\n        missed {_f(r['missed']['median'], '.0f')}, "
                     f"late {_f(r['late']['median'], '.0f')}, jitter median {_f(r['jitter_ms']['median']['median'], '.3f')} ms, "
                     f"p99 {_f(r['jitter_ms']['p99']['median'], '.3f')} ms")
    lines.append('Targets')
    for key, (what, op, goal) in TARGETS.items():
        v = doc['targets'].get(key)
        ok = v is not None and {'>=': v >= goal, '<=': v <= goal, '<': v < goal}[op]
        lines.append(f"  {'MET ' if ok else 'MISS'}  {what:<45} {op} {goal:<6g} measured {_f(v, '.2f')}")
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_bench', description=__doc__.split('\n\n')[0])
    ap.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--config', default=None, help='scenario file (default: config/paper.yaml)')
    ap.add_argument('--repeats', type=int, default=3, help='runs per figure (default 3)')
    ap.add_argument('--lockstep-duration', type=float, default=5.0, help='plant seconds per graph run')
    ap.add_argument('--realtime-duration', type=float, default=60.0, help='seconds per real-time run')
    ap.add_argument('--rates', type=int, nargs='+', default=list(RATES), choices=RATES)
    ap.add_argument('--realtime-rates', type=int, nargs='*', default=[200, 500], choices=RATES)
    ap.add_argument('--json', type=Path, help='write the figures as JSON here')
    a = ap.parse_args(argv)
    if a.echo:
        return echo_main()
    from cbf_transport_common.domain import reserve_domain_id
    config = a.config or launcher.default_config()
    tmp = Path(tempfile.mkdtemp(prefix='cbf_bench_'))
    doc: dict = {'repeats': a.repeats, 'machine': {'cpus': os.cpu_count(), 'load': os.getloadavg()}}
    print(f'[bench] {a.repeats} repeats; work folder {tmp}', flush=True)
    ip_runs = [bench_inprocess(config, 20.0) for _ in range(a.repeats)]
    doc['inprocess'] = {'wall_s': spread([r['wall_s'] for r in ip_runs]), 'rtf': spread([r['rtf'] for r in ip_runs])}
    for k in ('plant_us', 'allocator_us', 'uav_us', 'qp_us'):
        doc['inprocess'][k] = {s: spread([r[k][s] for r in ip_runs]) for s in ('median', 'p99')}
    print('[bench] in-process done', flush=True)
    with reserve_domain_id() as dom:
        os.environ['ROS_DOMAIN_ID'] = str(dom.domain_id)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or 'LOCALHOST'
        floors = [bench_floor() for _ in range(a.repeats)]
        del os.environ['ROS_DOMAIN_ID']
    doc['floor'] = {'roundtrip_us': {s: spread([f['roundtrip_us'][s] for f in floors]) for s in ('median', 'p99')}}
    print('[bench] floor done', flush=True)
    doc['lockstep'] = {}
    for rate in a.rates:
        runs = [run_graph(config, tmp / f'ls{rate}_{k}', rate, a.lockstep_duration, 'lockstep')
                for k in range(a.repeats)]
        doc['lockstep'][rate] = {
            'rtf': spread([r['rtf'] for r in runs]),
            'hops_us': {h: {s: spread([r['hops_us'][h][s] for r in runs]) for s in ('median', 'p99')}
                        for h in runs[0]['hops_us']}}
        print(f'[bench] lockstep {rate} Hz: real-time factor {doc["lockstep"][rate]["rtf"]["median"]:.2f}', flush=True)
    doc['realtime'] = {}
    doc['realtime_duration'] = a.realtime_duration
    for rate in a.realtime_rates:
        runs = [run_graph(config, tmp / f'rt{rate}_{k}', rate, a.realtime_duration, 'realtime')
                for k in range(max(1, a.repeats // 2))]
        doc['realtime'][rate] = {'ended_at_s': spread([r['ended_at_s'] for r in runs]),
                                 'failures': [r['failure'] for r in runs if r['failure']],
                                 'missed': spread([r['missed'] for r in runs]),
                                 'late': spread([r['late'] for r in runs]),
                                 'jitter_ms': {s: spread([r['jitter_ms'][s] for r in runs]) for s in ('median', 'p99')}}
        print(f'[bench] real time {rate} Hz done', flush=True)
    one_way = (doc['floor']['roundtrip_us']['median']['median'] or 0) / 2
    worst_hop = max((doc['lockstep'][r]['hops_us'][h]['median']['median'] or 0)
                    for r in doc['lockstep'] for h in doc['lockstep'][r]['hops_us']) if doc['lockstep'] else None
    rt500 = doc['realtime'].get(500, {})
    doc['targets'] = {
        'inprocess_rtf': doc['inprocess']['rtf']['median'],
        'lockstep_rtf_200': doc['lockstep'].get(200, {}).get('rtf', {}).get('median'),
        'lockstep_rtf_500': doc['lockstep'].get(500, {}).get('rtf', {}).get('median'),
        'hop_ratio': (worst_hop / one_way) if (worst_hop and one_way) else None,
        'rt500_missed': rt500.get('missed', {}).get('median'),
        'rt500_jitter_p99_ms': rt500.get('jitter_ms', {}).get('p99', {}).get('median'),
        'uav_step_p99_us': doc['inprocess']['uav_us']['p99']['median'],
    }
    text = report(doc)
    print(text)
    if a.json:
        a.json.write_text(json.dumps(doc, indent=2) + '\n')
        print(f'[bench] JSON: {a.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
