"""The ``mujoco_plant`` node speaks the bridge contract: driven by thrust commands from another
process (lockstep, 0.5 s), it publishes exactly the states of the plain ``MujocoPlant`` fed the
same commands, reports slack as a state and contacts in ``/plant/status``, and refuses a bad
command as the simulator does.

The commands: UAV 1 is pushed down (10 N) for 0.1 s, then climbs (hover + 6 N) until its cable
pulls again and hovers; UAVs 2 and 3 are pushed towards each other with 6 N each all along; UAV 2
sends one NaN command at step 5 (refused: its last valid command is held). Checked:

- every team state equals the plain plant's observation to 1e-12 (the same plant, the same
  inputs, the node adds nothing), and its step count, stamps and echoes;
- UAV 1's cable is reported slack with tension exactly 0 (never a negative tension) in some
  states, and ``/plant/status`` counts slack steps;
- ``/plant/status.contact_steps`` > 0 and its message names the first contact (UAV 2 - UAV 3);
- the NaN command is counted in ``rejected_commands`` and the run still finishes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosutil import python_child, wait_for

from cbf_transport_common import conversions as cv
from cbf_transport_common import topics
from cbf_transport_common.graph import GraphParams
from cbf_transport_common.paramfile import merge, read_section, write_params_file
from cbf_transport_common.ros import qos
from cbf_transport_common.states import ThrustCommand as Thrust
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import Section
from cbf_transport_msgs.msg import PlantStatus, TeamState, ThrustCommand
from cbf_transport_mujoco.model import MujocoParams
from cbf_transport_mujoco.plant import MujocoPlant
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import disturbances_from_section
from cbf_transport_sim.initial import InitialConditions
from cbf_transport_sim.plant import PlantParams

pytestmark = pytest.mark.ros

N = 3
DURATION = 0.5
DT = 0.005
HOVER = PayloadCableModel(SystemParams()).hover_thrust()


def commands(k: int, cables, caught: list) -> np.ndarray:
    """The thrusts answering state k (see the module docstring); ``caught`` remembers the catch."""
    u = HOVER.copy()
    if 0.0 <= k * DT < 0.1:
        u[0] = [0.0, 0.0, -10.0]
    elif not caught:
        if cables[0].tension > 0.0:
            caught.append(k)
        else:
            u[0, 2] += 6.0
    u[1, 1] -= 6.0
    u[2, 1] += 6.0
    if k == 5:
        u[1] = [math.nan, 0.0, 0.0]
    return u


def node_params(tmp_path):
    where = 'test'
    parts = [read_section(SystemParams.from_section, {}, where, 'system')[1],
             read_section(PlantParams.from_section, {}, where, 'simulator')[1],
             read_section(GraphParams.from_section, {'duration': DURATION}, where, 'graph')[1],
             read_section(lambda s: disturbances_from_section(s, N), {}, where, 'disturbances')[1],
             read_section(InitialConditions.from_section, {}, where, 'initial')[1],
             read_section(MujocoParams.from_section, {}, where, 'mujoco')[1]]
    return write_params_file(tmp_path / 'mujoco_plant.yaml', '/mujoco_plant', merge(*parts))


def test_the_node_is_the_plant_behind_the_contract(ros, tmp_path):
    params = node_params(tmp_path)
    node = ros.node('driver')
    q = qos(topics.LOCKSTEP)
    got = {'team': {}, 'status': []}
    caught: list = []
    pubs = {i: node.create_publisher(ThrustCommand, topics.thrust_command(i), q) for i in range(1, N + 1)}

    def on_team(data):
        team = cv.decode_team_state(data)
        if team.stamp_ns in got['team']:      # several subscriptions of this node get each message
            return
        got['team'][team.stamp_ns] = team
        u = commands(len(got['team']) - 1, team.cables, caught)
        for i in range(1, N + 1):
            pubs[i].publish(cv.encode_thrust_command(Thrust(team.stamp_ns, i, u[i - 1], np.zeros(3))))

    for _ in range(N + 1):      # the plant waits for the allocator and N UAV nodes: this node is all
        node.create_subscription(TeamState, topics.TEAM_STATE, on_team, q, raw=True)
    node.create_subscription(PlantStatus, topics.PLANT_STATUS, lambda m: got['status'].append(m), q)
    child = python_child(ros, tmp_path, 'mujoco_plant', '-m', 'cbf_transport_mujoco.node',
                         '--ros-args', '--params-file', str(params))
    steps = round(DURATION / DT)
    try:
        wait_for(lambda: any(s.state == PlantStatus.STATE_FINISHED for s in got['status']) or not child.alive(),
                 timeout=120, what='the MuJoCo plant to finish its run')
        assert child.alive(), child.output()
        wait_for(lambda: len(got['team']) >= steps + 1, 10, 'every state')
    finally:
        code = child.stop()
    assert code == 0, child.output()

    system = SystemParams()
    init = InitialConditions()
    plant = MujocoPlant.from_params(system, PlantParams(), disturbances_from_section(Section({}), N),
                                    init.state(system), init.thrust(system), MujocoParams())
    stamps = sorted(got['team'])
    assert len(stamps) == steps + 1 and stamps[0] == 0
    held, replay = np.zeros((N, 3)), []
    worst, slack_seen = 0.0, 0
    for k, stamp in enumerate(stamps):
        assert plant.stamp_ns == stamp
        payload, cables = plant.observe()
        m = got['team'][stamp]
        assert m.step == k
        assert np.array_equal(m.payload.orientation, payload.orientation)
        for a, b in [(m.payload.position, payload.position), (m.payload.velocity, payload.velocity),
                     (m.payload.angular_velocity, payload.angular_velocity)]:
            worst = max(worst, float(np.max(np.abs(a - b))))
        for c, mc in zip(cables, m.cables):
            for a, b in [(mc.direction, c.direction), (mc.angular_velocity, c.angular_velocity),
                         (mc.uav_position, c.uav_position), (mc.uav_velocity, c.uav_velocity)]:
                worst = max(worst, float(np.max(np.abs(a - b))))
            worst = max(worst, abs(mc.tension - c.tension), abs(mc.length - c.length))
            assert mc.slack == c.slack and mc.tension >= 0.0
            assert mc.slack == (mc.tension == 0.0)
        slack_seen += m.cables[0].slack
        if k < len(stamps) - 1:
            u = commands(k, m.cables, replay)
            ok = np.all(np.isfinite(u), axis=1)
            held[ok] = u[ok]
            plant.step(held)
    assert worst <= 1e-12, f'the node and the plain plant differ by {worst}'
    assert slack_seen > 0, 'UAV 1 pushed down: its cable must be reported slack'
    assert plant.contact_steps > 0
    final = got['status'][-1]
    assert final.steps == steps and final.rejected_commands == 1, final
    assert final.slack_steps == plant.slack_steps > 0
    assert final.contact_steps == plant.contact_steps
    assert 'UAV 2 - UAV 3' in final.message and 'first at t =' in final.message, final.message
    assert 'contact at t' in child.output()
