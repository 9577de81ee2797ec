"""Figures and metrics of recorded runs (no rclpy): the paper's figures 5-10 and a results table.

``cbf_analyze BAG [BAG ...] [--label L ...] [--out DIR] [--window-start 5]`` reads one bag or
two (typically with and without the CBF), writes PNG figures and ``metrics.json`` into ``DIR``
(default ``<parent of the first bag>/analysis``) and prints the table (``--markdown`` for a
README table).

Conventions
    Time ``t`` is the header stamp relative to the first ``/payload/state`` stamp [s]. The
    reference is ``/allocator/status`` ``reference_position``/``reference_orientation``, paired
    with the payload state of the same stamp. The position error is ``|x_L - x_L^d|`` [m]; the
    attitude error is the angle of ``R_d^T R`` [rad] (``2 acos|q_d . q|``); roll/pitch/yaw are
    ZYX angles (``geometry.roll_pitch_yaw``). RMS and max errors use ``t >= window_start``;
    minima (D, h, tension) and counts use the whole run. A "step" is one plant stamp: the CBF is
    active in a step when any UAV's ``constraint_active`` is set with the filter enabled
    (``qp_status != QP_DISABLED``; with it disabled a correction is input clipping, counted as
    ``corrected_steps_cbf_disabled``); a step is slack when any cable tension is <= 0. QP solve
    times pool every UAV's ``solve_time`` over the QPs that ran (``solve_time > 0``: the filter
    skips the QP when the nominal input satisfies the row); ``filter_time_*`` include the
    skipped steps (0).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cbf_transport_common import topics as T

from . import bag as bagmod

QP_STATUS = {0: 'QP_SOLVED', 1: 'QP_SOLVED_INACCURATE', 2: 'QP_INFEASIBLE_FALLBACK',
             3: 'QP_ERROR_FALLBACK', 4: 'QP_DISABLED', 5: 'QP_SAFE_HOLD'}
QP_DISABLED = 4
DEFAULT_WINDOW = 5.0


# --------------------------------------------------------------------------------------------
# series


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions [x, y, z, w] -> (N, 3, 3) rotations body -> world (normalised)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def rpy(q: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions -> (N, 3) ZYX roll, pitch, yaw [rad] (as geometry.roll_pitch_yaw)."""
    r = quat_to_rot(q)
    return np.stack([np.arctan2(r[:, 2, 1], r[:, 2, 2]),
                     -np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0)),
                     np.arctan2(r[:, 1, 0], r[:, 0, 0])], -1)


