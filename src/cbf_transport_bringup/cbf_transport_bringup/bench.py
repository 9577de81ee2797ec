"""``cbf_bench``: where the time goes, on this machine, for the scenario of section 5.1.

Prints a table and writes JSON (``--json PATH``):

1. **In-process reference run** (``reference_run``, no ROS): wall time and real-time factor
   of the 20 s scenario at 200 Hz; cost per control step of the plant, the allocator and one
   UAV controller (median, p99, microseconds).
2. **Distributed graph in lockstep** at 100, 200, 500 and 1000 Hz (RK4 step 1 ms at 1000 Hz,
   the same 1 ms step split into 10/5/2 substeps below), run twice: the graph alone (plant,
   allocator, UAV nodes) and recording every topic (the recorder is one more reliable reader
   on every topic, so it costs every publisher too). Real-time factor (plant seconds per wall
   second, from the launcher); the latency of each hop (plant -> allocator -> UAV -> plant),
   median and p99, measured where the messages arrive: every node marks the steady-clock time
   at which it starts sending a step's messages and at which the step's messages arrived
   (``cbf_transport_common.steptimes``; one CLOCK_MONOTONIC for all processes); the compute
   between the hops; CPU time per control step of every node (``/proc``, all its threads).
3. **Graph in real-time mode** at 200 and 500 Hz, alone and recording: missed and late
   commands (the plant's counters) and control-loop jitter (|interval - period| of the
   plant's own timer ticks), median and p99.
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
    'lockstep_rtf_200_rec': ('  the same, recording every topic, 200 Hz', '>=', 2.0),
    'lockstep_rtf_500_rec': ('  the same, recording every topic, 500 Hz', '>=', 1.0),
    'hop_ratio': ('worst hop median / one-way floor', '<=', 1.5),
    'rt500_missed': ('real time 500 Hz: missed commands', '<=', 0),
    'rt500_jitter_p99_ms': ('real time 500 Hz: jitter p99 [ms]', '<', 1.0),
    'uav_step_p99_us': ('UAV control step incl. QP, p99 [us]', '<', 200.0),
}
HOPS = ('plant_to_allocator', 'allocator_to_uav', 'uav_to_plant')
VARIANTS = (('graph', False), ('recording', True))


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
def run_graph(config, out: Path, rate: int, duration: float, mode: str, record: bool) -> dict:
    """One launch of the whole graph; every figure comes from the nodes themselves: the pace
    and CPU per node from the launcher, hop latencies from the nodes' step marks
    (``steptimes``), the real-time plant's timer ticks and its counters from its status."""
    from cbf_transport_common.steptimes import hop_latencies, load_timing, pace
    over = {'run': {'duration': duration, 'record': record},
            'simulator': {'control_rate': float(rate), 'substeps': SUBSTEPS[rate], 'mode': mode}}
    cfg = load_config(config, over)
    t0 = time.monotonic()
    launch = launcher.Launcher(cfg, out, quiet=True, progress_interval=1e9)
    code = launch.run()
    # real time: a graph that cannot keep pace loses its UAVs (their commands come too late)
    # and the run ends early -- that is a measurement, reported as such
    if code != 0 and (mode != 'realtime' or launch.status is None):
        raise RuntimeError(f'graph run at {rate} Hz ({mode}) failed with exit {code}; logs in {out}/logs')
    st = launch.status
    res = {'wall_s': time.monotonic() - t0, 'exit': code, 'failure': launch.failure,
           'ended_at_s': st.header.stamp.sec + st.header.stamp.nanosec * 1e-9,
           'missed': int(st.missing_commands), 'late': int(st.late_commands),
           'rejected': int(st.rejected_commands)}
    timing = load_timing(out / 'counts')
    p = pace(timing)
    res['rtf'] = p['rtf']
    res['cpu_us'] = {k.replace('__uav_controller', ''): v for k, v in p['cpu_us'].items()}
    res['hops_us'] = {k: stats(np.asarray(v) * 1e6) for k, v in hop_latencies(timing).items()}
    ticks = np.asarray(timing.get('simulator', {}).get('ticks', []), dtype=float)
    res['jitter_ms'] = stats(np.abs(np.diff(ticks) * 1e3 - 1e3 / rate)) if len(ticks) > 2 else stats([])
    return res


