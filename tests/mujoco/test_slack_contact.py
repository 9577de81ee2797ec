"""What the MuJoCo plant models beyond the project's plant: slack cables, touching UAVs, and
what it conserves.

- Slack (``scenarios.slack_and_catch``): UAV 1 of the hovering team is pushed down (10 N) for
  0.1 s: it falls faster than the payload, its cable goes slack (tension exactly 0, the slack
  flag, the periods counted, the cable shorter than l_1 by more than 0.1 mm, the other cables
  taut); then it climbs back and the cable is taut again (tension > 0, length l_1 to 1e-5 m).
  The project's plant, fed the same thrust, reports a negative tension instead.
- UAV-UAV contact (``scenarios.squeeze``): UAVs 2 and 3 pushed towards each other (3 N each) touch: a ``uav-uav`` contact (2, 3)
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
- Release: a released cable reads 0 N, is not slack but RELEASED, and is reported frozen as it
  was at the release; its UAV holds its place, the payload goes on with the others; the last
  cable cannot be released.
"""

from __future__ import annotations

import numpy as np
import pytest
from mj_cases import PERIOD_NS, swinging, system

from cbf_transport_common.states import RELEASED
from cbf_transport_mujoco.plant import MujocoPlant
from cbf_transport_mujoco.scenarios import slack_and_catch, squeeze
from cbf_transport_mujoco.summary import CABLE_UAV, UAV_PAYLOAD, UAV_UAV
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.plant import Plant, initial_state_hanging


def hover_pair(n=3):
    sysp = system(n)
    model = PayloadCableModel(sysp)
    start = initial_state_hanging(sysp)
    u = model.hover_thrust()
    mj = MujocoPlant(sysp, ZeroDisturbances(n), PERIOD_NS, 5, start, u)
    ref = Plant(sysp, ZeroDisturbances(n), PERIOD_NS, 5, start, u)
    return sysp, u, mj, ref


def test_a_cable_goes_slack_and_taut_again():
    r = slack_and_catch()                       # 0.1 s hover, 0.1 s pushed down, climb, hover
    sysp = r.mj.system
    hover, pushed = slice(0, 20), slice(20, 40)
    assert np.all(r.mj_tension[hover] > 0.0) and not r.mj_slack[hover].any()
    assert r.mj_slack[pushed, 0].any()
    k = 20 + int(np.argmax(r.mj_slack[pushed, 0]))
    assert r.mj_tension[k, 0] == 0.0, 'a slack cable reads exactly 0 N'
    assert r.ref_tension[k, 0] < 0.0, 'the rigid model reports the slack cable as a negative tension'
    assert np.min(r.mj_length[pushed, 0]) < sysp.cable_length[0] - 1e-4
    assert np.all(r.mj_tension >= 0.0)
    # counted: every period that ends slack, and at most the two periods of the transitions besides
    # (slack inside the period, taut at its end); cables 2 and 3 stay taut
    ends_slack = int(np.sum(r.mj_slack[:, 0]))
    assert 0 < ends_slack <= r.mj.slack_steps <= ends_slack + 2
    assert not r.mj_slack[:, 1:].any()
    assert r.mj_tension[-1, 0] > 0.0 and not r.mj_slack[-1, 0], 'taut again'
    assert abs(r.mj_length[-1, 0] - sysp.cable_length[0]) < 1e-5


def test_two_uavs_driven_into_each_other_touch():
    r = squeeze()
    sysp = r.mj.system
    assert r.mj.contact_steps > 0 and np.any(r.contact_depth > 0.0)
    assert all((c.kind, c.first, c.second) == (UAV_UAV, 2, 3) for c in r.mj.last_contacts)
    depth = float(np.max(r.contact_depth))
    assert 0.0 < depth < 0.01 and r.mj.max_penetration == pytest.approx(depth)
    assert np.min(r.mj_gap) > sysp.uav_size - depth - 1e-9, 'the UAVs passed through each other'
    assert np.min(r.ref_d23) < -0.05, 'the point-mass UAVs of the project plant pass through each other'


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
    x_l = mj.observe()[0].position
    x2 = mj.uav_positions()[1].copy()
    before = mj.observe()[1][1]
    mj.release(2)
    assert mj.released == {2}
    for _ in range(40):
        mj.step(hover)
    assert mj.tensions()[1] == 0.0 and np.all(mj.tensions()[[0, 2, 3]] > 0.0)
    np.testing.assert_allclose(mj.uav_positions()[1], x2, atol=1e-12)
    after = mj.observe()[1][1]
    assert after.tension == 0.0 and not after.slack and after.status == RELEASED
    # the released cable is reported as it was at the release, omega 0 (the payload moved on)
    assert np.array_equal(after.direction, before.direction) and after.length == before.length
    assert not np.any(after.angular_velocity) and np.max(np.abs(mj.observe()[0].position - x_l)) > 1e-4
    mj.release(1)
    mj.release(3)
    with pytest.raises(ValueError, match='at least one cable'):
        mj.release(4)
    with pytest.raises(ValueError, match='not in 1..4'):
        mj.release(5)
