"""The team estimator (``cbf_transport_estimation``) on the real plant's motion-capture frames:
convergence on exact frames, consistency of its covariances on the lab's noisy frames, latency
compensation, dropped frames, and its inputs refused when they cannot be used."""

import math

import numpy as np
import pytest
from est_cases import EXACT, LAB, PERIOD_NS, SYSTEM, drive, wobbly

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_estimation.params import EstimatorParams
from cbf_transport_estimation.team_estimator import TeamEstimator
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.sensors import SensorParams


def test_exact_frames_converge_to_the_truth():
    """No noise, no latency, no disturbance: the model is exact, and after a few frames every
    estimate (payload, cables) is the truth to round-off; q_i is a unit vector."""
    d = drive(0.6, sensors=EXACT, params=EstimatorParams(position_noise=1e-6, attitude_noise=1e-6),
              disturbances=False, moving=True, warm=0.0)
    first = [float(np.max(np.abs(np.asarray(getattr(d, k)[0])))) for k in ('v', 'Omega', 'omega')]
    assert min(first) > 0.1                           # it starts at rest, the team does not
    # after 12 frames (0.1 s) the poses are right to 1e-6 and the rates to 1e-4 (from 0.3-0.5 m/s
    # or rad/s), from 0.3 s on to 2e-7 and 3e-5: the acceleration biases are still settling, and
    # the estimates between frames carry their error over up to 8 ms of prediction
    for start, tol_pose, tol_rate in ((20, 1e-6, 1e-4), (60, 2e-7, 3e-5)):
        for name, tol in (('x', tol_pose), ('R', tol_pose), ('q', tol_pose), ('v', tol_rate), ('Omega', tol_rate),
                          ('omega', tol_rate)):
            err = float(np.max(np.abs(np.asarray(getattr(d, name))[start:])))
            assert err < tol, (name, start, err)
    p, cables, _ = d.estimator.estimate(d.plant.stamp_ns)
    for c in cables:
        assert abs(np.linalg.norm(c.direction) - 1.0) < 1e-14 and abs(float(c.direction @ c.angular_velocity)) < 1e-14
        np.testing.assert_allclose(c.uav_position, p.position + p.rotation @ SYSTEM.attachment_points[c.uav_index - 1]
                                   + c.length * c.direction, atol=1e-14)


def test_covariances_are_computed_when_first_read(monkeypatch):
    """The controllers' state does not wait for the covariances: ``estimate`` leaves them to the
    first reading of one of them (once per estimate), and they are then the same numbers as
    when read at once."""
    d = drive(0.1, sensors=LAB, warm=0.05)
    calls = []
    real = TeamEstimator._covariances
    monkeypatch.setattr(TeamEstimator, '_covariances', lambda self, *a: calls.append(1) or real(self, *a))
    t = d.plant.stamp_ns
    _, _, info = d.estimator.estimate(t)
    assert info['stamp_ns'] == t and info['tension'].shape == (3,) and 'eps_q' in info and not calls
    eps_q = info['eps_q']
    assert len(calls) == 1 and eps_q.shape == (3,) and np.all(eps_q > 0.0)
    assert info['cov_cable'].shape == (3, 6, 6) and len(calls) == 1
    again = dict(d.estimator.estimate(t).info)          # every key read at once
    assert len(calls) == 2 and set(again) == set(info) and len(again) == len(info)
    for key in ('eps_q', 'eps_omega', 'cov_cable', 'cov_x_L'):
        np.testing.assert_array_equal(np.asarray(again[key]), np.asarray(info[key]))


