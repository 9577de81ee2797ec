"""``cbf_bench``: where the time goes, on this machine, for the scenario of section 5.1.

Prints a table and writes JSON (``--json PATH``); ``--report PATH`` reprints a saved run.

1. **In-process reference run** (``closed_loop``, no ROS): wall time (and its set-up) and the
   loop's real-time factor for the 20 s scenario at 200 Hz; cost per control step of the plant,
   the allocator and one UAV controller (median, p99), and the loop's step (its time / steps)
   against the plant's step (mean, and median) in the same run.
2. **The floor of this layout** (``bench_floor``), in the same run: one-way latency, CPU per
   publish and per take of the team-state message between two processes.
3. **Distributed graph in lockstep** at the ``--rates`` (a 1 ms RK4 step), the graph alone and
   recording every topic: real-time factor; the latency of each hop (plant -> allocator -> UAV
   -> plant) where the messages arrive (every node marks the steady-clock time at which it
   sends a step's messages and at which they arrived, ``steptimes``); per node and step: CPU
   (process CPU time, DDS included), messages taken and published, the CPU those deliveries
   imply at the floor's prices, and the split of that CPU the node measures itself: decoding,
   its math, building and publishing, and the rest (executor, DDS threads, bookkeeping).
   ``--executors`` repeats the lockstep runs with each executor (``CBF_EXECUTOR``) side by side,
   and ``--layouts`` with each layout of the allocator's commands (``launch.command_layout``:
   one message per UAV, or the team's in one); the first of each is the one every other figure
   is of.
4. **Graph in real time** at the ``--realtime-rates``: UAVs lost, late and missed commands (the
   plant's counters), plant tick jitter (|interval - period| of its own timer), median and p99.

Every figure is the median over ``--repeats`` runs, with the spread (min..max); the targets
table states each goal of issue 12 against the measured value (ratios to the floor where the
goal is one).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cbf_transport_common.ros import EXECUTORS
from cbf_transport_common.topics import COMMAND_LAYOUTS
from cbf_transport_launch import launcher
from cbf_transport_scenario import options
from cbf_transport_scenario.scenario_file import load_config

RATES = (100, 200, 250, 500, 1000)
SUBSTEPS = {100: 10, 200: 5, 250: 4, 500: 2, 1000: 1}

TARGETS = {
    'lockstep_rtf_200': ('graph lockstep real-time factor at 200 Hz', '>=', 1.0),
    'lockstep_rtf_200_rec': ('  the same, recording every topic', '>=', 0.8),
    'step_ratio': ('lockstep step wall time / (3 hops x floor + compute)', '<=', 2.0),
    'hop_ratio': ('worst hop median / one-way floor', '<=', 3.0),
    'rt200_lost': ('real time 200 Hz, recording: UAVs lost', '<=', 0),
    'rt200_late_pct': ('real time 200 Hz, recording: late commands [%]', '<=', 0.5),
    'rt200_jitter_p99_ms': ('real time 200 Hz, recording: jitter p99 [ms]', '<', 1.0),
    'rt500_lost': ('real time 500 Hz, graph alone: UAVs lost (stretch)', '<=', 0),
    'lockstep_rtf_1000': ('graph lockstep real-time factor at 1 kHz (issue 23)', '>=', 1.0),
    'lockstep_rtf_1000_rec': ('  the same, recording every topic', '>=', 0.8),
    'step_ratio_23': ('  step wall time / (3 hops x floor + compute), issue 23', '<=', 2.5),
    'rt500_rec_lost': ('real time 500 Hz, recording: UAVs lost', '<=', 0),
    'rt500_rec_late_pct': ('real time 500 Hz, recording: late commands [%]', '<=', 0.5),
    'rt1000_lost': ('real time 1 kHz, graph alone: UAVs lost', '<=', 0),
    'rt1000_late_pct': ('real time 1 kHz, graph alone: late commands [%]', '<=', 5.0),
    'lockstep_rtf_200_estimator': ('graph with the estimator node, lockstep 200 Hz (issue 22)', '>=', 1.0),
    'inprocess_step_ratio': ('in-process step / plant step, means (issue 15)', '<=', 2.5),
    'inprocess_step_ratio_median': ('  the same against the plant step\'s median', '<=', 2.5),
}
#: targets measured only with some configs (the estimator's: sensors enabled); not printed otherwise
OPTIONAL_TARGETS = {'lockstep_rtf_200_estimator'}
HOPS = ('plant_to_allocator', 'allocator_to_uav', 'uav_to_plant')
PARTS = ('decode', 'math', 'publish', 'rest')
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
    from cbf_transport_inprocess import closed_loop
    from cbf_transport_sim.plant import Plant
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
        res = closed_loop.run(cfg)
        wall = time.perf_counter() - t0
    finally:
        Plant.step = orig
    plant = np.array(plant_times) * 1e6
    step = res.wall_time / len(res.t) * 1e6            # the loop alone: no set-up
    return {'wall_s': wall, 'setup_s': wall - res.wall_time, 'rtf': duration / res.wall_time,
            'step_us': stats([step]), 'plant_us': stats(plant), 'plant_mean_us': stats([plant.mean()]),
            'allocator_us': stats(res.allocator_time * 1e6),
            'uav_us': stats(res.uav_time.ravel() * 1e6),
            'qp_us': stats(res.qp_time[res.qp_time > 0] * 1e6)}


# -- 2./3. the graph --------------------------------------------------------------------------------
def run_graph(config, out: Path, rate: int, duration: float, mode: str, record: bool,
              layout: str = 'per_uav', extra: dict | None = None) -> dict:
    """One launch of the whole graph; every figure comes from the nodes themselves: the pace
    and CPU per node from the launcher, hop latencies from the nodes' step marks
    (``steptimes``), the real-time plant's timer ticks and its counters from its status."""
    from cbf_transport_common.steptimes import hop_latencies, load_timing, pace
    over = {'run': {'duration': duration, 'record': record},
            'launch': {'preflight': 'off', 'command_layout': layout},
            'simulator': {'control_rate': float(rate), 'substeps': SUBSTEPS[rate], 'mode': mode}, **(extra or {})}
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
           'rejected': int(st.rejected_commands), 'lost': len(st.stopped_uavs),
           'steps': int(st.steps)}
    timing = load_timing(out / 'counts')
    p = pace(timing)
    res['rtf'] = p['rtf']
    res['cpu_us'] = {k.replace('__uav_controller', ''): v for k, v in p['cpu_us'].items()}
    res['publishes'] = {k.replace('__uav_controller', ''): v for k, v in p['publishes'].items()}
    res['takes'] = {k.replace('__uav_controller', ''): v for k, v in p['takes'].items()}
    res['parts_us'] = {k.replace('__uav_controller', ''): v for k, v in p['parts'].items()}
    res['late_pct'] = 100.0 * res['late'] / max(1, res['steps'] * cfg.system.n)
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
            'late_pct': spread([r['late_pct'] for r in runs]),
            'lost': spread([r['lost'] for r in runs]),
            'publishes': {n: spread([r['publishes'].get(n) for r in runs]) for n in names},
            'takes': {n: spread([r['takes'].get(n) for r in runs]) for n in names},
            'hops_us': {h: {s: spread([r['hops_us'][h][s] for r in runs]) for s in ('median', 'p99')}
                        for h in runs[0]['hops_us']},
            'jitter_ms': {s: spread([r['jitter_ms'][s] for r in runs]) for s in ('median', 'p99')},
            'cpu_us': {n: spread([r['cpu_us'].get(n) for r in runs]) for n in names},
            'parts_us': {n: {part: spread([r['parts_us'].get(n, {}).get(part) for r in runs])
                             for part in PARTS} for n in names if any(n in r['parts_us'] for r in runs)}}


