"""The new ``trajectory.type`` values in the config: every key checked, path files with their
row-numbered errors, the feasibility refusal / time scaling on load, and the example files."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_control.curves import Circle, Figure8
from cbf_transport_control.polynomial_paths import PolynomialPath
from cbf_transport_control.reference import TimeScaled
from cbf_transport_control.trajectories import trajectory_from_section
from cbf_transport_scenario.scenario_file import load_config

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config'
EXAMPLES = ['figure8.yaml', 'circle.yaml', 'waypoints.yaml', 'path_file.yaml']
SIX = [[0, 0, 0], [2, 0, 0], [3, 1.5, 0], [3, 3, 0.5], [1.5, 4, 1], [0, 4, 1]]


def read(data, where='f.yaml'):
    return trajectory_from_section(Section(data, where, 'trajectory'))


def test_curves_are_read():
    f = read({'type': 'figure8', 'size': [5, 2], 'period': 18, 'height': 0.3, 'yaw_mode': 'fixed', 'yaw': 0.4,
              'blend_time': 5.0, 'origin': [1, 1, 0]})
    assert isinstance(f, Figure8) and f.period == 18.0 and f.yaw == 0.4 and f.height == 0.3
    np.testing.assert_allclose(f.at(0.0).x, [1, 1, 0])
    c = read({'type': 'circle', 'radius': 1.0, 'direction': 'cw'})
    assert isinstance(c, Circle) and c.sign == -1.0 and c.yaw_mode == 'along'


@pytest.mark.parametrize('data, words', [
    ({'type': 'figure8', 'radius': 2.0}, ['trajectory: unknown key(s) radius']),
    ({'type': 'figure8', 'yaw': 0.3}, ['unknown key(s) yaw']),                # yaw only with yaw_mode fixed
    ({'type': 'figure8', 'size': [4.0]}, ['trajectory.size', 'shape 2']),
    ({'type': 'circle', 'period': -3}, ['trajectory.period', 'must be >']),
    ({'type': 'circle', 'direction': 'up'}, ['trajectory.direction', 'ccw, cw']),
    ({'type': 'circle', 'yaw_mode': 'sideways'}, ['trajectory.yaw_mode', 'along, fixed']),
    ({'type': 'waypoints'}, ['trajectory.waypoints', 'at least 2 waypoints']),
    ({'type': 'waypoints', 'waypoints': [[0, 0, 0]]}, ['trajectory.waypoints', 'got 1']),
    ({'type': 'waypoints', 'waypoints': [[0, 0], [1, 0]]}, ['trajectory.waypoints', 'shape N x 3']),
    ({'type': 'waypoints', 'waypoints': [[0, 0, 0], [0, 0, 0]]}, ['waypoints 1 and 2 are the same']),
    ({'type': 'waypoints', 'waypoints': SIX, 'timing': 'times', 'times': [0, 4, 8]},
     ['trajectory.times', 'one time per waypoint (6), got 3']),
    ({'type': 'waypoints', 'waypoints': SIX, 'timing': 'times', 'times': [0, 4, 8, 7, 12, 16]},
     ['trajectory.times', 'times[3] = 7 s is not after times[2] = 8 s']),
    ({'type': 'waypoints', 'waypoints': SIX, 'yaw_mode': 'waypoints', 'yaws': [0, 1]},
     ['trajectory.yaws', 'one yaw per waypoint (6), got 2']),
    ({'type': 'waypoints', 'waypoints': SIX, 'times': [0, 1, 2, 3, 4, 5]}, ['unknown key(s) times']),
    ({'type': 'waypoints', 'waypoints': SIX, 'speed': 0.0}, ['trajectory.speed', 'must be >']),
    ({'type': 'file'}, ['trajectory.file', 'is missing', 'CSV']),
    ({'type': 'file', 'file': 'nowhere.csv'}, ['nowhere.csv', 'no such path file']),
    ({'type': 'hover', 'feasibility': 'maybe'}, ['trajectory.feasibility', 'refuse, time_scale']),
])
def test_bad_keys_are_explained(data, words):
    with pytest.raises(ConfigError) as info:
        read(data)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_waypoints_with_times_and_yaws():
    p = read({'type': 'waypoints', 'waypoints': SIX, 'timing': 'times', 'times': [0, 5, 9, 13, 17, 22],
              'yaw_mode': 'waypoints', 'yaws': [0, 0, 0.8, 1.57, 2.4, 3.14]})
    assert isinstance(p, PolynomialPath)
    np.testing.assert_allclose(p.at(13.0).x, SIX[3], atol=1e-9)
    assert p.at(17.0).yaw == pytest.approx(2.4)


def test_too_fast_paths_are_refused_on_load_naming_time_limit_and_fix():
    with pytest.raises(ConfigError) as info:
        read({'type': 'figure8', 'size': [6.0, 3.0], 'period': 8.0})
    msg = str(info.value)
    for w in ('f.yaml: trajectory', 'too aggressive', 'at t = ', 'exceeds its limit', 'trajectory.period',
              'trajectory.feasibility: time_scale'):
        assert w in msg, (w, msg)
    with pytest.raises(ConfigError, match=r'between waypoints 1 and 2 .*lower trajectory.speed'):
        read({'type': 'waypoints', 'waypoints': [[0, 0, 0], [6, 0, 0]], 'speed': 3.0, 'ramp_time': 0.0})
    with pytest.raises(ConfigError, match='a smaller trajectory.speed or trajectory.amplitude'):
        read({'type': 'paper_sine', 'start': 'smooth', 'blend_time': 3.0})   # its start asks too much


def test_time_scale_on_load_gives_a_feasible_path_and_a_note(tmp_path):
    t = read({'type': 'figure8', 'size': [6.0, 3.0], 'period': 8.0, 'feasibility': 'time_scale'})
    assert isinstance(t, TimeScaled) and t.factor > 1.0
    assert 'times slower' in t.feasibility_note and t.feasibility_note.startswith('f.yaml: trajectory')
    data = yaml.safe_load((CONFIG / 'figure8.yaml').read_text())
    data['trajectory'].update(period=8.0, feasibility='time_scale')
    path = tmp_path / 'fast.yaml'
    path.write_text(yaml.safe_dump(data))
    cfg = load_config(path)
    assert any('times slower' in w for w in cfg.warnings)
    assert read({'type': 'figure8'}).feasibility_note is None


# -- path files ----------------------------------------------------------------------------------
def csv_config(tmp_path, text, **keys):
    (tmp_path / 'p.csv').write_text(text)
    where = tmp_path / 'scenario.yaml'
    where.write_text('')
    return read({'type': 'file', 'file': 'p.csv', **keys}, str(where))


@pytest.mark.parametrize('text, words', [
    ('t,x,y,z\n0,0,0,0\n2,1,0,0\n1.5,2,0,0\n', ['row 4', 't = 1.5 s is not after t = 2 s of row 3', 'sort the rows']),
    ('0,0,0,0\n2,1,0,0\n2,2,0,0\n', ['row 3', 'increase strictly', 'remove duplicate times']),
    ('t,x,y,z\n0,0,0,0\n3,1,nan,0\n6,2,0,0\n', ['row 3', "y = 'nan' is not a finite number"]),
    ('t,x,y,z\n0,0,0,0\n3,1,abc,0\n', ['row 3', "y = 'abc' is not a number"]),
    ('t,x,y,z\n0,0,0,0\n', ['1 data row(s) (row 2)', 'at least 2 rows']),
    ('# only a comment\n', ['0 data row(s)', 'at least 2 rows']),
    ('time,x,y,z\n0,0,0,0\n3,1,0,0\n', ['row 1', 'header', 't, x, y, z']),
    ('0,0,0,0\n3,1,0\n', ['row 2', '3 columns, the file has 4']),
    ('0,0,0\n3,1,0\n', ['row 1', '3 columns']),
    ('-1,0,0,0\n3,1,0,0\n', ['row 1', 'first time must be >= 0']),
])
def test_bad_path_files_name_the_file_the_row_and_the_fix(tmp_path, text, words):
    with pytest.raises(ConfigError) as info:
        csv_config(tmp_path, text)
    msg = str(info.value)
    assert str(tmp_path / 'p.csv') in msg, msg
    for w in words:
        assert w in msg, (w, msg)


def test_a_path_file_with_uneven_times_is_refused_for_its_swing(tmp_path):
    text = 't,x,y,z\n0,0,0,0\n10,1,0,0\n11,4,0,0\n20,5,0,0\n'   # 0.1, 3, 0.1 m/s: overshoots 4.5 m
    with pytest.raises(ConfigError) as info:
        csv_config(tmp_path, text)
    msg = str(info.value)
    assert msg.startswith(str(tmp_path / 'p.csv') + ': between rows 2 and 3 (t = 0 to 10 s): the fitted path swings')
    assert 'trajectory.max_deviation = 1 m' in msg and 'in proportion to the distances' in msg
    assert isinstance(csv_config(tmp_path, text, max_deviation=5.0), PolynomialPath)


def test_a_path_file_beyond_the_limit_names_its_rows(tmp_path):
    text = 't,x,y,z\n0,0,0,0\n3,1,0,0\n4,3,0,0\n7,4,0,0\n'     # 2 m/s between rows 3 and 4
    with pytest.raises(ConfigError) as info:
        csv_config(tmp_path, text)
    msg = str(info.value)
    # the fit speeds up before row 3 to pass it at 2 m/s: the limit breaks first on the rows before
    assert msg.startswith(str(tmp_path / 'p.csv') + ': between rows 2 and 3 (t = 0 to 3 s): '), msg
    assert 'horizontal acceleration' in msg, msg
    assert 'too aggressive' in msg and 'space those rows further apart' in msg
    slow = csv_config(tmp_path, text, feasibility='time_scale')
    assert isinstance(slow, TimeScaled) and 'times slower' in slow.feasibility_note


def test_path_file_with_yaw_column_header_comments_and_relative_name(tmp_path):
    p = csv_config(tmp_path, '# a comment\n\nT, X, Y, Z, Yaw\n0,0,0,0,0\n5,1,1,0.2,0.5\n10,2,0,0.2,1.0\n')
    assert isinstance(p, PolynomialPath) and p.rows == [4, 5, 6]
    np.testing.assert_allclose(p.at(5.0).x, [1, 1, 0.2], atol=1e-9)
    assert p.at(10.0).yaw == pytest.approx(1.0)
    with pytest.raises(ConfigError, match='unknown key'):        # the file has a yaw column
        csv_config(tmp_path, 't,x,y,z,yaw\n0,0,0,0,0\n5,1,0,0,0\n', yaw=0.3)
    sec = Section({'type': 'file', 'file': 'p.csv'}, str(tmp_path / 'scenario.yaml'), 'trajectory')
    trajectory_from_section(sec)
    recorded = {p.key: p.value for p in sec.trace}
    assert recorded['trajectory.file'] == str((tmp_path / 'p.csv').resolve())   # what a node is given


# -- the example files ---------------------------------------------------------------------------
@pytest.mark.parametrize('name', EXAMPLES)
def test_example_files_load_and_are_paper_yaml_otherwise(name):
    cfg = load_config(CONFIG / name)
    paper = load_config(CONFIG / 'paper.yaml')
    assert cfg.warnings == []
    for sec in ('system', 'initial', 'disturbances', 'simulator', 'controller', 'launch', 'faults'):
        assert cfg.params[sec] == paper.params[sec], sec
    traj = cfg['trajectory']
    assert math.isfinite(traj.horizon) and traj.horizon < cfg.run.duration


def test_six_waypoints_through_the_building():
    cfg = load_config(CONFIG / 'waypoints.yaml')
    p = cfg['trajectory']
    assert len(p.times) == 6
    data = yaml.safe_load((CONFIG / 'waypoints.yaml').read_text())['trajectory']
    for k, t in enumerate(p.times):
        np.testing.assert_allclose(p.at(t).x, data['waypoints'][k], atol=1e-9)


def test_warn_flies_a_path_beyond_the_limits_with_a_note():
    t = read({'type': 'paper_sine', 'speed': 2.0, 'feasibility': 'warn'})
    assert t.speed == 2.0 and 'beyond the limits' in t.feasibility_note
    assert 'flown as given' in t.feasibility_note
