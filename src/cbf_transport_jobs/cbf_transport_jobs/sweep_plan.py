"""What a sweep runs: the parsed options, the list of runs, their keys, and one run (no Dask here).

A sweep is the product of

* grid axes ``--grid KEY=v1,v2,...`` (values read as YAML: ``1.5``, ``true``, ``random``),
* ``--samples N`` random points of the sampled keys ``--sample KEY=uniform(a,b)``,
  ``loguniform(a,b)`` (``0 < a < b``) or ``choice(v1,v2,...)``, drawn with ``sample_seed``
  (so the same options give the same points, and a sweep can resume),
* seeds ``seed_start .. seed_start + seeds - 1``: a run's seed sets ``disturbances.seed`` when the
  profile is ``random`` and ``mismatch.seed`` when the mismatch section has a non-zero fraction,
* the CBF on and/or off (``controller.cbf.enabled``).

Every run is resolved to a full :class:`ScenarioConfig` before anything starts (so a bad key or
value stops the sweep with a named error), and gets a key: the SHA-256 of its resolved config
(every value every reader resolved, defaults included), its seed and the code version (a hash of
the sources that compute a run, and the versions of numpy, numba and OSQP).
"""

from __future__ import annotations

import ast
import copy
import functools
import hashlib
import itertools
import json
import math
import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbf_transport_common.paramfile import merge
from cbf_transport_common.validation import ConfigError
from cbf_transport_common.yamlfile import load_value
from cbf_transport_scenario.scenario_file import config_from_data, load_scenario

CBF_KEY = 'controller.cbf.enabled'
SEED_KEYS = ('disturbances.seed', 'mismatch.seed')
DISTRIBUTIONS = ('uniform', 'loguniform', 'choice')


class SweepError(ConfigError):
    """A sweep option is malformed or names a bad config key or value (nothing was started)."""


# -- options ----------------------------------------------------------------------------------
def _yaml_value(raw: str, where: str):
    try:
        return load_value(raw)
    except ConfigError:
        raise SweepError(f'{where}: the value {raw!r} is not valid YAML') from None


def _split_key(text: str, option: str) -> tuple[str, str]:
    if '=' not in text:
        raise SweepError(f'{option} {text!r}: expected KEY=..., e.g. {option} '
                         + ('trajectory.speed=0.5,1,1.5' if option == '--grid'
                            else 'disturbances.scale=uniform(0,3)'))
    key, rest = text.split('=', 1)
    key = key.strip()
    if not key or any(not p.isidentifier() for p in key.split('.')):
        raise SweepError(f'{option} {text!r}: {key!r} is not a dotted config key such as '
                         'trajectory.speed')
    return key, rest.strip()


@dataclass(frozen=True)
class Axis:
    """A grid axis: ``key`` takes each of ``values`` in turn."""

    key: str
    values: tuple

    @classmethod
    def parse(cls, text: str) -> 'Axis':
        key, rest = _split_key(text, '--grid')
        vals = tuple(_yaml_value(v.strip(), f'--grid {key}') for v in rest.split(',') if v.strip())
        if not vals:
            raise SweepError(f'--grid {text!r}: no values; give them comma-separated, e.g. {key}=1,2,3')
        if len(set(map(repr, vals))) != len(vals):
            raise SweepError(f'--grid {text!r}: a value is repeated')
        return cls(key, vals)


@dataclass(frozen=True)
class Distribution:
    """A sampled key: ``uniform(a, b)``, ``loguniform(a, b)`` or ``choice(v1, ...)``."""

    key: str
    kind: str
    args: tuple

    @classmethod
    def parse(cls, text: str) -> 'Distribution':
        key, rest = _split_key(text, '--sample')
        where = f'--sample {text!r}'
        kind, _, tail = rest.partition('(')
        kind = kind.strip()
        if kind not in DISTRIBUTIONS or not tail.endswith(')'):
            raise SweepError(f'{where}: expected {key}=uniform(a,b), loguniform(a,b) or choice(v1,v2,...)')
        parts = [p.strip() for p in tail[:-1].split(',') if p.strip()]
        if kind == 'choice':
            if not parts:
                raise SweepError(f'{where}: choice() needs at least one value')
            return cls(key, kind, tuple(_yaml_value(p, where) for p in parts))
        try:
            a, b = (float(ast.literal_eval(p)) for p in parts) if len(parts) == 2 else (None, None)
        except (ValueError, SyntaxError, TypeError):
            a = b = None
        if a is None or not (math.isfinite(a) and math.isfinite(b)):
            raise SweepError(f'{where}: {kind}(a,b) needs two finite numbers')
        if not a < b:
            raise SweepError(f'{where}: the range is empty or reversed: need a < b, got {a:g} >= {b:g}')
        if kind == 'loguniform' and not a > 0.0:
            raise SweepError(f'{where}: loguniform(a,b) needs 0 < a, got a = {a:g}')
        return cls(key, kind, (a, b))

    def draw(self, rng: np.random.Generator):
        if self.kind == 'uniform':
            return float(rng.uniform(*self.args))
        if self.kind == 'loguniform':
            return float(math.exp(rng.uniform(math.log(self.args[0]), math.log(self.args[1]))))
        return self.args[int(rng.integers(len(self.args)))]

    def ends(self) -> tuple:
        """Values that check the range against the config: both ends, or every choice."""
        return self.args


