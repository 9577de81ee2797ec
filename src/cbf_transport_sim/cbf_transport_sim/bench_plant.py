"""Micro-benchmark of the plant core: what one evaluation, one RK4 step and one control period cost.

    python -m cbf_transport_sim.bench_plant [--json] [--runs 5] [--scale 1.0]

Three timings, for N = 3 (the paper's system) and N = 4 (an asymmetric one), each taken as
``--runs`` runs of a few hundred to a few thousand calls, every call timed on its own with
``time.perf_counter_ns``:

- ``evaluation``: one ``PayloadCableModel.accelerations`` call (eqs. 1-3 and the tensions);
- ``rk4_step``: one ``RK4Integrator.step_flat`` (4 evaluations, 3 disturbance samples, the
  projection) from a state that advances every call;
- ``control_period``: one ``Plant.step`` (200 Hz, 5 substeps, the 5.1 disturbances) under a
  thrust that changes every period, as the closed loop calls it;
- ``observe``: one ``Plant.observe()`` (the payload and cable states with tensions, as the node
  publishes them and the in-process run reads them every control step).

Reported per timing: the median and p99 over all calls of all runs [us], and the spread: the
smallest and largest of the per-run medians [us]. The machine is shared, so read the medians;
the p99 mostly shows other processes. ``--json`` prints the same figures as one JSON object.
``--scale`` multiplies the call counts (0.1 for a quick look).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import sys
import time

import numpy as np

from cbf_transport_common.geometry import expm_so3
from cbf_transport_common.system import SystemParams

from .cable_model import PayloadCableModel
from .disturbances import PaperDisturbances
from .dynamics import PlantState
from .integrator import RK4Integrator
from .plant import Plant

E3 = np.array([0.0, 0.0, 1.0])
KINDS = ('evaluation', 'rk4_step', 'control_period', 'observe')
CALLS = {'evaluation': 4000, 'rk4_step': 1000, 'control_period': 400, 'observe': 1000}


def bench_system(n: int) -> SystemParams:
    """N = 3: the paper's system (section 5.1); N = 4: unequal masses, lengths and points."""
    if n == 3:
        return SystemParams()
    if n != 4:
        raise ValueError(f'bench_plant: N must be 3 or 4, got {n}')
    return SystemParams(uav_mass=np.array([1.0, 1.1, 0.9, 1.05]),
                        cable_length=np.array([1.0, 0.9, 1.1, 0.95]),
                        attachment_points=np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2],
                                                    [-0.4, -0.3, 0.2], [0.35, -0.3, 0.15]]))


def bench_state(n: int) -> PlantState:
    """Cables tilted and swinging, the payload moving and spinning (a generic state)."""
    tilts = ([0.15, 0.05, 0.0], [-0.1, 0.12, 0.0], [0.05, -0.2, 0.0], [0.12, 0.1, 0.0])[:n]
    q = np.array([expm_so3(np.array(a)) @ E3 for a in tilts])
    om = np.array([[0.4, -0.3, 0.2], [-0.2, 0.5, 0.1], [0.3, 0.3, -0.4], [-0.3, -0.2, 0.3]])[:n]
    om -= q * np.sum(q * om, axis=1)[:, None]
    return PlantState(np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.2, -0.1]),
                      expm_so3(np.array([0.1, -0.05, 0.3])), np.array([0.3, -0.2, 0.5]), q, om)


def _thrust(model: PayloadCableModel, t: float) -> np.ndarray:
    return model.swaying_thrust(t, amplitude=(2.0, 1.5, 3.0))


