"""One run as per-step arrays (no rclpy): :class:`Flight`, built from a bag of the graph
(:func:`flight_from_bag`) or by the in-process run (``closed_loop.ClosedLoopRun`` is a
Flight). The metrics (``metrics.py``), the figures (``figures.py``) and the animation read only
this, so a bag and an in-process run are measured by one piece of code.

Rows are control steps: the team states the allocator answered (the plant's final state at
``run.duration`` is not answered, and not a row). Shapes: K steps, N UAVs, P pairs; SI units,
world frame unless noted; values a run does not carry are NaN (telemetry sent every
``telemetry_decimation`` steps, a topic not recorded).

From a bag: the payload, cables, UAVs, tensions and the CBF flag come from ``/team/state``;
``thrust`` from ``/uav<i>/thrust_command``; ``mu_d`` from ``/uav<i>/allocator_command``; the
reference and the split status from ``/allocator/status``; the QP's status, time and relaxation
from ``/uav<i>/safety_status``. ``h``, ``D`` and the tensions are the project's one definition
(``cbf_transport_common.cone`` and ``separation.team_separation_arrays``, with the cone angle and
UAV size of the scenario the recorder stored in the bag's metadata, ``cbf_transport.scenario``):
a released cable's h and tension, and its UAV's pairs in D, are NaN (it left the team), in a bag
and in an in-process run alike. ``cable_length``, ``D_kind`` and ``log_time_ns`` (the bag time of
each row's team state) come from a bag only (None for an in-process run). A bag's ``/viz/*``
topics (the 3D scene) are not read.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbf_transport_common import cone
from cbf_transport_common import topics as T
from cbf_transport_common.geometry import quaternion_to_rotation
from cbf_transport_common.separation import team_separation_arrays
from cbf_transport_common.states import PlantStatus, SafetyStatus
from cbf_transport_recording import bag as bagmod

SCENARIO_KEY = 'cbf_transport.scenario'


@dataclass
class Flight:
    """Per-step arrays of one run (see the module docstring)."""

    t: np.ndarray                 # (K,) plant time [s]
    x: np.ndarray                 # (K, 3) payload position
    v: np.ndarray                 # (K, 3)
    R: np.ndarray                 # (K, 3, 3) body -> world
    Omega: np.ndarray             # (K, 3) [rad/s; body]
    x_ref: np.ndarray             # (K, 3) reference position (NaN where unknown)
    v_ref: np.ndarray             # (K, 3)
    R_ref: np.ndarray             # (K, 3, 3)
    q: np.ndarray                 # (K, N, 3) cable directions
    omega: np.ndarray             # (K, N, 3)
    uav_position: np.ndarray      # (K, N, 3)
    tension: np.ndarray           # (K, N) [N] (NaN: the cable is released) (NaN: released)
    slack: np.ndarray             # (K, N) bool
    h: np.ndarray                 # (K, N) barrier q_i . e3 - cos(theta_c) (cone.barrier; NaN: released)
    D: np.ndarray                 # (K, P) separations, pairs in ``pairs`` order (NaN: pair gone)
    pairs: list                   # [(i, j), ...] 1-based, sorted
    thrust: np.ndarray            # (K, N, 3) u_i sent for the step
    mu_d: np.ndarray              # (K, N, 3) desired cable forces
    qp_status: np.ndarray         # (K, N) SafetyStatus.QP_* (-1 unknown)
    qp_time: np.ndarray           # (K, N) [s] OSQP update + solve (0 when skipped)
    cbf_active: np.ndarray        # (K, N) the filter changed the nominal input (CBF enabled)
    relaxation: np.ndarray        # (K, N) slack of the CBF row
    split_status: np.ndarray      # (K,) SPLIT_* (-1 unknown)
    estimates_held: np.ndarray    # (K,) bool
    status: np.ndarray | None = None   # (K, N) states.ACTIVE / STOPPED / RELEASED
    diverged: bool = False        # the plant stopped because its state diverged (PlantStatus.STATE_FAILED)
    cbf: bool | None = True       # the CBF was enabled
    label: str = ''
    source: str = ''              # bag path or config path
    extra: dict = field(default_factory=dict)
    cable_length: np.ndarray | None = None   # (K, N) l_i [m] (a bag)
    D_kind: np.ndarray | None = None         # (K, P) separation.UAV_UAV / CABLE_UAV, -1 = pair gone
    log_time_ns: np.ndarray | None = None    # (K,) bag time of the row's team state [ns] (a bag)

    @property
    def steps(self) -> int:
        return len(self.t)

    @property
    def n(self) -> int:
        return self.q.shape[1] if self.q.ndim == 3 else 0

    @property
    def position_error(self) -> np.ndarray:
        """|x - x_ref| per step [m] (NaN where the reference is unknown)."""
        return np.linalg.norm(self.x - self.x_ref, axis=1)

    @property
    def attitude_error(self) -> np.ndarray:
        """Angle of R_ref^T R [rad] per step."""
        c = (np.einsum('kji,kji->k', self.R_ref, self.R) - 1.0) * 0.5
        return np.arccos(np.clip(c, -1.0, 1.0))


def team_arrays(uav_position: np.ndarray, q: np.ndarray, length: np.ndarray, status: np.ndarray,
                tension: np.ndarray, system: dict) -> tuple[list, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The run's measures from its per-step states (a bag's team states or the in-process rows):
    ``(pairs, D (K, P), D_kind (K, P), h (K, N), tension (K, N))`` by the one definition of each
    (``team_separation_arrays`` with the anchors ``x_i - l_i q_i``, ``cone.barrier``,
    ``cone.attached_only``); ``system`` the scenario's ``system`` section."""
    N = uav_position.shape[1]
    pairs = [(i + 1, j + 1) for i in range(N) for j in range(i + 1, N)]
    anchors = uav_position - length[..., None] * q
    D, kind = team_separation_arrays(uav_position, anchors, status, float(system['uav_size']),
                                     float(system['uav_thickness']))
    h = cone.barrier(q, float(system.get('cone_half_angle', math.pi / 16)), status)
    return pairs, D, kind, h, cone.attached_only(tension, status)


