"""``cbf_markers BAG --out DIR [--rate 30]``: the 3D scene of a recorded run as a bag of
``visualization_msgs/MarkerArray`` on ``/viz/markers``, to open in Foxglove (or RViz) next to
the run's own bag with ``docs/foxglove_layout.json``.

One MarkerArray (``markers.flight_markers`` of that step, with the reference path and the path
flown so far) every ``1 / rate`` s of plant time, stamped with the step's plant time; its bag
time is the bag time of that step's ``/payload/state``, so both bags share one time line. Uses
the message classes and ``rclpy.serialization`` only (no node, no ROS graph).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from cbf_transport_common.validation import ConfigError

from . import bag as bagmod
from . import markers as mk
from .animate import frame_markers
from .flight import FlightArrays, load_flight, system_for_bag
from .marker_msgs import MSG_TYPE, to_marker_array

MARKERS_TOPIC = '/viz/markers'
DEFAULT_RATE = 30.0


def decimated_steps(t: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the steps kept at ``rate`` [Hz] of plant time: the first step at or after
    each multiple of ``1 / rate`` (the first and every later one at most once)."""
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f'--rate {rate}: must be a positive number of markers per plant second')
    slots = np.floor((t - t[0]) * rate + 1e-9).astype(np.int64)
    return np.flatnonzero(np.r_[True, np.diff(slots) > 0])


def write_marker_bag(flight: FlightArrays, system, out: Path | str, *, rate: float = DEFAULT_RATE,
                     style: mk.MarkerStyle | None = None) -> int:
    """Write the marker bag of one run; returns the number of MarkerArray messages."""
    steps = decimated_steps(flight.t, rate)
    style = style or mk.MarkerStyle()
    with bagmod.BagWriter(out, flush_interval=3600) as w:
        w.add_topic(MARKERS_TOPIC, MSG_TYPE)
        for k in steps:
            msg = to_marker_array(frame_markers(flight, int(k), system, style))
            w.write(MARKERS_TOPIC, serialize_message(msg), int(flight.log_time_ns[k]))
    return len(steps)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_markers', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', type=Path, help='a bag recorded by cbf_launch / cbf_paper')
    ap.add_argument('--out', type=Path, required=True, help='folder of the new bag (must not exist)')
    ap.add_argument('--rate', type=float, default=DEFAULT_RATE, help='MarkerArrays per plant second')
    ap.add_argument('--config', type=Path, help="scenario file of the run (default: the run's "
                                                'params/simulator.yaml, else config/paper.yaml)')
    ap.add_argument('--d-show', type=float, default=mk.MarkerStyle.d_show,
                    help='show D of pairs closer than this [m]')
    a = ap.parse_args(argv)
    try:
        flight = load_flight(a.bag)
        system, source = system_for_bag(a.bag, a.config)
        count = write_marker_bag(flight, system, a.out, rate=a.rate,
                                 style=mk.MarkerStyle(d_show=a.d_show))
    except (bagmod.BagError, ConfigError, ValueError) as err:
        print(f'cbf_markers: error: {err}', file=sys.stderr)
        return 1
    print(f'[markers] {a.out}: {count} MarkerArrays on {MARKERS_TOPIC} from {a.bag} '
          f'(system from {source}); open both bags in Foxglove with docs/foxglove_layout.json',
          file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