def _time_calls(kind: str, n: int, calls: int) -> np.ndarray:
    """Durations [ns] of ``calls`` calls of one kind (after a short warm-up)."""
    system = bench_system(n)
    dist = PaperDisturbances(n)
    clock = time.perf_counter_ns
    out = np.empty(calls, dtype=np.int64)
    warm = max(10, calls // 20)
    if kind == 'evaluation':
        model = PayloadCableModel(system)
        s = bench_state(n)
        u = _thrust(model, 0.3)
        d_xl, d_xi, d_rl = dist(0.3)
        acc = model.accelerations
        for k in range(warm + calls):
            t0 = clock()
            acc(s, u, d_xl, d_xi, d_rl)
            t1 = clock()
            if k >= warm:
                out[k - warm] = t1 - t0
    elif kind == 'rk4_step':
        model = PayloadCableModel(system)
        integ = RK4Integrator(model)
        y = integ.pack(bench_state(n))
        u = _thrust(model, 0.0)
        h = 0.001
        step = integ.step_flat
        for k in range(warm + calls):
            t = k * h
            t0 = clock()
            y, _ = step(y, u, dist, t, h)
            t1 = clock()
            if k >= warm:
                out[k - warm] = t1 - t0
    elif kind == 'control_period':
        plant = Plant(system, dist, 5_000_000, 5, bench_state(n))
        thrusts = [_thrust(plant.model, 0.005 * k) for k in range(64)]
        step = plant.step
        for k in range(warm + calls):
            u = thrusts[k % 64]
            t0 = clock()
            step(u)
            t1 = clock()
            if k >= warm:
                out[k - warm] = t1 - t0
    elif kind == 'observe':
        plant = Plant(system, dist, 5_000_000, 5, bench_state(n))
        for k in range(20):
            plant.step(_thrust(plant.model, 0.005 * k))
        observe = plant.observe
        for k in range(warm + calls):
            t0 = clock()
            observe()
            t1 = clock()
            if k >= warm:
                out[k - warm] = t1 - t0
    else:
        raise ValueError(kind)
    return out


def measure(runs: int = 5, scale: float = 1.0, sizes: tuple[int, ...] = (3, 4)) -> dict:
    """The figures of the module docstring, as a dict ``{f'N={n}': {kind: {...}}}``."""
    result: dict = {'runs': runs, 'unit': 'us', 'python': sys.version.split()[0], 'numpy': np.__version__}
    for n in sizes:
        per_n = {}
        for kind in KINDS:
            calls = max(20, int(CALLS[kind] * scale))
            samples = []
            gc_was = gc.isenabled()
            gc.disable()
            try:
                for _ in range(runs):
                    samples.append(_time_calls(kind, n, calls) * 1e-3)
            finally:
                if gc_was:
                    gc.enable()
            run_medians = [float(np.median(s)) for s in samples]
            every = np.concatenate(samples)
            per_n[kind] = {'median': float(np.median(every)), 'p99': float(np.percentile(every, 99)),
                           'run_median_min': min(run_medians), 'run_median_max': max(run_medians),
                           'calls': int(every.size)}
        result[f'N={n}'] = per_n
    return result


def format_table(result: dict) -> str:
    rows = [f'plant core, {result["runs"]} runs each (us per call; spread = min..max of the run medians)',
            f'{"N":>2}  {"what":<15} {"median":>9} {"p99":>9}   spread']
    for key, per_n in result.items():
        if not key.startswith('N='):
            continue
        for kind in KINDS:
            f = per_n[kind]
            rows.append(f'{key[2:]:>2}  {kind:<15} {f["median"]:9.1f} {f["p99"]:9.1f}   '
                        f'{f["run_median_min"]:.1f}..{f["run_median_max"]:.1f}')
    return '\n'.join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m cbf_transport_sim.bench_plant',
                                 description='Cost of one evaluation, RK4 step and control period of the plant.')
    ap.add_argument('--json', action='store_true', help='print the figures as JSON instead of a table')
    ap.add_argument('--runs', type=int, default=5, help='repeated runs per figure (default 5)')
    ap.add_argument('--scale', type=float, default=1.0, help='multiplies the number of calls per run')
    a = ap.parse_args(argv)
    if a.runs < 1 or not (a.scale > 0.0 and math.isfinite(a.scale)):
        ap.error('--runs must be >= 1 and --scale > 0')
    result = measure(a.runs, a.scale)
    print(json.dumps(result, indent=2) if a.json else format_table(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