# -- report --------------------------------------------------------------------------------------------
def _f(v, fmt='.1f'):
    return '-' if v is None else format(v, fmt)


def _cell(d, key='median'):
    return d[key]['median'] if d and d.get(key) else None


def _med(d):
    """The median over runs of a per-run median (``{'median': spread, 'p99': spread}``)."""
    return d['median']['median'] if d and d.get('median') else None


def report(doc: dict) -> str:
    lines = []
    ip = doc['inprocess']
    lines.append('In-process reference run (20 s scenario, 200 Hz)')
    lines.append(f"  wall time {_f(ip['wall_s']['median'], '.2f')} s (runs {_f(ip['wall_s']['min'], '.2f')}.."
                 f"{_f(ip['wall_s']['max'], '.2f')}; set-up {_f((ip.get('setup_s') or {}).get('median'), '.2f')} s), "
                 f"real-time factor of the loop {_f(ip['rtf']['median'])}x, one step {_f(_med(ip['step_us']))} us "
                 f"(the loop's time / steps; the plant's step: mean {_f(_med(ip.get('plant_mean_us')))} us)")
    for k in ('plant_us', 'allocator_us', 'uav_us', 'qp_us'):
        lines.append(f"  {k[:-3]:<10} per step: median {_f(ip[k]['median']['median'])} us, "
                     f"p99 {_f(ip[k]['p99']['median'])} us")
    lines.append('  (uav: the team\'s compiled step per UAV, with its QPs; qp: one OSQP update + solve)')
    fl = doc['floor']
    lines.append(f"Floor of this layout (team state, {fl['bytes']} bytes, between two processes): one way "
                 f"{_f(fl['one_way_us']['median'])} us (runs {_f(fl['one_way_us']['min'])}..{_f(fl['one_way_us']['max'])}), "
                 f"CPU per publish {_f(fl['publish_cpu_us']['median'])} us, per take {_f(fl['take_cpu_us']['median'])} us")
    one_way = fl['one_way_us']['median']
    lines.append('Graph in lockstep (real-time factor: graph alone / recording every topic; hops measured '
                 'where the messages arrive, graph alone, and as multiples of the one-way floor)')
    lines.append(f"  {'rate':>6} {'RTF':>6} {'spread':>11} {'RTF rec':>8} {'spread':>11}   " + '   '.join(
        f'{h:>24}' for h in ('plant->allocator med/p99', 'allocator->UAV med/p99', 'UAV->plant med/p99')))
    for rate, r in doc['lockstep'].items():
        g, rec = r['graph'], r['recording']
        cells = []
        for h in HOPS:
            m, pp = _cell(g['hops_us'][h]), _cell(g['hops_us'][h], 'p99')
            ratio = '' if (m is None or not one_way) else f' ({m / one_way:.1f}x)'
            cells.append(f'{_f(m, ".0f")}/{_f(pp, ".0f")} us{ratio}'.rjust(24))
        lines.append(f"  {rate:>4}Hz {_f(g['rtf']['median'], '.2f'):>6} "
                     f"{_f(g['rtf']['min'], '.2f') + '..' + _f(g['rtf']['max'], '.2f'):>11} "
                     f"{_f(rec['rtf']['median'], '.2f'):>8} "
                     f"{_f(rec['rtf']['min'], '.2f') + '..' + _f(rec['rtf']['max'], '.2f'):>11}   " + '   '.join(cells))
    pub, take = fl['publish_cpu_us']['median'] or 0.0, fl['take_cpu_us']['median'] or 0.0
    lines.append(f"  per node and control step: CPU [us] | messages taken, published | the CPU those deliveries "
                 f"imply at the floor ({_f(take, '.0f')} us a take, {_f(pub, '.0f')} us a publish) | share of "
                 "the CPU (graph alone / recording)")
    for rate, r in doc['lockstep'].items():
        for variant in ('graph', 'recording'):
            g = r[variant]
            cells = []
            for name in sorted(g['cpu_us']):
                cpu = g['cpu_us'][name]['median']
                n_in = (g.get('takes', {}).get(name) or {}).get('median')
                n_out = (g.get('publishes', {}).get(name) or {}).get('median')
                if cpu is None or n_in is None:
                    continue
                implied = n_in * take + n_out * pub
                cells.append(f"{name} {cpu:.0f} | {n_in:.1f}, {n_out:.1f} | {implied:.0f} ({implied / cpu:.0%})")
            lines.append(f"  {rate:>4}Hz {variant:<9} " + '; '.join(cells))
    lines.append('  where a node\'s CPU of a step goes [us] (its thread in decode / math / build+publish; rest: '
                 'executor, DDS threads, bookkeeping = process CPU - the three)')
    for rate, r in doc['lockstep'].items():
        for variant in ('graph', 'recording'):
            parts = r[variant].get('parts_us') or {}
            cells = [f"{name} " + ' / '.join(_f((parts[name].get(p) or {}).get('median'), '.0f') for p in PARTS)
                     for name in sorted(parts)]
            if cells:
                lines.append(f"  {rate:>4}Hz {variant:<9} " + '; '.join(cells))
    by_exe = doc.get('executors') or {}
    if len(by_exe) > 1:
        lines.append('Executors side by side (lockstep; real-time factor graph alone / recording; CPU per step of '
                     'the allocator and of UAV 1 [us], graph alone)')
        for exe, rates in by_exe.items():
            cells = []
            for rate, r in rates.items():
                g, rec = r['graph'], r['recording']
                cpu = g['cpu_us']
                cells.append(f"{rate} Hz {_f(g['rtf']['median'], '.2f')} / {_f(rec['rtf']['median'], '.2f')}x, "
                             f"CPU {_f((cpu.get('allocator') or {}).get('median'), '.0f')}, "
                             f"{_f((cpu.get('uav1') or {}).get('median'), '.0f')}")
            lines.append(f"  {exe:<8} " + '; '.join(cells))
    by_layout = doc.get('layouts') or {}
    if len(by_layout) > 1:
        lines.append("Layouts of the allocator's commands side by side (lockstep, executor "
                     f"{doc.get('executor', 'events')}; real-time factor graph alone / recording; CPU per step of "
                     'the allocator, of UAV 1 and of the recorder [us]; messages the allocator publishes and '
                     'the recorder takes per step)')
        for lay, rates in by_layout.items():
            cells = []
            for rate, r in rates.items():
                g, rec = r['graph'], r['recording']

                def med(d, name):
                    return (d.get(name) or {}).get('median')
                cells.append(f"{rate} Hz {_f(g['rtf']['median'], '.2f')} / {_f(rec['rtf']['median'], '.2f')}x, "
                             f"CPU {_f(med(g['cpu_us'], 'allocator'), '.0f')}, {_f(med(g['cpu_us'], 'uav1'), '.0f')}, "
                             f"rec {_f(med(rec['cpu_us'], 'recorder'), '.0f')}; allocator publishes "
                             f"{_f(med(g['publishes'], 'allocator'), '.1f')}, recorder takes "
                             f"{_f(med(rec['takes'], 'recorder'), '.1f')}")
            lines.append(f"  {lay:<8} " + '; '.join(cells))
    noest = doc.get('without_estimator') or {}
    if noest:
        cells = []
        for rate, r in noest.items():
            w, wo = doc['lockstep'].get(rate, {}).get('graph', {}).get('rtf', {}).get('median'), r['rtf']['median']
            est = (doc['lockstep'].get(rate, {}).get('graph', {}).get('cpu_us', {}).get('estimator') or {}).get('median')
            cells.append(f"{rate} Hz {_f(w, '.2f')}x with it, {_f(wo, '.2f')}x without"
                         + (f' (ratio {w / wo:.2f})' if w and wo else '') + f", estimator CPU {_f(est, '.0f')} us a step")
        lines.append('Estimator node (sensors on; lockstep, graph alone, against the same graph without it in this '
                     'run): ' + '; '.join(cells))
    lines.append('  compute inside the hops (median): ' + ', '.join(
        f"{rate} Hz allocator {_f(_cell(r['graph']['hops_us']['allocator_compute']), '.0f')} us / UAV "
        f"{_f(_cell(r['graph']['hops_us']['uav_compute']), '.0f')} us" for rate, r in doc['lockstep'].items()))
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
            lines.append(f"  {rate:>4}Hz {variant:<9} for {doc['realtime_duration']:g} s, {nrun} run(s)"
                         f"{early}\n        UAVs lost {rng(r['lost'], '.0f')}, late {rng(r['late'], '.0f')} "
                         f"({rng(r['late_pct'], '.2f')} %), missed {rng(r['missed'], '.0f')}, jitter median "
                         f"{rng(r['jitter_ms']['median'], '.3f')} ms, p99 {rng(r['jitter_ms']['p99'], '.3f')} ms")
    lines.append('Targets (issue 12; the machine\'s own floor measured in this run)')
    for key, (what, op, goal) in TARGETS.items():
        v = doc['targets'].get(key)
        if v is None and key in OPTIONAL_TARGETS:
            continue
        ok = v is not None and {'>=': v >= goal, '<=': v <= goal, '<': v < goal}[op]
        lines.append(f"  {'MET ' if ok else 'MISS'}  {what:<55} {op} {goal:<6g} measured {_f(v, '.2f')}")
    return '\n'.join(lines)


