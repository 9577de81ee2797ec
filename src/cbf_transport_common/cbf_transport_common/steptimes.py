"""Per-step event times of a node, for latency figures measured where the messages arrive (no
rclpy).

Every node of the graph marks, per control step (its stamp), the steady-clock time of a few
events: the plant when it starts sending a step's state (``state_tx``) and when the last thrust
of a step has arrived (``thrust_rx``); the allocator when the last state message of a step has
arrived (``state_rx``) and when it starts sending its commands (``cmd_tx``); a UAV node when its
command has arrived (``cmd_rx``) and when it starts sending its thrust (``thrust_tx``).
``time.monotonic`` is CLOCK_MONOTONIC, one clock for every process on a machine, so the
difference of two nodes' marks of the same stamp is the latency of that hop (transport plus
(de)serialisation). Each mark also reads the process's CPU time (``time.process_time``: all
its threads, DDS included), so the CPU a node spent between its first and last step is known.
Inside its callbacks a node also adds the CPU of its thread to three parts (:meth:`spent`):
``decode`` (bytes to data), ``math`` (the step of its core) and ``publish`` (building and
sending its messages); what the process spent beyond them is the executor's, DDS's and the
bookkeeping's (``cbf_bench`` prints the split). A mark costs about two microseconds; a node
writes its marks to
``<counts_dir>/timing/<node>.json`` when it stops (the launcher and ``cbf_bench`` read them).
"""

from __future__ import annotations

import json
import os
import time


class StepTimes:
    """``mark(event, stamp_ns)`` keeps the first time of each (event, stamp); ``write(folder,
    name)`` dumps ``{event: [[stamp_ns, t_s], ...]}``. ``ticks`` collects free-running times
    (the real-time plant's timer)."""

    def __init__(self, limit: int = 2_000_000):
        self.events: dict[str, dict[int, float]] = {}
        self.ticks: list[float] = []
        self.limit = limit           # bound on memory for an unlimited run
        self.cpu_first: float | None = None     # process CPU seconds at the first mark
        self.cpu_last: float | None = None      # ... and at the latest
        self.wall_first: float | None = None
        self.wall_last: float | None = None
        self.parts: dict[str, float] = {}       # CPU seconds of the thread in decode/math/publish

    def spent(self, part: str, since: float) -> float:
        """Add the calling thread's CPU since ``since`` (a ``time.thread_time()``) to ``part``
        (``decode``, ``math``, ``publish``); returns the thread's CPU now (the next ``since``)."""
        now = time.thread_time()
        self.parts[part] = self.parts.get(part, 0.0) + (now - since)
        return now

    def _cpu(self, now: float) -> None:
        c = time.process_time()
        if self.cpu_first is None:
            self.cpu_first, self.wall_first = c, now
        self.cpu_last, self.wall_last = c, now

    def mark(self, event: str, stamp_ns: int, t: float | None = None) -> None:
        d = self.events.setdefault(event, {})
        now = time.monotonic() if t is None else t
        if stamp_ns not in d and len(d) < self.limit:
            d[stamp_ns] = now
        self._cpu(now)

    def mark_last(self, event: str, stamp_ns: int, t: float | None = None) -> None:
        """Like ``mark`` but keeps the latest time (e.g. the last of several messages of a step)."""
        d = self.events.setdefault(event, {})
        now = time.monotonic() if t is None else t
        if stamp_ns in d or len(d) < self.limit:
            d[stamp_ns] = now
        self._cpu(now)

    def tick(self) -> None:
        if len(self.ticks) < self.limit:
            self.ticks.append(time.monotonic())

    def touch(self) -> None:
        """Only the CPU and wall marks (a node without steps of its own, e.g. the recorder)."""
        self._cpu(time.monotonic())

    def write(self, folder: str, name: str, deliveries: dict | None = None) -> str | None:
        """Dump the marks (and ``deliveries``: ``{'published': {topic: n}, 'taken': {topic: n}}``)."""
        if not folder:
            return None
        path = os.path.join(folder, 'timing')
        os.makedirs(path, exist_ok=True)
        fname = os.path.join(path, name.strip('/').replace('/', '__') + '.json')
        doc = {'events': {e: sorted(d.items()) for e, d in self.events.items()}, 'ticks': self.ticks,
               'cpu': [self.cpu_first, self.cpu_last], 'wall': [self.wall_first, self.wall_last],
               'deliveries': deliveries or {}, 'parts': self.parts}
        with open(fname, 'w') as f:
            json.dump(doc, f)
        return fname


