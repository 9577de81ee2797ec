"""The motion-capture model (``sensors.py``): noise statistics, bias, dropped frames, latency and
delivery order, reproducibility, the capture grid of the plant, and the config checks."""

import math

import numpy as np
import pytest
from sim_cases import swinging_state, wobbly_thrust

from cbf_transport_common.geometry import expm_so3, vee
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.plant import Plant
from cbf_transport_sim.sensors import MocapSensor, SensorParams, body_names

N_UAV = 3
B = N_UAV + 1


def true_poses(rng):
    pos = rng.normal(size=(B, 3))
    rot = np.array([expm_so3(rng.normal(size=3)) for _ in range(B)])
    return pos, rot


def run_frames(params, count, poses, rate_ns=None):
    """Capture ``count`` frames of fixed true ``poses`` at their ideal instants; returns the
    sensor and the frames (None for the lost ones)."""
    s = MocapSensor(params, N_UAV)
    period = 1e9 / params.rate if rate_ns is None else rate_ns
    frames = [s.capture(int(round(k * period)), 0.5 * period, *poses) for k in range(count)]
    return s, frames


def rotation_errors(frames, rot):
    """Body-frame rotation vectors log(R_true^T R_meas), (F, B, 3)."""
    out = []
    for f in frames:
        e = []
        for j in range(B):
            d = rot[j].T @ f.rotation(f.names[j])
            angle = math.acos(max(-1.0, min(1.0, (np.trace(d) - 1.0) / 2.0)))
            axis = vee(d - d.T) / (2.0 * math.sin(angle)) if angle > 1e-12 else np.zeros(3)
            e.append(axis * angle)
        out.append(e)
    return np.array(out)


def test_noise_statistics_and_bias():
    rng = np.random.default_rng(1)
    pos, rot = true_poses(rng)
    bias_p, bias_a = np.array([0.002, -0.001, 0.003]), np.array([0.01, 0.0, -0.02])
    p = SensorParams(enabled=True, position_noise=0.001, attitude_noise=0.005, dropout=0.0,
                     position_bias=bias_p, attitude_bias=bias_a, seed=3)
    _, frames = run_frames(p, 4000, (pos, rot))
    err = np.array([f.positions - pos for f in frames])                 # (F, B, 3)
    n = err.shape[0] * B
    np.testing.assert_allclose(err.reshape(-1, 3).mean(axis=0), bias_p, atol=4 * 0.001 / math.sqrt(n))
    np.testing.assert_allclose(err.reshape(-1, 3).std(axis=0), 0.001, rtol=0.03)
    ang = rotation_errors(frames, rot).reshape(-1, 3)
    # R = R_true exp(b) exp(n): log is b + n to second order (|b| |n| ~ 1e-4 rad)
    np.testing.assert_allclose(ang.mean(axis=0), bias_a, atol=4 * 0.005 / math.sqrt(n) + 2e-4)
    np.testing.assert_allclose(ang.std(axis=0), 0.005, rtol=0.03)
    for f in frames:           # unit quaternions with w >= 0
        np.testing.assert_allclose(np.linalg.norm(f.orientations, axis=1), 1.0, rtol=1e-12)
        assert np.all(f.orientations[:, 3] >= 0.0)


def test_no_noise_no_bias_gives_the_truth():
    rng = np.random.default_rng(2)
    pos, rot = true_poses(rng)
    p = SensorParams(enabled=True, position_noise=0.0, attitude_noise=0.0, dropout=0.0)
    _, frames = run_frames(p, 5, (pos, rot))
    for f in frames:
        np.testing.assert_array_equal(f.positions, pos)
        for j, name in enumerate(f.names):
            np.testing.assert_allclose(f.rotation(name), rot[j], atol=1e-14)
        assert f.velocities is None and f.angular_velocities is None


def test_dropout_fraction():
    rng = np.random.default_rng(4)
    s, frames = run_frames(SensorParams(enabled=True, dropout=0.2, seed=9), 5000, true_poses(rng))
    lost = sum(f is None for f in frames)
    assert s.dropped == lost and s.captured == 5000
    assert abs(lost / 5000 - 0.2) < 4 * math.sqrt(0.2 * 0.8 / 5000)
    assert [f.seq for f in frames if f is not None] == [k for k, f in enumerate(frames) if f is not None]