def nested(key: str, value) -> dict:
    """``'a.b.c', 1`` -> ``{'a': {'b': {'c': 1}}}``."""
    out: dict = {}
    d = out
    parts = key.split('.')
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = value
    return out


def overrides_of(values: dict) -> dict:
    """Nested overrides of a ``{dotted key: value}`` mapping."""
    out: dict = {}
    for k, v in values.items():
        out = merge(out, nested(k, v))
    return out


# -- code version and keys -------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of every source file that computes a run (the common, control, sim, scenario,
    analysis and in-process packages, and the estimation package when installed) and the numeric
    libraries' versions."""
    import importlib

    import numba
    import osqp
    h = hashlib.sha256()
    files = []
    for name in ('cbf_transport_common', 'cbf_transport_control', 'cbf_transport_sim', 'cbf_transport_scenario',
                 'cbf_transport_analysis', 'cbf_transport_inprocess', 'cbf_transport_estimation'):
        try:
            pkg = importlib.import_module(name)
        except ImportError:
            continue
        files += sorted(Path(pkg.__file__).resolve().parent.glob('*.py'))
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    h.update(f'numpy {np.__version__} numba {numba.__version__} osqp {osqp.__version__}'.encode())
    return h.hexdigest()[:16]


def resolved(cfg) -> dict:
    """Every value the readers resolved for ``cfg`` (nested, JSON-able), defaults included."""
    return merge(*(cfg.params[s] for s in sorted(cfg.params) if s != 'controller_system'))


