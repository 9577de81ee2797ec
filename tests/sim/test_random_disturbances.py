"""The seeded random disturbance profile (disturbances.profile: random)."""

import math

import numpy as np
import pytest

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances, disturbances_from_section
from cbf_transport_sim.random_disturbances import RandomDisturbances

T = np.linspace(0.0, 60.0, 6001)


def test_sines_stay_within_their_bounds():
    d = RandomDisturbances(3, seed=5, payload_force=0.8, payload_moment=0.6, uav_force=0.35, gust_rate=0.0)
    s = np.array(d.flat_samples(T)).reshape(len(T), -1)
    assert np.max(np.linalg.norm(s[:, 0:3], axis=1)) <= 0.8 + 1e-12
    assert np.max(np.linalg.norm(s[:, 3:6], axis=1)) <= 0.6 + 1e-12
    uav = s[:, 6:].reshape(len(T), 3, 3)
    assert np.max(np.linalg.norm(uav, axis=2)) <= 0.35 + 1e-12
    # the bound is approached, not a loose one: each component reaches a good share of B / sqrt(3)
    assert np.max(np.abs(uav)) > 0.5 * 0.35 / math.sqrt(3)
    # every UAV has its own profile
    assert not np.allclose(uav[:, 0], uav[:, 1])


def test_gusts_are_smooth_pulses_that_add_to_the_sines():
    base = RandomDisturbances(3, seed=2, gust_rate=0.0)
    gusty = RandomDisturbances(3, seed=2, gust_rate=0.5, gust_force=1.0, gust_uav_force=0.2)
    g = gusty.gusts(60.0)
    assert len(g) > 10
    diff = np.array(gusty.flat_samples(T)).reshape(len(T), -1) - np.array(base.flat_samples(T)).reshape(len(T), -1)
    inside = np.zeros(len(T), dtype=bool)
    for t0, dur, *_ in g:
        inside |= (T > t0) & (T < t0 + dur)
    assert np.all(diff[~inside] == 0.0)              # nothing outside the gusts
    assert np.max(np.linalg.norm(diff[:, 0:3], axis=1)) > 0.4
    assert np.all(diff[:, 3:6] == 0.0)               # gusts push, they do not twist
    # an isolated gust peaks at its drawn magnitude (0.5 .. 1 x gust_force) at mid-gust
    ends = g[:, 0] + g[:, 1]
    j = next(j for j in range(1, len(g) - 1) if ends[j - 1] < g[j, 0] and ends[j] < g[j + 1, 0])
    t0, dur = g[j, 0], g[j, 1]
    mid = np.array(gusty.flat_samples([t0 + dur / 2])) - np.array(base.flat_samples([t0 + dur / 2]))
    np.testing.assert_allclose(mid[0:3], g[j, 2:5], atol=1e-12)
    np.testing.assert_allclose(mid[6:9], g[j, 5:8], atol=1e-12)
    assert 0.5 - 1e-12 <= np.linalg.norm(g[j, 2:5]) <= 1.0 + 1e-12
    # C^1: the pulse and its slope vanish at both ends (finite differences near the start)
    eps = 1e-4
    a = np.array(gusty.flat_samples([t0 + eps])) - np.array(base.flat_samples([t0 + eps]))
    assert np.linalg.norm(a[0:3]) < 1e-6


def test_the_profile_is_a_function_of_the_seed_whatever_the_order_of_calls():
    a = RandomDisturbances(3, seed=11, gust_rate=0.3)
    b = RandomDisturbances(3, seed=11, gust_rate=0.3)
    late = b.flat_samples([55.0, 56.0])          # b draws its gusts far ahead first
    seq = [a.flat_samples([t]) for t in np.arange(0.0, 57.0, 0.5)]
    assert a.flat_samples([55.0, 56.0]) == late
    assert [b.flat_samples([t]) for t in np.arange(0.0, 57.0, 0.5)] == seq
    c = RandomDisturbances(3, seed=12, gust_rate=0.3)
    assert c.flat_samples([1.0]) != a.flat_samples([1.0])


def test_call_and_flat_samples_agree_and_scale_multiplies():
    d = RandomDisturbances(4, seed=3, scale=1.0)
    d2 = RandomDisturbances(4, seed=3, scale=2.5)
    for t in (0.0, 0.37, 12.5, 40.0):
        xl, xi, rl = d(t)
        np.testing.assert_array_equal(np.array(d.flat_samples([t])),
                                      np.concatenate([xl, rl, xi.ravel()]))
        np.testing.assert_allclose(np.array(d2.flat_samples([t])), 2.5 * np.array(d.flat_samples([t])),
                                   rtol=1e-14, atol=1e-15)
    assert d.uav_bound() == pytest.approx(0.35 + 0.15)


def _read(data, n=3):
    return disturbances_from_section(Section(data, 'test.yaml', 'disturbances'), n)


def test_config_section():
    d = _read({'profile': 'random', 'seed': 4, 'scale': 2.0, 'uav_force': 0.3, 'gust_rate': 0.0})
    assert isinstance(d, RandomDisturbances) and d.seed == 4 and d.scale == 2.0
    assert isinstance(_read({'profile': 'random', 'scale': 0.0}), ZeroDisturbances)
    assert isinstance(_read({'profile': 'random', 'enabled': False}), ZeroDisturbances)
    assert isinstance(_read({'profile': 'paper'}), PaperDisturbances)


@pytest.mark.parametrize('data, words', [
    ({'profile': 'random', 'seed': -1}, ['disturbances.seed', '>= 0']),
    ({'profile': 'random', 'seed': 1.5}, ['disturbances.seed', 'integer']),
    ({'profile': 'random', 'frequency_min': 3.0, 'frequency_max': 1.0}, ['disturbances.frequency_max', '>= frequency_min']),
    ({'profile': 'random', 'gust_duration_min': 0.0}, ['disturbances.gust_duration_min', '> 0']),
    ({'profile': 'random', 'uav_forc': 0.3}, ['unknown key(s) uav_forc']),
    ({'profile': 'paper', 'seed': 3}, ['unknown key(s) seed']),    # only the random profile has a seed
    ({'profile': 'windy'}, ['disturbances.profile', 'paper, random, zero']),
])
def test_bad_keys_are_named(data, words):
    with pytest.raises(ConfigError) as e:
        _read(data)
    for w in words:
        assert w in str(e.value)
