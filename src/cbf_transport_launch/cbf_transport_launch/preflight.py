"""Before a real-time run: can this machine hold the requested control rate?

The same graph (same nodes, same recorder setting, same priority) runs in lockstep for
``launch.preflight_duration`` plant seconds; its pace after the first quarter -- plant steps per
wall second, from the plant's own marks -- is what this machine can do now, with everything else it is running. A
real-time run at rate f needs every step's round trip (plant -> allocator -> UAVs -> plant) to
fit in one period, so it is allowed when ``pace >= preflight_margin * f``; otherwise it is
refused, naming the highest rate of :data:`RATES` the measured pace holds.
"""

from __future__ import annotations

import dataclasses

#: Control rates with a whole number of nanoseconds per period [Hz].
RATES = (1000, 800, 500, 400, 250, 200, 160, 125, 100, 80, 50, 40, 25, 20, 10)


@dataclasses.dataclass(frozen=True)
class Verdict:
    ok: bool
    rate: float                 # requested [Hz]
    pace: float | None          # steps per wall second held in lockstep
    margin: float
    highest: int | None         # highest rate of RATES the pace holds (None: not even the lowest)

    def text(self) -> str:
        if self.pace is None:
            return 'the preflight run measured no pace (see its logs)'
        need = self.margin * self.rate
        head = (f'this machine held {self.pace:.0f} steps/s in lockstep; real time at '
                f'{self.rate:g} Hz needs {need:.0f} (x{self.margin:g})')
        if self.ok:
            return head + ': it can'
        best = (f'the highest rate it can hold now is {self.highest} Hz (--set simulator.control_rate='
                f'{self.highest} with substeps to keep a 1 ms RK4 step)' if self.highest else
                'it cannot hold even 10 Hz now')
        return (f'{head}: it cannot; {best}; or free the machine, or skip this check with '
                '--set launch.preflight=off')


def decide(rate: float, pace: float | None, margin: float) -> Verdict:
    """The verdict for a measured ``pace`` [steps/s] (pure)."""
    if pace is None:
        return Verdict(False, rate, None, margin, None)
    highest = next((r for r in RATES if pace >= margin * r), None)
    return Verdict(pace >= margin * rate, rate, pace, margin, highest)