def rotation_angle(q_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation between two (N, 4) quaternion series."""
    a = q_ref / np.linalg.norm(q_ref, axis=-1, keepdims=True)
    b = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


class RunSeries:
    """The time series of one run that the figures and metrics use."""

    def __init__(self, run: bagmod.Run, label: str | None = None):
        self.run = run
        self.path = run.path
        ps = run.get(T.PAYLOAD_STATE)
        if ps is None or not ps.count:
            raise bagmod.BagError(f'bag {run.path} has no {T.PAYLOAD_STATE} messages: it is not '
                                  f'a recording of the graph (topics: {sorted(run.counts)})')
        self.stamp0 = int(ps['stamp_ns'][0])
        self.t = self.time(ps)
        self.position = ps.vec('position')
        self.quat = ps.quat('orientation')
        self.rpy = rpy(self.quat)
        self.n_uavs = self._count_uavs()
        # reference, paired by stamp
        self.ref_t = self.ref_position = self.ref_quat = self.ref_rpy = None
        self.e_pos = self.e_att = self.e_t = None
        al = run.get(T.ALLOCATOR_STATUS)
        if al is not None and al.count:
            self.ref_t = self.time(al)
            self.ref_position = al.vec('reference_position')
            self.ref_quat = al.quat('reference_orientation')
            self.ref_rpy = rpy(self.ref_quat)
            _, ia, ib = np.intersect1d(ps['stamp_ns'], al['stamp_ns'], return_indices=True)
            self.e_t = self.t[ia]
            self.e_vec = self.position[ia] - self.ref_position[ib]
            self.e_pos = np.linalg.norm(self.e_vec, axis=-1)
            self.e_att = rotation_angle(self.ref_quat[ib], self.quat[ia])
        self.cbf = self._cbf_used()
        self.label = label or self._default_label()

    def time(self, data: bagmod.TopicData) -> np.ndarray:
        return (data['stamp_ns'].astype(np.int64) - self.stamp0) * 1e-9

    def _count_uavs(self) -> int:
        n = 0
        while self.run.get(T.cable_state(n + 1)) is not None or \
                self.run.get(T.safety_status(n + 1)) is not None:
            n += 1
        return n

    def uav_topic(self, topic_of, i: int) -> bagmod.TopicData | None:
        d = self.run.get(topic_of(i))
        return d if d is not None and d.count else None

    def _cbf_used(self) -> bool | None:
        statuses = [d['qp_status'] for i in range(1, self.n_uavs + 1)
                    if (d := self.uav_topic(T.safety_status, i)) is not None]
        if not statuses:
            return None
        return bool(np.any(np.concatenate(statuses) != QP_DISABLED))

    def _default_label(self) -> str:
        name = self.path.name
        if self.cbf is None:
            return name
        return f'{"with" if self.cbf else "without"} CBF ({name})'

    def pair_series(self) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]:
        """(i, j) -> (t, D) from /separations."""
        sep = self.run.get(T.SEPARATIONS)
        out: dict[tuple[int, int], tuple[list, list]] = {}
        if sep is None or not sep.count:
            return {}
        t = self.time(sep)
        ii, jj, dd = sep['pairs.i'], sep['pairs.j'], sep['pairs.distance']
        if dd.dtype != object and dd.ndim == 2:
            for c in range(dd.shape[1]):
                for key in set(zip(ii[:, c].tolist(), jj[:, c].tolist())):
                    m = (ii[:, c] == key[0]) & (jj[:, c] == key[1])
                    ts, ds = out.setdefault(key, ([], []))
                    ts.append(t[m])
                    ds.append(dd[m, c])
        else:                                             # pairs of varying number
            for k in range(len(t)):
                for i, j, d in zip(np.atleast_1d(ii[k]), np.atleast_1d(jj[k]),
                                   np.atleast_1d(dd[k])):
                    ts, ds = out.setdefault((int(i), int(j)), ([], []))
                    ts.append(np.array([t[k]]))
                    ds.append(np.array([d]))
        res = {}
        for key in sorted(out):
            ts, ds = (np.concatenate(x) for x in out[key])
            order = np.argsort(ts, kind='stable')
            res[key] = (ts[order], ds[order].astype(float))
        return res

    def per_uav(self, topic_of, field: str) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        out = {}
        for i in range(1, self.n_uavs + 1):
            d = self.uav_topic(topic_of, i)
            if d is not None:
                out[i] = (self.time(d), d[field], d['stamp_ns'])
        return out


# --------------------------------------------------------------------------------------------
# metrics


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def _max(x: np.ndarray) -> float | None:
    return float(np.max(x)) if len(x) else None


def _min(x: np.ndarray) -> float | None:
    return float(np.min(x)) if len(x) else None


def _steps_where(per_uav: dict, pred) -> int:
    """Number of distinct stamps at which ``pred(value)`` holds for some UAV."""
    stamps = [s[pred(v)] for (_, v, s) in per_uav.values()]
    return int(len(np.unique(np.concatenate(stamps)))) if stamps else 0


def compute_metrics(series: RunSeries, window_start: float = DEFAULT_WINDOW) -> dict[str, Any]:
    """The metrics of one run (see the module docstring for definitions and names)."""
    s = series
    m: dict[str, Any] = {'label': s.label, 'bag': str(s.path), 'cbf': s.cbf,
                         'window_start_s': window_start}
    m['duration_s'] = float(s.t[-1] - s.t[0])
    m['steps'] = int(len(s.t))
    log = np.concatenate([d['log_time_ns'] for d in s.run.topics.values() if d.count])
    wall = float((log.max() - log.min()) * 1e-9) if len(log) else 0.0
    m['wall_duration_s'] = wall
    m['real_time_factor'] = m['duration_s'] / wall if wall > 0 else None
    # tracking
    if s.e_pos is not None:
        w = s.e_t >= window_start
        m['error_samples'] = int(np.sum(w))
        m['position_error_rms_m'] = _rms(s.e_pos[w])
        m['position_error_max_m'] = _max(s.e_pos[w])
        m['position_error_rms_xyz_m'] = ([float(np.sqrt(np.mean(s.e_vec[w, k] ** 2)))
                                          for k in range(3)] if np.any(w) else None)
        m['attitude_error_rms_rad'] = _rms(s.e_att[w])
        m['attitude_error_max_rad'] = _max(s.e_att[w])
        m['attitude_error_rms_deg'] = None if m['attitude_error_rms_rad'] is None else \
            math.degrees(m['attitude_error_rms_rad'])
        m['attitude_error_max_deg'] = None if m['attitude_error_max_rad'] is None else \
            math.degrees(m['attitude_error_max_rad'])
    else:
        for k in ('position_error_rms_m', 'position_error_max_m', 'attitude_error_rms_rad',
                  'attitude_error_max_rad'):
            m[k] = None
    # separations
    pairs = s.pair_series()
    m['min_separation_m'] = {f'{i}-{j}': _min(d) for (i, j), (_, d) in pairs.items()}
    m['min_separation_overall_m'] = min((v for v in m['min_separation_m'].values()
                                         if v is not None), default=None)
    sep = s.run.get(T.SEPARATIONS)
    if sep is not None and sep.count:
        dd = sep['pairs.distance']
        neg = [bool(np.any(np.asarray(r, dtype=float) < 0)) for r in dd]
        m['collision_steps'] = int(np.sum(neg))
    else:
        m['collision_steps'] = None
    # barriers and the CBF
    h = s.per_uav(T.safety_status, 'barrier')
    m['min_barrier'] = {str(i): _min(v) for i, (_, v, _) in h.items()}
    m['min_barrier_overall'] = min((v for v in m['min_barrier'].values() if v is not None),
                                   default=None)
    # the CBF is active where it changed the input and was enabled; with QP_DISABLED a
    # non-zero correction is the input clipping (uav_controller), counted apart
    active, clipped = {}, {}
    for i in range(1, s.n_uavs + 1):
        d = s.uav_topic(T.safety_status, i)
        if d is not None:
            on = d['qp_status'] != QP_DISABLED
            act = d['constraint_active'].astype(bool)
            active[i] = (None, act & on, d['stamp_ns'])
            clipped[i] = (None, act & ~on, d['stamp_ns'])
    m['cbf_active_steps'] = _steps_where(active, lambda v: v) if active else None
    m['cbf_active_steps_per_uav'] = {str(i): int(np.sum(v)) for i, (_, v, _) in active.items()}
    m['corrected_steps_cbf_disabled'] = _steps_where(clipped, lambda v: v) if clipped else None
    # tensions
    ten = s.per_uav(T.cable_state, 'tension')
    m['slack_steps'] = _steps_where(ten, lambda v: v <= 0) if ten else None
    m['min_tension_per_cable_N'] = {str(i): _min(v) for i, (_, v, _) in ten.items()}
    m['min_tension_N'] = min((v for v in m['min_tension_per_cable_N'].values() if v is not None),
                             default=None)
    # solver
    # solve_time is 0 in the steps where the filter did not need to run the QP (the nominal
    # input satisfies the row): the QP statistics use the solves that ran (solve_time > 0), the
    # filter statistics every step with the filter enabled
    filt, status = [], []
    for i in range(1, s.n_uavs + 1):
        d = s.uav_topic(T.safety_status, i)
        if d is not None:
            filt.append(d['solve_time'][d['qp_status'] != QP_DISABLED].astype(float))
            status.append(d['qp_status'])
    filt_all = np.concatenate(filt) if filt else np.empty(0)
    solves = filt_all[filt_all > 0]
    m['filter_steps'] = int(len(filt_all))
    m['filter_time_median_s'] = float(np.median(filt_all)) if len(filt_all) else None
    m['filter_time_p99_s'] = float(np.percentile(filt_all, 99)) if len(filt_all) else None
    m['qp_solves'] = int(len(solves))
    m['qp_solve_time_median_s'] = float(np.median(solves)) if len(solves) else None
    m['qp_solve_time_p99_s'] = float(np.percentile(solves, 99)) if len(solves) else None
    m['qp_solve_time_max_s'] = float(np.max(solves)) if len(solves) else None
    if status:
        vals, cnt = np.unique(np.concatenate(status), return_counts=True)
        m['qp_status_counts'] = {QP_STATUS.get(int(v), str(int(v))): int(c)
                                 for v, c in zip(vals, cnt)}
    else:
        m['qp_status_counts'] = {}
    al = s.run.get(T.ALLOCATOR_STATUS)
    if al is not None and al.count:
        st = al['solve_time']
        m['split_solve_time_median_s'] = float(np.median(st))
        m['split_solve_time_p99_s'] = float(np.percentile(st, 99))
    ps = s.run.get(T.PLANT_STATUS)
    if ps is not None and ps.count:
        m['plant_status_last'] = {k: (ps[k][-1].item() if hasattr(ps[k][-1], 'item')
                                      else ps[k][-1])
                                  for k in ('steps', 'slack_steps', 'min_tension',
                                            'rejected_commands', 'late_commands',
                                            'missing_commands', 'message')}
    m['message_counts'] = dict(s.run.counts)
    m['clean_close'] = s.run.clean_close
    m['bag_problems'] = list(s.run.problems)
    return m


# --------------------------------------------------------------------------------------------
# table

_ROWS = [
    ('duration [s]', 'duration_s', '{:.2f}'),
    ('steps', 'steps', '{:d}'),
    ('RMS position error [m]', 'position_error_rms_m', '{:.4f}'),
    ('max position error [m]', 'position_error_max_m', '{:.4f}'),
    ('RMS attitude error [deg]', 'attitude_error_rms_deg', '{:.3f}'),
    ('max attitude error [deg]', 'attitude_error_max_deg', '{:.3f}'),
    ('min D overall [m]', 'min_separation_overall_m', '{:.4f}'),
    ('steps with D < 0', 'collision_steps', '{:d}'),
    ('min h overall [-]', 'min_barrier_overall', '{:.5f}'),
    ('steps with CBF active', 'cbf_active_steps', '{:d}'),
    ('slack-cable steps', 'slack_steps', '{:d}'),
    ('min tension [N]', 'min_tension_N', '{:.3f}'),
    ('QP solves run', 'qp_solves', '{:d}'),
    ('QP solve median [us]', 'qp_solve_time_median_s', 'us'),
    ('QP solve p99 [us]', 'qp_solve_time_p99_s', 'us'),
    ('real-time factor', 'real_time_factor', '{:.2f}'),
]


def _fmt(v, f: str) -> str:
    if v is None:
        return '-'
    if f == 'us':
        return f'{v * 1e6:.1f}'
    try:
        return f.format(v)
    except (ValueError, TypeError):
        return str(v)


def table_rows(results: list[dict[str, Any]]) -> list[list[str]]:
    """[header, rows...] of the results table."""
    rows = [['metric'] + [r['label'] for r in results]]
    for name, key, f in _ROWS:
        rows.append([name] + [_fmt(r.get(key), f) for r in results])
        if key == 'min_separation_overall_m':
            pairs = sorted({p for r in results for p in r['min_separation_m']})
            for p in pairs:
                rows.append([f'  min D {p} [m]'] + [_fmt(r['min_separation_m'].get(p), '{:.4f}')
                                                   for r in results])
        if key == 'min_barrier_overall':
            uavs = sorted({u for r in results for u in r['min_barrier']}, key=int)
            for u in uavs:
                rows.append([f'  min h_{u} [-]'] + [_fmt(r['min_barrier'].get(u), '{:.5f}')
                                                   for r in results])
    topics = sorted({t for r in results for t in r['message_counts']})
    for t in topics:
        rows.append([f'messages {t}'] + [_fmt(r['message_counts'].get(t), '{:d}')
                                         for r in results])
    return rows


def format_table(results: list[dict[str, Any]], markdown: bool = False) -> str:
    rows = table_rows(results)
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    if markdown:
        out = ['| ' + ' | '.join(rows[0]) + ' |',
               '|' + '|'.join(['---'] + ['---:'] * (len(rows[0]) - 1)) + '|']
        out += ['| ' + ' | '.join(r) + ' |' for r in rows[1:]]
        return '\n'.join(out)
    line = lambda r: '  '.join([r[0].ljust(widths[0])] +  # noqa: E731
                               [c.rjust(w) for c, w in zip(r[1:], widths[1:])])
    return '\n'.join([line(rows[0]), '  '.join('-' * w for w in widths)] +
                     [line(r) for r in rows[1:]])


# --------------------------------------------------------------------------------------------
# figures

UAV_COLORS = ['tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown']
RUN_COLORS = ['tab:blue', 'tab:red', 'tab:green', 'tab:purple']
RUN_STYLES = ['-', '--', '-.', ':']


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _columns(plt, n_rows: int, runs: list[RunSeries], title: str, row_height: float = 2.1):
    ncol = len(runs)
    fig, axes = plt.subplots(n_rows, ncol, figsize=(5.8 * ncol + 0.6, row_height * n_rows + 1.0),
                             sharex=True, sharey='row', squeeze=False, layout='constrained')
    fig.suptitle(title, fontsize=13)
    for c, r in enumerate(runs):
        axes[0, c].set_title(r.label, fontsize=11)
        axes[-1, c].set_xlabel('time t [s]')
    return fig, axes


def _zero_line(ax, label: str):
    """The 0 line, and a light red band below it when the data go there (violation)."""
    ax.axhline(0.0, color='k', lw=1.0, ls='--', label=label)
    lo, hi = ax.get_ylim()
    if lo < 0:
        ax.axhspan(lo, 0.0, color='tab:red', alpha=0.07, lw=0)
        ax.set_ylim(lo, hi)


def _save(fig, out: Path, name: str, files: list[Path]) -> None:
    p = out / name
    fig.savefig(p, dpi=110)
    _plt().close(fig)
    files.append(p)


def _window(ax, t0: float, window_start: float, label: str | None = None):
    if window_start > t0:
        ax.axvspan(t0, window_start, color='0.9', lw=0, label=label)


def make_figures(runs: list[RunSeries], out: Path, window_start: float = DEFAULT_WINDOW,
                 ) -> list[Path]:
    """Write the PNG figures of ``runs`` (side by side) into ``out``; returns their paths."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []

    # figs. 5-6: position against the reference
    fig, axes = _columns(plt, 3, runs, 'Payload position against the reference (paper figs. 5-6)')
    for c, r in enumerate(runs):
        for k, axis in enumerate('xyz'):
            ax = axes[k, c]
            ax.plot(r.t, r.position[:, k], color='tab:blue', lw=1.4, label=f'${axis}_L$')
            if r.ref_position is not None:
                ax.plot(r.ref_t, r.ref_position[:, k], color='k', lw=1.0, ls='--',
                        label=f'${axis}_L^d$ (reference)')
            ax.set_ylabel(f'{axis} [m]')
            ax.grid(alpha=0.3)
            ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'position.png', files)

    # figs. 7-8: attitude against the reference
    fig, axes = _columns(plt, 3, runs, 'Payload attitude against the reference (paper figs. 7-8)')
    for c, r in enumerate(runs):
        for k, name in enumerate(('roll', 'pitch', 'yaw')):
            ax = axes[k, c]
            ang = np.degrees(np.unwrap(r.rpy[:, k]))
            ax.plot(r.t, ang, color='tab:blue', lw=1.4, label=name)
            if r.ref_rpy is not None:
                ax.plot(r.ref_t, np.degrees(np.unwrap(r.ref_rpy[:, k])), color='k', lw=1.0,
                        ls='--', label=f'{name} reference')
            ax.set_ylabel(f'{name} [deg]')
            ax.grid(alpha=0.3)
            ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'attitude.png', files)

    # tracking errors, overlaid
    if any(r.e_pos is not None for r in runs):
        fig, axes = plt.subplots(2, 1, figsize=(8.5, 5.6), sharex=True, layout='constrained')
        fig.suptitle('Payload tracking error (the metrics use the white part)', fontsize=13)
        for c, r in enumerate(runs):
            if r.e_pos is None:
                continue
            col, ls = RUN_COLORS[c % len(RUN_COLORS)], RUN_STYLES[c % len(RUN_STYLES)]
            axes[0].plot(r.e_t, r.e_pos, color=col, ls=ls, lw=1.3, label=r.label)
            axes[1].plot(r.e_t, np.degrees(r.e_att), color=col, ls=ls, lw=1.3, label=r.label)
        t0 = min(r.e_t[0] for r in runs if r.e_pos is not None and len(r.e_t))
        for k, ax in enumerate(axes):
            _window(ax, t0, window_start, None if k else
                    f'before t = {window_start:g} s: not in RMS/max')
            ax.grid(alpha=0.3, which='both')
            ax.set_yscale('log')      # the start-up transient is metres, the tracking error cm
        axes[0].set_ylabel(r'$|x_L - x_L^d|$ [m] (log)')
        axes[1].set_ylabel('attitude error angle [deg] (log)')
        axes[1].set_xlabel('time t [s]')
        axes[0].legend(loc='best', fontsize=8)
        _save(fig, out, 'tracking_error.png', files)

    # fig. 9: D between UAVs 2 and 3, overlaid
    fig, ax = plt.subplots(figsize=(8.5, 4.0), layout='constrained')
    ax.set_title('Separation D between UAV 2 and UAV 3 (paper fig. 9)', fontsize=12)
    for c, r in enumerate(runs):
        p = r.pair_series().get((2, 3))
        if p is None:
            continue
        col, ls = RUN_COLORS[c % len(RUN_COLORS)], RUN_STYLES[c % len(RUN_STYLES)]
        ax.plot(p[0], p[1], color=col, ls=ls, lw=1.4, label=r.label)
        k = int(np.argmin(p[1]))
        ax.plot(p[0][k], p[1][k], 'o', color=col, ms=5,
                label=f'min {p[1][k]:.3f} m at t = {p[0][k]:.2f} s')
    _zero_line(ax, 'D = 0 (collision below)')
    ax.set_xlabel('time t [s]')
    ax.set_ylabel(r'$D_{23}$ [m]')
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'separation_23.png', files)

    # D of every pair
    fig, axes = _columns(plt, 1, runs, 'Separation D of every UAV pair (section 4.1)',
                         row_height=3.2)
    for c, r in enumerate(runs):
        ax = axes[0, c]
        for k, ((i, j), (t, d)) in enumerate(r.pair_series().items()):
            ax.plot(t, d, lw=1.3, color=UAV_COLORS[k % len(UAV_COLORS)], label=f'$D_{{{i}{j}}}$')
        _zero_line(ax, 'D = 0')
        ax.set_ylabel('D [m]')
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'separations.png', files)

    # fig. 10: h_i
    fig, axes = _columns(plt, 1, runs, r'Conic barrier $h_i = q_i \cdot e_3 - \cos\theta_c$ of '
                         'every cable (paper fig. 10)', row_height=3.2)
    for c, r in enumerate(runs):
        ax = axes[0, c]
        for i, (t, h, _) in r.per_uav(T.safety_status, 'barrier').items():
            ax.plot(t, h, lw=1.3, color=UAV_COLORS[(i - 1) % len(UAV_COLORS)], label=f'$h_{i}$')
        _zero_line(ax, 'h = 0 (cone boundary)')
        ax.set_ylabel(r'$h_i$ [-]')
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'barrier.png', files)

    # tensions
    fig, axes = _columns(plt, 1, runs, 'Cable tensions', row_height=3.2)
    for c, r in enumerate(runs):
        ax = axes[0, c]
        for i, (t, ten, _) in r.per_uav(T.cable_state, 'tension').items():
            ax.plot(t, ten, lw=1.3, color=UAV_COLORS[(i - 1) % len(UAV_COLORS)],
                    label=f'$T_{i}$')
        _zero_line(ax, 'T = 0 (slack below)')
        ax.set_ylabel(r'tension $T_i$ [N]')
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'tensions.png', files)
    return files


