"""The figure of docs/results/estimation_study.md from a cbf_sweep table:
python3 docs/results/estimation_study_figure.py out/estimation_study/sweep.csv docs/results/estimation_study.png"""
import csv
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

KEYS = ['sensors.position_noise', 'sensors.attitude_noise', 'sensors.latency', 'actuators.lag']
rows = list(csv.DictReader(open(sys.argv[1])))
cases = sorted({tuple(r[k] for k in KEYS) for r in rows}, key=lambda c: tuple(float(x) for x in c))
label = [f'{float(p)*1e3:.0f} mm, {float(a)*57.2958:.1f} deg\n{float(lat)*1e3:.0f} ms, lag {float(g)*1e3:.0f} ms'
         for p, a, lat, g in cases]
get = {(tuple(r[k] for k in KEYS), r['controller.cbf.robust.enabled'] == 'True'): r for r in rows}
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(13, 7.5), sharex=True)
x = range(len(cases))
for off, (name, color) in enumerate([("paper's CBF on the estimates", 'tab:red'), ('robust margin', 'tab:blue')]):
    robust = off == 1
    xs = [i + (0.2 if robust else -0.2) for i in x]
    ax1.bar(xs, [float(get[(c, robust)]['min_h']) for c in cases], 0.4, color=color, label=name)
    ax2.bar(xs, [100 * float(get[(c, robust)]['position_rms']) for c in cases], 0.4, color=color, label=name)
ax1.axhline(0.0, color='k', lw=0.8)
ax1.set_ylabel('min h (below 0: a cable left its cone)')
ax1.set_title('The lab profile varied (noise, latency, motor lag; the estimator models a 30 ms lag): '
              'paper scenario, 3 UAVs, in process')
ax1.legend(loc='lower left')
ax2.set_ylabel('RMS tracking error after 5 s [cm]')
ax2.set_xticks(list(x), label, rotation=60, ha='right', fontsize=7)
ax2.set_xlabel('position noise, attitude noise, latency, motor lag')
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=110)
