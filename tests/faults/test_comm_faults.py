"""Communication faults (issue 6, item 6): in real time, faults.link_drop / link_delay act on the
allocator -> UAV commands: the bag shows the dropped commands (fewer allocator commands than
allocator steps), the log counts them, and the run goes on (UAVs hold the newest command).

The real-time runs here are at 50 Hz (1 ms RK4 steps as at 200 Hz): what they test does not
depend on the rate, and the launcher's preflight refuses a real-time rate the machine cannot hold
with a margin (100 Hz needs 125 lockstep steps/s; a loaded 2-core machine held 81 in CI)."""

import re

import numpy as np
import pytest
from faultutil import launch, scenario

from cbf_transport_recording.bag import load_run

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REALTIME = {'mode': 'realtime', 'command_timeout': 2.0, 'control_rate': 50.0, 'substeps': 20}


@pytest.mark.realtime
def test_lossy_delayed_link_in_real_time(tmp_path):
    cfg = scenario(tmp_path, run={'duration': 3.0}, trajectory={'start': 'smooth'},
                   simulator=REALTIME,
                   faults={'link_drop': 0.3, 'link_delay': 0.01, 'link_seed': 1, 'peer_timeout': 3.0})
    code, log, out = launch(tmp_path, cfg)
    assert code == 0, log[-3000:]
    alog = (out / 'logs' / 'allocator.log').read_text()
    m = re.search(r'emulated link: (\d+) commands dropped, (\d+) delayed', alog)
    assert m, alog[-2000:]
    dropped, delayed = int(m.group(1)), int(m.group(2))
    run = load_run(out / 'bag', topics=['/allocator/status', '/uav1/allocator_command', '/team/state'])
    steps = run['/allocator/status'].count
    sent = run['/uav1/allocator_command'].count
    assert dropped > 0.2 * 3 * steps and delayed > 0
    assert sent < 0.8 * steps                     # about 30 % of UAV 1's commands never came
    assert np.all(np.isfinite(run['/team/state'].vec('payload_position')))


def test_link_faults_need_real_time(tmp_path):
    from cbf_transport_common.validation import ConfigError
    from cbf_transport_scenario.scenario_file import load_config
    with pytest.raises(ConfigError, match='simulator.mode: realtime'):
        load_config(scenario(tmp_path, faults={'link_drop': 0.1}))


@pytest.mark.realtime
def test_real_time_starts_after_every_uav_answered_t0_with_a_command(tmp_path):
    """Real time begins with one lockstep step: the plant's clock runs only once every UAV has
    answered t = 0, and the UAVs answer it with a real allocator command (not the safe hold
    of "no command yet", which is what a UAV whose first command is still in flight sends)."""
    cfg = scenario(tmp_path, run={'duration': 1.0}, trajectory={'start': 'smooth'},
                   simulator=REALTIME, faults={'peer_timeout': 3.0})
    code, log, out = launch(tmp_path, cfg)
    assert code == 0, log[-3000:]
    assert 'every UAV answered t = 0' in (out / 'logs' / 'simulator.log').read_text()
    run = load_run(out / 'bag', topics=[f'/uav{i}/safety_status' for i in (1, 2, 3)])
    for i in (1, 2, 3):
        ss = run[f'/uav{i}/safety_status']
        first = int(np.argmin(ss['stamp_ns']))
        assert ss['stamp_ns'][first] == 0
        assert ss['qp_status'][first] != 5, f'UAV {i} answered t = 0 with the safe hold'
        assert 'no command yet' not in (out / 'logs' / f'uav{i}.log').read_text()
