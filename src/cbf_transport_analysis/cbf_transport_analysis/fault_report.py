"""``python -m cbf_transport_analysis.fault_report BAG [--out DIR]``: what a lost UAV did to a run.

From the bag alone: the last command of each lost UAV (when it went silent), the plant time at
which the plant listed it in ``/plant/status.stopped_uavs`` and the allocator dropped it from
``AllocatorStatus.active_uavs`` (detection), the payload tracking error before the fault, its
peak in the transient and the time until it is back under the threshold
(recovery; threshold max(2 x pre-fault RMS, 1 cm)), the smallest h_i of the survivors after the fault and the smallest D. Writes
``fault.png`` (error, tensions, h_i and active UAVs over time, the fault marked) and
``fault.json``; prints a summary.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from cbf_transport_recording.bag import load_run

from .figures import pyplot, save
from .run_arrays import flight_from_bag


def fault_summary(flight) -> dict:
    """The fault's figures from a run's arrays alone (a bag or the in-process run, the same numbers):
    the lost UAVs (status not ACTIVE at some step), ``last_command_t`` (the last step a lost UAV
    answered: its last finite thrust), ``lost_t`` (the first team state marking it lost), the
    payload error before the fault (``pre_rms``, over the 3 s before), its peak after the fault
    (``peak_error``, ``peak_t``), ``recovery_s`` (from the fault until the error stays under
    ``recovery_threshold`` = 2 x the pre-fault RMS), each survivor's min h after the fault, and min D."""
    status = flight.status
    lost = [i + 1 for i in range(flight.n) if np.any(status[:, i] != 0)]
    if not lost:
        return {'lost': []}
    j = lost[0] - 1
    answered = np.flatnonzero(np.all(np.isfinite(flight.thrust[:, j]), axis=1))
    t_f = float(flight.t[answered[-1]]) if answered.size else float(flight.t[0])
    lost_t = float(flight.t[np.flatnonzero(status[:, j] != 0)[0]])
    t, err = flight.t, flight.position_error
    pre, sel = err[(t > max(t_f - 3.0, 0.0)) & (t <= t_f)], t > t_f
    post, tp = err[sel], t[sel]
    pre_rms = float(np.sqrt(np.mean(pre ** 2))) if len(pre) else math.nan
    thr = max(2.0 * pre_rms if len(pre) else 0.05, 0.01)
    above = np.nonzero(post > thr)[0]
    rec = (float(tp[above[-1] + 1] - t_f) if len(above) and above[-1] + 1 < len(tp) else
           (0.0 if not len(above) else math.nan))
    return {'lost': lost, 'last_command_t': t_f, 'lost_t': lost_t, 'pre_rms': pre_rms,
            'peak_error': float(np.nanmax(post)), 'peak_t': float(tp[np.nanargmax(post)]),
            'recovery_threshold': thr, 'recovery_s': rec,
            'min_h_after': {i: float(np.nanmin(flight.h[sel, i - 1])) for i in range(1, flight.n + 1) if i not in lost},
            'min_D': float(np.nanmin(flight.D))}


