"""``cbf_compare_plants --out DIR``: both plants through the node graph, side by side.

Each case runs twice with the launcher (``cbf_transport_launch.launcher.Launcher``, lockstep,
recorded): once on the project's rigid-cable plant (``cbf_transport_sim/simulator_node``) and once
on the MuJoCo plant (``cbf_transport_mujoco/mujoco_plant``); the controllers, the config and the
graph are the same. The bags are read with ``flight_from_bag`` and measured with ``metrics``.

Cases (:data:`CASES`):

* ``paper``: config/paper.yaml as it is (robust variant, CBF on, 20 s): where the models agree;
* ``printed``: the paper's scenario with the printed variant on the paper's start (1 s: it
  leaves the cones within 0.15 s and loses the payload within the first second on both plants);
* ``fault``: config/paper_4uav_fault.yaml (4 UAVs, UAV 2's node SIGKILLed at 8 s, its cable
  released: ``uav_loss: drop``, constrained split; 16 s);
* ``fault_min_norm``: the same with the minimum-norm split (after the loss it asks a cable to push);
* ``fault_hold``: the same with ``uav_loss: hold`` (the lost UAV gets zero thrust and falls on its
  cable).

The plant's time of the loss depends on when the launcher's SIGKILL lands (a step or two after
8 s), so the two plants' fault runs may lose UAV 2 at plant times 5-10 ms apart.

Writes ``DIR/<case>-<plant>/`` (the launcher's output and bag), ``DIR/compare.md`` (the tables),
``DIR/compare.json`` (every metric) and the figures ``DIR/mujoco_paper.png`` (the paper's scenario
on both plants) and ``DIR/mujoco_differ.png`` (the printed variant and the UAV loss on both).
``--reuse`` analyses bags already in DIR instead of running them again. A released cable
(status RELEASED) is left out of h, the tensions and D (its UAV has left the team).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbf_transport_analysis.metrics import flight_metrics, fmt, markdown_table
from cbf_transport_analysis.run_arrays import Flight, flight_from_bag
from cbf_transport_scenario.scenario_file import load_config

PLANTS = {'rigid': {'package': 'cbf_transport_sim', 'executable': 'simulator_node'},
          'mujoco': {'package': 'cbf_transport_mujoco', 'executable': 'mujoco_plant'}}
PLANT_LABEL = {'rigid': 'rigid cables (simulator_node)', 'mujoco': 'MuJoCo tendons (mujoco_plant)'}
STATES = {0: 'WAITING', 1: 'RUNNING', 2: 'FINISHED', 3: 'ALL_LOST', 4: 'FAILED', 5: 'STOPPED'}


@dataclass(frozen=True)
class Case:
    """One scenario: its config file (in ``config/``), overrides, a title."""

    name: str
    config: str
    overrides: dict = field(default_factory=dict)
    title: str = ''


CASES = (
    Case('paper', 'paper.yaml', {}, "paper's scenario, robust variant"),
    Case('printed', 'paper.yaml', {'controller': {'variant': 'printed'}, 'run': {'duration': 1.0}},
         "printed variant, paper's start"),
    Case('fault', 'paper_4uav_fault.yaml', {}, '4 UAVs, UAV 2 lost at 8 s (drop)'),
    Case('fault_min_norm', 'paper_4uav_fault.yaml', {'controller': {'split': {'mode': 'min_norm'}}},
         'UAV 2 lost at 8 s (drop), min-norm split'),
    Case('fault_hold', 'paper_4uav_fault.yaml', {'faults': {'uav_loss': 'hold'}},
         'UAV 2 lost at 8 s (hold: zero thrust)'),
)


#: the cases of the second figure (``fault`` as configured agrees on both plants: table only)
FIGURE_CASES = ('printed', 'fault_min_norm', 'fault_hold')


@dataclass
class Result:
    """One run of one case on one plant: its flight, metrics and what ``/plant/status`` said."""

    case: Case
    plant: str
    flight: Flight
    metrics: dict
    contact_times: np.ndarray      # plant times [s] of the control periods with a contact
    status: dict                   # the last /plant/status (state, counters, message)
    exit_code: int | None


def config_dir() -> Path:
    from cbf_transport_scenario.options import default_config
    return Path(default_config()).parent


def scenario(case: Case, plant: str, duration: float | None = None):
    """The checked config of ``case`` on ``plant`` (``duration`` [s] overrides the run's)."""
    from cbf_transport_common.paramfile import merge
    over = merge(case.overrides, {'launch': {'plant': PLANTS[plant]}})
    if duration is not None and case.name == 'paper':
        over = merge(over, {'run': {'duration': float(duration)}})
    return load_config(config_dir() / case.config, over)


def planned_run(case: Case, plant: str, out: Path, duration: float | None = None):
    """The launch of ``case`` on ``plant`` into ``out`` (a ``lanes.Run``)."""
    from cbf_transport_common.outputs import prepare_output
    from cbf_transport_launch.lanes import Run
    prepare_output(out)
    return Run(f'{case.name}-{plant}', scenario(case, plant, duration), out)


def contact_times(bag: Path) -> np.ndarray:
    """Plant times [s] at which ``/plant/status.contact_steps`` grew (the node publishes a status
    at once when it changes, so each is the end of a control period with a contact)."""
    from cbf_transport_common import topics
    from cbf_transport_recording import bag as bagmod
    ps = bagmod.load_run(bag).get(topics.PLANT_STATUS)
    if ps is None or not ps.count:
        return np.zeros(0)
    steps = np.asarray(ps['contact_steps'], dtype=int)
    t = np.asarray(ps['stamp_ns'], dtype=np.int64) * 1e-9
    grew = np.flatnonzero(np.diff(np.concatenate([[0], steps])) > 0)
    return t[grew]


def analyse(case: Case, plant: str, out: Path, exit_code: int | None) -> Result:
    f = flight_from_bag(out / 'bag', label=f'{case.title}: {PLANT_LABEL[plant]}')
    window = float(f.extra['scenario'].get('run', {}).get('window_start', 5.0))
    m = flight_metrics(f, window)
    m['min_tension_all'] = float(np.nanmin(f.tension)) if f.steps else math.nan
    m['negative_tension_steps'] = int(np.sum(np.any(f.tension < 0.0, axis=1)))
    m['pass_through_steps'] = int(np.sum(np.any(f.D < 0.0, axis=1)))
    return Result(case, plant, f, m, contact_times(out / 'bag'), dict(f.extra['plant_status']), exit_code)


# -- tables --------------------------------------------------------------------------------------
def _t(x: float) -> str:
    return '-' if x is None or (isinstance(x, float) and math.isnan(x)) else f'{x:.3f}'


def _outcome(r: Result) -> str:
    st = r.status
    state = STATES.get(int(st.get('state', -1)), '?')
    text = f'{state} at {r.metrics["end_time"] + 0.005:.2f} s'
    if state == 'FAILED':
        text += ' (plant diverged)'
    err, after = r.metrics['position_max'], f' after {r.metrics["window_start"]:g} s'
    if math.isnan(err) and r.flight.steps:           # a run shorter than the window: all of it
        err, after = float(np.nanmax(r.flight.position_error)), ''
    if err > 1.0:
        text += f'; error up to {err:.1f} m{after}'
    return text


def table(results: list[Result]) -> str:
    """The Markdown table: one row per case and plant."""
    head = ['case', 'plant', 'outcome', 'RMS >5 s [cm]', 'min h', 'first h < 0 [s]', 'min D [m]',
            'D < 0 steps', 'min tension [N]', 'slack steps', 'first slack [s]', 'contact steps',
            'first contact [s]', 'max thrust [N]']
    cells = []
    for r in results:
        m = r.metrics
        rms = m['position_rms']
        contacts = int(r.status.get('contact_steps', 0))
        cells.append([r.case.name, r.plant, _outcome(r),
                      '-' if math.isnan(rms) else fmt(100 * rms, 2),
                      fmt(m['min_h'], 4), _t(m['first_cone_exit_time']), fmt(m['min_D'], 3),
                      str(m['pass_through_steps']), fmt(m['min_tension_all'], 2), str(m['slack_steps']),
                      _t(m['first_slack_time']), str(contacts) if r.plant == 'mujoco' else 'n/a (points)',
                      _t(float(r.contact_times[0])) if r.contact_times.size else '-', fmt(m['max_thrust'], 1)])
    return markdown_table(head, cells)


def agreement(results: list[Result]) -> str:
    """How far apart the two plants' runs of the ``paper`` case are (max over the steps)."""
    by = {r.plant: r for r in results if r.case.name == 'paper'}
    if set(by) != {'rigid', 'mujoco'}:
        return ''
    a, b = by['rigid'].flight, by['mujoco'].flight
    k = min(a.steps, b.steps)
    rows = [('x_L [m]', np.abs(a.x[:k] - b.x[:k])), ('q_i [-]', np.abs(a.q[:k] - b.q[:k])),
            ('tension [N]', np.abs(a.tension[:k] - b.tension[:k])), ('thrust [N]', np.abs(a.thrust[:k] - b.thrust[:k]))]
    ma, mb = by['rigid'].metrics, by['mujoco'].metrics
    cells = [[name, f'{float(np.nanmax(d)):.2e}'] for name, d in rows]
    cells.append(['RMS >5 s [cm]', f'{100 * abs(ma["position_rms"] - mb["position_rms"]):.2e}'])
    return markdown_table(['paper case, MuJoCo - rigid', 'max difference'], cells)


def notes(results: list[Result]) -> str:
    """What ``/plant/status`` said at the end of each run (its message names the first contact)."""
    out = []
    for r in results:
        msg = str(r.status.get('message', '')).strip()
        out.append(f'* {r.case.name}, {r.plant}: ' + (msg if msg else '(no message)'))
    return '\n'.join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_compare_plants', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, required=True, help='output folder')
    ap.add_argument('--cases', nargs='+', choices=[c.name for c in CASES], default=[c.name for c in CASES])
    ap.add_argument('--duration', type=float, help="plant seconds of the paper case (default: the config's)")
    ap.add_argument('--reuse', action='store_true', help='analyse the bags already in --out')
    ap.add_argument('--lanes', type=int, default=2, choices=range(1, 5), metavar='N',
                    help='runs at once (default 2: a lockstep run leaves part of two cores idle; 1-4)')
    a = ap.parse_args(argv)
    from cbf_transport_launch.lanes import run_lanes
    from cbf_transport_launch.launcher import EXIT_INTERRUPTED

    from .compare_plants_figures import differ_figure, paper_figure
    pairs = [(case, plant, a.out / f'{case.name}-{plant}') for case in CASES if case.name in a.cases
             for plant in PLANTS]
    runs = [planned_run(case, plant, out, a.duration) for case, plant, out in pairs
            if not (a.reuse and (out / 'bag').exists())]
    # a run that fails (the printed variant loses its payload) does not stop the others
    codes = run_lanes(runs, a.lanes, tag='compare', stop_on_failure=False)
    if any(c == EXIT_INTERRUPTED for c in codes.values()) or len(codes) < len(runs):
        print('[compare] interrupted: no tables or figures written', file=sys.stderr)
        return EXIT_INTERRUPTED
    results = []
    for case, plant, out in pairs:
        code = codes.get(f'{case.name}-{plant}')        # None: its bag was reused
        if code not in (None, 0):
            print(f'[compare] {case.name} on {plant}: the launcher exited {code} (see {out}/logs)',
                  file=sys.stderr)
        results.append(analyse(case, plant, out, code))
    text = ['## Both plants through the graph', '', table(results), '']
    agree = agreement(results)
    if agree:
        text += [agree, '']
    text += ['/plant/status at the end of each run:', '', notes(results), '']
    figures = []
    paper = [r for r in results if r.case.name == 'paper']
    if len(paper) == 2:
        figures.append(paper_figure(paper, a.out / 'mujoco_paper.png'))
    differ = [r for r in results if r.case.name in FIGURE_CASES]
    if differ:
        figures.append(differ_figure(differ, a.out / 'mujoco_differ.png'))
    (a.out / 'compare.md').write_text('\n'.join(text))
    (a.out / 'compare.json').write_text(json.dumps(
        [dict(case=r.case.name, plant=r.plant, exit_code=r.exit_code, status=r.status,
              contact_times=r.contact_times.tolist()[:50], **r.metrics) for r in results], indent=1, default=str))
    print('\n'.join(text))
    for p in figures:
        print(f'[compare] figure {p}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
