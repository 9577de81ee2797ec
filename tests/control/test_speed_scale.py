"""The paper path's aggressiveness knobs: trajectory.speed_scale and trajectory.amplitude."""

import numpy as np
import pytest

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_control.trajectories import PaperSine, trajectory_from_section


def _read(data):
    return trajectory_from_section(Section(data, 'test.yaml', 'trajectory'))


@pytest.mark.parametrize('start', ['paper', 'smooth'])
def test_speed_scale_runs_the_same_path_faster(start):
    k = 1.7
    fast = _read({'start': start, 'speed_scale': k})
    paper = PaperSine(start='paper')      # s = t: x^d(s) and its s-derivatives
    for t in (0.0, 0.8, 3.3, 7.5, 12.0):
        s = fast.warp(t)[0]               # the start's time warp is unchanged by k
        b, ref = fast.at(t), paper.at(k * s)
        np.testing.assert_allclose(b.x, ref.x, atol=1e-12)
        if start == 'paper' or t >= 4.0:  # off the blend: k times the speed, k^2 the acceleration
            np.testing.assert_allclose(b.v, k * ref.v, atol=1e-12)
            np.testing.assert_allclose(b.a, k * k * ref.a, atol=1e-12)
            np.testing.assert_allclose(b.yaw, ref.yaw, atol=1e-12)
            np.testing.assert_allclose(b.yaw_rate, k * ref.yaw_rate, atol=1e-12)
    # k = 1 is the paper path, bit for bit
    one, dflt = _read({'start': start, 'speed_scale': 1.0}), PaperSine(start=start)
    for t in (0.3, 6.1):
        assert one.at(t).x.tolist() == dflt.at(t).x.tolist()
        assert one.at(t).a.tolist() == dflt.at(t).a.tolist()


def test_amplitude_and_defaults():
    p = _read({'amplitude': 1.0})
    t = 2.5   # a quarter period of the 10 s sine
    np.testing.assert_allclose(p.at(t).x, [t, 1.0, 0.0], atol=1e-12)
    flat = _read({'amplitude': 0.0})
    np.testing.assert_allclose(flat.at(3.0).v, [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize('data, words', [
    ({'speed_scale': 0.0}, ['trajectory.speed_scale', 'must be > 0']),
    ({'speed_scale': 'fast'}, ['trajectory.speed_scale', 'must be a number']),
    ({'amplitude': -1.0}, ['trajectory.amplitude', '>= 0']),
    ({'type': 'hover', 'speed_scale': 2.0}, ['unknown key(s) speed_scale']),
])
def test_bad_values_are_named(data, words):
    with pytest.raises(ConfigError) as e:
        _read(data)
    for w in words:
        assert w in str(e.value)
