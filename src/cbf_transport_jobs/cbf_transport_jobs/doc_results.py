"""``cbf_docs``: the numbers the docs print, computed by the code that gives them.

Every block of results in a doc sits between ``<!-- results: NAME -->`` and ``<!-- /results -->``;
NAME is a key of :data:`RESULTS`, whose function computes the block from runs of the scenario
files (in process: the same numbers as the graph in lockstep, which
``tests/ros/test_graph_equals_reference.py`` shows for the full 20 s, and the fault scenario bit for
bit). ``cbf_docs --check`` exits 1 naming each block that differs from what the code gives now
(the suite runs it, so the docs and the code cannot drift apart); ``cbf_docs --write`` rewrites
the blocks; ``cbf_docs NAME`` prints one. All of them take about a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

from cbf_transport_analysis.metrics import fmt, markdown_table, metrics_table

MUJOCO = {'launch': {'plant': {'package': 'cbf_transport_mujoco', 'executable': 'mujoco_plant'}}}
BLOCK = re.compile(r'(<!-- results: (\w+) -->\n)(.*?)(<!-- /results -->)', re.S)


def root() -> Path:
    from cbf_transport_scenario.options import default_config
    return default_config().parent.parent


@functools.lru_cache(maxsize=None)
def _run(config: str, overrides: str):
    """One in-process run (cached: several blocks share runs); ``overrides`` as JSON."""
    from cbf_transport_inprocess import closed_loop
    cfg = closed_loop.load(root() / 'config' / config, json.loads(overrides))
    res = closed_loop.run(cfg)
    return res, res.metrics(), cfg


def run(config: str = 'paper.yaml', **over):
    return _run(config, json.dumps(over, sort_keys=True))


def _sign(x: float, nd: int = 4) -> str:
    return f'{x:+.{nd}f}'


def _worst_cable(res, m) -> str:
    i = int(np.nanargmin(m['min_h_per_cable']))
    angle = math.degrees(math.acos(min(1.0, max(-1.0, float(np.nanmin(res.q[:, i, 2]))))))
    return f'cable {i + 1} at {angle:.1f} deg'


def headline() -> str:
    """The paper's scenario with and without the CBF (README's first table)."""
    (on, a, cfg), (off, b, _) = run(), run(controller={'cbf': {'enabled': False}})
    cone = math.degrees(cfg.system.cone_half_angle)
    pairs = ', '.join(a['min_D_per_pair'])

    def h(res, m):
        return f'**{_sign(m["min_h"])}**' + (f' ({_worst_cable(res, m)}; the cone is {cone:.2f} deg)'
                                             if m['min_h'] < 0 else '')
    w = a['window_start']
    rows = [('min h_i (cone: h >= 0)', h(on, a), h(off, b)),
            (f'min D ({pairs})', *(', '.join(fmt(v) for v in m['min_D_per_pair'].values()) + ' m' for m in (a, b))),
            (f'RMS / max position error after {w:g} s',
             *(f'{100 * m["position_rms"]:.2f} / {100 * m["position_max"]:.2f} cm' for m in (a, b))),
            (f'RMS / max attitude error after {w:g} s',
             *(f'{m["attitude_rms_deg"]:.2f} / {m["attitude_max_deg"]:.2f} deg' for m in (a, b))),
            ('min tension, slack-cable steps', *(f'{m["min_tension"]:.2f} N, {m["slack_steps"]}' for m in (a, b))),
            (f'steps with the CBF active (of {a["steps"]})', f'{a["cbf_active_steps"]} ({a["relaxed_steps"]} with the '
                                                             'row relaxed)', '-')]
    exit_t = b['first_cone_exit_time']
    lines = [markdown_table(['metric', 'with CBF', 'without CBF'], rows), '', f'Without the CBF the minimum-norm split asks for cable directions the cone does not allow, '
                  f'and the cables follow them out ({_worst_cable(off, b)}; the first leaves its cone at '
                  f't = {exit_t:.2f} s); with it every UAV\'s filter holds its own cable inside, at the price of '
                  f'{100 * (a["position_rms"] - b["position_rms"]):.2f} cm of RMS tracking.']
    return '\n'.join(lines)


def matrix() -> str:
    """Both variants with and without the CBF on both starts, and the constrained split (README;
    ``cbf_results`` runs the same through the graph)."""
    from .results_matrix import MATRIX
    rows = []
    for variant, split, cbf, start in MATRIX:
        _, m, _ = run(controller={'variant': variant, 'cbf': {'enabled': cbf}, 'split': {'mode': split}},
                      trajectory={'start': start})
        rows.append(dict(m, variant=variant, split=split, start=start))
    return metrics_table(rows, first=('variant', 'split', 'cbf', 'start'))


def collision() -> str:
    """Where the team first collides without the CBF, and what the CBF does there (README)."""
    import tempfile

    from .collision_study import STUDIES, run_study
    with tempfile.TemporaryDirectory(prefix='cbf_docs_collision_') as tmp:
        rows = run_study(str(root() / 'config' / 'paper.yaml'), list(STUDIES), None, Path(tmp), workers=2)
    cells = []
    for section, key, label, _ in STUDIES.values():
        k = f'{section}.{key}'
        off = sorted((r for r in rows if r['key'] == k and not r['cbf']), key=lambda r: r['value'])
        hit = next((r for r in off if r['min_D'] < 0), None)
        if hit is None:
            cells.append([f'{label}: no collision up to {off[-1]["value"]:g}', '-'])
            continue
        on = next(r for r in rows if r['key'] == k and r['cbf'] and r['value'] == hit['value'])
        cells.append([f'{label.split(" (")[0]} {hit["value"]:g} (min D {hit["min_D"]:+.3f} m)',
                      f'min D {on["min_D"]:.3f} m, min h {_sign(on["min_h"])}'])
    with_cbf = [r for r in rows if r['cbf']]
    lines = [markdown_table(['without the CBF the UAVs first collide at', 'with the CBF'], cells), '', f'With the CBF no run of the {len(rows)} collides: min D stays at or above '
                  f'{min(r["min_D"] for r in with_cbf):.2f} m everywhere, and the cones hold to within '
                  f'{-min(r["min_h"] for r in with_cbf):.3f} (min h {_sign(min(r["min_h"] for r in with_cbf))}).']
    return '\n'.join(lines)


def paths() -> str:
    """Every path type flown in process with the default controller (README)."""
    from cbf_transport_control.path_feasibility import FeasibilityLimits, peak_usage

    from .path_figures import EXAMPLES
    cells = []
    for kind, config in EXAMPLES.items():
        _, m, cfg = run(config)
        use = peak_usage(cfg['trajectory'], FeasibilityLimits.from_params(cfg.system, cfg['controller']))
        a = use['horizontal acceleration']
        cells.append([kind, f'`ros2_ws/cbf run cbf_reference --config config/{config}`',
                      f'{100 * m["position_rms"]:.2f} / {100 * m["position_max"]:.2f}', _sign(m['min_h']),
                      f'{a.value / a.limit:.2f} of {a.limit:.2f} m/s^2'])
    return markdown_table(['type', 'command', 'RMS / max error [cm]', 'min h',
                           'share of the horizontal acceleration limit'], cells)


def live() -> str:
    """The live switch in process: the answers ``cbf_send_path`` prints, and the run's numbers."""
    from cbf_transport_inprocess import closed_loop

    from .live_figure import SCENARIO, requests
    from .path_client import describe
    cfg = closed_loop.load(root() / 'config' / SCENARIO)
    res = closed_loop.run(cfg, live=requests(root() / 'config'))
    m = res.metrics()
    # the plant time at which a real-time allocator answers a rejected path depends on the machine
    # (the doc says so): shown as ``...``, what a reader's run matches
    out = ['```text'] + [f'[send_path] {_machine_time(describe(a), a)}' for a in res.path_answers] + ['```', '']
    out.append(f'In process: RMS {100 * m["position_rms"]:.2f} cm after {m["window_start"]:g} s (max '
               f'{100 * m["position_max"]:.2f} cm), min h {_sign(m["min_h"])}, {m["slack_steps"]} slack steps.')
    return '\n'.join(out)


