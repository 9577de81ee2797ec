"""The controllers are unchanged: the paper's scenario (config/paper.yaml, default controller)
through the node graph with the MuJoCo plant (``launch.plant`` = cbf_transport_mujoco/mujoco_plant),
3 s in lockstep, against the rigid plant's run of the same length.

The rigid plant's run is the in-process reference run (``closed_loop.run``), which equals the
rigid plant's graph to 1e-9 (``tests/ros/test_graph_equals_reference.py``). Checked:

- the launcher runs the graph with the MuJoCo plant to the end (exit 0, every message in the bag);
- the bag equals the in-process run of the same controllers on the MuJoCo plant to 1e-9 (the
  node wraps the plant and adds nothing);
- cones held (min h > 0), no contact (``/plant/status.contact_steps`` 0, min D > 0), no slack;
- the RMS position error after 1 s is within 0.5 cm of the rigid plant's (the issue's bound at
  full length; README: 20 s), and the payload path within 1e-4 m of the rigid plant's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosutil import CONFIG

from cbf_transport_analysis.metrics import flight_metrics
from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_inprocess import closed_loop
from cbf_transport_launch.launcher import Launcher
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 3.0
WINDOW = 1.0
MUJOCO = {'plant': {'package': 'cbf_transport_mujoco', 'executable': 'mujoco_plant'}}
FIELDS = ('x', 'v', 'R', 'Omega', 'q', 'omega', 'uav_position', 'tension', 'h', 'D', 'thrust', 'mu_d')


def test_the_paper_scenario_on_the_mujoco_plant(tmp_path):
    over = {'run': {'duration': DURATION}}
    cfg = load_config(CONFIG / 'paper.yaml', dict(over, launch=MUJOCO))
    assert Launcher(cfg, tmp_path / 'graph', quiet=True).run() == 0
    graph = flight_from_bag(tmp_path / 'graph' / 'bag')
    status = graph.extra['plant_status']
    soft = closed_loop.run(cfg)     # in process, on the plant cfg names (the MuJoCo plant)
    rigid = closed_loop.run(load_config(CONFIG / 'paper.yaml', over))
    k = round(DURATION * 200)
    assert graph.steps == len(soft.t) == len(rigid.t) == k
    worst = {f: float(np.max(np.abs(getattr(graph, f) - getattr(soft, f)))) for f in FIELDS}
    assert max(worst.values()) <= 1e-9, worst

    m, r = flight_metrics(graph, WINDOW), flight_metrics(rigid, WINDOW)
    assert m['min_h'] > 0.0 and math.isnan(m['first_cone_exit_time'])
    assert m['min_D'] > 0.0 and status['contact_steps'] == 0
    assert m['slack_steps'] == 0 and status['slack_steps'] == 0 and m['min_tension'] > 0.0
    assert abs(m['position_rms'] - r['position_rms']) < 0.005, (m['position_rms'], r['position_rms'])
    assert np.max(np.abs(graph.x - rigid.x)) < 1e-4
