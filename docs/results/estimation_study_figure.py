"""The figures of docs/results/estimation_study.md from cbf_sweep tables (one row of panels per
table: min h and the RMS tracking error per case, the paper's CBF beside the robust margin):
python3 docs/results/estimation_study_figure.py OUT.png 'TITLE' out/estimation_study/sweep.csv [...]"""
import csv
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

KEYS = ['sensors.position_noise', 'sensors.attitude_noise', 'sensors.latency', 'actuators.lag']
UNIT = {'sensors.position_noise': (1e3, '{:.0f} mm'), 'sensors.attitude_noise': (57.2958, '{:.1f} deg'),
        'sensors.latency': (1e3, '{:.0f} ms'), 'actuators.lag': (1e3, 'lag {:.0f} ms')}

out, title, tables = sys.argv[1], sys.argv[2], sys.argv[3:]
fig, axes = plt.subplots(2, len(tables), figsize=(6.5 * len(tables) if len(tables) > 1 else 13, 7.5),
                         sharex='col', squeeze=False)
for col, path in enumerate(tables):
    rows = list(csv.DictReader(open(path)))
    keys = [k for k in KEYS if k in rows[0]]
    cases = sorted({tuple(r[k] for k in keys) for r in rows}, key=lambda c: tuple(float(x) for x in c))
    label = [', '.join(UNIT[k][1].format(float(v) * UNIT[k][0]) for k, v in zip(keys, c)) for c in cases]
    get = {(tuple(r[k] for k in keys), r['controller.cbf.robust.enabled'] == 'True'): r for r in rows}
    ax1, ax2 = axes[0, col], axes[1, col]
    x = range(len(cases))
    for robust, name, color in [(False, "paper's CBF on the estimates", 'tab:red'), (True, 'robust margin', 'tab:blue')]:
        xs = [i + (0.2 if robust else -0.2) for i in x]
        ax1.bar(xs, [float(get[(c, robust)]['min_h']) for c in cases], 0.4, color=color, label=name)
        ax2.bar(xs, [100 * float(get[(c, robust)]['position_rms']) for c in cases], 0.4, color=color, label=name)
    ax1.axhline(0.0, color='k', lw=0.8)
    ax1.set_title(path.split('/')[-2], fontsize=9)
    ax2.set_xticks(list(x), label, rotation=60, ha='right', fontsize=7)
    if col == 0:
        ax1.set_ylabel('min h (below 0: a cable left its cone)')
        ax2.set_ylabel('RMS tracking error after 5 s [cm]')
        ax1.legend(loc='lower left', fontsize=8)
fig.suptitle(title)
fig.tight_layout()
fig.savefig(out, dpi=110)
print(f'wrote {out}')