def _machine_time(text: str, answer) -> str:
    return text if answer.accepted else re.sub(r'at plant t = [0-9.]+ s', 'at plant t = ... s', text, count=1)


def fault() -> str:
    """The 4-UAV fault scenario: what losing UAV 2 does (README; ``cbf_fault_report`` of its bag)."""
    from cbf_transport_analysis.fault_report import fault_summary
    res, m, cfg = run('paper_4uav_fault.yaml')
    s = fault_summary(res)
    after = ', '.join(f'{v:+.4f}' for v in s['min_h_after'].values())
    return (f'UAV 2 answers its last team state at t = {s["last_command_t"]:.3f} s and is marked lost and dropped '
            f'from the split at t = {s["lost_t"]:.3f} s (in the graph after `faults.lockstep_timeout` = '
            f'{cfg["faults"].lockstep_timeout:g} s of wall time); the payload error, {100 * s["pre_rms"]:.1f} cm RMS '
            f'before the fault, peaks at {100 * s["peak_error"]:.1f} cm at t = {s["peak_t"]:.2f} s and is back under '
            f'{100 * s["recovery_threshold"]:.1f} cm (2 x the pre-fault RMS) {s["recovery_s"]:.1f} s after the fault; '
            f'the survivors\' min h_i {after}, min D {s["min_D"]:.2f} m, {m["slack_steps"]} slack steps (the '
            f'constrained split keeps every tension at or above {m["min_tension"]:.2f} N; the released cable is '
            'left out of the metrics).')


