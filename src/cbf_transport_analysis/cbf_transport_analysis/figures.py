"""The figures of one or more runs (:class:`flight.Flight`), side by side or overlaid: the paper's
figures 5-10 (position, attitude, D_23, h_i), every pair's D, the cables' angle from the
vertical against theta_c, the tensions and the tracking error. PNG, matplotlib (Agg)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cbf_transport_common.geometry import roll_pitch_yaw

from .run_arrays import Flight

UAV_COLORS = ['tab:blue', 'tab:orange', 'tab:green', 'tab:red', 'tab:purple', 'tab:brown']
RUN_COLORS = ['tab:blue', 'tab:red', 'tab:green', 'tab:purple']
RUN_STYLES = ['-', '--', '-.', ':']


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (files only, no display)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot
    return matplotlib.pyplot


def _columns(n_rows: int, runs: list[Flight], title: str, row_height: float = 2.1):
    fig, axes = pyplot().subplots(n_rows, len(runs), figsize=(5.8 * len(runs) + 0.6, row_height * n_rows + 1.0),
                               sharex=True, sharey='row', squeeze=False, layout='constrained')
    fig.suptitle(title, fontsize=13)
    for c, r in enumerate(runs):
        axes[0, c].set_title(r.label, fontsize=11)
        axes[-1, c].set_xlabel('time t [s]')
    return fig, axes


def zero_line(ax, label: str, y: float = 0.0):
    """A limit line, and a light red band beyond it when the data go there (violation)."""
    ax.axhline(y, color='k', lw=1.0, ls='--', label=label)
    lo, hi = ax.get_ylim()
    if lo < y:
        ax.axhspan(lo, y, color='tab:red', alpha=0.07, lw=0)
        ax.set_ylim(lo, hi)


def save(fig, path: Path, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG at ``path`` and close it; returns ``path``."""
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def _save(fig, out: Path, name: str, files: list[Path]) -> None:
    files.append(save(fig, out / name))


def _rpy(R: np.ndarray) -> np.ndarray:
    out = np.full((len(R), 3), np.nan)
    ok = np.all(np.isfinite(R.reshape(len(R), -1)), axis=1)
    if np.any(ok):
        out[ok] = np.array([roll_pitch_yaw(r) for r in R[ok]])
    return out


def _unwrap_deg(a: np.ndarray) -> np.ndarray:
    out = np.full(a.shape, np.nan)
    ok = np.isfinite(a)
    out[ok] = np.degrees(np.unwrap(a[ok]))
    return out


def _per_cable(runs: list[Flight], out: Path, files: list[Path], name: str, title: str, series,
               symbol: str, limit: str, ylabel: str) -> None:
    """One column per run of ``series(run)`` (K, N), a line per cable, and the limit 0."""
    fig, axes = _columns(1, runs, title, row_height=3.2)
    for c, r in enumerate(runs):
        ax = axes[0, c]
        y = series(r)
        for i in range(r.n):
            ax.plot(r.t, y[:, i], lw=1.3, color=UAV_COLORS[i % len(UAV_COLORS)], label=f'${symbol}_{i + 1}$')
        zero_line(ax, limit)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    _save(fig, out, name, files)


def tilt_deg(f: Flight) -> np.ndarray:
    """(K, N) angle of each cable from the vertical [deg]."""
    return np.degrees(np.arccos(np.clip(f.q[:, :, 2], -1.0, 1.0)))


