"""A recorded run as per-step arrays for the 3D views (no rclpy).

:func:`flight_from_run` is the only place that knows which topics and fields of a bag carry the
flight (payload state, cable states, barriers, separations, reference); everything downstream
(``markers.flight_markers``, ``cbf_animate``) takes :class:`FlightArrays` / ``FlightStep``.
:func:`system_for_bag` finds the physical parameters the run was made with.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cbf_transport_common import topics as T
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError, Section

from . import bag as bagmod
from .markers import FlightStep

_UAV_TOPIC = re.compile(r'^/uav(\d+)/(cable_state|safety_status)$')


@dataclass
class FlightArrays:
    """One run on the stamps of its payload states: K steps, N UAVs, P = N (N - 1) / 2 pairs.

    Every array is in the world frame (e3 up) in SI units; a value a topic did not provide at a
    step is NaN (the separation kind -1).

    Attributes:
        label: name of the run for titles.
        stamp_ns: (K,) plant time [ns]; ``t`` (K,) [s] since the first step.
        payload_position: x_L (K, 3) [m]; payload_orientation: R_L (K, 4) quaternion x, y, z, w.
        cable_directions: q_i (K, N, 3); uav_positions: x_i (K, N, 3) [m];
        attachment_points: x_i - l_i q_i = x_L + R_L rho_i (K, N, 3) [m].
        barrier: h_i (K, N) [-] as the UAV computed it (``SafetyStatus.barrier``).
        pairs: the P unordered pairs (a, b), a < b, 1-based; separation: D (K, P) [m];
        separation_kind: (K, P) 0 UAV-UAV, 1 cable-UAV.
        reference_position: x_L^d (K, 3) [m].
        log_time_ns: (K,) bag time of the payload state [ns] (when the recorder got it), so
            data derived from the run can be laid on the same time line as the bag.
    """

    label: str
    stamp_ns: np.ndarray
    t: np.ndarray
    payload_position: np.ndarray
    payload_orientation: np.ndarray
    cable_directions: np.ndarray
    uav_positions: np.ndarray
    attachment_points: np.ndarray
    barrier: np.ndarray
    pairs: list[tuple[int, int]]
    separation: np.ndarray
    separation_kind: np.ndarray
    reference_position: np.ndarray
    log_time_ns: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.t)

    @property
    def n(self) -> int:
        return self.uav_positions.shape[1]

    def index_at(self, t: float) -> int:
        """The last step at or before time ``t`` [s] (clamped to the run)."""
        return int(np.clip(np.searchsorted(self.t, t + 1e-9, side='right') - 1, 0, self.steps - 1))

    def step(self, k: int) -> FlightStep:
        """Step ``k`` as the markers core takes it (pairs ordered as ``separation.separations``:
        the higher UAV first for kind 1)."""
        x = self.uav_positions[k]
        pairs = []
        for p, (a, b) in enumerate(self.pairs):
            d, kind = float(self.separation[k, p]), int(self.separation_kind[k, p])
            if kind < 0 or not np.isfinite(d):
                continue
            if kind == 1 and x[b - 1, 2] > x[a - 1, 2]:
                a, b = b, a
            pairs.append((a, b, d, kind))
        return FlightStep(int(self.stamp_ns[k]), self.payload_position[k], self.payload_orientation[k],
                          self.cable_directions[k], x, self.attachment_points[k], self.barrier[k],
                          pairs)

    def min_separation(self, k: int) -> tuple[float, tuple[int, int] | None]:
        """Smallest D at step ``k`` and its pair (``inf, None`` when none is known)."""
        row = self.separation[k]
        if not np.any(np.isfinite(row)):
            return float('inf'), None
        p = int(np.nanargmin(row))
        return float(row[p]), self.pairs[p]


def _on(stamps: np.ndarray, data_stamps: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (M, ...) placed on ``stamps`` (K,) by equal stamp; NaN where none."""
    out = np.full((len(stamps),) + values.shape[1:], np.nan)
    _, ia, ib = np.intersect1d(stamps, data_stamps, return_indices=True)
    out[ia] = values[ib]
    return out


def flight_topics(topic_names) -> list[str]:
    """The topics :func:`flight_from_run` reads, among a bag's ``topic_names``."""
    fixed = {T.PAYLOAD_STATE, T.SEPARATIONS, T.ALLOCATOR_STATUS}
    return sorted(t for t in topic_names if t in fixed or _UAV_TOPIC.match(t))


