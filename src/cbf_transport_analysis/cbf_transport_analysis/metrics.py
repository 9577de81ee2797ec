"""The metrics of a run, from its :class:`run_arrays.Flight` (a bag or an in-process run), the
run's outcome by the one set of thresholds (the scenario's ``outcome`` section), and the one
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

from cbf_transport_common.states import AllocatorStatus, SafetyStatus

from .run_arrays import Flight

QP_FALLBACKS = (SafetyStatus.QP_INFEASIBLE_FALLBACK, SafetyStatus.QP_ERROR_FALLBACK, SafetyStatus.QP_SAFE_HOLD)
#: The ``outcome`` section's defaults (``scenario_file.OutcomeParams``), for a bag without a scenario.
DEFAULT_OUTCOME = {'lost_barrier': -0.9, 'lost_error': 1.0, 'cone_tolerance': 1.0e-3, 'tracking_error': 0.3}


def first_time(t: np.ndarray, flags: np.ndarray) -> float:
    """Time of the first step whose flag is set (NaN if none)."""
    k = np.flatnonzero(flags[:len(t)])
    return float(t[k[0]]) if k.size else math.nan


def _nanmin(a) -> float:
    a = np.asarray(a, dtype=float)
    return float(np.nanmin(a)) if a.size and np.any(np.isfinite(a)) else math.nan


def flight_metrics(f: Flight, window_start: float = 5.0, outcome: dict | None = None) -> dict:
    """The metrics of one run (see the module docstring) and its :func:`verdict` by ``outcome``
    (the ``outcome`` section: a dict or ``OutcomeParams``; default the scenario's in a bag, else
    the section's defaults); NaN where the run carries no data."""
    if outcome is None:
        outcome = (f.extra.get('scenario') or {}).get('outcome')
    oc = outcome_thresholds(outcome)
    n = f.n
    ep, ea = f.position_error, f.attitude_error
    w = (f.t >= window_start) & np.isfinite(ep)
    qt = f.qp_time[np.isfinite(f.qp_time) & (f.qp_time > 0.0)]
    dt = float(f.t[1] - f.t[0]) if f.steps > 1 else 0.0
    m = {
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
        'first_slack_time': first_time(f.t, np.any(f.slack, axis=1)),
        'first_cone_exit_time': first_time(f.t, np.any(f.h < -oc['cone_tolerance'], axis=1)) if n else math.nan,
        'first_fallen_time': first_time(f.t, np.any(f.h < oc['lost_barrier'], axis=1)) if n else math.nan,
        'first_far_time': first_time(f.t, w & (np.nan_to_num(ep) > oc['lost_error'])),
        'position_rms': float(np.sqrt(np.mean(ep[w] ** 2))) if np.any(w) else math.nan,
        'position_max': float(np.max(ep[w])) if np.any(w) else math.nan,
        'attitude_rms_deg': float(np.degrees(np.sqrt(np.mean(ea[w] ** 2)))) if np.any(w) else math.nan,
        'attitude_max_deg': float(np.degrees(np.max(ea[w]))) if np.any(w) else math.nan,
        'error_samples': int(np.sum(w)),
        'cbf_active_steps': int(np.sum(np.any(f.cbf_active, axis=1))) if n else 0,
        'relaxed_steps': int(np.sum(np.any(np.nan_to_num(f.relaxation) > 1e-9, axis=1))) if n else 0,
        'fallback_steps': int(np.sum(np.any(np.isin(f.qp_status, QP_FALLBACKS), axis=1))) if n else 0,
        'split_active_steps': int(np.sum(f.split_status >= AllocatorStatus.SPLIT_CONSTRAINED_ACTIVE)),
        'max_thrust': _nanmax_norm(f.thrust),
        'qp_solves': int(qt.size),
        'qp_time_median_us': float(np.median(qt) * 1e6) if qt.size else 0.0,
        'qp_time_p99_us': float(np.percentile(qt, 99) * 1e6) if qt.size else 0.0,
        'window_start': float(window_start),
        'diverged': bool(f.diverged),
    }
    m.update(verdict(m, oc))
    est = estimation_errors(f)
    if est is not None:
        m['estimation'] = est
    return m


def estimation_errors(f: Flight) -> dict | None:
    """How far the estimate the controllers flew on was from the truth, per step (``f.extra
    ['estimate']``: the estimator's fields, with sensors): RMS and max of |x_L^ - x_L| [m], the
    angle of R_L^T R_L^ [deg], |q_i^ - q_i| [-] and |omega_i^ - omega_i| [rad/s] over the attached
    cables, and, when the estimator's bounds are known, the share of the steps inside them.
    None for a run on exact states."""
    e = (f.extra or {}).get('estimate')
    if not e:
        return None
    keep = (f.status == 0) if f.status is not None else np.ones(f.q.shape[:2], bool)

    def stats(err):
        err = np.asarray(err, dtype=float)
        err = err[np.isfinite(err)]
        return {'rms': float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan,
                'max': float(np.max(err)) if err.size else math.nan}
    c = (np.einsum('kji,kji->k', e['R'], f.R) - 1.0) * 0.5
    dq = np.linalg.norm(e['q'] - f.q, axis=2)
    dw = np.linalg.norm(e['omega'] - f.omega, axis=2)
    out = {'x_L': stats(np.linalg.norm(e['x'] - f.x, axis=1)),
           'R_L_deg': stats(np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))),
           'q': stats(dq[keep]), 'omega': stats(dw[keep])}
    if 'eps_q' in e:
        out['q_within_bound'] = float(np.mean(dq[keep] <= e['eps_q'][keep]))
        out['omega_within_bound'] = float(np.mean(dw[keep] <= e['eps_omega'][keep]))
    return out