def lab() -> str:
    """The paper's scenario on what a lab team measures (config/paper_lab.yaml), in process: with the
    robust margin, with the paper's CBF on the same estimates, without the CBF, and three times the
    lab's noise; the same controllers on exact states for comparison (README)."""
    noisy = {'sensors': {'position_noise': 0.003, 'attitude_noise': 0.026}}
    plain = {'controller': {'cbf': {'robust': {'enabled': False}}}}
    cases = [('exact states (config/paper.yaml)', 'paper.yaml', {}),
             ('lab profile, robust margin (config/paper_lab.yaml)', 'paper_lab.yaml', {}),
             ("lab profile, the paper's CBF on the estimates", 'paper_lab.yaml', plain),
             ('lab profile, no CBF', 'paper_lab.yaml', {'controller': {'cbf': {'enabled': False}}}),
             ('3 x the noise, robust margin', 'paper_lab.yaml', noisy),
             ("3 x the noise, the paper's CBF", 'paper_lab.yaml', _merge(noisy, plain))]
    cells = []
    for name, config, over in cases:
        _, m, _ = run(config, **over)
        e = m.get('estimation')
        est = (f'{1000 * e["x_L"]["rms"]:.2f}, {e["R_L_deg"]["rms"]:.2f}, {e["q"]["rms"]:.4f}, '
               f'{e["omega"]["rms"]:.3f}' if e else '- (exact)')
        cells.append([name, _sign(m['min_h']), f'{m["min_D"]:.3f}',
                      f'{100 * m["position_rms"]:.2f} / {100 * m["position_max"]:.2f}', m['slack_steps'],
                      f'{m["cbf_active_steps"]} ({m["relaxed_steps"]})', est])
    return markdown_table(['run', 'min h', 'min D [m]', 'RMS / max >5 s [cm]', 'slack steps', 'CBF active (relaxed)',
                           'estimate RMS: x_L [mm], R_L [deg], q_i, omega_i [rad/s]'], cells)


def _mujoco_cases():
    from .compare_plants import CASES
    out = []
    for case in CASES:
        for plant, over in (('rigid', {}), ('mujoco', MUJOCO)):
            res, m, _ = run(case.config, **_merge(case.overrides, over))
            out.append((case, plant, res, m))
    return out


def _merge(a: dict, b: dict) -> dict:
    from cbf_transport_common.paramfile import merge
    return merge(json.loads(json.dumps(a)), b)


def mujoco_paper() -> str:
    """The paper's scenario on both plants, in process (MuJoCo README and README)."""
    rows = [r for r in _mujoco_cases() if r[0].name == 'paper']
    cells = [[plant, f'{100 * m["position_rms"]:.2f}', f'{m["min_h"]:.4f}', f'{m["min_D"]:.3f}',
              f'{m["min_tension"]:.2f}', m['slack_steps'], res.plant_summary.get('contact_steps', 'n/a (points)')]
             for _, plant, res, m in rows]
    (_, _, a, ma), (_, _, b, mb) = rows
    lines = [markdown_table(['plant', 'RMS >5 s [cm]', 'min h', 'min D [m]', 'min tension [N]', 'slack steps',
                             'contact steps'], cells), '', f'(MuJoCo - rigid over the run: x_L {np.max(np.abs(a.x - b.x)):.1e} m, q_i '
                  f'{np.max(np.abs(a.q - b.q)):.1e}, tension {np.nanmax(np.abs(a.tension - b.tension)):.0e} N, RMS '
                  f'{abs(ma["position_rms"] - mb["position_rms"]):.0e} m.)']
    return '\n'.join(lines)


