"""Every bad scenario file stops the launch with a message naming the file, the key and the fix."""

import subprocess
import sys

import pytest

from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario.scenario_file import load_config

# (name, file contents, substrings the error must contain)
BAD = [
    ('not yaml', 'system: {payload_mass: 1.8\n', ['not valid YAML', 'line']),
    ('top level a list', '- 1\n- 2\n', ['top level must be a mapping']),
    ('unknown section', 'sytem: {}\n', ['unknown key(s) sytem']),
    ('unknown key', 'system: {payload_mas: 1.8}\n', ['system', 'unknown key(s) payload_mas', 'known keys']),
    ('negative mass', 'system: {payload_mass: -1.8}\n', ['system.payload_mass', 'must be > 0']),
    ('mass is text', 'system: {payload_mass: heavy}\n', ['system.payload_mass', 'must be a number']),
    ('zero cable length', 'system: {cable_length: [1.0, 0.0, 1.0]}\n', ['system.cable_length', '> 0']),
    ('one rho too few', 'system: {attachment_points: [[0.4, 0, 0.2], [-0.4, 0.3, 0.2]]}\n',
     ['system.attachment_points', 'at least 3 UAVs']),
    ('rho of 2 numbers', 'system: {attachment_points: [[0.4, 0], [-0.4, 0.3], [-0.4, -0.3]]}\n',
     ['system.attachment_points', 'shape N x 3']),
    ('masses do not match UAVs', 'system: {uav_mass: [1.0, 1.0]}\n', ['system.uav_mass', 'one entry per UAV (3)']),
    ('collinear rho', 'system: {attachment_points: [[0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]]}\n',
     ['system.attachment_points', 'collinear']),
    ('inertia not positive', 'system: {payload_inertia: [0.078, -0.12, 0.15]}\n',
     ['system.payload_inertia', 'positive definite']),
    ('cone angle too big', 'system: {cone_half_angle: 2.0}\n', ['system.cone_half_angle', 'must be <']),
    ('nan gravity', 'system: {gravity: .nan}\n', ['system.gravity', 'finite']),
    ('rate not whole ns', 'simulator: {control_rate: 300}\n', ['simulator.control_rate', 'whole number of nanoseconds']),
    ('rate above the ceiling', 'simulator: {control_rate: 1.0e+9}\n', ['simulator.control_rate', '<= 10000']),
    ('zero substeps', 'simulator: {substeps: 0}\n', ['simulator.substeps', '>= 1']),
    ('bad mode', 'simulator: {mode: fast}\n', ['simulator.mode', 'lockstep, realtime']),
    ('duration text', 'run: {duration: twenty}\n', ['run.duration', 'must be a number']),
    ('negative duration', 'run: {duration: -5}\n', ['run.duration', 'must be > 0']),
    ('bad storage', 'run: {storage: rosbag1}\n', ['run.storage', 'mcap, sqlite3']),
    ('bad variant', 'controller: {variant: fancy}\n', ['controller.variant', 'printed, robust']),
    ('negative gain', 'controller: {payload_gains: {k_x: -6}}\n', ['controller.payload_gains.k_x', 'must be >']),
    ('bad bound', 'controller: {cbf: {bound: loose}}\n', ['controller.cbf.bound']),
    ('cbf switch not bool', 'controller: {cbf: {enabled: maybe}}\n', ['controller.cbf.enabled', 'true or false']),
    ('bad trajectory', 'trajectory: {type: spiral}\n', ['trajectory.type', 'paper_sine']),
    ('bad start', 'trajectory: {start: sudden}\n', ['trajectory.start', 'paper, smooth']),
    ('disturbance scale', 'disturbances: {scale: -1}\n', ['disturbances.scale', '>= 0']),
    ('initial position shape', 'initial: {position: [0, 0]}\n', ['initial.position', 'shape 3']),
    ('section not a mapping', 'simulator: 200\n', ['simulator', 'must be a mapping']),
]


@pytest.mark.parametrize('name,text,needles', BAD, ids=[b[0] for b in BAD])
def test_bad_file_is_explained(tmp_path, name, text, needles):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg, msg
    for needle in needles:
        assert needle in msg, f'{needle!r} not in: {msg}'


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match='no such config file'):
        load_config(tmp_path / 'nope.yaml')


def test_good_file_loads_and_eq28_warning(tmp_path):
    ok = tmp_path / 'ok.yaml'
    ok.write_text('system: {payload_mass: 2.0}\n')
    cfg = load_config(ok)
    assert cfg.system.payload_mass == 2.0 and cfg.warnings == []
    wide = tmp_path / 'wide.yaml'
    wide.write_text('system: {cone_half_angle: 0.5}\n')
    cfg = load_config(wide)
    assert len(cfg.warnings) == 1 and 'eq. (28) does not hold' in cfg.warnings[0]


def test_launcher_refuses_a_bad_file_before_starting_any_node(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('system: {payload_mass: -1}\n')
    out = tmp_path / 'out'
    res = subprocess.run([sys.executable, '-m', 'cbf_transport_launch.launcher', '--config', str(bad),
                          '--out', str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert 'system.payload_mass' in res.stderr and str(bad) in res.stderr
    assert not out.exists(), 'the launcher created output (started nodes?) for a bad file'


@pytest.mark.parametrize('arg', ['--duration=abc', '--duration=-3', '--duration=nan'])
def test_duration_must_be_a_number(tmp_path, arg):
    res = subprocess.run([sys.executable, '-m', 'cbf_transport_launch.launcher', arg,
                          '--out', str(tmp_path / 'o')], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert '--duration' in res.stderr and 'seconds' in res.stderr
    assert not (tmp_path / 'o').exists()
