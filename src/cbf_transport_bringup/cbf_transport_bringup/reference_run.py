"""The in-process reference run: the control core and the plant stepped in a plain Python loop.

Exactly the order of one lockstep control step of docs/architecture.md, on the same objects the
nodes use, so that the run agrees with the distributed graph to round-off::

    team = TeamState(t_k, k, *plant.observe(), feedback)               # 1. plant publishes t_k
    commands, status = allocator.step(team)                            # 2.
    thrust_i, safety_i = uav_i.step(payload, cables[i], commands[i])   # 3. every UAV
    plant.step(thrusts)                                                # 4. t_k -> t_{k+1}
    feedback = [UavFeedback.of(thrust_i) ...]                          #    what the plant applied

As the simulator node does, a command that is not finite or exceeds ``simulator.max_thrust`` is
not integrated: the UAV's last accepted command is held instead (zeros before the first), the
team state goes on carrying that command's estimate and flag, and the refusal is counted. The run stops cleanly -- ``diverged`` set, the reason recorded, the arrays
cut at the last completed step -- when the plant raises :class:`PlantDiverged`, a state is not
finite, the position error exceeds 20 m, or an angular velocity exceeds 50 rad/s.

``cbf_reference --config config/paper.yaml [--variant printed] [--start smooth] [--no-cbf]
[--duration 20] [--set KEY=VALUE] [--json out.json]`` runs one scenario and prints its metrics;
``--matrix`` runs both variants x CBF on/off x both starts and prints the table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbf_transport_common.separation import separations
from cbf_transport_common.states import SafetyStatus, TeamState, UavFeedback
from cbf_transport_common.validation import ConfigError
from cbf_transport_control.allocator import Allocator
from cbf_transport_control.uav_controller import UavController
from cbf_transport_sim.plant import Plant, PlantDiverged

from .flight import Flight
from .metrics import _fmt, flight_metrics, metrics_table

MAX_POSITION_ERROR = 20.0    # [m] beyond this the run is declared diverged
MAX_RATE = 50.0              # [rad/s] payload or cable angular velocity beyond this: diverged


def load(config: str | Path, overrides: dict | None = None):
    """Read a scenario file with the project's loader (``cbf_transport_bringup.config``)."""
    from .config import load_config
    return load_config(config, overrides or {})


def overrides_for(variant: str | None = None, cbf: bool | None = None, start: str | None = None,
                  duration: float | None = None, sets: dict | None = None) -> dict:
    """Nested overrides for the common switches (``variant``, CBF on/off, trajectory start)."""
    from cbf_transport_common.paramfile import merge
    ov: dict = {}
    if variant is not None:
        ov.setdefault('controller', {})['variant'] = variant
    if cbf is not None:
        ov.setdefault('controller', {}).setdefault('cbf', {})['enabled'] = bool(cbf)
    if start is not None:
        ov.setdefault('trajectory', {})['start'] = start
    if duration is not None:
        ov.setdefault('run', {})['duration'] = float(duration)
    return merge(ov, sets or {})


@dataclass
class ReferenceResult(Flight):
    """A :class:`flight.Flight` of the in-process run, with what only it measures (K steps)."""

    stage_min_tension: np.ndarray = None   # (K,) smallest RK-stage tension of the step t_k -> t_k+1
    stage_slack: np.ndarray = None         # (K,) that step had a tension <= 0 at some RK stage
    refused: np.ndarray = None             # (K,) some UAV's command was refused
    allocator_time: np.ndarray = None      # (K,) [s] wall time of Allocator.step
    uav_time: np.ndarray = None            # (K, N) [s] wall time of UavController.step
    allocator_cpu: np.ndarray = None       # (K,) [s] CPU time of this thread in Allocator.step
    uav_cpu: np.ndarray = None             # (K, N) [s] CPU time in UavController.step
    diverged: bool = False
    reason: str = ''
    rejected: int = 0
    variant: str = ''
    start: str = ''
    wall_time: float = 0.0
    path_answers: list = field(default_factory=list)   # answers to the live paths (``run(live=...)``)

    def metrics(self, window_start: float = 5.0) -> dict:
        """:func:`metrics.flight_metrics` plus the run's own: divergence, refused commands, the
        RK-stage tension (tension minima exclude step 0, observed under the zero thrust the plant
        assumes before the first command) and the cost of the control code."""
        m = flight_metrics(self, window_start)
        K = len(self.t)

        def stat(a, f):
            return float(f(a) * 1e6) if K else 0.0
        m.update({
            'variant': self.variant, 'start': self.start, 'diverged': bool(self.diverged),
            'reason': self.reason, 'rejected_commands': int(self.rejected),
            'min_tension_stage': float(np.min(self.stage_min_tension)) if K else math.nan,
            'stage_slack_steps': int(np.sum(self.stage_slack)),
            'first_refused_time': _first(self.t, self.refused),
            'allocator_step_median_us': stat(self.allocator_time, np.median),
            'allocator_step_p99_us': stat(self.allocator_time, lambda a: np.percentile(a, 99)),
            'uav_step_median_us': stat(self.uav_time, np.median),
            'uav_step_p99_us': stat(self.uav_time, lambda a: np.percentile(a, 99)),
            'allocator_cpu_median_us': stat(self.allocator_cpu, np.median),
            'allocator_cpu_p99_us': stat(self.allocator_cpu, lambda a: np.percentile(a, 99)),
            'uav_cpu_median_us': stat(self.uav_cpu, np.median),
            'uav_cpu_p99_us': stat(self.uav_cpu, lambda a: np.percentile(a, 99)),
            'wall_time_s': float(self.wall_time)})
        return m


