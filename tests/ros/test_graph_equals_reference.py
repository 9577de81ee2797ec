"""In lockstep, the distributed graph's bag and the in-process reference run agree to 1e-9 on
every state at every step (issue: end to end, item 5)."""

import numpy as np
import pytest

from cbf_transport_bringup import reference_run
from cbf_transport_bringup.bag import load_run
from cbf_transport_bringup.config import load_config
from cbf_transport_bringup.launcher import Launcher
from cbf_transport_common.geometry import quaternion_to_rotation
from rosutil import CONFIG

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 1.5


# the controllers' model off the plant's (they get ScenarioConfig.controller_system as their
# system parameters), under the seeded random disturbance profile
MISMATCH = {'mismatch': {'payload_mass': 0.2, 'cable_length': 0.05, 'attachment_points': 0.1, 'seed': 1},
            'disturbances': {'profile': 'random', 'seed': 2, 'gust_rate': 2.0}}


@pytest.mark.parametrize('cbf, extra', [(True, {}), (False, {}), (True, MISMATCH)],
                         ids=['cbf', 'no_cbf', 'mismatch_random'])
def test_graph_bag_equals_in_process_run(tmp_path, cbf, extra):
    over = {'run': {'duration': DURATION}, 'controller': {'cbf': {'enabled': cbf}}, **extra}
    cfg = load_config(CONFIG / 'paper.yaml', over)
    assert Launcher(cfg, tmp_path / 'graph', quiet=True).run() == 0
    bag = load_run(tmp_path / 'graph' / 'bag')
    ref = reference_run.run(load_config(CONFIG / 'paper.yaml', over))
    ps = bag['/payload/state']
    k = len(ref.t)
    # the graph also publishes (and answers) the final state at t = duration
    assert k == round(DURATION * 200) and ps.count == k + 1
    np.testing.assert_array_equal(ps['stamp_ns'][:k], np.round(ref.t * 1e9).astype(np.int64))
    worst = {}

    def diff(name, a, b):
        worst[name] = float(np.max(np.abs(np.asarray(a, float)[:k] - np.asarray(b, float))))

    diff('x', ps.vec('position'), ref.x)
    diff('v', ps.vec('velocity'), ref.v)
    diff('R', np.array([quaternion_to_rotation(q) for q in ps.quat('orientation')]), ref.R)
    diff('Omega', ps.vec('angular_velocity'), ref.Omega)
    n = ref.q.shape[1]
    for i in range(n):
        cs = bag[f'/uav{i + 1}/cable_state']
        diff(f'q{i + 1}', cs.vec('direction'), ref.q[:, i])
        diff(f'omega{i + 1}', cs.vec('angular_velocity'), ref.omega[:, i])
        diff(f'T{i + 1}', cs['tension'], ref.tension[:, i])
        th = bag[f'/uav{i + 1}/thrust_command']
        diff(f'u{i + 1}', th.vec('thrust'), ref.thrust[:, i])
        cmd = bag[f'/uav{i + 1}/allocator_command']
        diff(f'mu{i + 1}', cmd.vec('desired_cable_force'), ref.mu_d[:, i])
    sep = bag['/separations']
    diff('D', sep['pairs.distance'], ref.D)
    assert max(worst.values()) <= 1e-9, worst
