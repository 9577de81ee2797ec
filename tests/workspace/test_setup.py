"""The one-command set-up: idempotent, and loud when a step fails."""

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SETUP = ROOT / 'ros2_ws' / 'setup.sh'


def run_setup(env_extra=None, *args):
    env = dict(os.environ, **(env_extra or {}))
    return subprocess.run(['bash', str(SETUP), *args], env=env, capture_output=True, text=True,
                          timeout=900)


def test_rerun_is_a_no_op():
    first = run_setup()
    assert first.returncode == 0, first.stderr
    site = ROOT / 'ros2_ws' / '.venv' / 'lib' / 'python3.11' / 'site-packages'
    before = {p.name: p.stat().st_mtime_ns for p in site.iterdir()}
    second = run_setup()
    assert second.returncode == 0, second.stderr
    assert 'dependencies up to date' in second.stderr
    assert 'workspace build up to date' in second.stderr
    assert 'installing' not in second.stderr and 'building' not in second.stderr
    after = {p.name: p.stat().st_mtime_ns for p in site.iterdir()}
    assert after == before, 'a re-run touched the installed packages'


def test_missing_dependency_fails_with_a_clear_error(tmp_path):
    lock = tmp_path / 'bad.lock'
    lock.write_text('cbf-transport-no-such-package-xyz==0.0.1\n')
    res = run_setup({'CBF_VENV': str(tmp_path / 'venv'), 'CBF_LOCK': str(lock)})
    assert res.returncode != 0
    assert 'ERROR: pip could not install' in res.stderr and str(lock) in res.stderr
    assert 'ready in' not in res.stderr
    # nothing is marked as installed, so the next run tries again
    assert not (tmp_path / 'venv' / '.cbf_deps_stamp').exists()


def test_missing_lock_file_is_named(tmp_path):
    res = run_setup({'CBF_VENV': str(tmp_path / 'venv'), 'CBF_LOCK': str(tmp_path / 'gone.lock')})
    assert res.returncode != 0
    assert 'gone.lock is missing' in res.stderr and 'git checkout' in res.stderr


def test_wrong_python_is_refused(tmp_path):
    res = run_setup({'CBF_VENV': str(tmp_path / 'venv'), 'CBF_PYTHON': 'no-such-python3.11'})
    assert res.returncode != 0
    assert "'no-such-python3.11' not found" in res.stderr


def test_unknown_option():
    res = run_setup(None, '--frobnicate')
    assert res.returncode == 2 and "unknown option '--frobnicate'" in res.stderr


def test_build_outputs_are_ignored_by_git():
    out = subprocess.run(['git', 'check-ignore', 'ros2_ws/build', 'ros2_ws/install', 'ros2_ws/log',
                          'ros2_ws/.venv'], cwd=ROOT, capture_output=True, text=True)
    assert out.stdout.split() == ['ros2_ws/build', 'ros2_ws/install', 'ros2_ws/log', 'ros2_ws/.venv']