def flight_from_run(run: bagmod.Run, label: str | None = None) -> FlightArrays:
    """The per-step arrays of a run read by ``bag.load_run`` (see :class:`FlightArrays`).

    Reads ``/payload/state`` (x_L, R_L; its stamps are the steps), ``/uav<i>/cable_state``
    (q_i, x_i, l_i), ``/uav<i>/safety_status`` (h_i), ``/separations`` (D per pair) and
    ``/allocator/status`` (x_L^d). Raises ``BagError`` naming the bag when it has no payload
    state or no cable state.
    """
    ps = run.get(T.PAYLOAD_STATE)
    if ps is None or not ps.count:
        raise bagmod.BagError(f'bag {run.path} has no {T.PAYLOAD_STATE} messages: it is not a '
                              f'recording of the graph (topics: {sorted(run.counts)})')
    stamps = ps['stamp_ns'].astype(np.int64)
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order]
    k = len(stamps)
    uavs = sorted({int(m.group(1)) for t in run.msgtypes if (m := _UAV_TOPIC.match(t))})
    n = max(uavs, default=0)
    if n == 0 or run.get(T.cable_state(1)) is None or not run[T.cable_state(1)].count:
        raise bagmod.BagError(f'bag {run.path} has no {T.cable_state(1)} messages: the 3D view needs '
                              f'the cable states (topics: {sorted(run.counts)})')
    q = np.full((k, n, 3), np.nan)
    x = np.full((k, n, 3), np.nan)
    anchors = np.full((k, n, 3), np.nan)
    h = np.full((k, n), np.nan)
    for i in range(1, n + 1):
        cs = run.get(T.cable_state(i))
        if cs is not None and cs.count:
            st = cs['stamp_ns'].astype(np.int64)
            qi, xi = cs.vec('direction'), cs.vec('uav_position')
            q[:, i - 1] = _on(stamps, st, qi)
            x[:, i - 1] = _on(stamps, st, xi)
            anchors[:, i - 1] = _on(stamps, st, xi - cs['length'].astype(float)[:, None] * qi)
        ss = run.get(T.safety_status(i))
        if ss is not None and ss.count:
            h[:, i - 1] = _on(stamps, ss['stamp_ns'].astype(np.int64), ss['barrier'].astype(float))
    pairs = [(a, b) for a in range(1, n + 1) for b in range(a + 1, n + 1)]
    dist = np.full((k, len(pairs)), np.nan)
    kind = np.full((k, len(pairs)), -1, dtype=int)
    sep = run.get(T.SEPARATIONS)
    if sep is not None and sep.count:
        col = {p: c for c, p in enumerate(pairs)}
        row = {int(s): r for r, s in enumerate(stamps)}
        for s, ii, jj, dd, kk in zip(sep['stamp_ns'], sep['pairs.i'], sep['pairs.j'],
                                     sep['pairs.distance'], sep['pairs.kind']):
            r = row.get(int(s))
            if r is None:
                continue
            for i, j, d, kd in zip(np.atleast_1d(ii), np.atleast_1d(jj), np.atleast_1d(dd),
                                   np.atleast_1d(kk)):
                c = col.get((min(int(i), int(j)), max(int(i), int(j))))
                if c is not None:
                    dist[r, c], kind[r, c] = float(d), int(kd)
    ref = np.full((k, 3), np.nan)
    al = run.get(T.ALLOCATOR_STATUS)
    if al is not None and al.count:
        ref = _on(stamps, al['stamp_ns'].astype(np.int64), al.vec('reference_position'))
    return FlightArrays(
        label=label or run.path.name, stamp_ns=stamps, t=(stamps - stamps[0]) * 1e-9,
        payload_position=ps.vec('position')[order], payload_orientation=ps.quat('orientation')[order],
        cable_directions=q, uav_positions=x, attachment_points=anchors, barrier=h, pairs=pairs,
        separation=dist, separation_kind=kind, reference_position=ref,
        log_time_ns=ps['log_time_ns'].astype(np.int64)[order])


def load_flight(bag_path: Path | str, label: str | None = None) -> FlightArrays:
    """Read only the topics of the flight from a bag and return its :class:`FlightArrays`.

    The default label says whether the run had the CBF (any QP status other than disabled) and
    names the run (the bag's folder, or the run's folder for ``<out>/bag``)."""
    from .analysis import RunSeries  # noqa: PLC0415

    names = bagmod.bag_counts(bag_path) if Path(bag_path).is_dir() else None
    run = bagmod.load_run(bag_path, topics=flight_topics(names) if names is not None else None)
    if label is None:
        path = Path(bag_path)
        name = path.parent.name if path.name == 'bag' else path.name   # <out>/bag of cbf_launch
        try:
            cbf = RunSeries(run).cbf
        except bagmod.BagError:
            cbf = None
        label = name if cbf is None else f'{"with" if cbf else "without"} CBF ({name})'
    return flight_from_run(run, label)


# --------------------------------------------------------------------------------------------
# the physical parameters of a run


def _system_shapes() -> dict[str, tuple]:
    probe = Section({}, 'defaults', 'system')
    SystemParams.from_section(probe)
    return {p.key.split('.', 1)[1]: p.shape for p in probe.trace}


def system_from_params_file(path: Path | str) -> SystemParams:
    """The ``system`` parameters of a node's ROS parameter file written by the launcher
    (``<out>/params/simulator.yaml``: arrays flattened row by row)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
        params = next(iter(data.values()))['ros__parameters']['system']
    except (OSError, yaml.YAMLError, AttributeError, KeyError, TypeError, StopIteration) as err:
        raise ConfigError(f'{path}: not a parameter file with a system section ({err}); give a '
                          f'scenario file with --config') from None
    shapes = _system_shapes()
    sec_data = {}
    for key, value in params.items():
        shape = shapes.get(key, ())
        if key == 'payload_inertia' and isinstance(value, list) and len(value) == 9:
            value = [value[r:r + 3] for r in range(0, 9, 3)]
        elif len(shape) == 2 and isinstance(value, list) and len(value) % shape[1] == 0:
            value = [value[r:r + shape[1]] for r in range(0, len(value), shape[1])]
        sec_data[key] = value
    return SystemParams.from_section(Section(sec_data, str(path), 'system'))


def system_for_bag(bag_path: Path | str, config: Path | str | None = None) -> tuple[SystemParams, str]:
    """The physical parameters of the run that wrote ``bag_path`` and where they came from:
    ``config`` (a scenario file) when given, else ``<run>/params/simulator.yaml`` next to the bag
    (what the launcher gave the simulator), else ``config/paper.yaml``."""
    from .config import load_config  # noqa: PLC0415
    from .launcher import default_config  # noqa: PLC0415

    if config is not None:
        return load_config(config).system, str(config)
    params = Path(bag_path).resolve().parent / 'params' / 'simulator.yaml'
    if params.is_file():
        return system_from_params_file(params), str(params)
    path = default_config()
    return load_config(path).system, str(path)