def mujoco_differ() -> str:
    """Where the two plants part ways, in process (README)."""
    cells = []
    for case, plant, res, m in _mujoco_cases():
        if case.name == 'paper':
            continue
        contacts = 'n/a'
        if plant == 'mujoco':
            first = res.plant_summary.get('first_contact')
            contacts = str(res.plant_summary.get('contact_steps', 0)) + (
                f' ({first[1]}, {first[0] * 1e-9:.3f} s)' if first else '')
        lost = m['lost']
        rms = m['outcome'] if lost else f'ran, RMS {100 * m["position_rms"]:.1f} cm'
        k = _upto(res, m)
        tension = np.nanmin(res.tension[:k]) if res.steps else math.nan
        cells.append([case.title, plant, rms, f'{np.nanmin(res.h[:k]):.3f}', f'{tension:.2f}',
                      int(np.sum(np.any(res.slack[:k], axis=1))), int(np.sum(np.any(res.D[:k] < 0, axis=1))), contacts])
    return markdown_table(['case', 'plant', 'outcome', 'min h', 'min tension [N]', 'slack steps', 'D < 0 steps',
                           'contacts (first)'], cells)


def _upto(res, m) -> int:
    """Rows up to the loss (after it each plant goes on its own way to its own stop)."""
    t = m.get('lost_time', math.nan)
    return len(res.t) if math.isnan(t) else int(np.searchsorted(res.t, t, side='right'))


RESULTS = {'headline': headline, 'matrix': matrix, 'collision': collision, 'paths': paths, 'live': live,
           'fault': fault, 'lab': lab, 'mujoco_paper': mujoco_paper, 'mujoco_differ': mujoco_differ}


def docs() -> list[Path]:
    r = root()
    return [r / 'README.md', *sorted((r / 'docs').rglob('*.md')), *sorted((r / 'src').glob('*/README.md'))]


def blocks_in(text: str) -> list[str]:
    return [m.group(2) for m in BLOCK.finditer(text)]


def render(text: str, computed: dict) -> str:
    return BLOCK.sub(lambda m: m.group(1) + computed[m.group(2)].rstrip('\n') + '\n' + m.group(4)
                     if m.group(2) in computed else m.group(0), text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_docs', description=__doc__.split('\n\n')[0])
    ap.add_argument('names', nargs='*', help=f'print these blocks ({", ".join(RESULTS)}); with --check or '
                                              '--write, check or rewrite only these')
    what = ap.add_mutually_exclusive_group()
    what.add_argument('--check', action='store_true', help='exit 1 if a doc\'s block differs from the code\'s')
    what.add_argument('--write', action='store_true', help='rewrite the blocks of the docs')
    a = ap.parse_args(argv)
    unknown = [n for n in a.names if n not in RESULTS]
    if unknown:
        ap.error(f'no block {unknown[0]!r}; the blocks are: {", ".join(RESULTS)}')
    if a.names and not (a.check or a.write):
        for n in a.names:
            print(RESULTS[n]())
        return 0
    found = {p: blocks_in(p.read_text()) for p in docs()}
    if a.names:
        found = {p: [n for n in names if n in a.names] for p, names in found.items()}
    bad = sorted({n for names in found.values() for n in names if n not in RESULTS})
    if bad:
        print(f'[docs] unknown result blocks {bad}; the blocks are: {", ".join(RESULTS)}', file=sys.stderr)
        return 2
    computed = {n: RESULTS[n]() for n in dict.fromkeys(n for names in found.values() for n in names)}
    stale = []
    for p, names in found.items():
        if not names:
            continue
        text = p.read_text()
        new = render(text, computed)     # a block not computed (not among the names) is kept as it is
        if new != text:
            stale.append(p)
            if a.write:
                p.write_text(new)
    for p in stale:
        print(f'[docs] {"rewrote" if a.write else "differs from the code"}: {p}', file=sys.stderr)
    if a.check and stale:
        for p in stale:
            old = {m.group(2): m.group(3) for m in BLOCK.finditer(p.read_text())}
            for n, body in old.items():
                if n in computed and body.rstrip('\n') != computed[n].rstrip('\n'):
                    print(f'--- {p.name}: block {n} in the doc\n{body}+++ what the code gives now\n{computed[n]}\n',
                          file=sys.stderr)
        return 1
    print(f'[docs] {sum(len(v) for v in found.values())} blocks in {sum(1 for v in found.values() if v)} docs: '
          + ('rewritten' if a.write else 'as the code gives them'), file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
