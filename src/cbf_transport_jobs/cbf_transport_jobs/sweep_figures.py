"""Summary figures of a sweep table (``sweep.py``): outcome against each swept key, heat maps.

* ``sweep_<key>.png`` per swept key: success rate, worst (solid) and median (dashed) min h,
  min D [m] and position RMS after the window start [m], against the key's value,
  with and without the CBF (aggregated over every other key and the seeds);
* with two or more swept keys, ``heat_<metric>.png``: the metric over the first two keys (x, y),
  one column per CBF setting, one row per value of the third key when it has at most 4 values
  (aggregated over it otherwise): success rate, worst min D, worst min h, median RMS.

Keys with more than 8 distinct numeric values (random samples) are binned into 8 quantile bins,
shown at the bins' medians.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cbf_transport_analysis.figures import pyplot, save

MAX_LEVELS = 8


def _levels(df, key: str):
    """(series of level labels for every row, ordered unique levels) of ``key``."""
    import pandas as pd
    col = df[key]
    numeric = pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col)
    if numeric and col.nunique() > MAX_LEVELS:
        bins = pd.qcut(col, MAX_LEVELS, duplicates='drop')
        centers = col.groupby(bins, observed=True).median()
        lab = bins.map(lambda b: float(centers[b])).astype(float)
        return lab, sorted(lab.unique())
    if numeric:
        return col.astype(float), sorted(col.astype(float).unique())
    lab = col.astype(str)
    return lab, list(dict.fromkeys(lab))


def _tick(v) -> str:
    return f'{v:.3g}' if isinstance(v, float) else str(v)


def _cbf_groups(df):
    return [(v, 'CBF on' if v else 'CBF off') for v in (True, False) if v in set(df['cbf'])]


def per_key(df, key: str, path: Path) -> Path:
    plt = pyplot()
    lab, levels = _levels(df, key)
    numeric = all(isinstance(v, float) for v in levels)
    x = levels if numeric else list(range(len(levels)))
    fig, axs = plt.subplots(1, 4, figsize=(16, 3.6))
    colors = {True: 'tab:blue', False: 'tab:red'}
    for on, name in _cbf_groups(df):
        sub = df[df['cbf'] == on]
        g = sub.groupby(lab[sub.index])
        get = lambda col, how: [getattr(g[col], how)().get(v, np.nan) for v in levels]  # noqa: E731
        c = colors[on]
        axs[0].plot(x, get('success', 'mean'), 'o-', color=c, label=name)
        axs[1].plot(x, get('min_h', 'min'), 'o-', color=c, label=f'{name}: worst')
        axs[1].plot(x, get('min_h', 'median'), 's--', color=c, alpha=0.6, label=f'{name}: median')
        axs[2].plot(x, get('min_D', 'min'), 'o-', color=c, label=f'{name}: worst')
        axs[2].plot(x, get('min_D', 'median'), 's--', color=c, alpha=0.6, label=f'{name}: median')
        axs[3].plot(x, get('position_rms', 'max'), 'o-', color=c, label=f'{name}: worst')
        axs[3].plot(x, get('position_rms', 'median'), 's--', color=c, alpha=0.6, label=f'{name}: median')
    axs[0].set_ylim(-0.05, 1.05)
    axs[0].set_ylabel('success rate')
    axs[1].axhline(0.0, color='k', lw=0.8)
    axs[1].set_ylabel('min h (cone: h >= 0)')
    axs[2].axhline(0.0, color='k', lw=0.8)
    axs[2].set_ylabel('min D [m] (contact: D < 0)')
    axs[3].set_yscale('log')
    axs[3].set_ylabel('position RMS after window [m]')
    for ax in axs:
        ax.set_xlabel(key)
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(x, [str(v) for v in levels])
    axs[0].legend(fontsize=8)
    axs[3].legend(fontsize=7)
    fig.suptitle(f'{len(df)} runs against {key} (other keys and seeds pooled)')
    fig.tight_layout()
    return save(fig, path)


HEAT = (  # (column, aggregation, title, colour map, centre at 0)
    ('success', 'mean', 'success rate', 'RdYlGn', False),
    ('min_D', 'min', 'worst min D [m] (< 0: UAVs in contact)', 'RdBu', True),
    ('min_h', 'min', 'worst min h (< 0: cable out of its cone)', 'RdBu', True),
    ('position_rms', 'median', 'median position RMS [m]', 'viridis_r', False),
)


def heatmap(df, xkey: str, ykey: str, column: str, how: str, title: str, cmap: str, centre: bool,
            path: Path, facet: str | None = None) -> Path:
    plt = pyplot()
    from matplotlib.colors import CenteredNorm, LogNorm, Normalize
    xl, xs = _levels(df, xkey)
    yl, ys = _levels(df, ykey)
    if facet is not None:
        fl, fs = _levels(df, facet)
    else:
        fl, fs = None, [None]
    groups = _cbf_groups(df)
    grids = {}
    for fv in fs:
        for on, _ in groups:
            m = (df['cbf'] == on) if fv is None else (df['cbf'] == on) & (fl == fv)
            sub = df[m]
            agg = getattr(sub.groupby([xl[sub.index], yl[sub.index]])[column], how)()
            grids[(fv, on)] = np.array([[agg.get((x, y), np.nan) for x in xs] for y in ys], dtype=float)
    allv = np.concatenate([g.ravel() for g in grids.values()])
    allv = allv[np.isfinite(allv)]
    if column == 'success':
        norm = Normalize(0.0, 1.0)
    elif centre and allv.size:
        norm = CenteredNorm(0.0, max(float(np.max(np.abs(allv))), 1e-3))
    elif allv.size and allv.min() > 0:
        norm = LogNorm(allv.min(), max(allv.max(), allv.min() * 1.01))
    else:
        norm = Normalize()
    nr, nc = len(fs), len(groups)
    fig, axs = plt.subplots(nr, nc, figsize=(4.2 * nc + 1.2, 3.2 * nr + 0.6), squeeze=False,
                            layout='constrained')
    im = None
    for r, fv in enumerate(fs):
        for c, (on, name) in enumerate(groups):
            ax = axs[r][c]
            g = grids[(fv, on)]
            im = ax.imshow(g, origin='lower', aspect='auto', cmap=cmap, norm=norm)
            for (i, j), v in np.ndenumerate(g):
                if np.isfinite(v):
                    txt = f'{v:.2f}' if column == 'success' else (f'{v:.3g}' if abs(v) < 100 else f'{v:.0f}')
                    ax.text(j, i, txt, ha='center', va='center', fontsize=7)
            ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], fontsize=8)
            ax.set_yticks(range(len(ys)), [_tick(v) for v in ys], fontsize=8)
            ax.set_xlabel(xkey)
            ax.set_ylabel(ykey)
            ax.set_title(name if fv is None else f'{name}, {facet} = {_tick(fv)}', fontsize=9)
    fig.colorbar(im, ax=axs, shrink=0.8)
    fig.suptitle(title + ('' if facet is None else f' (rows: {facet})'), fontsize=10)
    return save(fig, path)


def write_figures(df, keys: list[str], out: Path) -> list[Path]:
    """Every figure of the module docstring for the table ``df`` swept over ``keys``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [per_key(df, k, out / f'sweep_{k.replace(".", "_")}.png') for k in keys]
    if len(keys) >= 2:
        facet = keys[2] if len(keys) >= 3 and df[keys[2]].nunique() <= 4 else None
        for column, how, title, cmap, centre in HEAT:
            paths.append(heatmap(df, keys[0], keys[1], column, how, title, cmap, centre,
                                 out / f'heat_{column}.png', facet))
    return paths