def scenario_of(run: bagmod.Run) -> dict | None:
    """The scenario the recorder stored in the bag's metadata (None for a bag without it)."""
    text = run.custom_data.get(SCENARIO_KEY)
    return json.loads(text) if text else None


def allocator_commands(run: bagmod.Run, n: int) -> list[bagmod.TopicData | None]:
    """The allocator's commands to each of the ``n`` UAVs (``stamp_ns`` and the command's fields),
    from ``/uav<i>/allocator_command`` or, in the team layout, from the elements of
    ``/team/allocator_command`` that name UAV i (None: no command of that UAV in the bag)."""
    team = run.get(T.TEAM_COMMAND)
    if team is None or not team.count:
        return [run.get(T.allocator_command(i)) for i in range(1, n + 1)]
    idx = team['commands.uav_index']
    fields = [k[len('commands.'):] for k in team if k.startswith('commands.') and k != 'commands.uav_index']
    rows: list[list] = [[] for _ in range(n)]          # per UAV: (message, element)
    for m in range(team.count):
        for e, i in enumerate(np.atleast_1d(idx[m])):
            if 1 <= int(i) <= n:
                rows[int(i) - 1].append((m, e))
    out: list[bagmod.TopicData | None] = []
    for i, r in enumerate(rows):
        cols = {'stamp_ns': np.array([team['stamp_ns'][m] for m, _ in r], dtype=np.int64),
                'uav_index': np.full(len(r), i + 1)}
        for f in fields:
            col = team[f'commands.{f}']
            cols[f] = np.array([np.atleast_1d(col[m])[e] for m, e in r])
        out.append(bagmod.TopicData(T.allocator_command(i + 1), 'cbf_transport_msgs/msg/AllocatorCommand',
                                    cols, len(r)))
    return out


def _by_stamp(stamps: np.ndarray, data: bagmod.TopicData | None, cols) -> dict:
    """Arrays of ``data``'s fields aligned to ``stamps`` (NaN where the topic has no message)."""
    out = {}
    idx = None
    if data is not None and data.count:
        pos = {int(s): k for k, s in enumerate(data['stamp_ns'])}
        idx = np.array([pos.get(int(s), -1) for s in stamps])
    for name, get, width in cols:
        shape = (len(stamps),) + ((width,) if width else ())
        a = np.full(shape, np.nan)
        if idx is not None:
            ok = idx >= 0
            a[ok] = np.asarray(get(data), dtype=float)[idx[ok]]
        out[name] = a
    return out