def outcome_thresholds(outcome=None) -> dict:
    """The ``outcome`` section (a dict, an ``OutcomeParams`` or None: the defaults) as a dict."""
    oc = dict(DEFAULT_OUTCOME)
    if isinstance(outcome, dict):
        oc.update({k: float(v) for k, v in outcome.items() if k in DEFAULT_OUTCOME})
    elif outcome is not None:
        oc.update({k: float(getattr(outcome, k)) for k in DEFAULT_OUTCOME})
    return oc


def verdict(m: dict, outcome=None) -> dict:
    """The run's outcome by one set of thresholds (``outcome``: the scenario's ``outcome`` section as
    a dict or ``OutcomeParams``; None: its defaults): ``completed`` (the plant did not diverge),
    ``lost`` (diverged, a cable below ``lost_barrier``, or an error above ``lost_error`` after the
    window start), ``cone_kept`` (min h >= -``cone_tolerance``), ``apart`` (min D > 0), ``tracked``
    (max error after the window start <= ``tracking_error``), ``success`` (completed, not lost,
    cone kept, apart, tracked) and ``outcome``, the same in a few words."""
    oc = outcome_thresholds(outcome)

    def holds(x, test):
        return isinstance(x, (int, float)) and not math.isnan(x) and bool(test(x))
    out = {'completed': not m.get('diverged', False)}
    below = holds(m['min_h'], lambda v: v < oc['lost_barrier'])
    far = holds(m['position_max'], lambda v: v > oc['lost_error'])
    out['lost'] = (not out['completed']) or below or far
    out['cone_kept'] = holds(m['min_h'], lambda v: v >= -oc['cone_tolerance'])
    out['apart'] = holds(m['min_D'], lambda v: v > 0.0)
    out['tracked'] = holds(m['position_max'], lambda v: v <= oc['tracking_error'])
    out['success'] = out['completed'] and not out['lost'] and out['cone_kept'] and out['apart'] and out['tracked']
    # when it was lost: the first step past a threshold (the same in a bag and in process, whatever
    # each does after it), else where the run stopped
    times = [(m.get('first_fallen_time', math.nan), 'a cable below the horizontal'),
             (m.get('first_far_time', math.nan), f"error above {oc['lost_error']:g} m")]
    times = sorted((t, why) for t, why in times if not math.isnan(t))
    out['lost_time'] = times[0][0] if out['lost'] and times else (m['end_time'] if out['lost'] else math.nan)
    if out['lost'] and times:
        text = f'lost at {times[0][0]:.2f} s ({times[0][1]})'
    elif not out['completed']:
        text = f"diverged at {m['end_time']:.2f} s"
        notes = [f'{what} from {m[key]:.2f} s' for key, what in (
            ('first_cone_exit_time', 'h < 0'), ('first_slack_time', 'slack'),
            ('first_refused_time', 'thrust refused')) if not math.isnan(m.get(key, math.nan))]
        text += ' (' + ', '.join(notes) + ')' if notes else ''
    else:
        text = f"ran {m['covered_time']:.1f} s"
    out['outcome'] = text
    return out


def _nanmax_norm(u: np.ndarray) -> float:
    norms = np.linalg.norm(u, axis=-1) if u.size else np.zeros(0)
    return float(np.nanmax(norms)) if np.any(np.isfinite(norms)) else math.nan


def fmt(x, nd: int = 3) -> str:
    if isinstance(x, (float, np.floating)):
        return 'nan' if math.isnan(x) else f'{x:.{nd}f}'
    return str(x)


def markdown_table(head: list[str], rows: list) -> str:
    """A Markdown table: the header cells ``head``, then one line per row of cells."""
    return '\n'.join(['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
                     + ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows])


def metrics_table(rows: list[dict], first: tuple[str, ...] = ('label',)) -> str:
    """A Markdown table of :func:`flight_metrics` dicts (one per run); ``first``: the columns
    that name the run (keys of the dicts)."""
    pairs = sorted({p for m in rows for p in m['min_D_per_pair']})
    head = [*first, 'outcome', 'min h', *(f'min D {p}' for p in pairs), 'min tension [N]',
            'slack steps', 'RMS >5s [cm]', 'max >5s [cm]', 'CBF active steps', 'relaxed steps',
            'max thrust [N]']
    cells = []
    for m in rows:
        d = m['min_D_per_pair']
        lost = m['lost']

        def cm(x):
            return 'lost' if lost or math.isnan(x) else fmt(100 * x, 2)

        def kept(text: str) -> str:
            # after the loss each tool stops at its own point (the plant's divergence, the
            # in-process loop's): values over the whole run would be of that point, not the run's
            return '-' if lost else text
        cells.append([*(('on' if m[k] else 'off') if k == 'cbf' else str(m.get(k, '')) for k in first),
                      m['outcome'], kept(fmt(m['min_h'], 4)), *(kept(fmt(d.get(p, math.nan))) for p in pairs),
                      kept(fmt(m['min_tension'], 2)), kept(str(m['slack_steps'])), cm(m['position_rms']),
                      cm(m['position_max']), kept(str(m['cbf_active_steps'])), kept(str(m['relaxed_steps'])),
                      kept(fmt(m['max_thrust'], 1))])
    return markdown_table(head, cells)
