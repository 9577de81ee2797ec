"""``python -m cbf_transport_inprocess.warm``: compile every numba kernel of a run once (the
plant's and the controllers'; numba caches them beside the sources), by a few in-process steps
of the paper's scenario with 3 and with 4 UAVs and the constrained split. ``ros2_ws/setup.sh``
runs it after a build, so that no node of the first run compiles during its start-up."""

from __future__ import annotations

import sys
import time


def main() -> int:
    from cbf_transport_scenario.options import default_config

    from . import closed_loop
    t0 = time.monotonic()
    paper = default_config()
    for config, over in ((paper, {}), (paper.parent / 'paper_4uav_fault.yaml', {'faults': {'kill': []}})):
        for split in ('min_norm', 'constrained'):
            cfg = closed_loop.load(config, closed_loop.overrides_for(duration=0.05, sets=dict(
                over, controller={'split': {'mode': split}})))
            closed_loop.run(cfg)
    print(f'[warm] kernels compiled (or loaded from the cache) in {time.monotonic() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
