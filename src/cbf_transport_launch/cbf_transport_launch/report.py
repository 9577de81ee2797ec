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
