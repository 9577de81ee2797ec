"""Before a real-time run the launcher measures whether this machine holds the rate (preflight):
a rate it cannot hold is refused with the highest rate it can, before any real-time node runs."""

import pytest
from faultutil import launch, scenario

from cbf_transport_launch import preflight


def test_decide_names_the_highest_rate_the_pace_holds():
    v = preflight.decide(200.0, 300.0, 1.25)
    assert v.ok and 'it can' in v.text()
    v = preflight.decide(200.0, 150.0, 1.25)
    assert not v.ok and v.highest == 100 and '100 Hz' in v.text() and 'launch.preflight=off' in v.text()
    v = preflight.decide(500.0, 5.0, 1.25)
    assert not v.ok and v.highest is None and 'cannot hold even 10 Hz' in v.text()
    assert not preflight.decide(200.0, None, 1.25).ok
    assert all(1e9 / r == int(1e9 / r) for r in preflight.RATES)        # whole-nanosecond periods


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.realtime
def test_a_rate_this_machine_cannot_hold_is_refused_before_the_run(tmp_path):
    # a margin no machine meets: the graph would need 10x the rate in lockstep
    cfg = scenario(tmp_path, run={'duration': 5.0, 'record': False}, simulator={'mode': 'realtime'},
                   launch={'preflight_margin': 10.0, 'preflight_duration': 0.5})
    code, log, out = launch(tmp_path, cfg)
    assert code == 1, log[-3000:]
    assert 'preflight: this machine held' in log and 'it cannot; the highest rate it can hold' in log
    # refused only after every try fell short (launch.preflight_tries, 2 by default)
    assert 'measuring again (2 of 2' in log and log.count('measuring again') == 1, log[-3000:]
    assert (out / 'preflight' / 'counts' / 'timing').is_dir() and (out / 'preflight_2' / 'counts' / 'timing').is_dir()
    assert not (out / 'logs' / 'simulator.log').exists(), 'the real-time run must not start'


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.realtime
def test_a_rate_this_machine_holds_passes_and_the_run_starts(tmp_path):
    cfg = scenario(tmp_path, run={'duration': 1.0, 'record': False},
                   simulator={'mode': 'realtime', 'control_rate': 20.0, 'substeps': 50},
                   launch={'preflight_duration': 0.5})
    code, log, out = launch(tmp_path, cfg)
    assert code == 0, log[-3000:]
    assert 'real time at 20 Hz needs 25 (x1.25): it can' in log and 'measuring again' not in log
    assert not (out / 'preflight_2').exists()
    assert 'every UAV answered t = 0' in (out / 'logs' / 'simulator.log').read_text()
