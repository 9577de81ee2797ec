"""The estimator's parts: the cable states and their Jacobian, the SO(3) logarithm, the filters'
covariance growth, and the command history."""

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3
from cbf_transport_estimation.cables import bound, cable_covariance, cable_jacobian, cable_state
from cbf_transport_estimation.kalman import TranslationFilter, log_so3
from cbf_transport_estimation.predictor import CommandHistory


def bodies(rng):
    R = expm_so3(rng.normal(size=3))
    rho = rng.normal(size=3) * 0.4
    q = rng.normal(size=3)
    q /= np.linalg.norm(q)
    x_L, v_L, Om = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    x_i = x_L + R @ rho + 1.3 * q + rng.normal(size=3) * 0.01
    v_i = rng.normal(size=3)
    return x_L, v_L, R, Om, x_i, v_i, rho


def perturbed(args, e):
    x_L, v_L, R, Om, x_i, v_i, rho = args
    return (x_L + e[0:3], v_L + e[3:6], R @ expm_so3(e[6:9]), Om + e[9:12], x_i + e[12:15], v_i + e[15:18], rho)


def test_cable_state_matches_the_kinematics():
    """On a rigid-cable state (x_i = x_L + R rho + l q, v_i = v_L + R (Omega x rho) + l omega x q)
    the formulas give back q and omega exactly."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        x_L, v_L, R, Om, _, _, rho = bodies(rng)
        q = rng.normal(size=3)
        q /= np.linalg.norm(q)
        om = rng.normal(size=3)
        om -= q * (q @ om)
        x_i = x_L + R @ rho + 1.2 * q
        v_i = v_L + R @ np.cross(Om, rho) + 1.2 * np.cross(om, q)
        qq, oo = cable_state(x_L, v_L, R, Om, x_i, v_i, rho, 1.2)
        np.testing.assert_allclose(qq, q, atol=1e-14)
        np.testing.assert_allclose(oo, om, atol=1e-13)


def test_cable_jacobian_by_finite_differences():
    rng = np.random.default_rng(2)
    for _ in range(20):
        args = bodies(rng)
        q, om, J = cable_jacobian(*args, 1.3)
        np.testing.assert_allclose(np.concatenate(cable_state(*args, 1.3)), np.concatenate((q, om)), atol=1e-15)
        h = 1e-6
        num = np.zeros((6, 18))
        for k in range(18):
            e = np.zeros(18)
            e[k] = h
            plus = np.concatenate(cable_state(*perturbed(args, e), 1.3))
            minus = np.concatenate(cable_state(*perturbed(args, -e), 1.3))
            num[:, k] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(J, num, atol=1e-7)


def test_cable_covariance_matches_sampling():
    """The propagated covariance of (q, omega) against the sample covariance of the exact formulas
    under small Gaussian body errors."""
    rng = np.random.default_rng(3)
    args = bodies(rng)
    A = rng.normal(size=(6, 6)) * 1e-3
    P = [A @ A.T + np.eye(6) * 1e-7 for _ in range(3)]
    _, _, J = cable_jacobian(*args, 1.3)
    C = cable_covariance(J, *P)
    L = [np.linalg.cholesky(p) for p in P]
    base = np.concatenate(cable_state(*args, 1.3))
    samples = np.array([np.concatenate(cable_state(*perturbed(args, np.concatenate([l @ rng.normal(size=6) for l in L])),
                                                   1.3)) - base for _ in range(20000)])
    np.testing.assert_allclose(np.cov(samples.T), C, rtol=0.05, atol=0.05 * np.max(np.abs(C)))
    assert bound(C[0:3, 0:3], 3.0) == pytest.approx(3.0 * np.sqrt(np.linalg.eigvalsh(C[0:3, 0:3])[-1]))


def test_log_so3_inverts_the_exponential():
    rng = np.random.default_rng(4)
    for angle in (0.0, 1e-9, 1e-4, 0.5, 2.0, 3.1, np.pi - 1e-8):
        for _ in range(10):
            axis = rng.normal(size=3)
            w = axis / np.linalg.norm(axis) * angle
            np.testing.assert_allclose(log_so3(expm_so3(w)), w, atol=1e-7 if angle > 3.1 else 1e-12)


def test_translation_filter_per_axis_is_the_full_filter():
    """The translation filter keeps one axis's 3 x 3 covariance: 40 predictions of varying steps
    and updates with noisy positions give the same mean, covariance and NIS as the 9 x 9 filter
    (``F P F^T + Q``, the Joseph update with ``H = [I 0 0]``) to 1e-12; a covariance with a
    cross-axis term is refused by name."""
    from cbf_transport_estimation.kalman import _process, _transition, _update

    P0 = np.diag([1e-6] * 3 + [0.25] * 3 + [1.0] * 3)
    f = TranslationFilter(np.zeros(3), np.zeros(3), np.zeros(3), P0, 0.03, 0.15)
    x, P = np.zeros(9), P0.copy()
    rng = np.random.default_rng(4)
    truth = np.array([0.3, -0.2, 0.1])
    for k in range(40):
        dt = float(rng.choice([0.004, 0.0083, 0.0125]))
        F = _transition(dt)
        f.predict_covariance(dt)
        P, x = F @ P @ F.T + _process(dt, 0.03, 0.15), F @ x
        f.x, f.v = f.x + dt * f.v + 0.5 * dt * dt * f.b, f.v + dt * f.b      # the mean, as the model moves it
        z = truth + rng.normal(scale=1e-3, size=3)
        nis = f.update(z, 1e-3)
        dx, P, nis9 = _update(P, z - x[0:3], 1e-6)
        x = x + dx
        np.testing.assert_allclose(f.P, P, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(np.concatenate([f.x, f.v, f.b]), x, rtol=1e-9, atol=1e-12)
        assert abs(nis - nis9) <= 1e-9 * max(1.0, nis9), k
    bad = P0.copy()
    bad[0, 4] = bad[4, 0] = 1e-3
    with pytest.raises(ValueError, match='kron'):
        TranslationFilter(np.zeros(3), np.zeros(3), np.zeros(3), bad, 0.03, 0.15)


def test_translation_filter_covariance_is_the_integrated_noise():
    """From zero covariance, the white acceleration alone grows the position variance as
    sigma^2 dt^3 / 3, whether predicted in one step or in many."""
    f = TranslationFilter(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((9, 9)), 0.2, 0.0)
    g = f.copy()
    f.predict_covariance(0.1)
    for _ in range(100):
        g.predict_covariance(0.001)
    np.testing.assert_allclose(f.P[0, 0], 0.04 * 0.1 ** 3 / 3, rtol=1e-12)
    np.testing.assert_allclose(g.P, f.P, rtol=1e-9, atol=1e-18)


def test_command_history():
    h = CommandHistory(np.zeros((3, 3)))
    h.add(10, np.ones((3, 3)))
    h.add(30, 3 * np.ones((3, 3)))
    h.add(20, 2 * np.ones((3, 3)))
    assert h.at(5)[0, 0] == 0 and h.at(10)[0, 0] == 1 and h.at(29)[0, 0] == 2 and h.at(99)[0, 0] == 3
    segs = [(a, b, u[0, 0]) for a, b, u in h.segments(5, 35)]
    assert segs == [(5, 10, 0), (10, 20, 1), (20, 30, 2), (30, 35, 3)]
    assert [(a, b, u[0, 0]) for a, b, u in h.segments(12, 18)] == [(12, 18, 1)]
    h.add(20, 5 * np.ones((3, 3)))                       # the same stamp: replaced
    assert h.at(25)[0, 0] == 5 and len(h) == 3
    h.prune(25)
    assert len(h) == 2 and h.at(25)[0, 0] == 5
    with pytest.raises(ValueError, match='not finite'):
        h.add(40, np.full((3, 3), np.nan))


def test_the_prediction_with_a_lag_is_the_plants_motion():
    """The predictor over a history of commands with a motor lag integrates the same lagged force
    as the plant's actuators (every RK4 stage time): from the plant's state, 20 control steps of
    changing commands predict the plant's state to rounding, whether predicted in one call or in
    pieces that end between commands; without the lag in the model its velocities are 1e4 times further off."""
    from cbf_transport_common.system import SystemParams
    from cbf_transport_estimation.predictor import ModelPredictor
    from cbf_transport_sim.actuators import ActuatorParams
    from cbf_transport_sim.cable_model import PayloadCableModel
    from cbf_transport_sim.disturbances import ZeroDisturbances
    from cbf_transport_sim.plant import Plant, initial_state_hanging

    system, period, tau = SystemParams(), 5_000_000, 0.03
    model = PayloadCableModel(system)
    hover = model.hover_thrust()
    plant = Plant(system, ZeroDisturbances(system.n), period, 5, initial_state_hanging(system),
                  initial_thrust=hover, actuators=ActuatorParams(lag=tau))
    s0 = plant.state
    history, unlagged = CommandHistory(hover, lag=tau), CommandHistory(hover)
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = hover + rng.normal(scale=2.0, size=hover.shape)
        history.add(plant.stamp_ns, u)
        unlagged.add(plant.stamp_ns, u)
        plant.step(u)
    pred = ModelPredictor(model, 1e-3)
    whole = pred.predict(s0, 0, plant.stamp_ns, history)
    mid = pred.predict(s0, 0, 37_500_000, history)                  # ends inside a command's piece
    pieces = pred.predict(mid, 37_500_000, plant.stamp_ns, history)
    truth = plant.state
    for s in (whole, pieces):
        assert np.max(np.abs(s.x - truth.x)) < 1e-9 and np.max(np.abs(s.q - truth.q)) < 1e-9
        assert np.max(np.abs(s.v - truth.v)) < 1e-8
    off = pred.predict(s0, 0, plant.stamp_ns, unlagged)
    assert np.max(np.abs(off.v - truth.v)) > 1e-4
