"""Feasibility of paths (path_feasibility.py): what is refused and why, the time scaling, and the
feasible splice."""

import dataclasses
import math

import numpy as np
import pytest

from cbf_transport_common.system import SystemParams
from cbf_transport_control.curves import Circle, Figure8
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.path_feasibility import (
    FeasibilityLimits,
    InfeasiblePath,
    check,
    feasible_splice,
    make_feasible,
    required_scale,
)
from cbf_transport_control.polynomial_paths import PolynomialPath
from cbf_transport_control.reference import TimeScaled
from cbf_transport_control.trajectories import Hover, Line, PaperSine

LIMITS = FeasibilityLimits.from_params(SystemParams(), ControllerParams.preset('robust'))
FAST_FIGURE8 = Figure8([6.0, 3.0], 8.0)


def hop(dz=0.0, dx=0.0, T=2.0):
    """Rest-to-rest minimum-snap hop of dx, dz in T s."""
    return PolynomialPath.through([0.0, T], [[0, 0, 0], [dx, 0, dz]], [0.0, 0.0])


def test_limits_come_from_the_cone_and_the_controller():
    sysp, ctrl = SystemParams(), ControllerParams.preset('robust')
    th_a = sysp.cone_half_angle - ctrl.split.cone_margin
    cap = ctrl.payload_limits.accel_fraction * sysp.gravity * math.tan(th_a) * math.cos(math.pi / ctrl.split.facets)
    assert LIMITS.horizontal_accel == pytest.approx((1 - ctrl.payload_limits.min_fraction) * cap)
    assert LIMITS.horizontal_accel < sysp.gravity * math.tan(sysp.cone_half_angle)     # margins taken off
    tighter = FeasibilityLimits.from_params(sysp, ctrl.with_switches(**{'payload_limits.min_fraction': 0.5}))
    assert tighter.horizontal_accel < LIMITS.horizontal_accel


@pytest.mark.parametrize('traj', [PaperSine('paper'), PaperSine('smooth'), Hover([1, 2, 3], 0.4),
                                  Line([0, 0, 0], [1.0, 0.5, 0.0]), Figure8([6.0, 3.0], 16.0),
                                  Circle(2.0, 16.0, height=0.5)], ids=['paper', 'smooth', 'hover', 'line', 'figure8', 'circle'])
def test_the_scenarios_that_fly_are_feasible(traj):
    rep = check(traj, LIMITS)
    assert rep.ok, rep.first
    assert required_scale(traj, LIMITS) == 1.0
    out, note = make_feasible(traj, LIMITS, 'refuse')
    assert out is traj and note is None


def test_a_too_fast_figure8_is_refused_naming_time_and_limit():
    rep = check(FAST_FIGURE8, LIMITS)
    assert not rep.ok
    v = rep.first
    assert v.value > v.limit and 0.0 <= v.t <= FAST_FIGURE8.horizon
    # the samples before the first violation are inside every limit
    assert check(FAST_FIGURE8, LIMITS, 0.0, v.t - 0.011).ok
    with pytest.raises(InfeasiblePath, match=r'at t = \d+\.\d\d s the .* = [\d.]+ \w+ exceeds its limit [\d.]+ .*'
                                             r'flown 1\.\d+ times slower'):
        make_feasible(FAST_FIGURE8, LIMITS, 'refuse')


def test_horizontal_acceleration_value_is_the_paths():
    p = hop(dx=3.0, T=2.5)
    v = check(p, LIMITS).first
    assert v.what.startswith('horizontal acceleration')
    r = p.at(v.t)
    assert v.value == pytest.approx(math.hypot(r.a[0], r.a[1]))
    assert v.limit == pytest.approx(LIMITS.horizontal_accel)


