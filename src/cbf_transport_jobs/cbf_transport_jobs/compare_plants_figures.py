"""The figures of ``compare_graph``: the paper's scenario on both plants (:func:`paper_figure`) and
the cases where they part ways (:func:`differ_figure`). PNG, matplotlib (Agg), from the runs'
``Flight`` (bags) and the contact times ``/plant/status`` reported."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cbf_transport_analysis.figures import UAV_COLORS, pyplot, save, zero_line

STYLE = {'rigid': dict(color='tab:blue', ls='-', lw=1.4), 'mujoco': dict(color='tab:red', ls='--', lw=1.4)}


def _legend(ax, **kw):
    ax.grid(alpha=0.3)
    ax.legend(loc=kw.pop('loc', 'best'), fontsize=7, **kw)


def paper_figure(results: list, path: Path) -> Path:
    """Five rows, both plants overlaid: tracking error, min h, min D, tensions, and how far the
    MuJoCo run is from the rigid one (x_L, q_i)."""
    by = {r.plant: r for r in results}
    fig, axes = pyplot().subplots(5, 1, figsize=(9.0, 12.0), sharex=True, layout='constrained')
    fig.suptitle("The paper's scenario through the graph on both plants (robust variant, CBF on)", fontsize=12)
    for plant, r in by.items():
        f, s = r.flight, STYLE[plant]
        name = 'rigid' if plant == 'rigid' else 'MuJoCo'
        m = r.metrics
        axes[0].plot(f.t, f.position_error, label=f'{name}: RMS >5 s {100 * m["position_rms"]:.2f} cm', **s)
        axes[1].plot(f.t, np.nanmin(f.h, axis=1), label=f'{name}: min {m["min_h"]:.4f}', **s)
        axes[2].plot(f.t, np.nanmin(f.D, axis=1), label=f'{name}: min {m["min_D"]:.3f} m', **s)
        for i in range(f.n):
            axes[3].plot(f.t, f.tension[:, i], color=UAV_COLORS[i], ls=s['ls'], lw=1.1,
                         label=f'$T_{i + 1}$' if plant == 'rigid' else None)
        axes[3].plot([], [], color='k', ls=s['ls'], label=f'{name}: min {m["min_tension"]:.2f} N, '
                     f'{m["slack_steps"]} slack steps' + ('' if plant == 'rigid' else
                                                          f', {int(r.status.get("contact_steps", 0))} contact steps'))
    a, b = by['rigid'].flight, by['mujoco'].flight
    k = min(a.steps, b.steps)
    axes[4].semilogy(a.t[:k], np.max(np.abs(a.x[:k] - b.x[:k]), axis=1) + 1e-16, color='k', lw=1.2,
                     label=r'$|x_L^{MuJoCo} - x_L^{rigid}|_\infty$ [m]')
    axes[4].semilogy(a.t[:k], np.max(np.abs(a.q[:k] - b.q[:k]), axis=(1, 2)) + 1e-16, color='tab:green', lw=1.2,
                     label=r'$\max_i |q_i^{MuJoCo} - q_i^{rigid}|_\infty$')
    axes[0].set_yscale('log')
    axes[4].set_ylim(bottom=1e-9)
    axes[0].axvspan(0.0, 5.0, color='0.92', lw=0, label='before 5 s: not in the RMS')
    axes[0].set_ylabel(r'$|x_L - x_L^d|$ [m]')
    axes[1].set_ylabel(r'$\min_i h_i$')
    axes[2].set_ylabel(r'$\min D$ [m]')
    axes[3].set_ylabel('tension [N]')
    axes[4].set_ylabel('MuJoCo - rigid')
    axes[4].set_xlabel('time t [s]')
    for ax, lab in ((axes[1], 'h = 0 (cone boundary)'), (axes[2], 'D = 0 (collision)'), (axes[3], 'T = 0')):
        zero_line(ax, lab)
    for ax in axes:
        _legend(ax, ncol=2 if ax is axes[3] else 1)
    return save(fig, path)


def _shade(ax, t: np.ndarray, flags: np.ndarray, color: str, label: str) -> None:
    """Light spans where ``flags`` (K,) is set."""
    if not np.any(flags):
        return
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.005
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(int), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[b - 1] + dt, color=color, alpha=0.18, lw=0, label=label if k == 0 else None)


def differ_figure(results: list, path: Path) -> Path:
    """One row per run (each case on both plants), three columns: the tensions (slack shaded;
    symlog axis when they pass 60 N), the separations D (MuJoCo contacts as red lines, the rigid model's D < 0 shaded:
    point UAVs passing through) and the cones h_i. Released cables are left out (NaN)."""
    rows = len(results)
    fig, axes = pyplot().subplots(rows, 3, figsize=(16.0, 2.55 * rows + 0.8), squeeze=False, layout='constrained')
    fig.suptitle('Where the plants part ways: rigid cables and point UAVs (blue titles) against '
                 'MuJoCo tendons and bodies (red titles)', fontsize=12)
    for row, r in enumerate(results):
        f = r.flight
        name = 'rigid' if r.plant == 'rigid' else 'MuJoCo'
        color = STYLE[r.plant]['color']
        ax = axes[row, 0]
        for i in range(f.n):
            ax.plot(f.t, f.tension[:, i], color=UAV_COLORS[i], lw=1.0, label=f'$T_{i + 1}$')
        _shade(ax, f.t, np.any(f.slack, axis=1), 'tab:orange', f'slack ({r.metrics["slack_steps"]} steps)')
        wide = np.nanmax(np.abs(f.tension)) > 60.0
        if wide:
            ax.set_yscale('symlog', linthresh=10.0)
        zero_line(ax, f'T = 0 (min {np.nanmin(f.tension):.1f} N)')
        ax.set_ylabel(f'{name}\ntension [N]' + (' (symlog)' if wide else ''), color=color)
        ax.set_title(f'{r.case.title}: {name}', fontsize=9, color=color, loc='left')
        ax = axes[row, 1]
        for k, (i, j) in enumerate(f.pairs):
            ax.plot(f.t, f.D[:, k], color=UAV_COLORS[k % len(UAV_COLORS)], lw=1.0, label=f'$D_{{{i}{j}}}$')
        zero_line(ax, 'D = 0')
        if r.contact_times.size:
            for k, tc in enumerate(r.contact_times[:200]):
                ax.axvline(tc, color='tab:red', lw=1.0, alpha=0.6,
                           label=f'contact ({r.contact_times.size} steps)' if k == 0 else None)
        if r.plant == 'rigid' and r.metrics['pass_through_steps']:
            _shade(ax, f.t, np.any(f.D < 0.0, axis=1), 'tab:red',
                   f'D < 0: pass through ({r.metrics["pass_through_steps"]} steps)')
        ax.set_ylabel('D [m]')
        ax = axes[row, 2]
        for i in range(f.n):
            ax.plot(f.t, f.h[:, i], color=UAV_COLORS[i], lw=1.0, label=f'$h_{i + 1}$')
        zero_line(ax, 'h = 0')
        ax.set_ylabel(r'$h_i$')
        for c in range(3):
            _legend(axes[row, c], ncol=3 if f.n > 3 or c == 1 else 2)
    for c in range(3):
        axes[-1, c].set_xlabel('time t [s]')
    return save(fig, path, dpi=90)
