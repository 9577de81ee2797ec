"""What the MuJoCo plant costs against the project's plant, and how well they agree per step size.

    python -m cbf_transport_mujoco.bench [--runs 5] [--calls 400] [--sweep] [--json]

Cost: for N = 3 and 4 (``compare.system``), both plants at 200 Hz with 5 substeps (the MuJoCo
plant at its defaults, the settings that give agreement), the 5.1 disturbances on and the thrust
of ``compare.taut_thrust`` changing every period, as a control loop calls them. Per plant:

- ``step``: one control period (``step(u)``);
- ``observe``: the payload and cable states (``observe()``);
- for MuJoCo, ``engine``: the ``substeps`` calls of ``mujoco.mj_step`` of one period with the
  period's forces written before each (the engine and the least Python around it; on another
  plant of the same model, so that the timed one's clock is not disturbed).

Every call is timed on its own (``time.perf_counter_ns``), ``--runs`` runs of ``--calls`` calls;
reported: median and p99 over all calls [us] and the smallest and largest per-run median. The
machine is shared: read the medians.

``--sweep`` adds the agreement table: ``compare.run_pair`` (3 s, both N) for the integrators
RK4, implicitfast and Euler at 1, 2, 5, 10 and 20 MuJoCo steps per control period (h = 5 ms to
0.25 ms), with the cable time constant at its default 2 h: the largest x_L and q_i differences,
and the wall time of each run.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time

import mujoco
import numpy as np

from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.plant import Plant, initial_state_hanging

from .compare import PERIOD_NS, run_pair, system, taut_thrust
from .model import MujocoParams
from .plant import MujocoPlant

INTEGRATORS = ('RK4', 'implicitfast', 'Euler')
SUBSTEPS = (1, 2, 5, 10, 20)


def _plants(n: int):
    s = system(n)
    model = PayloadCableModel(s)
    start = initial_state_hanging(s)
    dist = PaperDisturbances(n)
    return model, Plant(s, dist, PERIOD_NS, 5, start, model.hover_thrust()), \
        MujocoPlant(s, dist, PERIOD_NS, 5, start, model.hover_thrust())


def _time(fn, calls: int) -> np.ndarray:
    out = np.empty(calls, dtype=np.int64)
    gc.disable()
    try:
        for k in range(calls):
            t0 = time.perf_counter_ns()
            fn(k)
            out[k] = time.perf_counter_ns() - t0
    finally:
        gc.enable()
    return out


def cost(n: int, runs: int, calls: int) -> dict:
    """``{name: {'median', 'p99', 'run_min', 'run_max'}}`` [us] for one N (see the module docstring)."""
    per: dict[str, list[np.ndarray]] = {}
    for _ in range(runs):
        model, ref, mj = _plants(n)
        thrusts = [taut_thrust(model, k * PERIOD_NS * 1e-9) for k in range(calls)]
        for name, plant in (('project', ref), ('mujoco', mj)):
            plant.step(thrusts[0])                       # warm up
            per.setdefault(f'{name} step', []).append(_time(lambda k, p=plant: p.step(thrusts[k]), calls))
            per.setdefault(f'{name} observe', []).append(_time(lambda k, p=plant: p.observe(), calls))
        engine = _plants(n)[2]
        forces = [engine._forces(thrusts[k], [(k + (j + 0.5) / 5) * PERIOD_NS * 1e-9 for j in range(5)])
                  for k in range(calls)]
        per.setdefault('mujoco engine', []).append(_time(lambda k: engine._integrate(*forces[k], {}), calls))
    out = {}
    for name, parts in per.items():
        allc = np.concatenate(parts) * 1e-3
        meds = [float(np.median(p)) * 1e-3 for p in parts]
        out[name] = {'median': float(np.median(allc)), 'p99': float(np.percentile(allc, 99)),
                     'run_min': min(meds), 'run_max': max(meds)}
    return out


def sweep() -> list[dict]:
    """The agreement table (see the module docstring)."""
    rows = []
    for integ in INTEGRATORS:
        for sub in SUBSTEPS:
            for n in (3, 4):
                t0 = time.perf_counter()
                r = run_pair(n, substeps=sub, params=MujocoParams(integrator=integ))
                rows.append({'integrator': integ, 'substeps': sub, 'h_ms': PERIOD_NS * 1e-6 / sub, 'n': n,
                             'x_err': r.x_err, 'q_err': r.q_err, 'tension_err': r.tension_err,
                             'slack_steps': r.mj.slack_steps, 'contact_steps': r.mj.contact_steps,
                             'wall_s': time.perf_counter() - t0})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_mujoco_bench', description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=5, help='runs per timing (default 5)')
    ap.add_argument('--calls', type=int, default=400, help='calls per run (default 400 = 2 s of plant time)')
    ap.add_argument('--sweep', action='store_true', help='also print the agreement table per integrator and step')
    ap.add_argument('--json', action='store_true', help='print one JSON object instead of the tables')
    a = ap.parse_args(argv)
    if a.runs < 1 or a.calls < 10:
        ap.error('--runs must be >= 1 and --calls >= 10')
    result = {'cost_us': {n: cost(n, a.runs, a.calls) for n in (3, 4)},
              'mujoco': mujoco.__version__, 'runs': a.runs, 'calls': a.calls}
    if a.sweep:
        result['sweep'] = sweep()
    if a.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f'Cost per control period (200 Hz, 5 substeps, 5.1 disturbances, taut forcing; MuJoCo {mujoco.__version__};'
          f' {a.runs} x {a.calls} calls) [us]: median, p99, per-run medians min..max')
    for n, tab in result['cost_us'].items():
        print(f'  N = {n}')
        for name, v in tab.items():
            print(f'    {name:16s} {v["median"]:8.1f} {v["p99"]:8.1f}   {v["run_min"]:7.1f}..{v["run_max"]:.1f}')
        ratio = tab['mujoco step']['median'] / tab['project step']['median']
        share = tab['mujoco engine']['median'] / tab['mujoco step']['median']
        print(f'    MuJoCo step / project step: {ratio:.1f}x; the engine is {100 * share:.0f} % of the MuJoCo step')
    if a.sweep:
        print('Agreement with the project plant over 3 s (max |x_L diff| [m], max |q_i diff| [-], max |T diff| [N])')
        print('  integrator    h [ms]   N=3 x_L    N=3 q_i    N=3 T     N=4 x_L    N=4 q_i    N=4 T    wall [s]')
        rows = result['sweep']
        for i in range(0, len(rows), 2):
            r3, r4 = rows[i], rows[i + 1]
            flags = '' if not (r3['slack_steps'] or r4['slack_steps'] or r3['contact_steps'] or r4['contact_steps']) \
                else '  (slack or contact!)'
            print(f'  {r3["integrator"]:12s} {r3["h_ms"]:6.2f}   {r3["x_err"]:.2e}   {r3["q_err"]:.2e}   '
                  f'{r3["tension_err"]:.1e}   {r4["x_err"]:.2e}   {r4["q_err"]:.2e}   {r4["tension_err"]:.1e}'
                  f'   {r3["wall_s"] + r4["wall_s"]:5.1f}{flags}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
