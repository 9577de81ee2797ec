"""YAML-level traps and files that say nothing: each is refused (or read as meant) with an
error naming the file, the key and the fix. Before, each file below loaded and started a run
with a value nobody wrote (``1e-3`` as text, ``off`` as false, the last of two keys, defaults
everywhere)."""

import subprocess
import sys

import pytest
from rosutil import CONFIG

from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario.scenario_file import load_config, load_yaml, parse_set

PAPER = CONFIG / 'paper.yaml'


def write(tmp_path, text, name='s.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


def refused(path, *words):
    with pytest.raises(ConfigError) as e:
        load_config(path)
    msg = str(e.value)
    assert str(path) in msg, msg
    for w in words:
        assert w in msg, f'{w!r} not in: {msg}'
    return msg


def test_an_exponent_without_a_dot_is_a_number(tmp_path):
    cfg = load_config(write(tmp_path, 'controller:\n  qp: {eps_abs: 1e-6, eps_rel: 1E-7}\n'
                                      'run: {duration: 2e1}\n'))
    assert cfg['controller'].qp.eps_abs == 1e-6 and cfg['controller'].qp.eps_rel == 1e-7
    assert cfg.run.duration == 20.0
    assert parse_set(['controller.qp.eps_abs=1e-5']) == {'controller': {'qp': {'eps_abs': 1e-5}}}
    # the same text from elsewhere (a dict, a ROS parameter) is refused with the fix
    from cbf_transport_common.validation import Section
    from cbf_transport_control.params import QpParams
    with pytest.raises(ConfigError, match=r"x.yaml: qp.eps_abs: must be a number, got str '1e-3'.*write it as 0.001"):
        QpParams.from_section(Section({'eps_abs': '1e-3'}, 'x.yaml', 'qp'))


def test_yes_no_on_off_are_words_not_booleans(tmp_path):
    cfg = load_config(write(tmp_path, 'launch: {priority: off, preflight: off}\n'))
    assert cfg.launch.priority == 'off' and cfg.launch.preflight == 'off'      # YAML 1.1: False
    refused(write(tmp_path, 'simulator: {mode: off}\n', 'm.yaml'),
            "simulator.mode: must be one of lockstep, realtime; got 'off'")
    refused(write(tmp_path, 'controller:\n  cbf: {enabled: yes}\n', 'b.yaml'),
            "controller.cbf.enabled: must be true or false, got 'yes'", 'write true or false')
    refused(write(tmp_path, 'run: {duration: on}\n', 'd.yaml'), 'run.duration: must be a number')
    refused(write(tmp_path, 'run: {storage: true}\n', 's2.yaml'),
            'run.storage: must be a string (one of mcap, sqlite3), got True', 'quote')


def test_a_key_twice_in_one_mapping_is_refused(tmp_path):
    path = write(tmp_path, 'controller:\n  cbf:\n    alpha: 6.0\n    beta: 6.0\n    alpha: 4.0\n')
    refused(path, 'controller.cbf.alpha: appears twice in the same mapping (lines 3 and 5)', 'remove one')
    refused(write(tmp_path, 'run: {duration: 5}\nsystem: {}\nrun: {record: false}\n', 'r.yaml'),
            'run: appears twice', 'lines 1 and 3')
    # under a base, too
    refused(write(tmp_path, f'base: {PAPER}\ntrajectory:\n  start: smooth\n  start: paper\n', 'o.yaml'),
            'trajectory.start: appears twice')


def test_a_tab_in_the_indentation_is_named(tmp_path):
    refused(write(tmp_path, 'run:\n\tduration: 5.0\n'), 'line 2 is indented with a tab',
            'replace the tab with spaces')


def test_a_number_where_a_list_is_expected(tmp_path):
    refused(write(tmp_path, 'system: {payload_size: 0.8}\n'),
            'system.payload_size: must have shape 3: a list, got the single number 0.8',
            'write it in brackets, e.g. [0.8, 0.6, 0.4]')
    refused(write(tmp_path, 'initial: {position: 1}\n', 'i.yaml'), 'initial.position', 'in brackets')
    # one number for every UAV is meant (and documented) for the per-UAV arrays
    assert list(load_config(write(tmp_path, 'system: {uav_mass: 1.2}\n', 'u.yaml')).system.uav_mass) == [1.2] * 3


@pytest.mark.parametrize('text, words', [
    ('run: {duration: ~}\n', ['run.duration: is empty', 'remove the line to take the default (20.0)']),
    ('run:\n  duration:\n', ['run.duration: is empty']),
    ('system: {payload_mass: null}\n', ['system.payload_mass: is empty']),
    ('run: {duration: 5}\ntrajectory:\n', ['trajectory: is empty', 'give its keys, or remove the line']),
])
def test_a_null_value_is_refused(tmp_path, text, words):
    refused(write(tmp_path, text), *words)


def test_a_null_section_does_not_wipe_the_base(tmp_path):
    """``trajectory:`` left empty over a base used to replace the base's path by the defaults."""
    refused(write(tmp_path, f'base: {PAPER}\ntrajectory:\n'), 'trajectory: is empty')


@pytest.mark.parametrize('text', ['', '# only a comment\n\n# and another\n', 'base:\n', 'system:\nrun: {}\n',
                                  '---\n'])
def test_a_file_that_says_nothing_is_refused(tmp_path, text):
    path = write(tmp_path, text)
    msg = refused(path, 'config/paper.yaml') if text != 'base:\n' else refused(path, 'base: must name')
    assert 'says nothing' in msg or 'base: paper.yaml' in msg


def test_a_base_alone_is_a_scenario(tmp_path):
    cfg = load_config(write(tmp_path, f'base: {PAPER}\n'))
    assert cfg.run.duration == 20.0 and load_yaml(PAPER) == load_yaml(tmp_path / 's.yaml')


def test_the_launcher_refuses_an_empty_file_before_starting_anything(tmp_path):
    path = write(tmp_path, '# nothing here\n')
    out = tmp_path / 'out'
    res = subprocess.run([sys.executable, '-m', 'cbf_transport_launch.launcher', '--config', str(path),
                          '--out', str(out)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and 'says nothing' in res.stderr and str(path) in res.stderr, res.stderr
    assert not out.exists()
