"""Launches side by side (``cbf_transport_launch.lanes``): each run of a batch in a domain of its
own even when the batch was given one, the same flight as one run alone, and a failing run
starts no more runs."""

import re

import numpy as np
import pytest
from rosutil import CONFIG

from cbf_transport_analysis.run_arrays import flight_from_bag
from cbf_transport_launch.lanes import Run, run_lanes
from cbf_transport_scenario.scenario_file import load_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def cfg(**run):
    return load_config(CONFIG / 'paper.yaml', {'run': {'duration': 0.5, 'window_start': 0.0, **run}})


def test_two_at_once_in_domains_of_their_own_fly_as_one_alone(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', '77')        # as `cbf run` gives a command: one domain for all
    runs = [Run(name, cfg(), tmp_path / name) for name in ('a', 'b')]
    assert run_lanes(runs, lanes=2, tag='t') == {'a': 0, 'b': 0}
    domains = {re.search(r'ROS_DOMAIN_ID=(\d+)', (r.out / 'launch.log').read_text()).group(1) for r in runs}
    assert len(domains) == 2 and '77' not in domains, domains
    out = capsys.readouterr().out
    assert '[t] started a (1/2' in out and '[t] started b (2/2' in out and '[t] b: exit 0' in out
    alone = [Run('c', cfg(), tmp_path / 'c')]
    assert run_lanes(alone, lanes=1) == {'c': 0}
    assert 'ROS_DOMAIN_ID=77 ' in (tmp_path / 'c' / 'launch.log').read_text()   # one lane: the domain given
    fa, fc = flight_from_bag(tmp_path / 'a' / 'bag'), flight_from_bag(tmp_path / 'c' / 'bag')
    assert fa.steps == fc.steps == 100
    np.testing.assert_allclose(fa.x, fc.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fa.q, fc.q, rtol=0, atol=1e-12)


def test_a_failing_run_starts_no_more_and_shows_its_output(tmp_path, capsys):
    (tmp_path / 'bad' / 'bag').mkdir(parents=True)   # the launcher refuses to write over a bag
    runs = [Run('bad', cfg(), tmp_path / 'bad'), Run('next', cfg(), tmp_path / 'next')]
    codes = run_lanes(runs, lanes=1, tag='t')
    assert list(codes) == ['bad'] and codes['bad'] != 0
    err = capsys.readouterr().err
    assert 'bad failed' in err and 'exists already' in err, err
    assert not (tmp_path / 'next').exists()
