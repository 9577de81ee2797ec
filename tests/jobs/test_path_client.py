"""``cbf_send_path`` (issue 13 item 4): path files are read and fitted as in a config file, bad ones
are explained; the client waits for the allocator, sends, and prints the answer (exit 0 accepted,
1 rejected). The allocator here is a stand-in node in the test process that decides with the real
``ReferenceSwitcher`` and answers as the allocator node does."""

import subprocess
import sys

import numpy as np
import pytest
from rosutil import CONFIG, ROOT

from cbf_transport_common.validation import ConfigError
from cbf_transport_jobs.path_client import read_path

FIGURE8 = CONFIG / 'paths' / 'live_figure8.yaml'
TOO_FAST = CONFIG / 'paths' / 'live_too_fast.yaml'


def test_path_files_are_fitted_or_explained(tmp_path):
    p = read_path(FIGURE8)
    np.testing.assert_allclose(p.at(p.times[0]).x, [0, 0, 0], atol=1e-12)
    assert len(p.times) == 9 and np.all(np.diff(p.times) > 0)
    csv = read_path(CONFIG / 'paths' / 'lawnmower.csv')
    np.testing.assert_allclose(csv.at(6.0).x, [3.0, 0.0, 0.4], atol=1e-9)
    bad = tmp_path / 'circle.yaml'
    bad.write_text('path:\n  type: circle\n  radius: 1.0\n')
    with pytest.raises(ConfigError, match='waypoints or file'):
        read_path(bad)
    bad.write_text('waypoints: [[0, 0, 0], [1, 0, 0]]\n')
    with pytest.raises(ConfigError, match='needs a mapping `path:`'):
        read_path(bad)
    bad.write_text('path:\n  waypoints: [[0, 0, 0], [1, 0, 0]]\n  sped: 0.5\n')
    with pytest.raises(ConfigError, match='path: unknown key.*sped'):
        read_path(bad)


@pytest.mark.ros
def test_cli_sends_waits_and_prints_the_answer(ros, tmp_path):
    from cbf_transport_common import conversions as cv
    from cbf_transport_common import topics
    from cbf_transport_common.ros import qos
    from cbf_transport_common.system import SystemParams
    from cbf_transport_control.live_reference import ReferenceSwitcher
    from cbf_transport_control.params import ControllerParams
    from cbf_transport_control.path_feasibility import FeasibilityLimits
    from cbf_transport_control.trajectories import Hover
    from cbf_transport_msgs.msg import PathSegments, PathStatus, PlantStatus
    node = ros.node('allocator')
    sw = ReferenceSwitcher(Hover(), FeasibilityLimits.from_params(SystemParams(), ControllerParams.preset('robust')))
    now = 2_000_000_000
    answers = node.create_publisher(PathStatus, topics.PATH_STATUS, qos(topics.STATUS))
    got = []

    def on_path(m):
        got.append(cv.path_request_of(m))
        answers.publish(cv.path_status_msg(sw.submit(got[-1], now)))
    node.create_subscription(PathSegments, topics.PATH, on_path, qos(topics.PATH_QOS))
    plant = node.create_publisher(PlantStatus, topics.PLANT_STATUS, qos(topics.STATUS))
    plant.publish(cv.plant_status_msg(now))

    def client(*args):
        return subprocess.run([sys.executable, '-m', 'cbf_transport_jobs.path_client', *args, '--timeout', '60'],
                              env=ros.env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    ok = client(str(FIGURE8), '--id', '7', '--in', '1.5', '--relative')
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert 'path 7 ACCEPTED: switch at plant t = 3.500 s' in ok.stdout, ok.stdout
    assert got[-1].id == 7 and got[-1].start_ns == 3_500_000_000 and got[-1].relative
    no = client(str(TOO_FAST), '--id', '8', '--at', '4')
    assert no.returncode == 1, no.stdout + no.stderr
    assert 'path 8 REJECTED' in no.stdout and 'too aggressive' in no.stdout and 'times slower' in no.stdout
    late = client('--status', '7')                     # transient local: a late client sees it
    assert late.returncode == 0 and 'path 7 ACCEPTED' in late.stdout, late.stdout
    bad = client(str(tmp_path / 'missing.yaml'))
    assert bad.returncode == 2 and 'no such config file' in bad.stdout, bad.stdout
    assert len(got) == 2
