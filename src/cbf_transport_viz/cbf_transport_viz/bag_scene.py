"""What the 3D views need besides a :class:`flight.Flight` (no rclpy): the physical parameters
and the planned path of the run, read from the scenario the recorder stored in the bag, and one
row of a Flight as the ``markers.FlightStep`` the marker core draws.

A stored scenario (``Flight.extra['scenario']``, ``ScenarioConfig.resolved()``) is in the nodes'
ROS-parameter form (2-D arrays flattened row by row); :func:`read_resolved` reads a section of it
with the section's own reader, so defaults and checks apply as in a node.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cbf_transport_analysis.run_arrays import Flight, flight_from_bag
from cbf_transport_common.states import RELEASED
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError, Section

from .live_scene import PATH_DT, sample_path
from .markers import FlightStep


def _unflatten(shape: tuple, value):
    if len(shape) == 2 and shape[1] and isinstance(value, list) and value \
            and not isinstance(value[0], list) and len(value) % shape[1] == 0:
        return [value[r:r + shape[1]] for r in range(0, len(value), shape[1])]
    return value


def _lookup(data: dict, key: str):
    d = data
    for part in key.split('.'):
        if not isinstance(d, dict) or part not in d:
            raise KeyError(key)
        d = d[part]
    return d


def _put(data: dict, key: str, value) -> None:
    parts = key.split('.')
    for part in parts[:-1]:
        data = data.setdefault(part, {})
    data[parts[-1]] = value


def read_resolved(reader, params: dict | None, where: str, name: str):
    """Run ``reader`` (a ``from_section``) on section ``name`` given in ROS-parameter form.

    As ``ros.declare_config`` does for a node: the reader is run on what has been collected so
    far, every key it reads is looked up in ``params`` and unflattened to the shape the reader
    declares, until no new key appears. Keys ``params`` lacks take the reader's defaults; a bad
    value raises ``ConfigError`` naming ``where`` and the key.
    """
    params = params or {}
    seen: set[str] = set()
    data: dict = {}
    while True:
        sec = Section(data, where, name)
        try:
            result, failure = reader(sec), None
        except ConfigError as exc:
            result, failure = None, exc
        new = [p for p in sec.trace if p.key not in seen]
        if not new:
            if failure is not None:
                raise failure
            return result
        for p in new:
            seen.add(p.key)
            rel = p.key[len(name) + 1:] if name and p.key.startswith(name + '.') else p.key
            try:
                value = _lookup(params, rel)
            except KeyError:
                continue
            _put(data, rel, _unflatten(tuple(p.shape or ()), value) if p.kind == 'array' else value)


def system_of(scenario: dict, where: str = 'the scenario stored in the bag') -> SystemParams:
    """The ``system`` section of a stored scenario as :class:`SystemParams`."""
    return read_resolved(SystemParams.from_section, scenario.get('system', {}), where, 'system')


def planned_path(scenario: dict, where: str = 'the scenario stored in the bag', *,
                 system: SystemParams | None = None, duration: float | None = None,
                 dt: float = PATH_DT) -> np.ndarray:
    """x_L^d (M, 3) [m; world] of the scenario's ``trajectory`` built exactly as the allocator
    builds it (``trajectory_from_section`` with the run's system and controller limits), sampled
    every ``dt`` s over ``duration`` (default ``run.duration``; ``live_scene.sample_path``)."""
    from cbf_transport_control.params import ControllerParams  # noqa: PLC0415
    from cbf_transport_control.trajectories import trajectory_from_section  # noqa: PLC0415

    system = system or system_of(scenario, where)
    ctrl = read_resolved(ControllerParams.from_section, scenario.get('controller', {}), where,
                         'controller')
    traj = read_resolved(lambda s: trajectory_from_section(s, system, ctrl),
                         scenario.get('trajectory', {}), where, 'trajectory')
    if duration is None:
        duration = float((scenario.get('run') or {}).get('duration', 0.0) or 0.0)
    return sample_path(traj, duration, dt)


def step_of(f: Flight, k: int) -> FlightStep:
    """Row ``k`` of a bag's Flight as the marker core's step; pairs as ``separation.separations``
    orders them (the higher UAV first for a cable-UAV pair). A released UAV (it left the team)
    is not drawn: its position is NaN."""
    x = f.uav_position[k].copy()
    length = f.cable_length[k] if f.cable_length is not None else np.full(f.n, np.nan)
    anchors = x - length[:, None] * f.q[k]
    status = f.status
    if status is not None:
        gone = np.asarray(status[k]) == RELEASED
        x[gone] = anchors[gone] = np.nan
    pairs = []
    kinds = f.D_kind[k] if f.D_kind is not None else np.full(len(f.pairs), -1)
    for p, (a, b) in enumerate(f.pairs):
        d, kind = float(f.D[k, p]), int(kinds[p])
        if kind < 0 or not math.isfinite(d):
            continue
        if kind == 1 and x[b - 1, 2] > x[a - 1, 2]:
            a, b = b, a
        pairs.append((a, b, d, kind))
    return FlightStep(stamp_ns_of(f, k), f.x[k], f.R[k], f.q[k], x, anchors, f.h[k], pairs)


def stamp_ns_of(f: Flight, k: int) -> int:
    """Plant time of row ``k`` [ns]."""
    return int(round(float(f.t[k]) * 1e9))


def index_at(f: Flight, t: float) -> int:
    """The last row at or before plant time ``t`` [s] (clamped to the run)."""
    return int(np.clip(np.searchsorted(f.t, t + 1e-9, side='right') - 1, 0, f.steps - 1))


def min_separation(f: Flight, k: int) -> tuple[float, tuple[int, int] | None]:
    """Smallest D at row ``k`` and its pair (``inf, None`` when none is known)."""
    row = f.D[k]
    if not np.any(np.isfinite(row)):
        return float('inf'), None
    p = int(np.nanargmin(row))
    return float(row[p]), f.pairs[p]


def run_name(bag_path: Path | str) -> str:
    """The bag's folder name, or the run's folder for ``<out>/bag`` of cbf_launch."""
    path = Path(bag_path)
    return path.parent.name if path.name == 'bag' else path.name


def load_view(bag_path: Path | str, config: Path | str | None = None,
              label: str | None = None) -> tuple[Flight, SystemParams, str]:
    """A bag's Flight, its system parameters and where they came from: the scenario file
    ``config`` when given, else the scenario stored in the bag. The default label says whether
    the run had the CBF and names the run."""
    scenario, source = None, f'the scenario stored in {bag_path}'
    if config is not None:
        from cbf_transport_scenario.scenario_file import load_config  # noqa: PLC0415
        scenario, source = load_config(config).resolved(), str(config)
    f = flight_from_bag(bag_path, scenario=scenario)
    system = system_of(f.extra['scenario'], source)
    if system.n != f.n:
        raise ConfigError(f'{bag_path} has {f.n} UAVs but {source} has {system.n}; give the '
                          'scenario file of the run with --config')
    name = run_name(bag_path)
    f.label = label or (name if f.cbf is None else f'{"with" if f.cbf else "without"} CBF ({name})')
    return f, system, source


def reference_of(f: Flight, system: SystemParams) -> np.ndarray:
    """The reference path to draw for a recorded run: the x_L^d the allocator reported, or, in
    a bag without ``/allocator/status``, the planned path of its scenario."""
    ok = np.all(np.isfinite(f.x_ref), axis=1)
    if np.count_nonzero(ok) >= 2:
        return f.x_ref[ok]
    try:
        return planned_path(f.extra['scenario'], system=system, duration=float(f.t[-1]))
    except (ConfigError, KeyError, ValueError, OSError):
        return np.zeros((0, 3))
