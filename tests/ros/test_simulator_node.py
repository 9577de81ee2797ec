"""The simulator node, driven by thrust commands from another process, publishes exactly the
states of the plain-Python plant fed the same commands (lockstep)."""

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
from cbf_transport_msgs.msg import PlantStatus, Separations, TeamState, ThrustCommand
from cbf_transport_sim.disturbances import disturbances_from_section
from cbf_transport_sim.initial import InitialConditions
from cbf_transport_sim.plant import Plant, PlantParams

pytestmark = pytest.mark.ros

N = 3
DURATION = 0.5


def thrust_law(k: int, t: float, cables) -> np.ndarray:
    """A deterministic, state-dependent test input: hover share plus a swinging force."""
    u = np.zeros((N, 3))
    share = [0.5, 0.25, 0.25]
    for i in range(N):
        q = np.asarray(cables[i].direction)
        u[i] = (1.0 * 9.81 + 1.8 * 9.81 * share[i]) * np.array([0, 0, 1.0]) + \
            2.0 * np.array([math.sin(3 * t + i), math.cos(2 * t), 0.1 * k % 3]) + 0.5 * q
    return u


def node_params(tmp_path, duration=DURATION, **sim):
    where = 'test'
    _, p_sys = read_section(SystemParams.from_section, {}, where, 'system')
    _, p_sim = read_section(PlantParams.from_section, sim, where, 'simulator')
    _, p_graph = read_section(GraphParams.from_section, {'duration': duration}, where, 'graph')
    _, p_dist = read_section(lambda s: disturbances_from_section(s, N), {}, where, 'disturbances')
    _, p_init = read_section(InitialConditions.from_section, {}, where, 'initial')
    return write_params_file(tmp_path / 'sim.yaml', '/simulator',
                             merge(p_sys, p_sim, p_graph, p_dist, p_init))


def test_lockstep_states_equal_the_plain_model(ros, tmp_path):
    params = node_params(tmp_path)
    node = ros.node('driver')
    q = qos(topics.LOCKSTEP)
    got = {'team': {}, 'sep': {}, 'status': []}
    pubs = {i: node.create_publisher(ThrustCommand, topics.thrust_command(i), q) for i in range(1, N + 1)}

    def on_team(data):
        team = cv.decode_team_state(data)
        if team.stamp_ns in got['team']:      # several subscriptions of this node get each message
            return
        got['team'][team.stamp_ns] = team
        k = len(got['team']) - 1
        u = thrust_law(k, team.t, team.cables)
        for i in range(1, N + 1):
            pubs[i].publish(cv.encode_thrust_command(Thrust(team.stamp_ns, i, u[i - 1], np.full(3, 0.1 * i),
                                                            i == 2)))

    # the plant waits for N + 1 team-state subscribers: this process stands in for the allocator
    # and the UAV nodes
    for _ in range(N + 1):
        node.create_subscription(TeamState, topics.TEAM_STATE, on_team, q, raw=True)
    node.create_subscription(Separations, topics.SEPARATIONS,
                             lambda m: got['sep'].setdefault(cv.stamp_ns_of(m), m), q)
    node.create_subscription(PlantStatus, topics.PLANT_STATUS, lambda m: got['status'].append(m), q)

    child = python_child(ros, tmp_path, 'simulator', '-m', 'cbf_transport_sim.simulator_node',
                         '--ros-args', '--params-file', str(params))
    try:
        steps = round(DURATION * 200)
        wait_for(lambda: any(s.state == PlantStatus.STATE_FINISHED for s in got['status']) or not child.alive(),
                 timeout=120, what='the simulator to finish its run')
        assert child.alive(), child.output()
        wait_for(lambda: len(got['team']) >= steps + 1, 10, 'every state')
    finally:
        code = child.stop()
    assert code == 0, child.output()

    # the same commands into the plain-Python plant
    system = SystemParams()
    plant = Plant.from_params(system, PlantParams(), disturbances_from_section(
        __import__('cbf_transport_common.validation', fromlist=['Section']).Section({}), N),
        InitialConditions().state(system), InitialConditions().thrust(system))
    stamps = sorted(got['team'])
    assert len(stamps) == steps + 1 and stamps[0] == 0
    worst = 0.0
    for k, stamp in enumerate(stamps):
        assert plant.stamp_ns == stamp
        payload, cables = plant.observe()
        m = got['team'][stamp]
        assert m.step == k
        assert np.array_equal(m.payload.orientation, payload.orientation)
        for a, b in [(m.payload.position, payload.position), (m.payload.velocity, payload.velocity),
                     (m.payload.angular_velocity, payload.angular_velocity)]:
            worst = max(worst, float(np.max(np.abs(a - b))))
        for c, mc, f in zip(cables, m.cables, m.feedback):
            for a, b in [(mc.direction, c.direction), (mc.angular_velocity, c.angular_velocity),
                         (mc.uav_position, c.uav_position), (mc.uav_velocity, c.uav_velocity)]:
                worst = max(worst, float(np.max(np.abs(a - b))))
            worst = max(worst, abs(mc.tension - c.tension))
            # what the plant applied of the previous step's command, echoed
            assert f.command_valid == (k > 0)
            if k > 0:
                i = f.uav_index
                assert f.command_stamp_ns == stamps[k - 1] and f.constraint_active == (i == 2)
                assert np.array_equal(f.disturbance_estimate, np.full(3, 0.1 * i))
        if k % 10 == 0:
            assert len(got['sep'][stamp].pairs) == 3
        if k < len(stamps) - 1:
            plant.step(thrust_law(k, stamp * 1e-9, m.cables))
    assert worst <= 1e-12, f'graph and plain model differ by {worst}'
    final = got['status'][-1]
    assert final.steps == steps and final.rejected_commands == 0