def test_vertical_limits():
    drop = check(hop(dz=-6.0, T=2.0), LIMITS).first            # falls faster than the cables allow
    assert 'vertical pull of cable' in drop.what and drop.relation == '>=' and drop.value < LIMITS.tension_min
    weak = ControllerParams.preset('robust').with_switches(**{'thrust_limits.z_max': 25.0})
    L = FeasibilityLimits.from_params(SystemParams(), weak)
    assert check(Hover(), L).ok
    climb = check(hop(dz=2.0, T=2.0), L).first                  # more thrust than a UAV has
    assert climb.what == 'vertical thrust u_z of UAV 1' and climb.value > L.z_max   # UAV 1 carries half
    assert L.z_max == pytest.approx(25.0 - 0.5)                   # less the disturbance bound delta
    off = FeasibilityLimits.from_params(SystemParams(), weak.with_switches(**{'thrust_limits.enabled': False}))
    assert check(hop(dz=2.0, T=2.0), off).ok                    # no thrust limits, nothing to break


def test_fast_yaw_breaks_a_cable_tilt():
    spin = PolynomialPath.through([0.0, 1.5], [[0, 0, 0], [0, 0, 0]], [0.0, 3.0])
    v = check(spin, LIMITS).first
    assert v.what.startswith('tilt of cable') and v.unit == 'deg'
    assert v.limit == pytest.approx(math.degrees(LIMITS.theta_a))


@pytest.mark.parametrize('traj', [FAST_FIGURE8, Circle(2.0, 5.0), hop(dx=3.0, T=2.5), hop(dz=-6.0, T=2.0)],
                         ids=['figure8', 'circle', 'hop', 'drop'])
def test_time_scaling_makes_a_refused_path_feasible_and_is_minimal(traj):
    assert not check(traj, LIMITS).ok
    out, note = make_feasible(traj, LIMITS, 'time_scale')
    assert isinstance(out, TimeScaled) and check(out, LIMITS).ok
    k = out.factor
    assert f'{k:.3g} times slower' in note
    assert not check(TimeScaled(traj, 0.98 * k), LIMITS).ok      # 2 % faster breaks a limit again


def test_nothing_helps_when_the_team_cannot_hover():
    ctrl = ControllerParams.preset('robust').with_switches(**{'split.tension_min': 7.0})   # > m_L g / 3
    L = FeasibilityLimits.from_params(SystemParams(), ctrl)
    assert not check(Hover(), L).ok
    assert math.isinf(required_scale(FAST_FIGURE8, L))
    with pytest.raises(InfeasiblePath, match='cannot help'):
        make_feasible(FAST_FIGURE8, L, 'time_scale')


def test_four_uavs_have_their_own_limits():
    rho = np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]])
    sys4 = dataclasses.replace(SystemParams(), attachment_points=rho, uav_mass=np.ones(4), cable_length=np.ones(4))
    L4 = FeasibilityLimits.from_params(sys4, ControllerParams.preset('robust'))
    v = check(hop(dz=-6.0, T=2.0), L4).first
    assert 'cable' in v.what and int(v.what.split('cable ')[1].split()[0]) <= 4
    assert check(Figure8([6.0, 3.0], 16.0), L4).ok


def test_feasible_splice_lengthens_the_transition_until_it_passes():
    cur = Figure8([6.0, 3.0], 16.0)
    far = Circle(2.0, 16.0, origin=[2.0, 2.0, 0.0])              # 2.8 m away
    ts = 12.0
    sp = feasible_splice(cur, far, ts, LIMITS)
    assert check(sp, LIMITS, ts, ts + sp.duration).ok
    shorter = [d for d in (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0) if d < sp.duration]
    assert shorter, 'a 2.8 m jump from a moving path cannot be feasible in 1 s'
    from cbf_transport_control.polynomial_paths import splice
    assert not check(splice(cur, far, ts, shorter[-1]), LIMITS, ts, ts + shorter[-1]).ok
    with pytest.raises(InfeasiblePath, match='no transition'):
        feasible_splice(cur, Circle(2.0, 16.0, origin=[40.0, 0.0, 0.0]), ts, LIMITS, durations=(1.0, 2.0))
