"""What a launch says at its end (no rclpy): the run's pace and CPU per node from the marks
the nodes wrote (``steptimes.pace``), and the table of messages published against recorded."""

from __future__ import annotations

import json
import os
from pathlib import Path

from .processes import _say


def pace_report(out: Path) -> dict | None:
    """Print the run's pace and CPU per node and write ``<out>/cpu.json``; the pace, or None
    when the plant left no marks."""
    from cbf_transport_common.steptimes import load_timing, pace
    p = pace(load_timing(out / 'counts'))
    if p['rtf'] is None:
        return None
    (out / 'cpu.json').write_text(json.dumps(p, indent=1) + '\n')
    total = sum(p['cpu_share'].values())

    def node(k, v):
        d = f' ({p["takes"][k]:.1f} in, {p["publishes"][k]:.1f} out)' if k in p['takes'] else ''
        return f'{k.replace("__uav_controller", "")} {v:.0f} us{d}'
    _say(f'pace: {p["steps"]} steps in {p["wall_s"]:.2f} s of wall time, {p["rtf"]:.2f}x real time; '
         f'CPU {total:.2f} of {os.cpu_count()} cores; per step (CPU, messages taken, published): '
         + ', '.join(node(k, v) for k, v in sorted(p['cpu_us'].items())))
    return p


def check_counts(out: Path, bag_path: Path, killed: set, lost: set) -> bool:
    """Messages per topic in the bag == messages published (shown as a table). The topics of
    ``killed`` nodes are not checked (their counts died with them); a ``lost`` UAV published
    into the void after its link was cut, so its own topics are shown but not held against the
    run."""
    published: dict[str, int] = {}
    if killed:
        _say(f'killed by a fault: {", ".join(sorted(killed))}; their topics are not checked '
             '(their counts died with them)')
    for f in sorted((out / 'counts').glob('*.json')):
        for topic, n in json.loads(f.read_text()).items():
            published[topic] = published.get(topic, 0) + n
    try:
        from cbf_transport_recording import bag
        recorded = json.loads(bag.counts_path(bag_path).read_text())['counts']
    except (OSError, KeyError, ValueError) as exc:
        _say(f'cannot read the recorder\'s counts ({exc})')
        return False
    width = max(map(len, published), default=10)
    lost_topics = {f'/uav{i}/{t}' for i in lost for t in ('thrust_command', 'safety_status')}
    bad = []
    lines = []
    for topic in sorted(published):
        p, r = published[topic], recorded.get(topic, 0)
        note = '' if p == r else ('   (its UAV was lost)' if topic in lost_topics else '   MISMATCH')
        lines.append(f'  {topic:<{width}}  published {p:>7}  recorded {r:>7}{note}')
        if p != r and topic not in lost_topics:
            bad.append(topic)
    _say('messages per topic:\n' + '\n'.join(lines))
    if bad:
        _say(f'the bag misses messages on {", ".join(bad)}')
    else:
        _say(f'every one of {sum(published.values())} published messages is in the bag')
    return not bad


def _pace_file() -> Path:
    """Where this machine's last lockstep paces are kept (``$XDG_CACHE_HOME/cbf_transport``)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'cbf_transport' / 'lockstep_pace.json'


def graph_key(n: int, record: bool, sensors: bool, viz: bool) -> str:
    """The kind of graph a pace is of (what sets its cost per step: the nodes and the recorder)."""
    return f'n{n}{"-rec" if record else ""}{"-est" if sensors else ""}{"-viz" if viz else ""}'


def remember_pace(key: str, steps_per_s: float) -> None:
    """Keep the pace [steps per wall second] of a lockstep run of this kind of graph."""
    import time
    f = _pace_file()
    try:
        data = json.loads(f.read_text())
    except (OSError, ValueError):
        data = {}                   # none yet, or unreadable: start again
    if not isinstance(data, dict):
        data = {}
    try:
        data[key] = {'steps_per_s': float(steps_per_s), 'when': time.strftime('%Y-%m-%d %H:%M')}
        f.parent.mkdir(parents=True, exist_ok=True)
        tmp = f.with_suffix('.tmp')
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + '\n')
        tmp.replace(f)
    except (OSError, ValueError):
        pass                        # a cache: never a reason to fail a run


def expected_wall(key: str, steps: int) -> str:
    """The wall time a lockstep run of ``steps`` steps should take on this machine, from the last
    pace of the same kind of graph (or what is known when there is none)."""
    try:
        known = json.loads(_pace_file().read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        known = None
    if not isinstance(known, dict) or not isinstance(known.get('steps_per_s'), (int, float)) \
            or not known['steps_per_s'] > 0:
        return (f'{steps} steps; the wall time is measured by this first run of this graph on this machine '
                '(cbf_bench measures the pace)')
    rate = known['steps_per_s']
    return (f'{steps} steps, about {steps / rate:.0f} s of wall time (this machine held {rate:.0f} steps/s in '
            f'its last lockstep run of this graph, {known.get("when", "?")})')
