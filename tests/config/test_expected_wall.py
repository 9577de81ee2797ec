"""A lockstep run says at its start how long it will take on this machine: from the pace of the
last lockstep run of the same kind of graph (kept per machine), or that this run measures it."""

import json

from cbf_transport_launch.report import expected_wall, graph_key, remember_pace


def test_first_run_says_it_measures_the_pace(tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    text = expected_wall(graph_key(3, True, False, False), 4000)
    assert text.startswith('4000 steps') and 'measured by this first run' in text, text


def test_a_remembered_pace_gives_the_wall_time(tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    remember_pace(graph_key(3, True, False, False), 250.0)
    text = expected_wall(graph_key(3, True, False, False), 4000)
    assert 'about 16 s of wall time' in text and '250 steps/s' in text, text
    # another kind of graph (the estimator on) has no pace yet
    assert 'measured by this first run' in expected_wall(graph_key(3, True, True, False), 4000)
    stored = json.loads((tmp_path / 'cbf_transport' / 'lockstep_pace.json').read_text())
    assert set(stored) == {'n3-rec'} and stored['n3-rec']['steps_per_s'] == 250.0


def test_a_broken_cache_is_not_a_failure(tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    (tmp_path / 'cbf_transport').mkdir()
    (tmp_path / 'cbf_transport' / 'lockstep_pace.json').write_text('{not json')
    assert 'measured by this first run' in expected_wall('n3', 10)
    remember_pace('n3', 100.0)           # replaces the broken file
    assert 'about 0 s' in expected_wall('n3', 10)
    (tmp_path / 'cbf_transport' / 'lockstep_pace.json').write_text('[1, 2]')   # JSON, not a mapping
    assert 'measured by this first run' in expected_wall('n3', 10)