def _first(t: np.ndarray, flags: np.ndarray) -> float:
    """Time of the first step whose flag is set (nan if none)."""
    k = np.flatnonzero(flags[:len(t)])
    return float(t[k[0]]) if k.size else math.nan


def run(cfg, duration: float | None = None, progress: bool = False, live=(),
        make_plant=None) -> ReferenceResult:
    """Run the scenario ``cfg`` (a ``ScenarioConfig`` from :func:`load`) in process: the plant
    integrates ``cfg.system``, the allocator and UAV controllers use ``cfg.controller_system``
    (the same unless the ``mismatch`` section says otherwise).

    ``live``: ``(t, request)`` pairs, live paths (``states.PathRequest``) handed to the allocator
    (``Allocator.replace_reference``) right before the first step at or after plant time t [s],
    as the allocator node does between two steps; the answers are in ``path_answers``.
    ``make_plant(system, simulator_params, disturbances, state0, thrust0)`` builds the plant
    (default ``Plant.from_params``, the rigid-cable plant); another plant with its interface
    (the MuJoCo plant) runs the same loop."""
    system = cfg['system']
    ctrl = cfg['controller']
    plant_params = cfg['simulator']
    traj = cfg['trajectory']
    T = float(cfg['run'].duration if duration is None else duration)
    plant = (make_plant or Plant.from_params)(system, plant_params, cfg['disturbances'],
                                              cfg['initial'].state(system), cfg['initial'].thrust(system))
    model = cfg.objects.get('controller_system', system)    # the controllers' model (mismatch)
    alloc = Allocator(model, ctrl, traj)
    uavs = [UavController(i + 1, model, ctrl) for i in range(system.n)]
    n = system.n
    steps = int(round(T / (plant_params.control_period_ns * 1e-9)))
    pairs_idx = [(i + 1, j + 1) for i in range(n) for j in range(i + 1, n)]
    rec: dict[str, list] = {k: [] for k in (
        't', 'x', 'v', 'R', 'Omega', 'x_ref', 'v_ref', 'R_ref', 'q', 'omega', 'xi', 'tension', 'cslack', 'h', 'D',
        'thrust', 'mu_d', 'qp_status', 'qp_time', 'cbf_active', 'relaxation', 'split_status',
        'held', 'stage', 'slack', 't_alloc', 't_uav', 'c_alloc', 'c_uav', 'refused')}
    cos_tc = math.cos(system.cone_half_angle)
    held = np.zeros((n, 3))
    rejected = 0
    feedback = [UavFeedback(i + 1, False, 0, np.zeros(3), False) for i in range(n)]
    diverged, reason = False, ''
    pending = sorted(live, key=lambda p: p[0])
    answers = []
    wall0 = time.perf_counter()
    for k in range(steps):
        payload, cables = plant.observe()
        while pending and pending[0][0] <= payload.t:
            answers.append(alloc.replace_reference(pending.pop(0)[1]))
        Q = np.array([c.direction for c in cables])
        W = np.array([c.angular_velocity for c in cables])
        if not (np.all(np.isfinite(payload.position)) and np.all(np.isfinite(Q)) and np.all(np.isfinite(W))):
            diverged, reason = True, f'non-finite state at t = {payload.t:.3f} s'
            break
        c0 = time.thread_time()
        t0 = time.perf_counter()
        commands, status = alloc.step(TeamState(payload.stamp_ns, k, payload, cables, feedback))
        t1 = time.perf_counter()
        c1 = time.thread_time()
        outs, tu, cu = [], [], []
        for i in range(n):
            ca = time.thread_time()
            a = time.perf_counter()
            outs.append(uavs[i].step(payload, cables[i], commands[i]))
            tu.append(time.perf_counter() - a)
            cu.append(time.thread_time() - ca)
        prev_thrusts = [o[0] for o in outs]
        prev_safety = [o[1] for o in outs]
        u = np.array([th.thrust for th in prev_thrusts])
        refused = False
        for i in range(n):
            if plant_params.thrust_acceptable(u[i]):
                held[i] = u[i]
                feedback[i] = UavFeedback.of(prev_thrusts[i])
            else:
                rejected += 1
                refused = True
        rec['refused'].append(refused)
        ep = float(np.linalg.norm(payload.position - status.reference_position))
        pairs = separations(np.array([c.uav_position for c in cables]), plant.attachment_points_world(),
                            system.uav_size, system.uav_thickness)
        rec['t'].append(payload.t)
        rec['x'].append(payload.position)
        rec['v'].append(payload.velocity)
        rec['R'].append(payload.rotation)
        rec['Omega'].append(payload.angular_velocity)
        rec['x_ref'].append(status.reference_position)
        rec['v_ref'].append(status.reference_velocity)
        rec['R_ref'].append(status.reference_rotation)
        rec['q'].append(Q)
        rec['omega'].append(W)
        rec['tension'].append([c.tension for c in cables])
        rec['cslack'].append([c.slack for c in cables])
        rec['xi'].append([c.uav_position for c in cables])
        rec['h'].append(Q[:, 2] - cos_tc)
        dmap = {tuple(sorted((pi, pj))): d for pi, pj, d, _ in pairs}
        rec['D'].append([dmap[p] for p in pairs_idx])
        rec['thrust'].append(u)
        rec['mu_d'].append([c.desired_cable_force for c in commands])
        rec['qp_status'].append([s.qp_status for s in prev_safety])
        rec['qp_time'].append([s.solve_time for s in prev_safety])
        rec['cbf_active'].append([s.constraint_active and s.qp_status != SafetyStatus.QP_DISABLED
                                  for s in prev_safety])
        rec['relaxation'].append([s.relaxation for s in prev_safety])
        rec['split_status'].append(status.split_status)
        rec['held'].append(status.estimates_held)
        rec['t_alloc'].append(t1 - t0)
        rec['t_uav'].append(tu)
        rec['c_alloc'].append(c1 - c0)
        rec['c_uav'].append(cu)
        if ep > MAX_POSITION_ERROR or np.max(np.abs(W)) > MAX_RATE or \
                np.max(np.abs(payload.angular_velocity)) > MAX_RATE:
            diverged, reason = True, (f'state blew up at t = {payload.t:.3f} s (position error {ep:.1f} m, '
                                      f'max |omega_i| {np.max(np.abs(W)):.1f} rad/s)')
            rec['stage'].append(math.nan)
            rec['slack'].append(False)
            break
        try:
            plant.step(held)
        except (PlantDiverged, ValueError) as exc:
            diverged, reason = True, f'plant diverged at t = {payload.t:.3f} s: {exc}'
            rec['stage'].append(math.nan)
            rec['slack'].append(True)
            break
        rec['stage'].append(plant.last_min_tension)
        rec['slack'].append(plant.last_slack)
        if progress and k % 400 == 0:
            print(f'[reference] t = {payload.t:5.1f} s', file=sys.stderr, flush=True)
    wall = time.perf_counter() - wall0
    K = len(rec['t'])

    def arr(name, shape):
        return np.array(rec[name], dtype=float).reshape((K,) + shape) if K else np.zeros((0,) + shape)

    return ReferenceResult(
        t=arr('t', ()), x=arr('x', (3,)), v=arr('v', (3,)), R=arr('R', (3, 3)), Omega=arr('Omega', (3,)),
        x_ref=arr('x_ref', (3,)), v_ref=arr('v_ref', (3,)), R_ref=arr('R_ref', (3, 3)),
        q=arr('q', (n, 3)), omega=arr('omega', (n, 3)), uav_position=arr('xi', (n, 3)),
        tension=arr('tension', (n,)), slack=np.array(rec['cslack'], dtype=bool).reshape(K, n), h=arr('h', (n,)),
        D=arr('D', (len(pairs_idx),)), pairs=pairs_idx, thrust=arr('thrust', (n, 3)), mu_d=arr('mu_d', (n, 3)),
        qp_status=np.array(rec['qp_status'], dtype=int).reshape(K, n),
        qp_time=arr('qp_time', (n,)), cbf_active=np.array(rec['cbf_active'], dtype=bool).reshape(K, n),
        relaxation=arr('relaxation', (n,)), split_status=np.array(rec['split_status'], dtype=int),
        estimates_held=np.array(rec['held'], dtype=bool), stage_min_tension=arr('stage', ()),
        stage_slack=np.array(rec['slack'], dtype=bool), refused=np.array(rec['refused'], dtype=bool),
        allocator_time=arr('t_alloc', ()),
        uav_time=arr('t_uav', (n,)), allocator_cpu=arr('c_alloc', ()), uav_cpu=arr('c_uav', (n,)),
        diverged=diverged, reason=reason, rejected=rejected,
        variant=ctrl.variant, cbf=ctrl.cbf.enabled, start=getattr(traj, 'start', type(traj).__name__),
        label=f'{ctrl.variant} CBF {"on" if ctrl.cbf.enabled else "off"}', source=str(cfg.path),
        wall_time=wall, path_answers=answers)


