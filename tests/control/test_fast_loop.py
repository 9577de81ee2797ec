"""The in-process run (``closed_loop.run``: flat buffers, the UAVs' steps in one compiled call,
D after the run) equals, to 1e-9, the same lockstep protocol stepped object by object through
the API the nodes use: ``Plant.observe()`` states, a ``TeamState`` into ``Allocator.step``, each
UAV's ``UavController.step`` on its states and command, ``UavFeedback`` of what the plant
applied, ``separations`` per step. Paper and smooth starts, CBF on and off, 3 and 4 UAVs, the
constrained split, the printed variant's switches, the HOCBF row, model mismatch under random
disturbances."""

import math
from pathlib import Path

import numpy as np
import pytest

from cbf_transport_common.separation import separations
from cbf_transport_common.states import TeamState, UavFeedback
from cbf_transport_control.allocator import Allocator
from cbf_transport_control.uav_controller import UavController
from cbf_transport_inprocess import closed_loop as rr
from cbf_transport_scenario.scenario_file import load_config
from cbf_transport_sim.plant import Plant

CONFIG = Path(__file__).resolve().parents[2] / 'config'
CORNERS = [[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]]
DURATION = 5.0
TOL = 1e-9


def object_loop(cfg) -> dict:
    """The lockstep protocol on the message-level objects (the loop the in-process run had before
    it used flat buffers): arrays of x, thrust, mu_d, h, D, tension, qp_status."""
    system, plant_params = cfg['system'], cfg['simulator']
    plant = Plant.from_params(system, plant_params, cfg['disturbances'], cfg['initial'].state(system),
                              cfg['initial'].thrust(system))
    model = cfg.objects.get('controller_system', system)
    alloc = Allocator(model, cfg['controller'], cfg['trajectory'])
    n = system.n
    uavs = [UavController(i + 1, model, cfg['controller']) for i in range(n)]
    steps = int(round(cfg['run'].duration / (plant_params.control_period_ns * 1e-9)))
    held = np.zeros((n, 3))
    feedback = [UavFeedback(i + 1, False, 0, np.zeros(3), False) for i in range(n)]
    cos_tc = math.cos(system.cone_half_angle)
    rec = {k: [] for k in ('x', 'thrust', 'mu_d', 'h', 'D', 'tension', 'qp_status')}
    for k in range(steps):
        payload, cables = plant.observe()
        commands, status = alloc.step(TeamState(payload.stamp_ns, k, payload, cables, feedback))
        outs = [uavs[i].step(payload, cables[i], commands[i]) for i in range(n)]
        for i, (thrust, _) in enumerate(outs):
            if plant_params.thrust_acceptable(thrust.thrust):
                held[i] = thrust.thrust
                feedback[i] = UavFeedback.of(thrust)
        pairs = separations(np.array([c.uav_position for c in cables]), plant.attachment_points_world(),
                            system.uav_size, system.uav_thickness)
        rec['x'].append(payload.position)
        rec['thrust'].append([th.thrust for th, _ in outs])
        rec['mu_d'].append([c.desired_cable_force for c in commands])
        rec['h'].append([c.direction[2] - cos_tc for c in cables])
        rec['D'].append([d for _, _, d, _ in pairs])
        rec['tension'].append([c.tension for c in cables])
        rec['qp_status'].append([s.qp_status for _, s in outs])
        plant.step(held)
    return {k: np.array(v, dtype=float) for k, v in rec.items()}


CASES = {
    'paper_cbf': {},
    'paper_no_cbf': {'controller': {'cbf': {'enabled': False}}},
    'smooth_cbf': {'trajectory': {'start': 'smooth'}},
    'smooth_no_cbf': {'trajectory': {'start': 'smooth'}, 'controller': {'cbf': {'enabled': False}}},
    '4uav_paper_cbf': {'system': {'attachment_points': CORNERS}},
    '4uav_paper_no_cbf': {'system': {'attachment_points': CORNERS}, 'controller': {'cbf': {'enabled': False}}},
    '4uav_smooth_cbf': {'system': {'attachment_points': CORNERS}, 'trajectory': {'start': 'smooth'}},
    '4uav_smooth_no_cbf': {'system': {'attachment_points': CORNERS}, 'trajectory': {'start': 'smooth'},
                           'controller': {'cbf': {'enabled': False}}},
    'constrained': {'controller': {'split': {'mode': 'constrained'}}},
    'printed_no_cbf_smooth': {'controller': {'variant': 'printed', 'cbf': {'enabled': False}},
                              'trajectory': {'start': 'smooth'}},
    'hocbf_paper_bound': {'controller': {'cbf': {'barrier': 'hocbf', 'bound': 'paper'}}},
    'mismatch_random': {'mismatch': {'payload_mass': 0.2, 'cable_length': 0.05, 'attachment_points': 0.1,
                                     'seed': 1},
                        'disturbances': {'profile': 'random', 'seed': 2, 'gust_rate': 2.0}},
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_fast_loop_equals_the_object_loop(case):
    cfg = load_config(CONFIG / 'paper.yaml', {**CASES[case], 'run': {'duration': DURATION}})
    fast = rr.run(cfg)
    slow = object_loop(cfg)
    assert not fast.diverged and len(fast.t) == len(slow['x']) == round(DURATION * 200)
    worst = {key: float(np.max(np.abs(np.asarray(getattr(fast, key), float) - slow[key]))) for key in slow}
    assert max(worst.values()) <= TOL, worst
    # the run did something the comparison can see: the QP ran (CBF on, paper start: the smooth
    # start needs it from about 4.3 s on with 3 UAVs) and the payload moved
    if cfg['controller'].cbf.enabled and cfg['trajectory'].start == 'paper':
        assert np.any(fast.qp_time > 0.0)
    assert float(np.max(np.abs(fast.x - fast.x[0]))) > 0.05