def targets(doc: dict) -> dict:
    """The measured value of every entry of :data:`TARGETS` (None when not measured)."""
    fl, ip = doc['floor'], doc['inprocess']
    one_way = fl['one_way_us']['median']
    ls = doc['lockstep']

    def rtf(rate, variant):
        return ls.get(rate, {}).get(variant, {}).get('rtf', {}).get('median')
    worst_hop = max(((_cell(ls[r]['graph']['hops_us'][h]) or 0) for r in ls for h in HOPS), default=None)
    step_ratio = None
    compute = sum(_med(ip[k]) or 0.0 for k in ('plant_us', 'allocator_us', 'uav_us'))
    if rtf(200, 'graph') and one_way:
        step_ratio = (1e6 / (200 * rtf(200, 'graph'))) / (3 * one_way + compute)
    fastest = max((r for r in ls if rtf(r, 'graph')), default=None)     # the step's own cost shows at the top rate
    step_ratio_23 = ((1e6 / (fastest * rtf(fastest, 'graph'))) / (3 * one_way + compute)
                     if fastest and one_way else None)
    rt = doc['realtime']

    def rtv(rate, variant, key):
        r = rt.get(rate, {}).get(variant)
        return None if r is None else r[key]['median']
    return {
        'lockstep_rtf_200': rtf(200, 'graph'), 'lockstep_rtf_200_rec': rtf(200, 'recording'),
        'step_ratio': step_ratio,
        'hop_ratio': (worst_hop / one_way) if (worst_hop and one_way) else None,
        'rt200_lost': rtv(200, 'recording', 'lost'), 'rt200_late_pct': rtv(200, 'recording', 'late_pct'),
        'rt200_jitter_p99_ms': _cell(rt.get(200, {}).get('recording', {}).get('jitter_ms'), 'p99'),
        'rt500_lost': rtv(500, 'graph', 'lost'),
        'lockstep_rtf_1000': rtf(1000, 'graph'), 'lockstep_rtf_1000_rec': rtf(1000, 'recording'),
        'step_ratio_23': step_ratio_23,
        'rt500_rec_lost': rtv(500, 'recording', 'lost'), 'rt500_rec_late_pct': rtv(500, 'recording', 'late_pct'),
        'rt1000_lost': rtv(1000, 'graph', 'lost'), 'rt1000_late_pct': rtv(1000, 'graph', 'late_pct'),
        'lockstep_rtf_200_estimator': rtf(200, 'graph') if doc.get('without_estimator') else None,
        'inprocess_step_ratio': ((_med(ip['step_us']) or 0) / _med(ip['plant_mean_us']))
        if _med(ip.get('plant_mean_us')) else None,
        'inprocess_step_ratio_median': ((_med(ip['step_us']) or 0) / _med(ip['plant_us']))
        if _med(ip['plant_us']) else None,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_bench', description=__doc__.split('\n\n')[0])
    options.add_config_option(ap)
    ap.add_argument('--repeats', type=int, default=3, help='runs per figure (default 3)')
    ap.add_argument('--lockstep-duration', type=float, default=5.0, help='plant seconds per graph run')
    ap.add_argument('--realtime-duration', type=float, default=60.0, help='seconds per real-time run')
    ap.add_argument('--rates', type=int, nargs='*', default=[200, 500], choices=RATES,
                    help='lockstep control rates (none: skip the lockstep graph)')
    ap.add_argument('--realtime-repeats', type=int, default=None,
                    help='runs per real-time figure (default: --repeats)')
    ap.add_argument('--realtime-rates', type=int, nargs='*', default=[200, 500], choices=RATES)
    ap.add_argument('--executors', nargs='+', default=['events'], choices=EXECUTORS,
                    help='lockstep runs with each executor, side by side (default: events); the first is the '
                         'one every other figure is of')
    ap.add_argument('--layouts', nargs='+', default=['per_uav'], choices=COMMAND_LAYOUTS,
                    help="lockstep runs with each layout of the allocator's commands, side by side (default: "
                         'per_uav); the first is the one every other figure is of')
    ap.add_argument('--json', type=Path, help='write the figures as JSON here')
    ap.add_argument('--report', type=Path, metavar='JSON', help='print the table of a saved --json file and exit')
    a = ap.parse_args(argv)
    if a.report:
        try:
            print(report(json.loads(a.report.read_text())))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            print(f'cbf_bench: cannot report {a.report}: {exc!r}; pass a file written by --json', file=sys.stderr)
            return 2
        return 0
    from cbf_transport_common.domain import local_discovery, reserve_domain_id

    from .floor import bench_floor
    config = a.config or options.default_config()
    tmp = Path(tempfile.mkdtemp(prefix='cbf_bench_'))
    doc: dict = {'repeats': a.repeats, 'machine': {'cpus': os.cpu_count(), 'load': os.getloadavg()}}
    print(f'[bench] {a.repeats} repeats; work folder {tmp}; load average {os.getloadavg()[0]:.2f}', flush=True)
    ip_runs = [bench_inprocess(config, 20.0) for _ in range(a.repeats)]
    doc['inprocess'] = {k: spread([r[k] for r in ip_runs]) for k in ('wall_s', 'setup_s', 'rtf')}
    for k in ('step_us', 'plant_us', 'plant_mean_us', 'allocator_us', 'uav_us', 'qp_us'):
        doc['inprocess'][k] = {s: spread([r[k][s] for r in ip_runs]) for s in ('median', 'p99')}
    print('[bench] in-process done', flush=True)
    with reserve_domain_id() as dom:
        os.environ['ROS_DOMAIN_ID'] = str(dom.domain_id)
        os.environ.update(local_discovery())
        floors = [bench_floor() for _ in range(a.repeats)]
        del os.environ['ROS_DOMAIN_ID']
    doc['floor'] = {'bytes': floors[0]['bytes']}
    for k in ('one_way_us', 'publish_cpu_us', 'take_cpu_us'):
        doc['floor'][k] = spread([f[k] for f in floors])
    print('[bench] floor done', flush=True)
    layout = a.layouts[0]

    def lockstep(exe: str, lay: str) -> dict:
        os.environ['CBF_EXECUTOR'] = exe
        by_rate: dict = {}
        for rate in a.rates:
            by_rate[rate] = {}
            for variant, record in VARIANTS:
                runs = [run_graph(config, tmp / f'ls{rate}_{variant}_{exe}_{lay}_{k}', rate, a.lockstep_duration,
                                  'lockstep', record, lay) for k in range(a.repeats)]
                by_rate[rate][variant] = summarize(runs)
                print(f'[bench] lockstep {rate} Hz, {variant}, executor {exe}, layout {lay}: real-time factor '
                      f'{_f(by_rate[rate][variant]["rtf"]["median"], ".2f")}', flush=True)
        return by_rate
    doc['executors'] = {exe: lockstep(exe, layout) for exe in dict.fromkeys(a.executors)}
    doc['executor'] = a.executors[0]
    doc['lockstep'] = doc['executors'][a.executors[0]]
    doc['layout'] = layout
    doc['layouts'] = {lay: doc['lockstep'] if lay == layout else lockstep(a.executors[0], lay)
                      for lay in dict.fromkeys(a.layouts)}
    os.environ['CBF_EXECUTOR'] = a.executors[0]
    if load_config(config).objects['sensors'].enabled:
        # the graph flies on the estimator's state: the same graph without it (the plant's exact
        # state to the controllers), in the same run, is what the estimator node costs
        doc['without_estimator'] = {}
        for rate in a.rates:
            runs = [run_graph(config, tmp / f'ls{rate}_noest_{k}', rate, a.lockstep_duration, 'lockstep', False,
                              layout, {'sensors': {'enabled': False}}) for k in range(a.repeats)]
            doc['without_estimator'][rate] = summarize(runs)
            print(f'[bench] lockstep {rate} Hz, graph without the estimator: real-time factor '
                  f'{_f(doc["without_estimator"][rate]["rtf"]["median"], ".2f")}', flush=True)
    doc['realtime'] = {}
    doc['realtime_duration'] = a.realtime_duration
    for rate in a.realtime_rates:
        doc['realtime'][rate] = {}
        for variant, record in VARIANTS:
            runs = [run_graph(config, tmp / f'rt{rate}_{variant}_{k}', rate, a.realtime_duration,
                              'realtime', record, layout) for k in range(max(1, a.realtime_repeats or a.repeats))]
            doc['realtime'][rate][variant] = summarize(runs)
            print(f'[bench] real time {rate} Hz, {variant} done', flush=True)
    doc['targets'] = targets(doc)
    text = report(doc)
    print(text)
    if a.json:
        a.json.write_text(json.dumps(doc, indent=2) + '\n')
        print(f'[bench] JSON: {a.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