def fault_metrics(run, flight) -> dict:
    """The fault's figures from the bag ``run`` (``bag.Run``) and its ``flight``."""
    alloc = run['/allocator/status']
    t_a = alloc['stamp_ns'] * 1e-9
    ok = np.isfinite(flight.position_error)
    t, err = flight.t[ok], flight.position_error[ok]
    n = flight.n
    active = [set(int(v) for v in a) for a in alloc['active_uavs']]
    lost = sorted(set(range(1, n + 1)) - (active[-1] if active else set()))
    out = {'uavs': n, 'lost': lost, 'per_uav': {}}
    st = run['/plant/status']
    t_s = st['stamp_ns'] * 1e-9
    for j in lost:
        th = run.get(f'/uav{j}/thrust_command')
        last = float(th['stamp_ns'].max() * 1e-9) if th is not None and th.count else None
        stopped = [tt for tt, s in zip(t_s, st['stopped_uavs']) if j in set(int(v) for v in s)]
        dropped = [tt for tt, a in zip(t_a, active) if j not in a]
        out['per_uav'][j] = {'last_command_t': last,
                             'plant_stopped_t': float(stopped[0]) if stopped else None,
                             'allocator_dropped_t': float(dropped[0]) if dropped else None}
    t_f = min((v['last_command_t'] for v in out['per_uav'].values() if v['last_command_t'] is not None),
              default=None)
    out['fault_t'] = t_f
    # detection in wall time: from the receipt (at the recorder) of a lost UAV's last command to
    # the receipt of the first plant status that lists it as stopped -- in lockstep the plant
    # does not step while it waits, so the plant-time difference is one step and says nothing
    for j in lost:
        th = run.get(f'/uav{j}/thrust_command')
        rows = [lt for lt, s in zip(st['log_time_ns'], st['stopped_uavs']) if j in set(int(v) for v in s)]
        if th is not None and th.count and rows:
            out['per_uav'][j]['wall_detection_s'] = float((rows[0] - th['log_time_ns'].max()) * 1e-9)
    waits = [v.get('wall_detection_s') for v in out['per_uav'].values() if v.get('wall_detection_s') is not None]
    out['wall_detection_s'] = max(waits) if waits else None
    if t_f is not None:
        pre = err[(t > max(t_f - 3.0, 0.0)) & (t <= t_f)]
        post = err[t > t_f]
        tp = t[t > t_f]
        thr = max(2.0 * float(np.sqrt(np.mean(pre ** 2))) if len(pre) else 0.05, 0.01)
        above = np.nonzero(post > thr)[0]
        rec = float(tp[above[-1] + 1] - t_f) if len(above) and above[-1] + 1 < len(tp) else (
            0.0 if not len(above) else None)
        out.update(pre_rms=float(np.sqrt(np.mean(pre ** 2))) if len(pre) else None,
                   peak_error=float(post.max()) if len(post) else None,
                   peak_t=float(tp[np.argmax(post)]) if len(post) else None,
                   recovery_threshold=thr, recovery_s=rec,
                   final_error=float(err[-1]))
        sel = flight.t > t_f
        out['min_h_after'] = {i: float(flight.h[sel, i - 1].min()) if sel.any() else None
                              for i in range(1, n + 1) if i not in lost}
    out['min_D'] = float(np.nanmin(flight.D)) if np.any(np.isfinite(flight.D)) else None
    out['_series'] = (t, err)
    return out


def plot(run, flight, m: dict, path: Path) -> None:
    plt = pyplot()
    t, err = m['_series']
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t, err)
    ax[0].set_ylabel('|x_L - x_L^d| [m]')
    for i in range(1, m['uavs'] + 1):
        ax[1].plot(flight.t, flight.tension[:, i - 1], label=f'T{i}')
        ax[2].plot(flight.t, flight.h[:, i - 1], label=f'h{i}')
    ax[1].set_ylabel('tension [N]')
    ax[1].legend(ncol=4, fontsize=8)
    ax[2].axhline(0.0, color='k', lw=0.5)
    ax[2].set_ylabel('h_i [-]')
    ax[2].legend(ncol=4, fontsize=8)
    alloc = run['/allocator/status']
    ax[3].step(alloc['stamp_ns'] * 1e-9, [len(a) for a in alloc['active_uavs']], where='post')
    ax[3].set_ylabel('UAVs in the split')
    ax[3].set_xlabel('plant time [s]')
    if m.get('fault_t') is not None:
        for a in ax:
            a.axvline(m['fault_t'], color='r', ls='--', lw=0.8)
        for v in m['per_uav'].values():
            if v['allocator_dropped_t'] is not None:
                for a in ax:
                    a.axvline(v['allocator_dropped_t'], color='g', ls=':', lw=0.8)
        wd = m.get('wall_detection_s')
        rec = m.get('recovery_s')
        title = (f'UAV(s) {m["lost"]} silent after t = {m["fault_t"]:.3f} s (red), detected '
                 f'{"?" if wd is None else f"{wd:.2f}"} s of wall time later (lockstep: the plant waits), '
                 f'dropped from the split (green)\npeak error {m.get("peak_error", float("nan")):.3f} m; back under '
                 f'{m.get("recovery_threshold", float("nan")):.3f} m {"never" if rec is None else f"{rec:.2f} s"} after the fault')
        ax[0].set_title(title, fontsize=9)
    fig.tight_layout()
    save(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_fault_report', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--out', type=Path, help='folder for fault.png / fault.json (default: next to the bag)')
    a = ap.parse_args(argv)
    run = load_run(a.bag)
    flight = flight_from_bag(a.bag)
    m = fault_metrics(run, flight)
    out = a.out or a.bag.parent
    out.mkdir(parents=True, exist_ok=True)
    plot(run, flight, m, out / 'fault.png')
    m.pop('_series')
    (out / 'fault.json').write_text(json.dumps(m, indent=1, default=str))
    print(json.dumps(m, indent=1, default=str))
    print(f'figure: {out / "fault.png"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
