"""Every message type crosses a process boundary intact (issue: interface package)."""

import os
import subprocess
import sys

import pytest

from cbf_transport_bench import message_roundtrip as smoke
from cbf_transport_common.domain import reserve_domain_id
from cbf_transport_common.ros import isolated_env

pytestmark = pytest.mark.ros


def test_every_type_round_trips_between_processes():
    with reserve_domain_id(env={}) as dom:
        result = smoke.run(dom.domain_id, timeout=60)
    assert set(result) == set(smoke.TYPES)
    assert all(r == 'ok' for r in result.values()), result


def test_samples_fill_every_field():
    """The smoke samples would hide a broken field if they left it at its default."""
    import cbf_transport_msgs.msg as M
    for name, msg in smoke.sample_messages().items():
        default = getattr(M, name)()
        for field in msg.get_fields_and_field_types():
            if field == 'header':
                assert msg.header.frame_id != default.header.frame_id
                continue
            assert getattr(msg, field) != getattr(default, field), f'{name}.{field} left default'


def test_isolated_env_sets_loopback_and_domain():
    env = isolated_env(42, base={'ROS_AUTOMATIC_DISCOVERY_RANGE': ''})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and env['ROS_DOMAIN_ID'] == '42'


def test_domain_reservations_are_exclusive():
    a = reserve_domain_id(env={})
    b = reserve_domain_id(env={})
    try:
        assert a.domain_id != b.domain_id
        # another process cannot take a held id either
        code = ('from cbf_transport_common.domain import reserve_domain_id as r;'
                'print(r(env={}).domain_id)')
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             env=os.environ, check=True).stdout.split()[-1]
        assert int(out) not in (a.domain_id, b.domain_id)
    finally:
        a.release()
        b.release()


def test_bad_domain_id_is_explained():
    with pytest.raises(ValueError, match='not a domain id'):
        reserve_domain_id(env={'ROS_DOMAIN_ID': 'seven'})


def test_a_session_with_another_discovery_range_is_refused(tmp_path):
    """The suite refuses to run with discovery beyond loopback (tests/conftest.py), before any test
    starts ROS."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    tests = Path(__file__).resolve().parents[1]
    for name in ('conftest.py', 'machine.py'):
        shutil.copy(tests / name, tmp_path / name)
    (tmp_path / 'test_nothing.py').write_text('def test_nothing():\n    pass\n')
    # a session of its own: not this suite's machine lock (its test would wait for this one)
    env = {k: v for k, v in os.environ.items() if k != 'CBF_TEST_MACHINE_DIR'}
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    r = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '--rootdir', str(tmp_path),
                        '-c', '/dev/null', str(tmp_path)], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and 'only run with LOCALHOST discovery' in r.stdout + r.stderr, r.stdout + r.stderr
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    ok = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '--rootdir', str(tmp_path),
                         '-c', '/dev/null', str(tmp_path)], env=env, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stdout + ok.stderr
