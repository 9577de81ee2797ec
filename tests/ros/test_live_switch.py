"""The live reference in the graph (issue 13 item 4): a client in the test process sends a path
mid-run; the allocator's reference (``/allocator/status`` in the bag) leaves its current path at
the requested plant time, continuously, and follows the new path; a path that is too fast is
rejected with the reason and changes nothing: the bag equals the in-process run given only the
accepted path, to round-off."""

import subprocess
import sys

import numpy as np
import pytest
import yaml
from rosutil import CONFIG, wait_for

from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_control.live_reference import request_from_path
from cbf_transport_control.trajectories import Line
from cbf_transport_inprocess import closed_loop
from cbf_transport_jobs.live_figure import answers_from_bag
from cbf_transport_jobs.path_client import PathClient, read_path
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 8.0
LINE = {'type': 'line', 'velocity': [0.3, 0.1, 0.0], 'yaw': 0.2}
PATH = {'path': {'type': 'waypoints', 'waypoints': [[0, 0, 0], [0.5, 0.3, 0.2], [1.0, 0.0, 0.2]],
                 'speed': 0.5, 'ramp_time': 0.5, 'yaw_mode': 'fixed', 'yaw': 0.2}}
A_BOUND = 2.0          # [m/s^2] more than any accepted path asks (the cones allow ~1.2 horizontally)


def test_live_switch_follows_the_new_path_and_a_rejection_changes_nothing(ros, tmp_path):
    scenario = tmp_path / 'line.yaml'
    scenario.write_text(yaml.safe_dump({'run': {'duration': DURATION}, 'trajectory': LINE}))
    (tmp_path / 'path.yaml').write_text(yaml.safe_dump(PATH))
    path = read_path(tmp_path / 'path.yaml')
    too_fast = read_path(CONFIG / 'paths' / 'live_too_fast.yaml')
    log = open(tmp_path / 'launcher.log', 'w')
    proc = subprocess.Popen([sys.executable, '-u', '-m', 'cbf_transport_launch.launcher', '--config', str(scenario),
                             '--out', str(tmp_path / 'out'), '--quiet'], env=ros.env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        client = PathClient(ros.node('test_path_client'))
        wait_for(lambda: proc.poll() is None and client.allocator_listening() or proc.poll() is not None,
                 120, 'the allocator to subscribe to the path topic')
        wait_for(lambda: proc.poll() is not None or (client.plant_t or 0.0) >= 0.2, 120, 'the run to begin')
        assert proc.poll() is None, (tmp_path / 'launcher.log').read_text()
        # mid-run, ahead of the plant: a lockstep plant runs several times faster than real time
        # on a free machine, so the switch is 2.5 plant seconds ahead of the newest status
        start = round(client.plant_t + 2.5, 2)
        good = request_from_path(path, 1, round(start * 1e9), relative=True)
        client.send(good)
        wait_for(lambda: 1 in client.answers, 60, 'the answer to path 1')
        bad = request_from_path(too_fast, 2, 0, relative=True)
        client.send(bad)
        wait_for(lambda: 2 in client.answers, 60, 'the answer to path 2')
        assert proc.wait(timeout=180) == 0, (tmp_path / 'launcher.log').read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    ok, no = client.answers[1], client.answers[2]
    assert ok.accepted and ok.switch_ns == good.start_ns, ok.reason
    assert not no.accepted and 'too aggressive' in no.reason and 'times slower' in no.reason, no
    assert [a.id for a in answers_from_bag(tmp_path / 'out' / 'bag')] == [1, 2]     # recorded too

    f = flight_from_bag(tmp_path / 'out' / 'bag')
    t_s, t_p = ok.switch_ns * 1e-9, ok.path_start_ns * 1e-9
    assert t_p <= DURATION - 1.0, 'the run ends before the path has been followed for a second'
    line = Line([0, 0, 0], LINE['velocity'], LINE['yaw'])
    before, after = f.t < t_s, f.t >= t_p
    np.testing.assert_allclose(f.x_ref[before], [line.at(t).x for t in f.t[before]], atol=1e-12)
    here = line.at(t_s)
    expected = [path.at(t - t_p).x + here.x + 0.5 * ok.transition * here.v for t in f.t[after]]
    np.testing.assert_allclose(f.x_ref[after], expected, atol=1e-9)
    # continuous at the switch and where the transition meets the path: no step in position or
    # velocity, as everywhere else on the run
    dt = np.diff(f.t)
    dv = np.linalg.norm(np.diff(f.v_ref, axis=0), axis=1)
    dx = np.linalg.norm(np.diff(f.x_ref, axis=0) - f.v_ref[:-1] * dt[:, None], axis=1)
    ks, kp = int(np.argmax(f.t >= t_s)), int(np.argmax(f.t >= t_p))
    for k in (ks, kp):
        around = slice(k - 5, k + 5)
        assert np.all(dv[around] <= A_BOUND * dt[around]), dv[around]
        assert np.all(dx[around] <= 0.5 * A_BOUND * dt[around] ** 2), dx[around]
    assert np.linalg.norm(f.v_ref[ks]) > 0.25                     # the switch left a moving reference
    assert np.min(f.h) >= 0.0                                      # every cable inside its cone
    on_path = f.t >= t_p + 0.5
    assert np.sqrt(np.mean(f.position_error[on_path] ** 2)) < 0.03

    # the lockstep graph equals the in-process run given the accepted path only
    ref = closed_loop.run(load_config(scenario), live=[(0.0, good)])
    (ans,) = ref.path_answers
    assert (ans.switch_ns, ans.transition, ans.path_start_ns, ans.path_end_ns) == \
        (ok.switch_ns, ok.transition, ok.path_start_ns, ok.path_end_ns)
    assert len(ref.t) == f.steps
    for name in ('x', 'v', 'R', 'x_ref', 'v_ref', 'R_ref', 'q', 'tension', 'thrust', 'mu_d'):
        worst = float(np.max(np.abs(np.asarray(getattr(f, name)) - np.asarray(getattr(ref, name)))))
        assert worst <= 1e-9, (name, worst)
