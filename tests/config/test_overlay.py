"""A scenario file may start from another (``base:``): merged section into section, a section of
another ``type`` replacing the base's; a missing base or a cycle is a named error."""

import pytest
import yaml
from rosutil import CONFIG

from cbf_transport_common.validation import ConfigError
from cbf_transport_scenario.scenario_file import load_config, load_yaml


def test_the_fault_scenario_is_the_paper_scenario_with_its_differences():
    fault, paper = load_yaml(CONFIG / 'paper_4uav_fault.yaml'), load_yaml(CONFIG / 'paper.yaml')
    assert fault['system']['attachment_points'][3] == [0.4, -0.3, 0.2]
    assert fault['system']['payload_mass'] == paper['system']['payload_mass']     # inherited
    assert fault['trajectory'] == dict(paper['trajectory'], start='smooth')
    assert fault['controller']['split'] == dict(paper['controller']['split'], mode='constrained')
    assert fault['controller']['payload_gains'] == paper['controller']['payload_gains']
    cfg = load_config(CONFIG / 'paper_4uav_fault.yaml')
    assert cfg.system.n == 4 and cfg['faults'].uav_loss == 'drop' and cfg.run.duration == 16.0


def test_a_section_of_another_type_replaces_the_base(tmp_path):
    (tmp_path / 'f8.yaml').write_text(yaml.safe_dump({
        'base': str(CONFIG / 'paper.yaml'),
        'trajectory': {'type': 'figure8', 'size': [4.0, 2.0], 'period': 20.0}}))
    data = load_yaml(tmp_path / 'f8.yaml')
    assert data['trajectory'] == {'type': 'figure8', 'size': [4.0, 2.0], 'period': 20.0}
    assert load_config(tmp_path / 'f8.yaml')['trajectory'].__class__.__name__ == 'Figure8'


def test_bad_bases_are_named(tmp_path):
    (tmp_path / 'a.yaml').write_text('base: missing.yaml\n')
    with pytest.raises(ConfigError, match=r'missing.yaml \(the base of .*a.yaml\): no such config file'):
        load_yaml(tmp_path / 'a.yaml')
    (tmp_path / 'b.yaml').write_text('base: c.yaml\n')
    (tmp_path / 'c.yaml').write_text('base: b.yaml\n')
    with pytest.raises(ConfigError, match='makes a cycle'):
        load_yaml(tmp_path / 'b.yaml')
    (tmp_path / 'd.yaml').write_text('base: [paper.yaml]\n')
    with pytest.raises(ConfigError, match='base: must name another scenario file'):
        load_yaml(tmp_path / 'd.yaml')


def test_an_error_about_an_overridden_key_says_the_value_came_from_the_override(tmp_path):
    with pytest.raises(ConfigError, match=r'paper.yaml: simulator.control_rate: 5 Hz: .* \[simulator.control_rate '
                                          r'was given as an override \(--set\), not by the file\]'):
        load_config(CONFIG / 'paper.yaml', {'run': {'duration': 5.0}, 'simulator': {'control_rate': 5}})
    bad = tmp_path / 'bad.yaml'      # the bad value is the file's: the error does not blame the override
    bad.write_text(f"base: {CONFIG / 'paper.yaml'}\ncontroller:\n  cbf:\n    delta: -1.0\n")
    with pytest.raises(ConfigError, match='controller.cbf.delta: must be >= 0') as info:
        load_config(bad, {'run': {'duration': 5.0}})
    assert 'override' not in str(info.value)
