"""``cbf_markers BAG --out DIR [--rate 30] [--config FILE] [--d-show 0.4]``: the 3D scene of a
run recorded without the visualiser, as a bag of ``/viz/markers`` (``visualization_msgs/
MarkerArray``) and ``/viz/separations``, to open in Foxglove (or RViz) next to the run's own bag
with ``docs/foxglove_layout.json``.

The frames are what the live visualiser sends (``live_scene.LiveScene``: the same markers, the
static parts every second), one every ``1 / rate`` s of plant time, stamped with the step's
plant time; their bag time is the bag time of that step's ``/team/state``, so both bags share
one time line. No rclpy: the bytes come from ``marker_cdr`` and ``conversions``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from cbf_transport_analysis.run_arrays import Flight
from cbf_transport_common import conversions as cv
from cbf_transport_common import topics as T
from cbf_transport_common.validation import ConfigError
from cbf_transport_recording import bag as bagmod

from . import bag_scene as scene
from . import markers as mk
from .live_scene import LiveScene
from .marker_cdr import marker_array_bytes

MARKERS_TOPIC = T.VIZ_MARKERS
DEFAULT_RATE = 30.0


def decimated_steps(t: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the steps kept at ``rate`` [Hz] of plant time: the first step at or after
    each multiple of ``1 / rate`` (the first and every later one at most once)."""
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f'--rate {rate}: must be a positive number of markers per plant second')
    slots = np.floor((t - t[0]) * rate + 1e-9).astype(np.int64)
    return np.flatnonzero(np.r_[True, np.diff(slots) > 0])


def write_marker_bag(flight: Flight, system, out: Path | str, *, rate: float = DEFAULT_RATE,
                     style: mk.MarkerStyle | None = None) -> int:
    """Write the marker bag of one run (a Flight of a bag); returns the number of frames."""
    if flight.log_time_ns is None:
        raise ValueError('write_marker_bag needs the Flight of a bag (flight_from_bag): it lays '
                         'the frames on the bag\'s time line')
    steps = decimated_steps(flight.t, rate)
    live = LiveScene(system, scene.reference_of(flight, system), style or mk.MarkerStyle())
    with bagmod.BagWriter(out, flush_interval=3600) as w:
        for topic, msgtype in T.viz_topics().items():
            w.add_topic(topic, msgtype)
        for k in steps:
            step = scene.step_of(flight, int(k))
            log_ns = int(flight.log_time_ns[k])
            w.write(T.VIZ_MARKERS, marker_array_bytes(live.frame_step(step)), log_ns)
            w.write(T.VIZ_SEPARATIONS, cv.encode_separations(step.stamp_ns, step.separations), log_ns)
    return len(steps)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_markers', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', type=Path, help='a bag recorded by cbf_launch / cbf_paper')
    ap.add_argument('--out', type=Path, required=True, help='folder of the new bag (must not exist)')
    ap.add_argument('--rate', type=float, default=DEFAULT_RATE, help='frames per plant second')
    ap.add_argument('--config', type=Path, help='scenario file of the run (default: the scenario '
                                                'stored in the bag)')
    ap.add_argument('--d-show', type=float, default=mk.MarkerStyle.d_show,
                    help='show D of pairs closer than this [m]')
    a = ap.parse_args(argv)
    try:
        flight, system, source = scene.load_view(a.bag, a.config)
        count = write_marker_bag(flight, system, a.out, rate=a.rate,
                                 style=mk.MarkerStyle(d_show=a.d_show))
    except (bagmod.BagError, ConfigError, ValueError) as err:
        print(f'cbf_markers: error: {err}', file=sys.stderr)
        return 1
    print(f'[markers] {a.out}: {count} frames on {T.VIZ_MARKERS} and {T.VIZ_SEPARATIONS} from '
          f'{a.bag} (system from {source}); open both bags in Foxglove with '
          'docs/foxglove_layout.json', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
