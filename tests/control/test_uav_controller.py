"""The UAV controller's step: never NaN, the q^d differentiator, the switches, its estimate."""

import math

import numpy as np
import pytest

from cbf_transport_common.states import AllocatorCommand, CableState, PayloadState, SafetyStatus
from cbf_transport_common.system import SystemParams
from cbf_transport_control.estimators import rate_xi
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.uav_controller import QdDifferentiator, UavController

SYS = SystemParams()
MS = 1_000_000
Z = np.zeros(3)


def inputs(stamp=0, q=(0.0, 0.0, 1.0), w=(0.0, 0.0, 0.0), mu=(0.3, 0.2, 6.0), err=0.0):
    payload = PayloadState(stamp, np.zeros(3), np.zeros(3), rotation=np.eye(3), angular_velocity=np.zeros(3))
    cable = CableState(stamp, 1, np.array(q, float), np.array(w, float), 1.0, Z, Z, 6.0)
    e = np.full(3, err)
    cmd = AllocatorCommand(stamp, 1, np.array(mu, float), np.array([0, 0, 0.1]), Z, e, e, e * 0.1, e * 0.1, False)
    return payload, cable, cmd


@pytest.mark.parametrize('variant', ['printed', 'robust'])
def test_never_nan_safe_hold(variant):
    ctl = UavController(1, SYS, ControllerParams.preset(variant))
    p, c, cmd = inputs()
    cmd.desired_cable_force = np.array([np.nan, 0.0, 1.0])
    th, st = ctl.step(p, c, cmd)
    assert st.qp_status == SafetyStatus.QP_SAFE_HOLD and np.all(np.isfinite(th.thrust))
    assert th.thrust[2] == pytest.approx((1.0 + 1.8 / 3) * 9.81) and np.all(np.isfinite(th.disturbance_estimate))
    p, c, cmd = inputs(stamp=5 * MS)
    c.direction = np.array([np.inf, 0.0, 1.0])
    th, st = ctl.step(p, c, cmd)
    assert st.qp_status == SafetyStatus.QP_SAFE_HOLD and np.all(np.isfinite(th.thrust))
    assert math.isfinite(st.barrier) and math.isfinite(st.barrier_rate)


def test_printed_row_at_the_axis_is_infeasible_and_falls_back():
    ctl = UavController(1, SYS, ControllerParams.preset('printed'))
    th, st = ctl.step(*inputs())
    # alpha beta (1 - cos theta_c) = 0.69 < 2 delta / (m l) = 1: the printed row cannot hold at the axis
    assert st.qp_status == SafetyStatus.QP_INFEASIBLE_FALLBACK and np.all(np.isfinite(th.thrust))


def test_switches_cbf_off_and_limits():
    p = ControllerParams.preset('robust').with_switches(**{'cbf.enabled': False})
    ctl = UavController(1, SYS, p)
    th, st = ctl.step(*inputs(mu=(60.0, 0.0, 60.0)))       # asks for far more than the limits
    assert st.qp_status == SafetyStatus.QP_DISABLED
    assert abs(th.thrust[0]) <= 20.0 + 1e-12 and 0.0 <= th.thrust[2] <= 45.0 + 1e-12
    ctl = UavController(1, SYS, ControllerParams.preset('robust'))
    th, st = ctl.step(*inputs(q=(0.15, 0.0, math.sqrt(1 - 0.15 ** 2)), w=(0.0, 2.0, 0.0)))
    assert st.qp_status in (SafetyStatus.QP_SOLVED, SafetyStatus.QP_SOLVED_INACCURATE)
    assert st.constraint_active and st.correction > 0 and st.constraint_margin >= -st.relaxation - 1e-7
    assert np.all(np.abs(th.thrust[:2]) <= 20.0 + 1e-9) and -1e-9 <= th.thrust[2] <= 45.0 + 1e-9


def test_hover_input_is_exact():
    """q = q^d = e3 at rest, payload at rest: u = (m g + |mu^d|) e3 (no CBF correction)."""
    ctl = UavController(1, SYS, ControllerParams.preset('robust'))
    p, c, cmd = inputs(mu=(0.0, 0.0, 6.0))
    cmd.payload_acceleration = np.zeros(3)
    th, st = ctl.step(p, c, cmd)
    np.testing.assert_allclose(th.thrust, [0.0, 0.0, 9.81 + 6.0], atol=1e-12)
    assert st.qp_status == SafetyStatus.QP_SOLVED and not st.constraint_active


def test_differentiator_tracks_a_smooth_direction():
    d = QdDifferentiator(60.0, 1.0)
    f = lambda t: np.array([0.1 * math.sin(2 * t), 0.05 * math.cos(3 * t), 1.0])
    df = lambda t: np.array([0.2 * math.cos(2 * t), -0.15 * math.sin(3 * t), 0.0])
    ddf = lambda t: np.array([-0.4 * math.sin(2 * t), -0.45 * math.cos(3 * t), 0.0])
    for k in range(2000):
        t = k * 0.005
        zd, zdd = d.update(k * 5 * MS, f(t).tolist())
    # lag (2 zeta + 1) / w = 50 ms: compare with the derivatives 50 ms earlier (gain 0.996 at 3 rad/s)
    np.testing.assert_allclose(zd, df(t - 0.05), atol=1.5e-3)
    np.testing.assert_allclose(zdd, ddf(t - 0.05), atol=3e-3)
    # deterministic: the same inputs give bitwise the same outputs
    d2 = QdDifferentiator(60.0, 1.0)
    for k in range(2000):
        out = d2.update(k * 5 * MS, f(k * 0.005).tolist())
    assert out[0] == zd and out[1] == zdd


def test_estimate_goes_out_in_the_thrust_command():
    p = ControllerParams.preset('printed').with_switches(**{'cbf.enabled': False})
    ctl = UavController(1, SYS, p)
    q = np.array([0.1, 0.0, math.sqrt(0.99)])
    th0, _ = ctl.step(*inputs(0, q=q, err=0.1))
    np.testing.assert_array_equal(th0.disturbance_estimate, 0.0)            # first step: no interval
    ctl.keep_last = True
    th1, _ = ctl.step(*inputs(5 * MS, q=q, err=0.1))
    L = ctl.last
    e = p.estimators
    rate = rate_xi(e.gamma_xi, 1.8, 1.0, 1.0, q, np.eye(3), SYS.attachment_points[0], np.full(3, 0.1),
                   np.full(3, 0.1), np.full(3, 0.01), np.full(3, 0.01), L['e_q'], L['e_omega'], e.c_x, e.c_R, e.c_q)
    np.testing.assert_allclose(th1.disturbance_estimate, 0.005 * np.asarray(rate), atol=1e-14)
    _, _, cmd = inputs(10 * MS, q=q, err=0.1)
    cmd.hold_estimates = True
    th2, _ = ctl.step(*inputs(10 * MS, q=q, err=0.1)[:2], cmd)
    np.testing.assert_array_equal(th2.disturbance_estimate, th1.disturbance_estimate)
