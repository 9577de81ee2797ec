"""The in-process reference run: the control core and the plant stepped in a plain Python loop.

Exactly the order of one lockstep control step of docs/architecture.md, through the same
compiled kernels the nodes' classes call, so that the run agrees with the distributed graph to
round-off::

    plant.observe_into(obs[k])                                         # 1. plant publishes t_k
    allocator.step_arrays(t_k, obs[k], feedback, status[k], cmds[k])   # 2.
    uav_team.step_arrays(t_k, obs[k], cmds[k], out[k])                 # 3. every UAV
    plant.step(thrusts)                                                # 4. t_k -> t_{k+1}
    feedback[i] = what the plant applied of out[k, i]

``Allocator.step(TeamState)`` and ``UavController.step(states)`` (what the nodes call) pack the
message objects into these buffers and run the same kernels; ``tests/control/test_fast_loop.py``
runs that object-by-object loop against this one. Every step writes rows of preallocated
arrays (the observation, the allocator's status and commands, each UAV's output); the
separations D are computed from the recorded positions after the run. Another plant with the
rigid plant's interface (``observe_into`` included: the MuJoCo plant) runs the same loop.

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

from cbf_transport_analysis.metrics import first_time, flight_metrics, fmt, markdown_table, metrics_table
from cbf_transport_analysis.run_arrays import Flight, team_arrays
from cbf_transport_common import observation
from cbf_transport_common.mismatch import system_section
from cbf_transport_common.states import ACTIVE, STOPPED, SafetyStatus
from cbf_transport_common.validation import ConfigError
from cbf_transport_control import allocator_kernels as AK
from cbf_transport_control import uav_kernels as UK
from cbf_transport_control.allocator import Allocator
from cbf_transport_control.jit import kernel
from cbf_transport_control.uav_controller import UavController, UavTeam
from cbf_transport_scenario import options
from cbf_transport_sim.plant import PlantDiverged

from .measured import Measured

MAX_POSITION_ERROR = 20.0    # [m] beyond this the run is declared diverged
MAX_RATE = 50.0              # [rad/s] payload or cable angular velocity beyond this: diverged
CPU_EVERY = 10               # the CPU time of the allocator and the UAVs is measured every 10th step


def load(config: str | Path, overrides: dict | None = None):
    """Read a scenario file with the project's loader (``cbf_transport_scenario.scenario_file``)."""
    from cbf_transport_scenario.scenario_file import load_config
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
class ClosedLoopRun(Flight):
    """A :class:`flight.Flight` of the in-process run, with what only it measures (K steps)."""

    stage_min_tension: np.ndarray = None   # (K,) smallest RK-stage tension of the step t_k -> t_k+1
    stage_slack: np.ndarray = None         # (K,) that step had a tension <= 0 at some RK stage
    refused: np.ndarray = None             # (K,) some UAV's command was refused
    allocator_time: np.ndarray = None      # (K,) [s] wall time of Allocator.step
    uav_time: np.ndarray = None            # (K, N) [s] wall time of the UAVs' step (the team's, per UAV)
    allocator_cpu: np.ndarray = None       # (K,) [s] CPU time of this thread in the allocator's step
    uav_cpu: np.ndarray = None             # (K, N) [s] CPU time in the UAV's step (both measured every
    #                                        CPU_EVERY-th step, NaN in the others: the clock costs 1 us)
    reason: str = ''
    rejected: int = 0
    variant: str = ''
    start: str = ''
    wall_time: float = 0.0
    path_answers: list = field(default_factory=list)   # answers to the live paths (``run(live=...)``)
    window_start: float = 5.0     # the scenario's run.window_start [s]
    plant_summary: dict = field(default_factory=dict)   # a plant's own counters (MuJoCo: contacts)

    def metrics(self, window_start: float | None = None) -> dict:
        """:func:`metrics.flight_metrics` plus the run's own: divergence, refused commands, the
        RK-stage tension (tension minima exclude step 0, observed under the zero thrust the plant
        assumes before the first command) and the cost of the control code."""
        m = flight_metrics(self, self.window_start if window_start is None else window_start)
        K = len(self.t)

        def stat(a, f):
            a = a[np.isfinite(a)]
            return float(f(a) * 1e6) if a.size else 0.0
        m.update({
            'variant': self.variant, 'start': self.start, 'diverged': bool(self.diverged),
            'reason': self.reason, 'rejected_commands': int(self.rejected),
            'min_tension_stage': float(np.min(self.stage_min_tension)) if K else math.nan,
            'stage_slack_steps': int(np.sum(self.stage_slack)),
            'first_refused_time': first_time(self.t, self.refused),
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


class Faults:
    """``faults.kill`` of UAV nodes and ``faults.uav_loss`` in process, as the graph does them:
    UAV j crashes at its first input stamped at or after its kill time (``graph.kill_at``), so its
    command of that step never comes; the plant then declares it lost at that step (after
    ``lockstep_timeout`` of wall time in the graph; at once here) and integrates the step without
    it -- ``hold``: zero thrust, ``hover``: m_j g e3, ``drop``: its cable released -- and from the
    next step on the team state marks it STOPPED (or RELEASED). Fewer than 3 UAVs left end the run
    0.5 s of plant time later, as the launcher ends it. A kill of the allocator or the plant has no
    in-process equivalent (a ``ConfigError``)."""

    def __init__(self, cfg, plant, n: int):
        f = cfg['faults']
        self.plant, self.n, self.mode = plant, n, f.uav_loss
        self.kills = {}
        for name, t in f.kill:
            if not name.startswith('uav'):
                raise ConfigError(f'{cfg.path}: faults.kill {name}:{t:g}: the in-process run can lose UAVs, not the '
                                  f'{name} (run it through the graph: cbf_launch)')
            self.kills[int(name[3:])] = round(t * 1e9)
        self.lost: set[int] = set()
        self.since: dict[int, int] = {}         # plant time [ns] of each loss
        self.mass = np.asarray(cfg['system'].uav_mass, dtype=float) * float(cfg['system'].gravity)
        self.too_few_until: int | None = None
        self.too_few_reason = ''

    def mark(self, o, L) -> None:
        """A lost UAV whose cable is still on reads STOPPED in the team state."""
        for j in self.lost:
            if o[L.STATUS + j - 1] == ACTIVE:
                o[L.STATUS + j - 1] = STOPPED

    def before_apply(self, stamp: int, held, fb):
        """Declare the UAVs whose kill time has come lost; returns what to keep of their held
        thrust and feedback (their commands of this step never arrive)."""
        for j, t in self.kills.items():
            if j not in self.lost and stamp >= t:
                self.lost.add(j)
                if self.mode == 'drop' and len(self.plant.released) < self.n - 1:
                    self.plant.release(j)
                if self.n - len(self.lost) < 3 and self.too_few_until is None:
                    self.too_few_until = stamp + 500_000_000
                    self.too_few_reason = (f'only {self.n - len(self.lost)} UAV(s) left at t = {stamp * 1e-9:.3f} s: '
                                           'the attitude is uncontrollable; the run was ended after 0.5 s')
                self.since[j] = stamp
        return {j: fb[j - 1].copy() for j in self.lost}

    def after_apply(self, kept, held, fb) -> None:
        for j, f in kept.items():
            held[j - 1] = (0.0, 0.0, self.mass[j - 1]) if self.mode == 'hover' else (0.0, 0.0, 0.0)
            fb[j - 1] = f

    def answered(self, j: int, stamp_ns: int) -> bool:
        """Whether UAV j sent its thrust of the step stamped ``stamp_ns``."""
        return j not in self.since or stamp_ns < self.since[j]

    def blank(self, t_ns, thrust) -> None:
        """A lost UAV sent nothing from its loss on: its thrust rows are NaN, as in a bag."""
        for j, since in self.since.items():
            thrust[t_ns >= since, j - 1] = np.nan


def plant_factory(cfg):
    """The in-process constructor of the plant the scenario's ``launch.plant`` names, from the
    plants the packages declare (``cbf_transport_common.registry``), with its own config sections
    bound: ``make(system, simulator_params, disturbances, state0, thrust0)``."""
    from functools import partial

    from cbf_transport_common.registry import plant_of, plants
    spec = cfg.launch.plant
    entry = plant_of(spec.package, spec.executable)
    if entry is None or entry.factory() is None:
        known = ', '.join(f'{p.package}/{p.executable}' for p in plants().values() if p.in_process)
        raise ConfigError(f'{cfg.path}: launch.plant {spec.package}/{spec.executable} cannot run in process '
                          f'(it is not a declared plant with an in-process constructor; those are: {known}); '
                          'run it through the graph (cbf_launch)')
    sensors = cfg['sensors'] if cfg['sensors'].enabled else None
    return partial(entry.factory(), actuators=cfg['actuators'], sensors=sensors,
                   **{name: cfg[name] for name in entry.sections})


def run(cfg, duration: float | None = None, progress: bool = False, live=(),
        make_plant=None) -> ClosedLoopRun:
    """Run the scenario ``cfg`` (a ``ScenarioConfig`` from :func:`load`) in process: the plant
    integrates ``cfg.system``, the allocator and UAV controllers use ``cfg.controller_system``
    (the same unless the ``mismatch`` section says otherwise).

    ``live``: ``(t, request)`` pairs, live paths (``states.PathRequest``) handed to the allocator
    (``Allocator.replace_reference``) right before the first step at or after plant time t [s],
    as the allocator node does between two steps; the answers are in ``path_answers``.
    ``make_plant(system, simulator_params, disturbances, state0, thrust0)`` builds the plant
    (default: :func:`plant_factory` of the scenario's ``launch.plant``, the rigid-cable plant
    unless it names another); another plant with its interface (the MuJoCo plant) runs the
    same loop."""
    system = cfg['system']
    ctrl = cfg['controller']
    plant_params = cfg['simulator']
    traj = cfg['trajectory']
    T = float(cfg['run'].duration if duration is None else duration)
    plant = (make_plant or plant_factory(cfg))(system, plant_params, cfg['disturbances'],
                                              cfg['initial'].state(system), cfg['initial'].thrust(system))
    model = cfg.objects.get('controller_system', system)    # the controllers' model (mismatch)
    alloc = Allocator(model, ctrl, traj)
    team = UavTeam([UavController(i + 1, model, ctrl) for i in range(system.n)])
    n = system.n
    L = observation.layout(n)
    steps = int(round(T / (plant_params.control_period_ns * 1e-9)))
    # one row per step: the observation, the allocator's status and commands, every UAV's output
    obs = np.zeros((steps, L.size))
    aout = np.zeros((steps, AK.S_SIZE))
    cmds = np.zeros((steps, n, AK.C_SIZE))
    uout = np.zeros((steps, n, UK.O_SIZE))
    stamps = np.zeros(steps, dtype=np.int64)
    t_alloc, c_alloc = np.zeros(steps), np.full(steps, math.nan)
    t_uav, c_uav = np.zeros((steps, n)), np.full((steps, n), math.nan)
    stage, stage_slack, refused = np.zeros(steps), np.zeros(steps, dtype=bool), np.zeros(steps, dtype=bool)
    held = np.zeros((n, 3))                 # the thrust the plant integrates (the last accepted)
    fb = np.zeros((n, AK.F_SIZE))           # what the plant applied of each UAV's last command
    rejected = 0
    observe = plant.observe_into
    max_thrust = float(plant_params.max_thrust)
    offsets = np.array([UK.O_U, UK.O_D, UK.O_ACTIVE, AK.F_VALID, AK.F_D, AK.F_ACTIVE], dtype=np.int64)
    clock, cpu = time.perf_counter, time.thread_time
    diverged, reason = False, ''
    pending = sorted(live, key=lambda p: p[0])
    faults = Faults(cfg, plant, n)
    measured = Measured(cfg, plant, steps)
    answers = []
    K = 0
    wall0 = clock()
    for k in range(steps):
        truth = observe(obs[k])
        faults.mark(truth, L)
        stamp = stamps[k] = plant.stamp_ns
        o = measured.controllers_row(k, stamp, truth, uout[k - 1], stamps[k - 1], faults.answered)
        while pending and pending[0][0] <= stamp * 1e-9:
            answers.append(alloc.replace_reference(pending.pop(0)[1]))
        if not _state_finite(truth, n):
            diverged, reason = True, f'non-finite state at t = {stamp * 1e-9:.3f} s'
            break
        K = k + 1
        sampled = k % CPU_EVERY == 0
        c0 = cpu() if sampled else 0.0
        a, c, out = aout[k], cmds[k], uout[k]
        t0 = clock()
        alloc.step_arrays(stamp, o, fb, a, c)
        t_alloc[k] = clock() - t0
        if sampled:
            c_alloc[k] = cpu() - c0
        c0 = cpu() if sampled else 0.0
        t0 = clock()
        team.step_arrays(stamp, o, c, out)
        t_uav[k] = (clock() - t0) / n
        if sampled:
            c_uav[k] = (cpu() - c0) / n
        kept = faults.before_apply(stamp, held, fb)
        r = _apply_commands(out, n, max_thrust, held, fb, offsets)
        faults.after_apply(kept, held, fb)
        if r:
            rejected += r
            refused[k] = True
        ep, w_max, om_max = _divergence(truth, a, n)
        if ep > MAX_POSITION_ERROR or w_max > MAX_RATE or om_max > MAX_RATE:
            diverged, reason = True, (f'state blew up at t = {stamp * 1e-9:.3f} s (position error {ep:.1f} m, '
                                      f'max |omega_i| {w_max:.1f} rad/s)')
            stage[k] = math.nan
            break
        if faults.too_few_until is not None and stamp >= faults.too_few_until:
            reason = faults.too_few_reason
            K = k
            break
        try:
            plant.step(held)
        except (PlantDiverged, ValueError) as exc:
            diverged, reason = True, f'plant diverged at t = {stamp * 1e-9:.3f} s: {exc}'
            stage[k] = math.nan
            stage_slack[k] = True
            break
        stage[k] = plant.last_min_tension
        stage_slack[k] = plant.last_slack
        if progress and k % 400 == 0:
            print(f'[reference] t = {stamp * 1e-9:5.1f} s', file=sys.stderr, flush=True)
    wall = clock() - wall0
    f = observation.fields(obs[:K], n)
    U, A, C = uout[:K], aout[:K], cmds[:K]
    status = U[:, :, UK.O_STATUS].astype(int)
    length = np.broadcast_to(np.asarray(system.cable_length, dtype=float), f['status'].shape)
    status_i = f['status'].astype(int)
    pairs, D, D_kind, h, tension = team_arrays(f['uav_position'], f['q'], length, status_i, f['tension'],
                                               system_section(system))
    thrust = U[:, :, UK.O_U:UK.O_U + 3].copy()
    faults.blank(stamps[:K], thrust)
    return ClosedLoopRun(
        t=stamps[:K] * 1e-9, x=f['x'].copy(), v=f['v'].copy(), R=f['R'].copy(), Omega=f['Omega'].copy(),
        x_ref=A[:, AK.R_X:AK.R_X + 3].copy(), v_ref=A[:, AK.R_V:AK.R_V + 3].copy(),
        R_ref=A[:, AK.R_R:AK.R_R + 9].reshape(K, 3, 3).copy(),
        q=f['q'].copy(), omega=f['omega'].copy(), uav_position=f['uav_position'].copy(),
        tension=tension, slack=f['slack'], h=h, D=D, pairs=pairs, D_kind=D_kind, status=status_i,
        thrust=thrust, mu_d=C[:, :, AK.C_MU:AK.C_MU + 3].copy(), qp_status=status,
        qp_time=U[:, :, UK.O_TSOLVE].copy(),
        cbf_active=(U[:, :, UK.O_ACTIVE] != 0.0) & (status != SafetyStatus.QP_DISABLED),
        relaxation=U[:, :, UK.O_SLACK].copy(), split_status=A[:, AK.S_SPLIT].astype(int),
        estimates_held=A[:, AK.S_HELD] != 0.0, stage_min_tension=stage[:K].copy(),
        stage_slack=stage_slack[:K].copy(), refused=refused[:K].copy(), allocator_time=t_alloc[:K].copy(),
        uav_time=t_uav[:K].copy(), allocator_cpu=c_alloc[:K].copy(), uav_cpu=c_uav[:K].copy(),
        diverged=diverged, reason=reason, rejected=rejected,
        variant=ctrl.variant, cbf=ctrl.cbf.enabled, start=getattr(traj, 'start', type(traj).__name__),
        label=f'{ctrl.variant} CBF {"on" if ctrl.cbf.enabled else "off"}', source=str(cfg.path),
        wall_time=wall, path_answers=answers, window_start=float(cfg['run'].window_start),
        extra={'scenario': {'outcome': cfg.params['outcome']['outcome']}, 'estimate': measured.arrays(K)},
        plant_summary={k: getattr(plant, k) for k in ('contact_steps', 'first_contact', 'max_penetration')
                       if hasattr(plant, k)})


@kernel
def _apply_commands(out, n, max_thrust, held, fb, offsets):
    """What the simulator node does with the UAVs' commands (``PlantParams.thrust_acceptable``: a
    finite ``u_i`` with ``|u_i| <= max_thrust``): an acceptable one becomes UAV i's held thrust
    and its estimate and CBF flag the feedback (``fb``, (N, ``allocator_kernels.F_SIZE``)); the
    others are refused. ``out`` (N, ``uav_kernels.O_SIZE``); ``offsets``: O_U, O_D, O_ACTIVE,
    F_VALID, F_D, F_ACTIVE. Returns the number refused."""
    o_u, o_d, o_active, f_valid, f_d, f_active = (offsets[0], offsets[1], offsets[2], offsets[3], offsets[4],
                                                  offsets[5])
    refused = 0
    for i in range(n):
        ux, uy, uz = out[i, o_u], out[i, o_u + 1], out[i, o_u + 2]
        if math.sqrt(ux * ux + uy * uy + uz * uz) <= max_thrust:
            held[i, 0], held[i, 1], held[i, 2] = ux, uy, uz
            fb[i, f_valid] = 1.0
            for j in range(3):
                fb[i, f_d + j] = out[i, o_d + j]
            fb[i, f_active] = out[i, o_active]
        else:
            refused += 1
    return refused


@kernel
def _state_finite(o, n):
    """The payload position and every cable direction and angular velocity are finite."""
    for k in range(3):
        if not math.isfinite(o[k]):
            return False
    for k in range(18, 18 + 6 * n):
        if not math.isfinite(o[k]):
            return False
    return True


@kernel
def _divergence(o, status, n):
    """``(|x_L - x^d|, max |omega_i| entry, max |Omega_L| entry)`` of one step."""
    e = 0.0
    for k in range(3):
        d = o[k] - status[k]
        e += d * d
    w = 0.0
    for k in range(18 + 3 * n, 18 + 6 * n):
        if abs(o[k]) > w:
            w = abs(o[k])
    om = 0.0
    for k in range(15, 18):
        if abs(o[k]) > om:
            om = abs(o[k])
    return math.sqrt(e), w, om


# -- printing ------------------------------------------------------------------------------------
def cost_table(rows: list[dict]) -> str:
    head = ['variant', 'CBF', 'start', 'allocator median [us]', 'allocator p99 [us]',
            'allocator CPU median/p99 [us]', 'UAV median [us]', 'UAV p99 [us]', 'UAV CPU median/p99 [us]',
            'OSQP solves', 'OSQP median [us]', 'OSQP p99 [us]']
    cells = []
    for m in rows:
        cells.append([m['variant'], 'on' if m['cbf'] else 'off', m['start'],
                      fmt(m['allocator_step_median_us'], 0), fmt(m['allocator_step_p99_us'], 0),
                      f"{m['allocator_cpu_median_us']:.0f} / {m['allocator_cpu_p99_us']:.0f}",
                      fmt(m['uav_step_median_us'], 0), fmt(m['uav_step_p99_us'], 0),
                      f"{m['uav_cpu_median_us']:.0f} / {m['uav_cpu_p99_us']:.0f}", str(m['qp_solves']),
                      fmt(m['qp_time_median_us'], 0), fmt(m['qp_time_p99_us'], 0)])
    return markdown_table(head, cells)


def main(argv=None) -> int:
    from cbf_transport_scenario.scenario_file import parse_set
    ap = argparse.ArgumentParser(prog='cbf_reference', description=__doc__.split('\n\n')[0])
    options.add_config_option(ap)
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
        from cbf_transport_scenario.options import default_config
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
    for note in dict.fromkeys(x for cfg in cfgs for x in cfg.notes):
        print(f'[reference] {note}', file=sys.stderr)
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