def test_a_step_predicted_ahead_is_the_same_step():
    """``EstimatorStep.ahead`` (the prediction made when the thrusts are in, before the step's
    measurements) changes no number: 0.4 s of the lab's frames (120 Hz against 200 Hz steps, so
    about 2 steps in 5 bring no frame) give bit for bit the same team states with and without it,
    whether made at every step or only where ``frame_due`` foresees no frame; the steps without a
    frame used the estimate made ahead, and the foresight spares most of the redone ones."""
    from cbf_transport_common.states import ThrustCommand
    from cbf_transport_estimation.team_step import EstimatorStep
    from cbf_transport_sim.plant import Plant, initial_state_hanging
    model = PayloadCableModel(SYSTEM)
    plant = Plant(SYSTEM, PaperDisturbances(3), PERIOD_NS, 5, initial_state_hanging(SYSTEM), model.hover_thrust(),
                  sensors=LAB)
    s0 = initial_state_hanging(SYSTEM)
    plain, early, timed = (EstimatorStep(SYSTEM, EstimatorParams(), s0) for _ in range(3))
    thrusts, no_frame = [], 0
    for k in range(80):
        t = plant.stamp_ns
        if thrusts:
            early.ahead(t, thrusts)
            if not timed.frame_due(t):
                timed.ahead(t, thrusts)
        frames = plant.frames_due(t)
        no_frame += not frames
        a = plain.step(t, k, frames, [0, 0, 0], thrusts)
        b = early.step(t, k, frames, [0, 0, 0], thrusts)
        c = timed.step(t, k, frames, [0, 0, 0], thrusts)
        assert all(np.array_equal(ca.direction, cc.direction) for ca, cc in zip(a.cables, c.cables))
        for x, y in [(a.payload.position, b.payload.position), (a.payload.angular_velocity, b.payload.angular_velocity)] + [
                (ca.direction, cb.direction) for ca, cb in zip(a.cables, b.cables)] + [
                (ca.angular_velocity, cb.angular_velocity) for ca, cb in zip(a.cables, b.cables)]:
            assert np.array_equal(x, y), k
        u = wobbly(model, plant.t)
        thrusts = [ThrustCommand(t, i + 1, u[i], np.zeros(3)) for i in range(3)]
        plant.step(u)
    assert no_frame >= 20 and early.ahead_used == no_frame - 1 and plain.ahead_used == 0
    assert early.ahead_used + early.ahead_wasted == 79          # every step after the first was predicted ahead
    assert timed.ahead_used >= 0.8 * early.ahead_used, (timed.ahead_used, early.ahead_used)
    assert timed.ahead_wasted <= 0.2 * early.ahead_wasted, (timed.ahead_wasted, early.ahead_wasted)


def test_noisy_frames_stay_within_their_bounds():
    """The lab's frames (120 Hz, 10 ms, 1 mm, 0.5 deg, 1 % lost) under the paper's disturbances:
    the errors of q_i and omega_i are within the k-sigma bounds eps_q, eps_omega (the inputs of
    the CBF margin) at > 97 % of the steps, and the payload's NEES averages near its 3 degrees
    of freedom."""
    d = drive(3.0, moving=False)
    eq = np.linalg.norm(np.asarray(d.q), axis=2)
    ew = np.linalg.norm(np.asarray(d.omega), axis=2)
    eps_q = np.array([i['eps_q'] for i in d.info])
    eps_w = np.array([i['eps_omega'] for i in d.info])
    assert np.mean(eq <= eps_q) > 0.97 and np.mean(ew <= eps_w) > 0.97
    nees_x = np.array([e @ np.linalg.solve(i['cov_x_L'], e) for e, i in zip(d.x, d.info)])
    nees_R = np.array([e @ np.linalg.solve(i['cov_R_L'], e) for e, i in zip(d.R, d.info)])
    for nees in (nees_x, nees_R):
        assert 1.0 < float(np.mean(nees)) < 4.5
        assert np.mean(nees > 11.34) < 0.03          # chi-square(3) 99 % point
    # and the estimate is better than one frame: below the measurement noise
    assert d.rms('x') < math.sqrt(3) * 0.001 and d.rms('R') < math.sqrt(3) * math.radians(0.5)