def run_key(resolved_config: dict, seed: int | None, version: str) -> str:
    """The run's cache key (``seed`` None: a run with nothing random)."""
    blob = json.dumps({'config': resolved_config, 'seed': None if seed is None else int(seed), 'code': version},
                      sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def is_random(cfg) -> tuple[bool, bool]:
    """``(disturbances random, mismatch active)`` of a resolved config."""
    from cbf_transport_sim.random_disturbances import RandomDisturbances
    return isinstance(cfg['disturbances'], RandomDisturbances), cfg['mismatch'].active


# -- the plan -----------------------------------------------------------------------------------
@dataclass
class RunSpec:
    """One run of a sweep: its swept values, seed, CBF switch, overrides and key."""

    index: int
    values: dict                 # {dotted key: value} of the swept keys (grid and samples)
    seed: int
    cbf: bool
    overrides: dict              # nested overrides on top of the config file
    key: str = ''
    sample: int = -1             # index of the random sample (-1: none)


@dataclass
class Plan:
    config: str
    data: dict                   # the config file's contents
    runs: list
    keys: list                   # swept keys in column order
    version: str
    window_start: float          # [s] RMS and max errors are taken after it
    duration: float              # [s] plant time of every run
    seeds_used: tuple = ()
    notes: list = field(default_factory=list)


def _check(data: dict, where: str, overrides: dict, origin: str):
    try:
        return config_from_data(merge(data, overrides), where)
    except ConfigError as exc:
        raise SweepError(f'{origin}: {exc}') from None


def make_plan(config: str | Path, grid: list[str] = (), sample: list[str] = (), samples: int = 0,
              seeds: int = 1, seed_start: int = 0, cbf: str = 'both', duration: float | None = None,
              sample_seed: int = 0, sets: dict | None = None, window_start: float | None = None) -> Plan:
    """Parse and check every option, resolve every run; raises :class:`SweepError` (naming the
    option, key and value) before anything runs.

    ``window_start`` sets ``run.window_start`` (RMS and max errors are taken after it) for every
    run; by default the config's, or 0 when a run is not longer than that."""
    where = str(config)
    data = merge(load_scenario(config), sets or {})
    axes = [Axis.parse(g) for g in grid]
    dists = [Distribution.parse(s) for s in sample]
    keys = [a.key for a in axes] + [d.key for d in dists]
    for k in keys:
        if keys.count(k) > 1:
            raise SweepError(f'{k}: swept twice (--grid and/or --sample); sweep each key once')
        if k == CBF_KEY:
            raise SweepError(f'{k}: use --cbf on|off|both to switch the CBF')
        if k in SEED_KEYS:
            raise SweepError(f'{k}: set by --seeds (the run seed); use --seeds N / --seed-start S')
    if cbf not in ('on', 'off', 'both'):
        raise SweepError(f'--cbf {cbf!r}: must be on, off or both')
    if dists and samples < 1:
        raise SweepError('--sample needs --samples N (N >= 1 random points)')
    if samples and not dists:
        raise SweepError('--samples N needs at least one --sample KEY=uniform(a,b)')
    if seeds < 1 or seed_start < 0:
        raise SweepError(f'--seeds {seeds} / --seed-start {seed_start}: need seeds >= 1 and seed start >= 0')
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise SweepError(f'--duration {duration}: must be > 0 s')
    base = {} if duration is None else {'run': {'duration': float(duration)}}
    notes = []
    if window_start is not None:
        base = merge(base, nested('run.window_start', float(window_start)))
    cfg0 = _check(data, where, base, f'--config {where}')
    if cfg0.run.window_start >= cfg0.run.duration:
        if window_start is not None:
            raise SweepError(f'--window-start {window_start:g}: must be shorter than a run '
                             f'({cfg0.run.duration:g} s)')
        notes.append(f'runs of {cfg0.run.duration:g} s end before run.window_start = '
                     f'{cfg0.run.window_start:g} s: errors are taken over the whole run (window start 0)')
        base = merge(base, nested('run.window_start', 0.0))
        cfg0 = _check(data, where, base, f'--config {where}')
    for a in axes:   # every value on its own, so an error names the option that gave it
        for v in a.values:
            _check(data, where, merge(base, nested(a.key, v)), f'--grid {a.key}={v!r}')
    for d in dists:
        for v in d.ends():
            _check(data, where, merge(base, nested(d.key, v)), f'--sample {d.key} (value {v!r})')
    rng = np.random.default_rng([int(sample_seed), 4])
    points = [{d.key: d.draw(rng) for d in dists} for _ in range(samples)] if dists else [{}]
    grid_points = [dict(zip([a.key for a in axes], combo)) for combo in
                   itertools.product(*[a.values for a in axes])]
    switches = {'on': (True,), 'off': (False,), 'both': (True, False)}[cbf]
    version = code_version()
    runs, any_random, warnings = [], False, {}
    for gp in grid_points:
        for si, sp in enumerate(points):
            values = {**gp, **sp}
            origin = 'run ' + ', '.join(f'{k}={v!r}' for k, v in values.items()) if values else 'run'
            blocks = []
            for on in switches:   # one resolution per point and switch; the seeds are patched in
                ov = merge(merge(base, overrides_of(values)), nested(CBF_KEY, on))
                cfg = _check(data, where, ov, origin)
                for w in getattr(cfg, 'warnings', []):
                    warnings.setdefault(w, origin)
                seeded = [k for k, r in zip(SEED_KEYS, is_random(cfg)) if r]
                any_random |= bool(seeded)
                first, block = resolved(cfg), []
                for seed in range(seed_start, seed_start + seeds):
                    ovs = ov
                    for k in seeded:
                        ovs = merge(ovs, nested(k, seed))
                    res = copy.deepcopy(first)
                    for k in seeded:      # a seed is a plain integer in the resolved config
                        sec, name = k.split('.')
                        res[sec][name] = seed
                    # a run with nothing random does not depend on its seed: one key for all seeds
                    block.append(RunSpec(0, dict(values), seed, on, ovs,
                                         run_key(res, seed if seeded else None, version),
                                         si if dists else -1))
                blocks.append(block)
            for k in range(seeds):        # plan order: point, seed, CBF on/off
                runs += [blk[k] for blk in blocks]
    for i, r in enumerate(runs):
        r.index = i
    notes += [f'{origin}: {w}' for w, origin in list(warnings.items())[:5]]
    if len(warnings) > 5:
        notes.append(f'... and {len(warnings) - 5} more config warnings')
    if seeds > 1 and not any_random:
        raise SweepError(f'--seeds {seeds}: nothing in these runs is random (disturbances.profile is '
                         'not random and every mismatch fraction is 0), so every seed gives the same '
                         'run; use --seeds 1, or set disturbances.profile: random or a mismatch fraction')
    return Plan(where, data, runs, keys, version, float(cfg0.run.window_start), float(cfg0.run.duration),
                tuple(range(seed_start, seed_start + seeds)), notes)


# -- one run (on a worker) ------------------------------------------------------------------------
def execute(data: dict, where: str, overrides: dict, key: str, seed: int, version: str) -> dict:
    """Run one spec in this process; returns ``{'key', 'metrics', 'pid', 'task_s'}`` or
    ``{'key', 'error'}``; ``task_s`` and ``cpu_s`` are the wall and CPU time of the whole call [s]
    (CPU well below wall: the worker waited for a core). Refuses (error) when this process's code or the config differs from
    what the key was made from."""
    from cbf_transport_inprocess.closed_loop import run
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        mine = code_version()
        if mine != version:
            return {'key': key, 'error': f'code version {mine} on this worker, {version} in the sweep: '
                                         'the worker runs other sources; update it'}
        cfg = config_from_data(merge(copy.deepcopy(data), overrides), where)
        rand = any(is_random(cfg))
        if run_key(resolved(cfg), seed if rand else None, version) != key:
            return {'key': key, 'error': 'the resolved config differs from the one planned (was the '
                                         'config file edited during the sweep?)'}
        res = run(cfg)
        return {'key': key, 'metrics': res.metrics(cfg.run.window_start), 'pid': os.getpid(),
                'task_s': time.perf_counter() - t0, 'cpu_s': time.process_time() - c0}
    except Exception:   # a bug in one run must not kill the sweep: reported, not cached
        return {'key': key, 'error': traceback.format_exc(limit=8)}


def warm_up() -> int:
    """Import the run's modules and load the plant's compiled kernels (a worker's first run would
    otherwise pay for it); returns the pid."""
    from cbf_transport_common.system import SystemParams
    from cbf_transport_inprocess import closed_loop  # noqa: F401
    from cbf_transport_sim.disturbances import ZeroDisturbances
    from cbf_transport_sim.plant import Plant, PlantParams, initial_state_hanging
    s = SystemParams()
    p = Plant.from_params(s, PlantParams(), ZeroDisturbances(s.n), initial_state_hanging(s))
    p.step(p.model.hover_thrust())
    code_version()
    return os.getpid()


# -- rows -----------------------------------------------------------------------------------------
TIMING_COLUMNS = ('wall_time_s', 'task_s', 'cpu_s')   # plus every *_us column: they vary from run to run


def is_timing(column: str) -> bool:
    """Columns that measure the machine, not the run (excluded from determinism checks)."""
    return column in TIMING_COLUMNS or column.endswith('_us')


def flat_metrics(m: dict) -> dict:
    """``ClosedLoopRun.metrics()`` with its list and dict entries spread into columns
    (``min_h_per_cable`` -> ``min_h_1``.., ``min_D_per_pair`` -> ``min_D_1-2``..)."""
    out = {}
    for k, v in m.items():
        if k == 'min_h_per_cable':
            out.update({f'min_h_{i + 1}': float(x) for i, x in enumerate(v)})
        elif k == 'min_D_per_pair':
            out.update({f'min_D_{p}': float(x) for p, x in v.items()})
        else:
            out[k] = v
    return out


def row_of(spec: RunSpec, result: dict) -> dict:
    """One table row: key, seed, CBF, swept values, every metric (the outcome flags of
    ``metrics.verdict`` among them), task time."""
    m = result['metrics']
    row = {'run_key': spec.key, 'seed': spec.seed, 'cbf': spec.cbf, 'sample': spec.sample}
    row.update({k: v for k, v in spec.values.items()})
    row.update(flat_metrics(m))
    row['task_s'] = float(result.get('task_s', math.nan))
    row['cpu_s'] = float(result.get('cpu_s', math.nan))
    return row
