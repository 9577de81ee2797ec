"""The allocator's step on its own (compiled kernels behind ``Allocator.step``): a lost UAV's
cable force is taken off the wrench before the split over the others, so the remaining desired
cable forces and the lost cable's force make up F^d and M^d exactly; fewer than 3 UAVs, a
non-finite input or a wrong number of cable states give the degraded step."""

import math

import numpy as np
import pytest

from cbf_transport_common.states import STOPPED, TeamState, UavFeedback
from cbf_transport_common.system import SystemParams
from cbf_transport_control.allocation import SPLIT_DEGRADED, SPLIT_MIN_NORM, wrench_of
from cbf_transport_control.allocator import Allocator
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.trajectories import PaperSine
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.plant import Plant, initial_state_hanging

FOUR = SystemParams(attachment_points=((0.4, 0.3, 0.2), (-0.4, 0.3, 0.2), (-0.4, -0.3, 0.2), (0.4, -0.3, 0.2)),
                    uav_mass=(1.0,) * 4, cable_length=(1.0,) * 4)


def team_state(k_steps=25, lost=()):
    """A 4-UAV team after some wobbly steps, the cables of ``lost`` (1-based) marked STOPPED."""
    plant = Plant(FOUR, PaperDisturbances(4), 5_000_000, 5, initial_state_hanging(FOUR))
    hover = PayloadCableModel(FOUR).hover_thrust()
    for k in range(k_steps):
        plant.step(hover * (1.0 + 0.2 * math.sin(0.7 * k)) + 0.3 * math.cos(k))
    payload, cables = plant.observe()
    for c in cables:
        if c.uav_index in lost:
            c.status = STOPPED
    rng = np.random.default_rng(5)
    feedback = [UavFeedback(i + 1, True, payload.stamp_ns - 5_000_000, rng.normal(scale=0.2, size=3), False)
                for i in range(4)]
    return TeamState(payload.stamp_ns, k_steps, payload, cables, feedback)


@pytest.mark.parametrize('mode', ['min_norm', 'constrained'])
def test_a_lost_uavs_force_is_taken_off_before_the_split(mode):
    params = ControllerParams.preset('robust').with_switches(**{'split.mode': mode})
    alloc = Allocator(FOUR, params, PaperSine('smooth'))
    team = team_state(lost=(2,))
    cmds, status = alloc.step(team)
    assert alloc.active == [1, 3, 4] == status.active_uavs == [c.uav_index for c in cmds]
    R = team.payload.rotation
    lost = team.cables[1]
    mu = np.array([c.desired_cable_force for c in cmds] + [lost.tension * lost.direction])
    rho = np.array(FOUR.attachment_points)[[0, 2, 3, 1]]
    F, M = wrench_of(R, mu, rho)
    if mode == 'min_norm':
        assert status.split_status == SPLIT_MIN_NORM
        np.testing.assert_allclose(F, status.desired_force, atol=1e-10)
        np.testing.assert_allclose(M, status.desired_moment, atol=1e-10)
    else:                                       # the constrained split minimises the wrench error
        assert math.sqrt(np.sum((F - status.desired_force) ** 2) + np.sum((M - status.desired_moment) ** 2)) \
            == pytest.approx(status.wrench_residual, abs=1e-9)
    # the lost UAV's estimate is not used; every command carries the same predicted accelerations
    assert all(np.array_equal(c.payload_acceleration, cmds[0].payload_acceleration) for c in cmds)
    # its cable force enters the predicted accelerations: x'' = (D_xL + sum f) / m_L - g e3
    q = np.array([c.direction for c in team.cables])
    D = np.array([f.disturbance_estimate for f in team.feedback])
    D[1] = 0.0
    f = np.array([q[i] * (q[i] @ (cmds[[0, None, 1, 2][i]].desired_cable_force + D[i])) if i != 1
                  else lost.tension * lost.direction for i in range(4)])
    xdd = (status.payload_force_disturbance_estimate + f.sum(axis=0)) / FOUR.payload_mass - [0, 0, FOUR.gravity]
    np.testing.assert_allclose(cmds[0].payload_acceleration, xdd, atol=1e-12)


def test_two_left_nonfinite_and_wrong_counts_are_degraded():
    params = ControllerParams.preset('robust')
    alloc = Allocator(FOUR, params, PaperSine('smooth'))
    cmds, status = alloc.step(team_state(lost=(1, 2)))
    assert status.split_status == SPLIT_DEGRADED and status.estimates_held and alloc.active == [3, 4]
    for c in cmds:
        np.testing.assert_array_equal(c.desired_cable_force, [0.0, 0.0, FOUR.payload_mass * FOUR.gravity / 2])
        assert c.hold_estimates and not np.any(c.payload_acceleration)
    alloc = Allocator(FOUR, params, PaperSine('smooth'))
    team = team_state()
    team.cables[3].angular_velocity = np.array([np.nan, 0.0, 0.0])
    cmds, status = alloc.step(team)
    assert status.split_status == SPLIT_DEGRADED and len(cmds) == 4 and alloc.active == [1, 2, 3, 4]
    team = team_state()
    team.cables = team.cables[:3]
    cmds, status = alloc.step(team)
    assert status.split_status == SPLIT_DEGRADED and len(cmds) == 4
    # and a healthy step afterwards is not: the degraded steps left no state behind
    cmds, status = alloc.step(team_state(k_steps=26))
    assert status.split_status == SPLIT_MIN_NORM and all(c.uav_index == i + 1 for i, c in enumerate(cmds))
