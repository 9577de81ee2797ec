"""Losing a UAV (issue 6, item 3): 4 UAVs, one SIGKILLed mid-path -> detected, split re-solved
over the other three, the payload keeps tracking, nothing already recorded is lost. 3 UAVs
losing one -> SPLIT_DEGRADED, an ERROR naming the problem, and the launcher ends with exit 1."""

import numpy as np
import pytest
from faultutil import launch, scenario

from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_recording.bag import load_run

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SPLIT_DEGRADED = 4


def t_of(arr):
    return np.asarray(arr['stamp_ns'], dtype=np.int64) * 1e-9


def test_four_uavs_lose_one_and_keep_tracking(tmp_path):
    import yaml
    from rosutil import CONFIG

    from cbf_transport_scenario.scenario_file import load_yaml
    data = load_yaml(CONFIG / 'paper_4uav_fault.yaml')
    data['run']['duration'] = 10.5
    data['faults'].update(kill=['uav2:8.0'], lockstep_timeout=3.0, peer_timeout=5.0)
    cfg = tmp_path / 'fault4.yaml'
    cfg.write_text(yaml.safe_dump(data))
    code, log, out = launch(tmp_path, cfg)
    assert code == 0, log[-4000:]
    assert 'fault at plant t = 8.0' in log and 'SIGKILL uav2' in log
    run = load_run(out / 'bag')
    assert run['/team/state'].count == 2101        # the run went on to the end
    f = flight_from_bag(out / 'bag')
    alloc = run['/allocator/status']
    t_a = t_of(alloc)
    active = alloc['active_uavs']
    after = [list(a) for a, t in zip(active, t_a) if t > 8.1]
    assert after and all(a == [1, 3, 4] for a in after), after[:3]
    before = [list(a) for a, t in zip(active, t_a) if t < 7.9]
    assert all(a == [1, 2, 3, 4] for a in before)
    assert not np.any(alloc['split_status'] == SPLIT_DEGRADED)
    # uav_loss: drop -- UAV 2's cable is released: it reads no tension, and the three cables
    # left never go slack (a released cable is not a slack one)
    st = run['/plant/status']
    assert int(st['slack_steps'][-1]) == 0
    assert np.all(np.abs(f.tension[f.t > 8.2, 1]) < 1e-9)
    assert np.min(f.tension[f.t < 7.9, 1]) > 1.0
    assert np.all(f.status[f.t > 8.2, 1] == 2)          # RELEASED in the team state
    # UAV 2's thrusts: every step up to the kill is in the bag (nothing already recorded is lost)
    th2 = t_of(run['/uav2/thrust_command'])
    assert th2.max() >= 7.99 and len(th2) >= 1600
    # tracking: the payload error returns to the pre-fault level after the transient
    err = f.position_error
    assert np.all(np.isfinite(err))
    assert err[f.t > 8.0].max() < 0.4, err[f.t > 8.0].max()
    # the three survivors' cables stay in the cone (h_i >= 0) after the fault
    for i in (1, 3, 4):
        assert np.min(f.h[f.t > 8.0, i - 1]) > -0.01


def test_three_uavs_lose_one_fail_safe_and_loudly(tmp_path):
    cfg = scenario(tmp_path, run={'duration': 6.0},
                   faults={'kill': ['uav3:1.0'], 'lockstep_timeout': 3.0, 'peer_timeout': 5.0})
    code, log, out = launch(tmp_path, cfg)
    assert code == 1, log[-4000:]
    assert 'only 2 UAV(s) left' in log and 'uncontrollable' in log
    alloc_log = (out / 'logs' / 'allocator.log').read_text()
    assert 'ERROR' in alloc_log and 'uncontrollable' in alloc_log
    run = load_run(out / 'bag')
    alloc = run['/allocator/status']
    t_a = t_of(alloc)
    deg = alloc['split_status'][t_a > 1.01]
    assert len(deg) > 0 and np.all(deg == SPLIT_DEGRADED)
    # the fail-safe hold keeps the payload from falling during the 0.5 s the run goes on
    assert np.all(np.isfinite(run['/team/state'].vec('payload_position')))
