"""What the MuJoCo plant models beyond the project's plant: slack cables, touching UAVs, and
what it conserves.

- Slack: UAV 1 of the hovering team is pushed down (10 N) for 0.1 s: it falls faster than
  the payload, its cable goes slack (tension exactly 0, the slack flag, the period counted, the
  cable shorter than l_1); then it climbs back and the cable is taut again (tension > 0, length
  l_1 to 1e-5 m). The project's plant, fed the same thrust, reports a negative tension instead.
- UAV-UAV contact: UAVs 2 and 3 pushed towards each other touch: a ``uav-uav`` contact (2, 3)
  is reported with a penetration below 1 cm, and their centres never come closer than the
  diameter minus that depth (no pass-through), while the project's point-mass UAVs pass
  through each other (separation D < 0).
- UAV-payload contact: UAV 1 pushed down and inwards lands on the payload: a ``uav-payload``
  contact is reported with a penetration below 1 cm, and while it keeps pushing for another
  0.5 s its centre never enters the box (no pass-through; it may slide off).
- Cable-UAV: a state with UAV 3 sitting on cable 2 reports a ``cable-uav`` (2, 3) contact whose
  depth is the cylinder's half-height (the cable passes through its centre).
- Energy: a free taut swing (cables tilted, payload spinning) under constant hover thrust and
  no disturbance conserves E - sum u_i . x_i (a constant force has the potential -u . x) to
  1e-3 of the kinetic energy over 3 s.
- Release: a released cable reads 0 N, its UAV holds its place, the payload goes on with the
  others; the last cable cannot be released.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cbf_transport_common.separation import separations
from cbf_transport_mujoco.plant import MujocoPlant
from cbf_transport_mujoco.summary import CABLE_UAV, UAV_PAYLOAD, UAV_UAV
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.dynamics import PayloadCableModel, PlantState
from cbf_transport_sim.plant import Plant, initial_state_hanging

from mj_cases import PERIOD_NS, swinging, system



def hover_pair(n=3):
    sysp = system(n)
    model = PayloadCableModel(sysp)
    start = initial_state_hanging(sysp)
    u = model.hover_thrust()
    mj = MujocoPlant(sysp, ZeroDisturbances(n), PERIOD_NS, 5, start, u)
    ref = Plant(sysp, ZeroDisturbances(n), PERIOD_NS, 5, start, u)
    return sysp, u, mj, ref


def test_a_cable_goes_slack_and_taut_again():
    sysp, hover, mj, ref = hover_pair()
    for _ in range(20):                                  # 0.1 s of hover: taut
        mj.step(hover)
    assert not mj.last_slack and np.all(mj.tensions() > 0.0) and mj.slack_steps == 0
    drop = hover.copy()
    drop[0] = [0.0, 0.0, -10.0]                          # UAV 1 pushed down for 0.1 s
    slack_seen = []
    for _ in range(20):
        mj.step(drop)
        ref.step(drop)
        slack_seen.append(bool(mj.slack[0]))
    assert any(slack_seen)
    assert mj.tensions()[0] == 0.0 and mj.slack[0]
    assert mj.cable_lengths()[0] < sysp.cable_length[0] - 1e-4
    assert mj.last_slack and mj.last_min_tension == 0.0 and mj.slack_steps > 0
    assert mj.observe()[1][0].tension == 0.0
    assert ref.min_tension < 0.0, 'the rigid model reports the slack cable as a negative tension'
    climb = hover.copy()
    climb[0, 2] += 6.0                                   # UAV 1 climbs back: the cable catches
    for _ in range(200):
        mj.step(climb if not mj.tensions()[0] > 0.0 else hover)
    assert mj.tensions()[0] > 0.0 and not mj.slack[0]
    assert abs(mj.cable_lengths()[0] - sysp.cable_length[0]) < 1e-5


def test_two_uavs_driven_into_each_other_touch():
    sysp, hover, mj, ref = hover_pair()
    push = hover.copy()
    push[1, 1] -= 3.0                                    # UAV 2 (y = +0.3) towards -y
    push[2, 1] += 3.0                                    # UAV 3 (y = -0.3) towards +y
    closest, depth, touched = math.inf, 0.0, False
    ref_min_d = math.inf
    for _ in range(200):
        mj.step(push)
        ref.step(push)
        x = mj.uav_positions()
        closest = min(closest, float(np.hypot(*(x[1, :2] - x[2, :2]))))
        for c in mj.last_contacts:
            assert c.kind == UAV_UAV and (c.first, c.second) == (2, 3), c
            touched = True
            depth = max(depth, c.depth)
        d23 = [d for i, j, d, _ in separations(ref.uav_positions(), ref.attachment_points_world(),
                                               sysp.uav_size, sysp.uav_thickness) if {i, j} == {2, 3}]
        ref_min_d = min(ref_min_d, d23[0])
    assert touched and mj.contact_steps > 0
    assert 0.0 < depth < 0.01 and mj.max_penetration == pytest.approx(depth)
    assert closest > sysp.uav_size - depth - 1e-9, 'the UAVs passed through each other'
    assert ref_min_d < -0.05, 'the point-mass UAVs of the project plant pass through each other'


def test_a_falling_uav_lands_on_the_payload():
    sysp, hover, mj, _ = hover_pair()
    push = hover.copy()
    push[0] = [-8.0, 0.0, -12.0]                         # UAV 1 (above the +x edge) down and inwards
    landed = None
    for k in range(300):
        mj.step(push)
        kinds = {c.kind for c in mj.last_contacts if c.first == 1}
        assert kinds <= {UAV_PAYLOAD}
        if kinds and landed is None:
            landed = k
        st = mj.state
        p = st.R.T @ (mj.uav_positions()[0] - st.x)      # UAV 1's centre in the payload frame
        assert np.any(np.abs(p) >= 0.5 * sysp.payload_size), f'UAV 1 inside the payload at step {k}: {p}'
        if landed is not None and k > landed + 100:
            break
    assert landed is not None, 'UAV 1 never touched the payload'
    assert 0.0 < mj.max_penetration < 0.01


def test_a_cable_through_a_uav_is_reported():
    sysp = system(3)
    s = initial_state_hanging(sysp)
    q = s.q.copy()
    q[2] = [0.0, 0.6, 0.8]          # UAV 3 at a_3 + q_3 = (-0.4, 0.3, 1.0): on cable 2, 0.2 m below UAV 2
    u = PayloadCableModel(sysp).hover_thrust()
    mj = MujocoPlant(sysp, ZeroDisturbances(3), PERIOD_NS, 5, PlantState(s.x, s.v, s.R, s.Omega, q, s.omega), u)
    dist = mj.cable_uav_distance()
    assert dist[1, 2] == pytest.approx(-0.5 * sysp.uav_thickness, abs=1e-3)
    assert np.all(np.delete(dist.reshape(-1), [1 * 3 + 2, 0, 4, 8]) > 0.0)
    mj.step(u)
    hits = [c for c in mj.last_contacts if c.kind == CABLE_UAV]
    assert [(c.first, c.second) for c in hits] == [(2, 3)]
    assert hits[0].depth == pytest.approx(0.5 * sysp.uav_thickness, abs=2e-3)
    assert mj.report().cable_uav_distance[1, 2] < 0.0


def test_energy_is_conserved_in_a_free_taut_swing():
    sysp = system(3)
    u = PayloadCableModel(sysp).hover_thrust()
    mj = MujocoPlant(sysp, ZeroDisturbances(3), PERIOD_NS, 5, swinging(), u)

    def conserved():
        return mj.energy() - float(np.sum(u * mj.uav_positions()))

    e0 = conserved()
    potential = sysp.gravity * (sysp.payload_mass * mj.state.x[2] + float(sysp.uav_mass @ mj.uav_positions()[:, 2]))
    kinetic = mj.energy() - potential
    assert kinetic > 0.5
    drift = 0.0
    for _ in range(600):
        mj.step(u)
        drift = max(drift, abs(conserved() - e0))
    assert mj.slack_steps == 0 and mj.contact_steps == 0
    assert drift < 1e-3 * kinetic, f'energy drift {drift:.3g} J of {kinetic:.3g} J kinetic'


def test_release_a_cable():
    sysp, hover, mj, _ = hover_pair(4)
    for _ in range(10):
        mj.step(hover)
    x2 = mj.uav_positions()[1].copy()
    mj.release(2)
    assert mj.released == {2}
    for _ in range(40):
        mj.step(hover)
    assert mj.tensions()[1] == 0.0 and np.all(mj.tensions()[[0, 2, 3]] > 0.0)
    np.testing.assert_allclose(mj.uav_positions()[1], x2, atol=1e-12)
    assert mj.observe()[1][1].tension == 0.0
    mj.release(1)
    mj.release(3)
    with pytest.raises(ValueError, match='at least one cable'):
        mj.release(4)
    with pytest.raises(ValueError, match='not in 1..4'):
        mj.release(5)
