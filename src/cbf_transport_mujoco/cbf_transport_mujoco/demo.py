"""Figures of the two scenarios of ``scenarios.py``: what the MuJoCo plant models that the rigid one does not.

    python -m cbf_transport_mujoco.demo --out DIR

Writes ``DIR/mujoco_slack.png`` (cable 1's tension in both plants and its MuJoCo length while
UAV 1 is pushed down and caught again) and ``DIR/mujoco_contact.png`` (the horizontal distance
of UAVs 2 and 3 in both plants while they are pushed together, against the UAV diameter), and
prints one line per figure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .scenarios import slack_and_catch, squeeze


def slack_figure(path: Path) -> str:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    r = slack_and_catch()
    l1 = r.mj.system.cable_length[0]
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a.plot(r.t, r.ref_tension[:, 0], label='project plant (rigid cable)', color='tab:red')
    a.plot(r.t, r.mj_tension[:, 0], label='MuJoCo plant (tendon limit)', color='tab:blue')
    a.axhline(0.0, color='k', lw=0.5)
    a.axvspan(0.1, 0.2, color='0.9', label='UAV 1 pushed down (10 N)')
    peak = int(np.argmax(r.mj_tension[:, 0]))
    a.set_ylim(-4.0, 16.0)
    a.annotate(f'snap as the cable is caught: {r.mj_tension[peak, 0]:.0f} N', xy=(r.t[peak], 16.0),
               xytext=(r.t[peak] + 0.08, 13.0), fontsize=8, arrowprops={'arrowstyle': '->'})
    a.set_ylabel('cable 1 tension [N]')
    a.legend(loc='lower right', fontsize=8)
    b.plot(r.t, (r.mj_length[:, 0] - l1) * 1e3, color='tab:blue')
    b.axvspan(0.1, 0.2, color='0.9')
    b.set_ylabel('MuJoCo |x_1 - a_1| - l_1 [mm]')
    b.set_xlabel('t [s]')
    fig.suptitle('A cable goes slack and is caught again')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    k = np.flatnonzero(r.mj_slack[:, 0])
    return (f'{path}: cable 1 slack from t = {r.t[k[0]]:.3f} to {r.t[k[-1]]:.3f} s in MuJoCo (tension 0, up to '
            f'{1e3 * (l1 - np.min(r.mj_length[:, 0])):.1f} mm shorter than l_1; caught with a '
            f'{np.max(r.mj_tension[:, 0]):.0f} N snap); rigid model down to {np.min(r.ref_tension[:, 0]):.2f} N')


def contact_figure(path: Path) -> str:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    r = squeeze()
    s = r.mj.system.uav_size
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(r.t, r.ref_gap, label='project plant (point masses)', color='tab:red')
    ax.plot(r.t, r.mj_gap, label='MuJoCo plant (cylinders)', color='tab:blue')
    ax.axhline(s, color='k', ls='--', lw=0.8, label=f'UAV diameter s = {s:g} m')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('horizontal distance UAV 2 - UAV 3 [m]')
    ax.set_title('UAVs 2 and 3 pushed together (3 N each)')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return (f'{path}: MuJoCo closest {np.min(r.mj_gap):.4f} m (contact in {r.mj.contact_steps} steps, '
            f'deepest {1e3 * r.mj.max_penetration:.1f} mm); rigid model closest {np.min(r.ref_gap):.4f} m')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_mujoco_demo', description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', type=Path, required=True, help='folder for the PNG files')
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    print(slack_figure(a.out / 'mujoco_slack.png'))
    print(contact_figure(a.out / 'mujoco_contact.png'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