def flight_from_bag(path: Path | str, label: str = '', scenario: dict | None = None) -> Flight:
    """Read a bag of the graph into a :class:`Flight` (raises ``bag.BagError`` naming the fix)."""
    names = bagmod.bag_counts(path) if Path(path).is_dir() else None
    run = bagmod.load_run(path, topics=None if names is None else
                          [t for t in names if not t.startswith('/viz/')])
    # with sensors the controllers flew on the estimator's /team/state; the plant's truth is
    # /plant/true_state: the run's arrays are the truth, the estimate goes to extra['estimate']
    truth = run.get(T.TRUE_STATE)
    estimate = run.get(T.TEAM_STATE) if truth is not None and truth.count else None
    team = truth if estimate is not None else run.get(T.TEAM_STATE)
    if team is None or not team.count:
        raise bagmod.BagError(f'bag {run.path} has no {T.TEAM_STATE} messages: it is not a '
                              f'recording of the graph (topics: {sorted(run.counts)})')
    sc = scenario or scenario_of(run)
    if sc is None:
        raise bagmod.BagError(f'bag {run.path} does not say which scenario it recorded (no '
                              f'{SCENARIO_KEY} in its metadata): pass the scenario file '
                              '(cbf_analyze --config FILE)')
    system = sc['system']
    stamps_all = team['stamp_ns'].astype(np.int64)
    n = team['uavs.uav_index'].shape[1]
    commands = allocator_commands(run, n)
    answered = set()
    for c in commands:
        if c is not None and c.count:
            answered.update(int(s) for s in c['stamp_ns'])
    rows = np.array([s in answered for s in stamps_all.tolist()]) if answered else \
        np.ones(len(stamps_all), bool)
    stamps = stamps_all[rows]

    def v3(d, f):
        return np.stack([d[f'{f}.{a}'] for a in 'xyz'], axis=-1).astype(float)[rows]
    quat = np.stack([team[f'payload_orientation.{a}'] for a in 'xyzw'], axis=-1).astype(float)[rows]
    R = np.array([quaternion_to_rotation(qq) for qq in quat]).reshape(-1, 3, 3)
    q = v3(team, 'uavs.cable_direction')
    status = team['uavs.status'][rows].astype(int)
    length = team['uavs.cable_length'][rows].astype(float)
    upos = v3(team, 'uavs.position')
    pairs, D, D_kind, h, tension = team_arrays(upos, q, length, status, team['uavs.tension'][rows], system)
    K = len(stamps)
    thrust, mu_d = np.full((K, n, 3), np.nan), np.full((K, n, 3), np.nan)
    qp_status, qp_time, relax = np.full((K, n), -1), np.full((K, n), np.nan), np.full((K, n), np.nan)
    safety_active = np.zeros((K, n), bool)
    have_safety = False
    for i in range(n):
        th = _by_stamp(stamps, run.get(T.thrust_command(i + 1)), [('u', lambda d: d.vec('thrust'), 3)])
        thrust[:, i] = th['u']
        cm = _by_stamp(stamps, commands[i],
                       [('mu', lambda d: d.vec('desired_cable_force'), 3)])
        mu_d[:, i] = cm['mu']
        ss = run.get(T.safety_status(i + 1))
        if ss is not None and ss.count:
            have_safety = True
            s = _by_stamp(stamps, ss, [('st', lambda d: d['qp_status'], 0), ('t', lambda d: d['solve_time'], 0),
                                      ('r', lambda d: d['relaxation'], 0),
                                      ('a', lambda d: d['constraint_active'], 0)])
            known = np.isfinite(s['st'])
            qp_status[known, i] = s['st'][known].astype(int)
            qp_time[:, i], relax[:, i] = s['t'], s['r']
            safety_active[:, i] = (np.nan_to_num(s['a']) > 0) & (qp_status[:, i] != SafetyStatus.QP_DISABLED)
    cbf_on = bool(sc.get('controller', {}).get('cbf', {}).get('enabled', True))
    if have_safety:
        cbf_active = safety_active
    else:
        # the flag the plant echoes in the next team state, for the steps whose next state is there
        echo = team['uavs.constraint_active'].astype(bool)
        nxt = np.flatnonzero(rows) + 1
        cbf_active = np.zeros((K, n), bool)
        ok = nxt < len(stamps_all)
        cbf_active[ok] = echo[nxt[ok]] & cbf_on
    al = _by_stamp(stamps, run.get(T.ALLOCATOR_STATUS), [
        ('x', lambda d: d.vec('reference_position'), 3), ('v', lambda d: d.vec('reference_velocity'), 3),
        ('q', lambda d: d.quat('reference_orientation'), 4), ('split', lambda d: d['split_status'], 0),
        ('held', lambda d: d['estimates_held'], 0)])
    R_ref = np.full((K, 3, 3), np.nan)
    ok = np.all(np.isfinite(al['q']), axis=1)
    if np.any(ok):
        R_ref[ok] = np.array([quaternion_to_rotation(qq) for qq in al['q'][ok]])
    return Flight(
        t=stamps * 1e-9, x=v3(team, 'payload_position'), v=v3(team, 'payload_velocity'), R=R,
        Omega=v3(team, 'payload_angular_velocity'), x_ref=al['x'], v_ref=al['v'], R_ref=R_ref,
        q=q, omega=v3(team, 'uavs.cable_angular_velocity'), uav_position=upos,
        tension=tension, slack=team['uavs.slack'][rows].astype(bool), h=h, D=D, pairs=pairs, thrust=thrust, mu_d=mu_d, qp_status=qp_status,
        qp_time=qp_time, cbf_active=cbf_active, relaxation=relax,
        split_status=np.where(np.isfinite(al['split']), al['split'], -1).astype(int),
        estimates_held=np.nan_to_num(al['held']) > 0, status=status,
        diverged=_last_status(run).get('state') == PlantStatus.STATE_FAILED, cbf=cbf_on, label=label or run.path.name,
        source=str(run.path),
        extra={'counts': dict(run.counts), 'clean_close': run.clean_close,
               'problems': list(run.problems), 'scenario': sc,
               'wall_s': _wall(run), 'plant_status': _last_status(run),
               'estimate': _estimate(estimate, stamps)},
        cable_length=length, D_kind=D_kind, log_time_ns=team['log_time_ns'].astype(np.int64)[rows])