def test_latency_jitter_and_delivery_in_order():
    rng = np.random.default_rng(5)
    p = SensorParams(enabled=True, rate=120.0, latency=0.010, jitter=0.008, dropout=0.1, seed=2)
    s, frames = run_frames(p, 600, true_poses(rng))
    kept = [f for f in frames if f is not None]
    arrivals = np.array([f.arrival_ns for f in kept])
    captures = np.array([f.capture_ns for f in kept])
    own = arrivals - captures
    assert np.all(own >= 10_000_000) and np.all(own <= 18_000_000)
    assert np.std(own) > 1e6                                          # the jitter is there
    assert np.all(np.diff(arrivals) >= 0)
    # frames_due hands out exactly the arrived frames, in capture order, once
    got = []
    for t in range(0, int(captures[-1]) + 30_000_000, 2_000_000):
        due = s.frames_due(t)
        assert all(f.arrival_ns <= t for f in due)
        got += due
        assert all(f.arrival_ns > t for f in s._queue)
    assert [f.seq for f in got] == [f.seq for f in kept] and s.delivered == len(kept) and s.pending == 0


def test_a_late_frame_holds_back_the_next_ones():
    """Captures closer together than the jitter (not what the plant does at a valid rate, where
    jitter < 1 / rate makes it impossible up to the grid rounding): arrival_k =
    max(arrival_{k-1}, capture_k + latency + jitter_k)."""
    s = MocapSensor(SensorParams(enabled=True, rate=120.0, latency=0.002, jitter=0.008, dropout=0.0, seed=1), N_UAV)
    poses = true_poses(np.random.default_rng(0))
    frames = [s.capture(k * 1_000_000, 0.0, *poses) for k in range(300)]
    arrivals = np.array([f.arrival_ns for f in frames])
    own = np.array([f.capture_ns for f in frames]) + 2_000_000
    assert np.all(np.diff(arrivals) >= 0) and np.all(arrivals >= own)
    held = np.diff(arrivals) == 0                     # arrives with the one before (own delays are all distinct)
    assert held.sum() > 50
    free = np.concatenate(([True], ~held))
    assert np.all(arrivals[free] <= own[free] + 8_000_000)


def test_same_seed_same_frames_other_seed_other_frames():
    rng = np.random.default_rng(6)
    poses = true_poses(rng)
    p = SensorParams(enabled=True, jitter=0.004, dropout=0.3, seed=11, twist=True)
    _, a = run_frames(p, 200, poses)
    _, b = run_frames(p, 200, poses)
    _, c = run_frames(SensorParams(enabled=True, jitter=0.004, dropout=0.3, seed=12, twist=True), 200, poses)
    assert [f is None for f in a] == [f is None for f in b]
    for fa, fb in zip(a, b):
        if fa is not None:
            for name in ('positions', 'orientations', 'velocities', 'angular_velocities'):
                np.testing.assert_array_equal(getattr(fa, name), getattr(fb, name))
            assert fa.arrival_ns == fb.arrival_ns
    assert [f is None for f in a] != [f is None for f in c]
    first = next(k for k in range(200) if a[k] is not None and c[k] is not None)
    assert not np.array_equal(a[first].positions, c[first].positions)


def test_twist_noise():
    rng = np.random.default_rng(7)
    pos, rot = true_poses(rng)
    v, w = rng.normal(size=(B, 3)), rng.normal(size=(B, 3))
    s = MocapSensor(SensorParams(enabled=True, twist=True, velocity_noise=0.02, angular_velocity_noise=0.05,
                                 dropout=0.0), N_UAV)
    frames = [s.capture(k * 8_333_333, 4e6, pos, rot, v, w) for k in range(3000)]
    dv = np.array([f.velocities - v for f in frames]).reshape(-1, 3)
    dw = np.array([f.angular_velocities - w for f in frames]).reshape(-1, 3)
    np.testing.assert_allclose(dv.std(axis=0), 0.02, rtol=0.04)
    np.testing.assert_allclose(dw.std(axis=0), 0.05, rtol=0.04)
    np.testing.assert_allclose(dv.mean(axis=0), 0.0, atol=4 * 0.02 / math.sqrt(len(dv)))