def load_timing(folder) -> dict[str, dict]:
    """``{node file stem: {'events': {event: {stamp_ns: t}}, 'ticks': [...]}}`` of a run's
    ``<counts_dir>/timing`` folder (empty when there is none)."""
    out = {}
    path = os.path.join(str(folder), 'timing')
    if not os.path.isdir(path):
        return out
    for fname in sorted(os.listdir(path)):
        if fname.endswith('.json'):
            with open(os.path.join(path, fname)) as f:
                doc = json.load(f)
            out[fname[:-5]] = {'events': {e: {int(s): float(t) for s, t in v}
                                          for e, v in doc.get('events', {}).items()},
                               'ticks': doc.get('ticks', []), 'deliveries': doc.get('deliveries', {}),
                               'cpu': doc.get('cpu', [None, None]), 'wall': doc.get('wall', [None, None]),
                               'parts': doc.get('parts', {})}
    return out


def pace(timing: dict[str, dict], skip_s: float = 0.0) -> dict:
    """The run's pace from the plant's marks: plant seconds per wall second between its first
    and last step (``rtf``), the steps, and per node the CPU microseconds per step between its
    own first and last mark (``cpu_us``; all threads of the process) and that CPU as a share
    of the wall time (``cpu_share``), and the messages it published and took per step
    (``publishes``, ``takes``), and the CPU microseconds per step of its parts (``parts``:
    decode, math, publish, and ``rest`` = the process's CPU beyond them: executor, DDS threads,
    bookkeeping). ``skip_s``: the pace leaves out the first plant seconds."""
    tx = timing.get('simulator', {}).get('events', {}).get('state_tx', {})
    out: dict = {'rtf': None, 'steps': len(tx), 'wall_s': None, 'cpu_us': {}, 'cpu_share': {},
                 'publishes': {}, 'takes': {}, 'parts': {}}
    if len(tx) > 1:
        s = sorted(tx)
        if skip_s > 0.0:          # the pace after the start-up (first solves, caches)
            later = [k for k in s if k >= s[0] + skip_s * 1e9]
            s = later if len(later) > 1 else s
        wall = tx[s[-1]] - tx[s[0]]
        out['wall_s'] = wall
        out['rtf'] = (s[-1] - s[0]) * 1e-9 / wall if wall > 0 else None
    for name, v in timing.items():
        (c0, c1), (w0, w1) = v.get('cpu', [None, None]), v.get('wall', [None, None])
        if c0 is not None and c1 is not None and len(tx) > 1:
            out['cpu_us'][name] = (c1 - c0) / (len(tx) - 1) * 1e6
            parts = {k: s / (len(tx) - 1) * 1e6 for k, s in (v.get('parts') or {}).items()}
            if parts:
                parts['rest'] = out['cpu_us'][name] - sum(parts.values())
                out['parts'][name] = parts
            if w1 and w0 is not None and w1 > w0:
                out['cpu_share'][name] = (c1 - c0) / (w1 - w0)
        d = v.get('deliveries') or {}
        if d and len(tx) > 1:
            out['publishes'][name] = sum(d.get('published', {}).values()) / len(tx)
            out['takes'][name] = sum(d.get('taken', {}).values()) / len(tx)
    return out


def hop_latencies(timing: dict[str, dict]) -> dict[str, list[float]]:
    """Per-stamp hop latencies [s] from the marks of one run: ``plant_to_allocator`` (state_tx
    -> the allocator's state_rx), ``allocator_to_uav`` (cmd_tx -> each UAV's cmd_rx),
    ``uav_to_plant`` (each UAV's thrust_tx -> the plant's receipt of that thrust); and the
    compute spans ``allocator_compute`` (state_rx -> cmd_tx), ``uav_compute`` (cmd_rx ->
    thrust_tx) for reference."""
    plant = next((v['events'] for k, v in timing.items() if k == 'simulator'), {})
    alloc = next((v['events'] for k, v in timing.items() if k == 'allocator'), {})
    uavs = {int(k[3:].split('__')[0]): v['events'] for k, v in timing.items()
            if k.startswith('uav') and k[3:].split('__')[0].isdigit()}
    out = {'plant_to_allocator': [], 'allocator_to_uav': [], 'uav_to_plant': [],
           'allocator_compute': [], 'uav_compute': []}
    tx, rx = plant.get('state_tx', {}), alloc.get('state_rx', {})
    out['plant_to_allocator'] = [rx[s] - tx[s] for s in tx if s in rx]
    ctx = alloc.get('cmd_tx', {})
    out['allocator_compute'] = [ctx[s] - rx[s] for s in ctx if s in rx]
    for i, u in sorted(uavs.items()):
        crx, ttx = u.get('cmd_rx', {}), u.get('thrust_tx', {})
        out['allocator_to_uav'] += [crx[s] - ctx[s] for s in crx if s in ctx]
        out['uav_compute'] += [ttx[s] - crx[s] for s in ttx if s in crx]
        prx = plant.get(f'thrust_rx_{i}', {})
        out['uav_to_plant'] += [prx[s] - ttx[s] for s in ttx if s in prx]
    return out
