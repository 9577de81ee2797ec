"""The metrics of a run, from its :class:`flight.Flight` (a bag or an in-process run), and the one
table they are printed in (no rclpy).

Definitions: RMS and max tracking errors use the steps with ``t >= window_start`` whose reference
is known; minima (D, h, tension) and counts use every step. A step is *CBF active* when some
UAV's filter changed its nominal input with the filter enabled; *slack* when some attached cable
was slack; *relaxed* when some CBF row used its slack variable; a *fallback* step sent some UAV's
documented fallback or safe hold. QP solve times pool the QPs that ran (``qp_time > 0``: the
filter skips OSQP when the nominal input is feasible).
"""

from __future__ import annotations

import math

import numpy as np

from .run_arrays import Flight

QP_FALLBACKS = (2, 3, 5)      # SafetyStatus.QP_INFEASIBLE_FALLBACK, QP_ERROR_FALLBACK, QP_SAFE_HOLD
SPLIT_ACTIVE = 2              # AllocatorStatus.SPLIT_CONSTRAINED_ACTIVE and above


def _first(t: np.ndarray, flags: np.ndarray) -> float:
    k = np.flatnonzero(flags[:len(t)])
    return float(t[k[0]]) if k.size else math.nan


def _nanmin(a) -> float:
    a = np.asarray(a, dtype=float)
    return float(np.nanmin(a)) if a.size and np.any(np.isfinite(a)) else math.nan


def flight_metrics(f: Flight, window_start: float = 5.0) -> dict:
    """The metrics of one run (see the module docstring); NaN where the run carries no data."""
    n = f.n
    ep, ea = f.position_error, f.attitude_error
    w = (f.t >= window_start) & np.isfinite(ep)
    qt = f.qp_time[np.isfinite(f.qp_time) & (f.qp_time > 0.0)]
    dt = float(f.t[1] - f.t[0]) if f.steps > 1 else 0.0
    return {
        'label': f.label, 'cbf': f.cbf, 'steps': int(f.steps),
        'end_time': float(f.t[-1]) if f.steps else 0.0,
        'covered_time': float(f.t[-1] - f.t[0] + dt) if f.steps > 1 else 0.0,
        'min_h': _nanmin(f.h),
        'min_h_per_cable': [_nanmin(f.h[:, i]) for i in range(n)],
        'min_D': _nanmin(f.D),
        'min_D_per_pair': {f'{i}-{j}': _nanmin(f.D[:, k]) for k, (i, j) in enumerate(f.pairs)},
        'collision_steps': int(np.sum(np.any(f.D < 0.0, axis=1))),
        'min_tension': _nanmin(f.tension[1:]) if f.steps > 1 else math.nan,
        'slack_steps': int(np.sum(np.any(f.slack, axis=1))),
        'first_slack_time': _first(f.t, np.any(f.slack, axis=1)),
        'first_cone_exit_time': _first(f.t, np.any(f.h < -1e-3, axis=1)) if n else math.nan,
        'position_rms': float(np.sqrt(np.mean(ep[w] ** 2))) if np.any(w) else math.nan,
        'position_max': float(np.max(ep[w])) if np.any(w) else math.nan,
        'attitude_rms_deg': float(np.degrees(np.sqrt(np.mean(ea[w] ** 2)))) if np.any(w) else math.nan,
        'attitude_max_deg': float(np.degrees(np.max(ea[w]))) if np.any(w) else math.nan,
        'error_samples': int(np.sum(w)),
        'cbf_active_steps': int(np.sum(np.any(f.cbf_active, axis=1))) if n else 0,
        'relaxed_steps': int(np.sum(np.any(np.nan_to_num(f.relaxation) > 1e-9, axis=1))) if n else 0,
        'fallback_steps': int(np.sum(np.any(np.isin(f.qp_status, QP_FALLBACKS), axis=1))) if n else 0,
        'split_active_steps': int(np.sum(f.split_status >= SPLIT_ACTIVE)),
        'max_thrust': _nanmax_norm(f.thrust),
        'qp_solves': int(qt.size),
        'qp_time_median_us': float(np.median(qt) * 1e6) if qt.size else 0.0,
        'qp_time_p99_us': float(np.percentile(qt, 99) * 1e6) if qt.size else 0.0,
        'window_start': float(window_start),
    }


def _nanmax_norm(u: np.ndarray) -> float:
    norms = np.linalg.norm(u, axis=-1) if u.size else np.zeros(0)
    return float(np.nanmax(norms)) if np.any(np.isfinite(norms)) else math.nan


def fmt(x, nd: int = 3) -> str:
    if isinstance(x, (float, np.floating)):
        return 'nan' if math.isnan(x) else f'{x:.{nd}f}'
    return str(x)


def outcome(m: dict) -> str:
    """What happened to the run, in a few words."""
    if m.get('diverged'):
        out = f"diverged at {m['end_time']:.2f} s"
        notes = [f'{what} from {m[key]:.2f} s' for key, what in (
            ('first_cone_exit_time', 'h < 0'), ('first_slack_time', 'slack'),
            ('first_refused_time', 'thrust refused')) if not math.isnan(m.get(key, math.nan))]
        return out + (' (' + ', '.join(notes) + ')' if notes else '')
    if (m['min_h'] < -0.9) or (m['position_max'] > 1.0):
        return 'lost (cable below horizontal or error > 1 m)'
    return f"ran {m['covered_time']:.1f} s"


def metrics_table(rows: list[dict], first: tuple[str, ...] = ('label',)) -> str:
    """A Markdown table of :func:`flight_metrics` dicts (one per run); ``first``: the columns
    that name the run (keys of the dicts)."""
    pairs = sorted({p for m in rows for p in m['min_D_per_pair']})
    head = [*first, 'outcome', 'min h', *(f'min D {p}' for p in pairs), 'min tension [N]',
            'slack steps', 'RMS >5s [cm]', 'max >5s [cm]', 'CBF active steps', 'relaxed steps',
            'max thrust [N]']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for m in rows:
        d = m['min_D_per_pair']
        lost = outcome(m).startswith(('lost', 'diverged'))

        def cm(x):
            return 'lost' if lost or math.isnan(x) else fmt(100 * x, 2)
        cells = [*(('on' if m[k] else 'off') if k == 'cbf' else str(m.get(k, '')) for k in first),
                 outcome(m), fmt(m['min_h'], 4), *(fmt(d.get(p, math.nan)) for p in pairs),
                 fmt(m['min_tension'], 2), str(m['slack_steps']), cm(m['position_rms']),
                 cm(m['position_max']), str(m['cbf_active_steps']), str(m['relaxed_steps']),
                 fmt(m['max_thrust'], 1)]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