def test_bad_commands_are_refused_and_reported(ros, tmp_path):
    params = node_params(tmp_path, duration=0.05)
    node = ros.node('driver')
    q = qos(topics.LOCKSTEP)
    status = []
    payloads = {}
    pubs = {i: node.create_publisher(ThrustCommand, topics.thrust_command(i), q) for i in range(1, N + 1)}

    def on_team(data):
        team = cv.decode_team_state(data)
        stamp = team.stamp_ns
        if stamp in payloads:   # several subscriptions of this node get each message
            return
        payloads[stamp] = team.payload
        bad = {0: [math.nan, 0, 0], 1: [0, 0, 1e6]}.get(len(payloads) - 1)
        for i in range(1, N + 1):
            u = np.array(bad if (bad is not None and i == 2) else [0, 0, 20.0])
            pubs[i].publish(cv.encode_thrust_command(Thrust(stamp, i, u, np.zeros(3))))
        if len(payloads) == 3:       # a command that names another UAV than its topic
            pubs[1].publish(cv.encode_thrust_command(Thrust(stamp, 3, np.array([0, 0, 20.0]), np.zeros(3))))

    for _ in range(N + 1):
        node.create_subscription(TeamState, topics.TEAM_STATE, on_team, q, raw=True)
    node.create_subscription(PlantStatus, topics.PLANT_STATUS, status.append, q)
    child = python_child(ros, tmp_path, 'simulator', '-m', 'cbf_transport_sim.simulator_node',
                         '--ros-args', '--params-file', str(params))
    try:
        wait_for(lambda: any(s.state == PlantStatus.STATE_FINISHED for s in status) or not child.alive(),
                 timeout=120, what='the simulator to finish')
    finally:
        child.stop()
    final = status[-1]
    assert final.rejected_commands == 3, final
    assert 'refused' in final.message and 'names uav_index 3' in final.message
    assert 'refused' in child.output()
    # the plant kept integrating finite states
    for m in payloads.values():
        assert np.all(np.isfinite(m.position))


def test_bad_parameter_stops_the_node_with_a_clear_error(ros, tmp_path):
    path = write_params_file(tmp_path / 'bad.yaml', '/simulator',
                             {'simulator': {'control_rate': 300.0}})
    child = python_child(ros, tmp_path, 'simulator', '-m', 'cbf_transport_sim.simulator_node',
                         '--ros-args', '--params-file', str(path))
    wait_for(lambda: not child.alive(), 60, 'the simulator to exit')
    code = child.stop()
    out = child.output()
    assert code == 2, out
    assert 'simulator.control_rate' in out and 'whole number of nanoseconds' in out