# -- printing ------------------------------------------------------------------------------------
def cost_table(rows: list[dict]) -> str:
    head = ['variant', 'CBF', 'start', 'allocator median [us]', 'allocator p99 [us]',
            'allocator CPU median/p99 [us]', 'UAV median [us]', 'UAV p99 [us]', 'UAV CPU median/p99 [us]',
            'OSQP solves', 'OSQP median [us]', 'OSQP p99 [us]']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for m in rows:
        cells = [m['variant'], 'on' if m['cbf'] else 'off', m['start'],
                 _fmt(m['allocator_step_median_us'], 0), _fmt(m['allocator_step_p99_us'], 0),
                 f"{m['allocator_cpu_median_us']:.0f} / {m['allocator_cpu_p99_us']:.0f}",
                 _fmt(m['uav_step_median_us'], 0), _fmt(m['uav_step_p99_us'], 0),
                 f"{m['uav_cpu_median_us']:.0f} / {m['uav_cpu_p99_us']:.0f}", str(m['qp_solves']),
                 _fmt(m['qp_time_median_us'], 0), _fmt(m['qp_time_p99_us'], 0)]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None) -> int:
    from .config import parse_set
    ap = argparse.ArgumentParser(prog='cbf_reference', description=__doc__.split('\n\n')[0])
    ap.add_argument('--config', default=None, help='scenario file (default: config/paper.yaml)')
    ap.add_argument('--variant', choices=('robust', 'printed'), help='controller variant')
    ap.add_argument('--start', choices=('paper', 'smooth'), help='start of the paper path')
    ap.add_argument('--no-cbf', action='store_true', help='switch the conic CBF off')
    ap.add_argument('--duration', type=float, help='plant seconds to run')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='override a config value, e.g. --set controller.cbf.alpha=4 (repeatable)')
    ap.add_argument('--matrix', action='store_true',
                    help='run printed/robust x CBF on/off x paper/smooth start and print the table')
    ap.add_argument('--json', type=Path, help='write the metrics here (a list with --matrix)')
    ap.add_argument('--window-start', type=float, default=None, help='metrics window start [s]')
    a = ap.parse_args(argv)
    config = a.config
    if config is None:
        from .launcher import default_config
        config = default_config()
    try:
        sets = parse_set(a.set)
        if a.matrix:
            combos = [(v, c, s) for v in ('printed', 'robust') for c in (True, False) for s in ('paper', 'smooth')]
        else:
            combos = [(a.variant, None if not a.no_cbf else False, a.start)]
        cfgs = [load(config, overrides_for(v, c, s, a.duration, sets)) for v, c, s in combos]
    except ConfigError as exc:
        print(f'[reference] config error: {exc}', file=sys.stderr)
        return 2
    rows = []
    for w in dict.fromkeys(w for cfg in cfgs for w in getattr(cfg, 'warnings', [])):
        print(f'[reference] WARNING: {w}', file=sys.stderr)
    for cfg in cfgs:
        ws = cfg['run'].window_start if a.window_start is None else a.window_start
        c = cfg['controller']
        print(f'[reference] {cfg.path}: variant {c.variant}, CBF {"on" if c.cbf.enabled else "off"}, '
              f'start {getattr(cfg["trajectory"], "start", "-")}, {cfg["run"].duration:g} s', file=sys.stderr,
              flush=True)
        res = run(cfg)
        m = res.metrics(ws)
        rows.append(m)
        if res.diverged:
            print(f'[reference]   DIVERGED: {res.reason}', file=sys.stderr, flush=True)
        print(f'[reference]   done in {res.wall_time:.1f} s of wall time', file=sys.stderr, flush=True)
    print(metrics_table(rows, first=('variant', 'cbf', 'start')))
    print()
    print(cost_table(rows))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows if a.matrix else rows[0], indent=2))
        print(f'[reference] metrics written to {a.json}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