def test_plant_captures_on_its_substep_grid(system, model):
    """120 Hz on a 1 ms grid: every capture at the substep boundary nearest k / 120 s, holding
    the state of that instant (exactly, with no noise: against a plant stepped every 1 ms)."""
    p = SensorParams(enabled=True, rate=120.0, latency=0.0, position_noise=0.0, attitude_noise=0.0, dropout=0.0)
    plant = Plant(system, ZeroDisturbances(), 5_000_000, 5, swinging_state(), model.hover_thrust(), sensors=p)
    fine = Plant(system, ZeroDisturbances(), 1_000_000, 1, swinging_state(), model.hover_thrust())
    truth = {0: (fine.state, fine.uav_positions())}
    frames = plant.frames_due()
    for _ in range(100):
        u = wobbly_thrust(model, plant.t)
        plant.step(u)
        for _ in range(5):
            fine.step(u)
            truth[fine.stamp_ns] = (fine.state, fine.uav_positions())
        frames += plant.frames_due()
    assert len(frames) == math.ceil(0.5005 * 120)
    for f in frames:
        k = f.seq
        assert f.capture_ns % 1_000_000 == 0 and abs(f.capture_ns - k * 1e9 / 120) <= 0.5e6
        s, xi = truth[f.capture_ns]
        np.testing.assert_allclose(f.positions[0], s.x, atol=1e-12)
        np.testing.assert_allclose(f.positions[1:], xi, atol=1e-12)
        np.testing.assert_allclose(f.rotation('payload'), s.R, atol=1e-12)
        np.testing.assert_allclose(f.rotation('uav2'), np.eye(3), atol=1e-15)
    assert body_names(3) == frames[0].names == ('payload', 'uav1', 'uav2', 'uav3')


def test_plant_refuses_a_rate_above_its_grid(system):
    with pytest.raises(ValueError, match='sensors.rate'):
        Plant(system, ZeroDisturbances(), 5_000_000, 1, swinging_state(), sensors=SensorParams(enabled=True, rate=250.0))


def test_sensor_params_reading():
    p = SensorParams.from_section(Section({}, 'config/x.yaml', 'sensors'))
    assert not p.enabled and p.rate == 120.0 and p.latency == 0.01 and p.dropout == 0.01
    assert p.position_noise == 0.001 and abs(p.attitude_noise - math.radians(0.5)) < 1e-15 and not p.twist
    p = SensorParams.from_section(Section({'enabled': True, 'twist': True, 'velocity_noise': 0.05, 'seed': 4,
                                           'position_bias': [0.001, 0, 0]}, 'config/x.yaml', 'sensors'))
    assert p.enabled and p.twist and p.velocity_noise == 0.05 and p.seed == 4 and p.position_bias[0] == 0.001


@pytest.mark.parametrize('data, key, words', [
    ({'rate': -120}, 'sensors.rate', '> 0'),
    ({'rate': 0}, 'sensors.rate', '> 0'),
    ({'latency': -0.01}, 'sensors.latency', '>= 0'),
    ({'dropout': 1.0}, 'sensors.dropout', '< 1'),
    ({'dropout': -0.1}, 'sensors.dropout', '>= 0'),
    ({'jitter': 0.01}, 'sensors.jitter', 'one frame period'),
    ({'position_noise': -1e-3}, 'sensors.position_noise', '>= 0'),
    ({'position_bias': 0.001}, 'sensors.position_bias', 'shape 3'),
    ({'seed': 1.5}, 'sensors.seed', 'integer'),
    ({'seed': -1}, 'sensors.seed', '>= 0'),
    ({'enabled': 'yes'}, 'sensors.enabled', 'true or false'),
    ({'velocity_noise': 0.1}, 'sensors', 'unknown key'),       # only with twist: true
    ({'frame_rate': 100}, 'sensors', 'unknown key'),
])
def test_sensor_params_errors(data, key, words):
    with pytest.raises(ConfigError) as e:
        SensorParams.from_section(Section(data, 'config/x.yaml', 'sensors'))
    msg = str(e.value)
    assert msg.startswith('config/x.yaml: ' + key) and words in msg, msg