# --------------------------------------------------------------------------------------------
# entry points


def analyze(bags: list[Path | str], out: Path | str | None = None,
            labels: list[str] | None = None, window_start: float = DEFAULT_WINDOW,
            figures: bool = True) -> dict[str, Any]:
    """Load ``bags``, write figures and ``metrics.json`` into ``out``; returns the JSON dict."""
    if not bags:
        raise ValueError('give at least one bag')
    if labels and len(labels) != len(bags):
        raise ValueError(f'{len(labels)} labels for {len(bags)} bags')
    runs = [RunSeries(bagmod.load_run(b), labels[k] if labels else None)
            for k, b in enumerate(bags)]
    short = [r.label.split(' (')[0] for r in runs]
    if not labels and len(set(short)) == len(short):
        for r, s in zip(runs, short):
            r.label = s
    outdir = Path(out) if out is not None else Path(bags[0]).resolve().parent / 'analysis'
    outdir.mkdir(parents=True, exist_ok=True)
    results = [compute_metrics(r, window_start) for r in runs]
    doc = {'window_start_s': window_start, 'runs': results}
    files = make_figures(runs, outdir, window_start) if figures else []
    doc['figures'] = [str(f) for f in files]
    (outdir / 'metrics.json').write_text(json.dumps(doc, indent=2) + '\n')
    doc['out'] = str(outdir)
    return doc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog='cbf_analyze', description='Figures (paper figs. 5-10, tensions) and metrics of '
        'one or two recorded runs, e.g. with and without the CBF.')
    ap.add_argument('bags', nargs='+', type=Path, help='bag directories written by the recorder')
    ap.add_argument('--labels', nargs='+', metavar='TEXT',
                    help='labels of the bags, in order (default: "with CBF"/"without CBF", '
                    'from the bag\'s safety status)')
    ap.add_argument('--label', action='append', dest='label_each', metavar='TEXT',
                    help='label of the next bag (repeatable; same as --labels)')
    ap.add_argument('--out', type=Path, help='output folder (default: <first bag>/../analysis)')
    ap.add_argument('--window-start', type=float, default=DEFAULT_WINDOW, metavar='SECONDS',
                    help='RMS/max errors use t >= this (default %(default)s s)')
    ap.add_argument('--no-figures', action='store_true', help='metrics only')
    ap.add_argument('--markdown', action='store_true', help='print the table as markdown')
    a = ap.parse_args(argv)
    if not math.isfinite(a.window_start) or a.window_start < 0:
        ap.error(f'--window-start must be a non-negative number of seconds, got {a.window_start}')
    labels = (a.labels or []) + (a.label_each or []) or None
    try:
        doc = analyze(a.bags, a.out, labels, a.window_start, figures=not a.no_figures)
    except (bagmod.BagError, ValueError) as err:
        print(f'cbf_analyze: error: {err}', file=sys.stderr)
        return 1
    print(format_table(doc['runs'], markdown=a.markdown))
    for r in doc['runs']:
        for p in r['bag_problems']:
            print(f'warning: {r["bag"]}: {p}', file=sys.stderr)
    print(f'\nmetrics: {Path(doc["out"]) / "metrics.json"}')
    for f in doc['figures']:
        print(f'figure:  {f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