def test_consistent_on_a_swinging_team_too():
    d = drive(2.0, moving=True)
    eq = np.linalg.norm(np.asarray(d.q), axis=2)
    ew = np.linalg.norm(np.asarray(d.omega), axis=2)
    assert np.mean(eq <= np.array([i['eps_q'] for i in d.info])) > 0.95
    assert np.mean(ew <= np.array([i['eps_omega'] for i in d.info])) > 0.95


def test_latency_compensation():
    """10 ms late frames, the team swinging: the estimate predicted to t_k is far closer to the
    truth at t_k than the filters' own (late) state."""
    d = drive(2.0, moving=True)
    assert all(i['age'] >= 0.010 - 1e-12 for i in d.info)
    assert d.rms('x') < 0.1 * d.rms('x_late')
    assert d.rms('q') < 0.25 * d.rms('q_late')


def test_dropped_frames_and_a_silent_sensor():
    """A third of the frames lost: every delivered frame is used, the estimate stays within its
    (wider) bounds; when the frames stop, the estimate ages, its bounds grow and it goes stale."""
    sensors = SensorParams(**{**LAB.__dict__, 'dropout': 0.33, 'seed': 4})
    d = drive(2.0, sensors=sensors, stop_frames=1.5)
    s = d.plant.sensor
    assert abs(s.dropped / s.captured - 0.33) < 0.1
    assert d.estimator.frames_used + s.pending <= s.captured - s.dropped
    assert d.estimator.frames_ignored == 0
    before = [k for k, i in enumerate(d.info) if i['stamp_ns'] < 1.5e9]
    eq = np.linalg.norm(np.asarray(d.q)[before], axis=2)
    assert np.mean(eq <= np.array([d.info[k]['eps_q'] for k in before])) > 0.95
    last = d.info[-1]
    assert last['age'] > 0.4 and last['stale'] and not d.info[before[-1]]['stale']
    assert np.all(last['eps_q'] > 3 * d.info[before[-1]]['eps_q'])


def test_old_frames_are_ignored_and_bad_times_refused():
    est = TeamEstimator(SYSTEM)
    assert not est.ready
    with pytest.raises(RuntimeError, match='no frame'):
        est.estimate(0)
    d = drive(0.3, sensors=EXACT, disturbances=False)
    frames = []
    plant = d.plant
    for _ in range(4):
        plant.step(plant.model.hover_thrust())
        frames += plant.frames_due()
    est = d.estimator
    used = est.frames_used
    assert est.add_frame(frames[-1]) and not est.add_frame(frames[-1]) and not est.add_frame(frames[0])
    assert est.frames_used == used + 1 and est.frames_ignored == 2
    with pytest.raises(ValueError, match='before the last frame'):
        est.estimate(frames[-1].capture_ns - 1)


def test_estimator_params():
    p = EstimatorParams.from_section(Section({}, 'config/x.yaml', 'estimator'))
    assert p.k_sigma == 3.0 and p.max_horizon == 0.1 and p.position_noise == 0.001


@pytest.mark.parametrize('data, key, words', [
    ({'k_sigma': 0}, 'estimator.k_sigma', '> 0'),
    ({'position_noise': -0.001}, 'estimator.position_noise', '> 0'),
    ({'uav_accel_noise': 'high'}, 'estimator.uav_accel_noise', 'number'),
    ({'step': 0.5}, 'estimator.step', 'max_horizon'),
    ({'max_horizon': 0.0}, 'estimator.max_horizon', '> 0'),
    ({'kalman_gain': 1}, 'estimator', 'unknown key'),
])
def test_estimator_params_errors(data, key, words):
    with pytest.raises(ConfigError) as e:
        EstimatorParams.from_section(Section(data, 'config/x.yaml', 'estimator'))
    msg = str(e.value)
    assert msg.startswith('config/x.yaml: ' + key) and words in msg, msg