def _estimate(est, stamps) -> dict | None:
    """The estimator's team states at ``stamps`` (``observation.fields`` keys x, v, R, Omega, q,
    omega; NaN where a step has none), or None."""
    if est is None or not est.count:
        return None
    pos = {int(s): k for k, s in enumerate(est['stamp_ns'])}
    idx = np.array([pos.get(int(s), -1) for s in stamps])
    ok = idx >= 0

    def take(a):
        out = np.full((len(stamps),) + a.shape[1:], np.nan)
        out[ok] = a[idx[ok]]
        return out

    def v3(f):
        return take(np.stack([est[f'{f}.{a}'] for a in 'xyz'], axis=-1).astype(float))
    quat = np.stack([est[f'payload_orientation.{a}'] for a in 'xyzw'], axis=-1).astype(float)
    R = take(np.array([quaternion_to_rotation(q) for q in quat]).reshape(-1, 3, 3))
    return {'x': v3('payload_position'), 'v': v3('payload_velocity'), 'R': R, 'Omega': v3('payload_angular_velocity'),
            'q': v3('uavs.cable_direction'), 'omega': v3('uavs.cable_angular_velocity')}


def _wall(run: bagmod.Run) -> float:
    log = [d['log_time_ns'] for d in run.topics.values() if d.count]
    if not log:
        return 0.0
    log = np.concatenate(log)
    return float((log.max() - log.min()) * 1e-9)


def _last_status(run: bagmod.Run) -> dict:
    ps = run.get(T.PLANT_STATUS)
    if ps is None or not ps.count:
        return {}
    keys = ('state', 'steps', 'slack_steps', 'contact_steps', 'min_tension', 'rejected_commands',
            'late_commands', 'missing_commands', 'message')
    return {k: (ps[k][-1].item() if hasattr(ps[k][-1], 'item') else ps[k][-1]) for k in keys if k in ps}
