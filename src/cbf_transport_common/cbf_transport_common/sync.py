"""Pairing the messages of one control step by their stamp (no rclpy).

A node of the graph needs several messages of the same step (stamp) before it can compute;
they arrive on different topics in any order. :class:`StepSync` keeps them per stamp and hands
out the oldest step whose every required slot is filled, in stamp order. Older incomplete steps
are dropped when a newer one completes (real time) or kept until complete (lockstep).
"""

from __future__ import annotations


class StepSync:
    """Collect ``put(stamp_ns, slot, value)``; ``pop_ready()`` -> ``(stamp_ns, {slot: value})``.

    Args:
        slots: the slots every step needs (e.g. ``{'payload', 'cable1', 'cable2', ...}``).
        keep: how many distinct pending stamps to keep at most; the oldest are dropped beyond
            it (a bound on memory when a peer is silent).
    """

    def __init__(self, slots, keep: int = 1000):
        self.slots = frozenset(slots)
        self.keep = keep
        self.pending: dict[int, dict] = {}
        self.last_done: int | None = None
        self.dropped = 0

    def set_slots(self, slots) -> None:
        """Change the required slots (e.g. a UAV was lost); pending steps are re-checked."""
        self.slots = frozenset(slots)

    def put(self, stamp_ns: int, slot, value) -> bool:
        """Store one message; False if its step was already handed out (a late duplicate)."""
        if self.last_done is not None and stamp_ns <= self.last_done:
            return False
        self.pending.setdefault(stamp_ns, {})[slot] = value
        while len(self.pending) > self.keep:
            del self.pending[min(self.pending)]
            self.dropped += 1
        return True

    def pop_ready(self, in_order: bool = True):
        """The oldest complete step, or None.

        ``in_order=True`` (lockstep): only the oldest pending step may complete.
        ``in_order=False`` (real time): the newest complete step is returned and every older
        pending step is dropped.
        """
        if not self.pending:
            return None
        if in_order:
            stamp = min(self.pending)
            if not self.slots <= self.pending[stamp].keys():
                return None
        else:
            done = [s for s, d in self.pending.items() if self.slots <= d.keys()]
            if not done:
                return None
            stamp = max(done)
            for s in [s for s in self.pending if s < stamp]:
                del self.pending[s]
                self.dropped += 1
        self.last_done = stamp
        return stamp, self.pending.pop(stamp)

    def missing(self) -> set:
        """Slots still missing for the oldest pending step (for diagnostics)."""
        if not self.pending:
            return set(self.slots)
        return set(self.slots - self.pending[min(self.pending)].keys())