def summarize(runs: list[dict]) -> dict:
    """Median and spread over repeated runs of every figure of ``run_graph``."""
    names = sorted({k for r in runs for k in r['cpu_us']})
    return {'rtf': spread([r['rtf'] for r in runs]),
            'ended_at_s': spread([r['ended_at_s'] for r in runs]),
            'failures': [r['failure'] for r in runs if r['failure']],
            'missed': spread([r['missed'] for r in runs]),
            'late': spread([r['late'] for r in runs]),
            'hops_us': {h: {s: spread([r['hops_us'][h][s] for r in runs]) for s in ('median', 'p99')}
                        for h in runs[0]['hops_us']},
            'jitter_ms': {s: spread([r['jitter_ms'][s] for r in runs]) for s in ('median', 'p99')},
            'cpu_us': {n: spread([r['cpu_us'].get(n) for r in runs]) for n in names}}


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


def _cell(d, key='median'):
    return d[key]['median'] if d and d.get(key) else None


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
    lines.append('Graph in lockstep (real-time factor: graph alone / recording every topic; hops measured '
                 'where the messages arrive, graph alone)')
    lines.append(f"  {'rate':>6} {'RTF':>6} {'spread':>11} {'RTF rec':>8} {'spread':>11}   " + '   '.join(
        f'{h:>24}' for h in ('plant->allocator med/p99', 'allocator->UAV med/p99', 'UAV->plant med/p99')))
    for rate, r in doc['lockstep'].items():
        g, rec = r['graph'], r['recording']
        cells = []
        for h in HOPS:
            m, p = _cell(g['hops_us'][h]), _cell(g['hops_us'][h], 'p99')
            ratio = '' if (m is None or not one_way) else f' ({m / one_way:.1f}x)'
            cells.append(f'{_f(m, ".0f")}/{_f(p, ".0f")} us{ratio}'.rjust(24))
        lines.append(f"  {rate:>4}Hz {_f(g['rtf']['median'], '.2f'):>6} "
                     f"{_f(g['rtf']['min'], '.2f') + '..' + _f(g['rtf']['max'], '.2f'):>11} "
                     f"{_f(rec['rtf']['median'], '.2f'):>8} "
                     f"{_f(rec['rtf']['min'], '.2f') + '..' + _f(rec['rtf']['max'], '.2f'):>11}   " + '   '.join(cells))
    lines.append('  compute inside the hops (median): ' + ', '.join(
        f"{rate} Hz allocator {_f(_cell(r['graph']['hops_us']['allocator_compute']), '.0f')} us / UAV "
        f"{_f(_cell(r['graph']['hops_us']['uav_compute']), '.0f')} us" for rate, r in doc['lockstep'].items()))
    lines.append("  CPU per control step and node [us] (process CPU time, all threads, DDS included; graph alone | recording):")
    for rate, r in doc['lockstep'].items():
        cells = []
        for name in sorted(set(r['graph']['cpu_us']) | set(r['recording']['cpu_us'])):
            a, b = r['graph']['cpu_us'].get(name), r['recording']['cpu_us'].get(name)
            cells.append(f"{name} {_f(a and a['median'], '.0f')}|{_f(b and b['median'], '.0f')}")
        lines.append(f"  {rate:>4}Hz  " + ', '.join(cells))
    lines.append('Graph in real time (plant timer jitter: |tick interval - period|, in the plant)')
    for rate, rr in doc['realtime'].items():
        for variant, r in rr.items():
            ended = r['ended_at_s']['median']
            nrun = len(r['missed']['runs'])
            early = '' if not r['failures'] else (
                f" -- {len(r['failures'])} of {nrun} ended early (median end t = {_f(ended, '.2f')} s; counts "
                f"cover the time run), first: {r['failures'][0][:100]}")
            def rng(d, fmt):
                return f"{_f(d['median'], fmt)} ({_f(d['min'], fmt)}..{_f(d['max'], fmt)})"
            lines.append(f"  {rate:>4}Hz {variant:<9} for {doc['realtime_duration']:g} s, {len(r['missed']['runs'])} run(s)"
                         f"{early}\n        missed {rng(r['missed'], '.0f')}, late {rng(r['late'], '.0f')}, "
                         f"jitter median {rng(r['jitter_ms']['median'], '.3f')} ms, "
                         f"p99 {rng(r['jitter_ms']['p99'], '.3f')} ms")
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
    ap.add_argument('--rates', type=int, nargs='*', default=list(RATES), choices=RATES,
                    help='lockstep control rates (none: skip the lockstep graph)')
    ap.add_argument('--realtime-repeats', type=int, default=None,
                    help='runs per real-time figure (default: --repeats)')
    ap.add_argument('--realtime-rates', type=int, nargs='*', default=[200, 500], choices=RATES)
    ap.add_argument('--json', type=Path, help='write the figures as JSON here')
    ap.add_argument('--report', type=Path, metavar='JSON', help='print the table of a saved --json file and exit')
    a = ap.parse_args(argv)
    if a.echo:
        return echo_main()
    if a.report:
        try:
            print(report(json.loads(a.report.read_text())))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            print(f'cbf_bench: cannot report {a.report}: {exc!r}; pass a file written by --json', file=sys.stderr)
            return 2
        return 0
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
        doc['lockstep'][rate] = {}
        for variant, record in VARIANTS:
            runs = [run_graph(config, tmp / f'ls{rate}_{variant}_{k}', rate, a.lockstep_duration,
                              'lockstep', record) for k in range(a.repeats)]
            doc['lockstep'][rate][variant] = summarize(runs)
            print(f'[bench] lockstep {rate} Hz, {variant}: real-time factor '
                  f'{_f(doc["lockstep"][rate][variant]["rtf"]["median"], ".2f")}', flush=True)
    doc['realtime'] = {}
    doc['realtime_duration'] = a.realtime_duration
    for rate in a.realtime_rates:
        doc['realtime'][rate] = {}
        for variant, record in VARIANTS:
            runs = [run_graph(config, tmp / f'rt{rate}_{variant}_{k}', rate, a.realtime_duration,
                              'realtime', record) for k in range(max(1, a.realtime_repeats or a.repeats))]
            doc['realtime'][rate][variant] = summarize(runs)
            print(f'[bench] real time {rate} Hz, {variant} done', flush=True)
    one_way = (doc['floor']['roundtrip_us']['median']['median'] or 0) / 2
    worst_hop = max((_cell(doc['lockstep'][r]['graph']['hops_us'][h]) or 0)
                    for r in doc['lockstep'] for h in HOPS) if doc['lockstep'] else None
    rt500 = doc['realtime'].get(500, {}).get('graph', {})

    def rtf(rate, variant):
        return doc['lockstep'].get(rate, {}).get(variant, {}).get('rtf', {}).get('median')
    doc['targets'] = {
        'inprocess_rtf': doc['inprocess']['rtf']['median'],
        'lockstep_rtf_200': rtf(200, 'graph'), 'lockstep_rtf_500': rtf(500, 'graph'),
        'lockstep_rtf_200_rec': rtf(200, 'recording'), 'lockstep_rtf_500_rec': rtf(500, 'recording'),
        'hop_ratio': (worst_hop / one_way) if (worst_hop and one_way) else None,
        'rt500_missed': rt500.get('missed', {}).get('median'),
        'rt500_jitter_p99_ms': _cell(rt500.get('jitter_ms'), 'p99'),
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