def make_figures(runs: list[Flight], out: Path, window_start: float = 5.0,
                 cone_half_angle: float | None = None) -> list[Path]:
    """Write the PNG figures of ``runs`` into ``out``; returns their paths. ``cone_half_angle``
    [rad] draws theta_c on the tilt figure (default: from h and q of the first run)."""
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []

    fig, axes = _columns(3, runs, 'Payload position against the reference (paper figs. 5-6)')
    for c, r in enumerate(runs):
        for k, axis in enumerate('xyz'):
            ax = axes[k, c]
            ax.plot(r.t, r.x[:, k], color='tab:blue', lw=1.4, label=f'${axis}_L$')
            ax.plot(r.t, r.x_ref[:, k], color='k', lw=1.0, ls='--', label=f'${axis}_L^d$ (reference)')
            ax.set_ylabel(f'{axis} [m]')
            ax.grid(alpha=0.3)
            ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'position.png', files)

    fig, axes = _columns(3, runs, 'Payload attitude against the reference (paper figs. 7-8)')
    for c, r in enumerate(runs):
        rpy, rpy_ref = _rpy(r.R), _rpy(r.R_ref)
        for k, name in enumerate(('roll', 'pitch', 'yaw')):
            ax = axes[k, c]
            ax.plot(r.t, _unwrap_deg(rpy[:, k]), color='tab:blue', lw=1.4, label=name)
            ax.plot(r.t, _unwrap_deg(rpy_ref[:, k]), color='k', lw=1.0, ls='--', label=f'{name} reference')
            ax.set_ylabel(f'{name} [deg]')
            ax.grid(alpha=0.3)
            ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'attitude.png', files)

    fig, axes = pyplot().subplots(2, 1, figsize=(8.5, 5.6), sharex=True, layout='constrained')
    fig.suptitle('Payload tracking error (the metrics use the white part)', fontsize=13)
    for c, r in enumerate(runs):
        col, ls = RUN_COLORS[c % len(RUN_COLORS)], RUN_STYLES[c % len(RUN_STYLES)]
        axes[0].plot(r.t, r.position_error, color=col, ls=ls, lw=1.3, label=r.label)
        axes[1].plot(r.t, np.degrees(r.attitude_error), color=col, ls=ls, lw=1.3, label=r.label)
    t0 = min(float(r.t[0]) for r in runs)
    for k, ax in enumerate(axes):
        if window_start > t0:
            ax.axvspan(t0, window_start, color='0.9', lw=0,
                       label=None if k else f'before t = {window_start:g} s: not in RMS/max')
        ax.grid(alpha=0.3, which='both')
        ax.set_yscale('log')
    axes[0].set_ylabel(r'$|x_L - x_L^d|$ [m] (log)')
    axes[1].set_ylabel('attitude error angle [deg] (log)')
    axes[1].set_xlabel('time t [s]')
    axes[0].legend(loc='best', fontsize=8)
    _save(fig, out, 'tracking_error.png', files)

    fig, ax = pyplot().subplots(figsize=(8.5, 4.0), layout='constrained')
    ax.set_title('Separation D between UAV 2 and UAV 3 (paper fig. 9)', fontsize=12)
    for c, r in enumerate(runs):
        if (2, 3) not in r.pairs:
            continue
        d = r.D[:, r.pairs.index((2, 3))]
        col, ls = RUN_COLORS[c % len(RUN_COLORS)], RUN_STYLES[c % len(RUN_STYLES)]
        ax.plot(r.t, d, color=col, ls=ls, lw=1.4, label=r.label)
        k = int(np.nanargmin(d))
        ax.plot(r.t[k], d[k], 'o', color=col, ms=5, label=f'min {d[k]:.3f} m at t = {r.t[k]:.2f} s')
    zero_line(ax, 'D = 0 (collision below)')
    ax.set_xlabel('time t [s]')
    ax.set_ylabel(r'$D_{23}$ [m]')
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'separation_23.png', files)

    fig, axes = _columns(1, runs, 'Separation D of every UAV pair (section 4.1)', row_height=3.2)
    for c, r in enumerate(runs):
        ax = axes[0, c]
        for k, (i, j) in enumerate(r.pairs):
            ax.plot(r.t, r.D[:, k], lw=1.3, color=UAV_COLORS[k % len(UAV_COLORS)], label=f'$D_{{{i}{j}}}$')
        zero_line(ax, 'D = 0')
        ax.set_ylabel('D [m]')
        ax.grid(alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    _save(fig, out, 'separations.png', files)

    _per_cable(runs, out, files, 'barrier.png', r'Conic barrier $h_i = q_i \cdot e_3 - \cos\theta_c$ of '
               'every cable (paper fig. 10)', lambda r: r.h, 'h', 'h = 0 (cone boundary)', r'$h_i$ [-]')

    if cone_half_angle is None and runs[0].steps:
        r = runs[0]
        cone_half_angle = float(np.arccos(np.clip(r.q[0, 0, 2] - r.h[0, 0], -1, 1)))
    fig, axes = _columns(1, runs, r'Angle of each cable from the vertical against the cone $\theta_c$',
                         row_height=3.4)
    lim = math.degrees(cone_half_angle)
    top = 1.05 * max([lim * 1.2] + [float(np.nanmax(tilt_deg(r))) for r in runs if r.steps])
    for c, r in enumerate(runs):
        ax = axes[0, c]
        tilt = tilt_deg(r)
        for i in range(r.n):
            ax.plot(r.t, tilt[:, i], lw=1.2, color=UAV_COLORS[i % len(UAV_COLORS)],
                    label=f'cable {i + 1} (max {np.nanmax(tilt[:, i]):.1f} deg)')
        ax.axhline(lim, color='k', lw=1.2, ls='--', label=rf'$\theta_c$ = {lim:.2f} deg')
        ax.axhspan(lim, top, color='tab:red', alpha=0.08, lw=0, label='outside the cone')
        ax.set_ylim(0.0, top)
        ax.set_ylabel('angle from vertical [deg]')
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    _save(fig, out, 'cable_angles.png', files)

    _per_cable(runs, out, files, 'tensions.png', 'Cable tensions', lambda r: r.tension, 'T',
               'T = 0 (slack below)', r'tension $T_i$ [N]')
    return files
