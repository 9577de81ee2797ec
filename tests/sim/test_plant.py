"""The fixed-step plant (``plant.py``), its config section and the disturbance profiles.

What is checked, with the tolerance of each check:
- observe_into() is observe() (and the attachment points) as one flat row, bitwise, a released
  cable included;
- observe(): x_i = x_L + R rho_i + l_i q_i with the decoded (quaternion round-trip) R (1e-12),
  v_i = v_L + R (Omega x rho_i) + l_i omega_i x q_i (1e-12), the decoded R within 1e-14 of the
  plant's, stamps / indices / lengths exact, tension = the model's tension under the last thrust;
- determinism: two plants fed the same commands are bitwise equal (observations and counters);
- slack counting: thrust pulling the UAVs down gives negative tensions and every such step is
  counted; a single slack period amid taut ones is counted once; taut runs count none;
- time: stamp_ns advances by exactly the period, t = stamp_ns * 1e-9;
- bad thrusts are refused and leave the state untouched;
- PlantParams / disturbances config sections: defaults, and errors naming file, key and fix;
- the 5.1 disturbance values by hand at t = 0 and t = 1 (1e-15), and the scale factor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sim_cases import swinging_state, wobbly_thrust

from cbf_transport_common.geometry import quaternion_to_rotation, rotation_to_quaternion
from cbf_transport_common.states import PayloadState
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances, disturbances_from_section
from cbf_transport_sim.plant import Plant, PlantParams, initial_state_hanging


@pytest.fixture
def system():
    return SystemParams()


@pytest.fixture
def model(system):
    return PayloadCableModel(system)


def _run(system, model, steps, dist=None):
    plant = Plant(system, PaperDisturbances() if dist is None else dist, 5_000_000, 5, swinging_state())
    for _ in range(steps):
        plant.step(wobbly_thrust(model, plant.t))
    return plant


def test_observe_is_consistent(system, model):
    plant = _run(system, model, 40)
    payload, cables = plant.observe()
    s = plant.state
    assert payload.stamp_ns == plant.stamp_ns == 40 * 5_000_000
    assert payload.t == plant.stamp_ns * 1e-9
    assert np.max(np.abs(payload.rotation - s.R)) < 1e-14
    # bit-identical to what a controller decodes from the message (quaternion x, y, z, w)
    decoded = PayloadState(payload.stamp_ns, np.array(list(map(float, s.x))), np.array(list(map(float, s.v))),
                           orientation=np.array(list(map(float, rotation_to_quaternion(s.R)))),
                           angular_velocity=np.array(list(map(float, s.Omega))))
    assert np.array_equal(payload.rotation, decoded.rotation) and np.array_equal(payload.orientation, decoded.orientation)
    assert np.array_equal(payload.rotation, quaternion_to_rotation(rotation_to_quaternion(s.R)))
    assert np.array_equal(payload.position, s.x) and np.array_equal(payload.velocity, s.v)
    assert np.array_equal(payload.angular_velocity, s.Omega)
    assert all(a.dtype == np.float64 for a in (payload.position, payload.velocity, payload.rotation, payload.angular_velocity))
    tension = model.tensions(s, plant.last_thrust, *PaperDisturbances()(plant.t))
    R = payload.rotation
    for i, c in enumerate(cables):
        assert c.stamp_ns == payload.stamp_ns and c.uav_index == i + 1 and c.length == system.cable_length[i]
        x_i = payload.position + R @ system.attachment_points[i] + c.length * c.direction
        v_i = payload.velocity + R @ np.cross(payload.angular_velocity, system.attachment_points[i]) \
            + c.length * np.cross(c.angular_velocity, c.direction)
        assert np.max(np.abs(c.uav_position - x_i)) < 1e-12
        assert np.max(np.abs(c.uav_velocity - v_i)) < 1e-12
        assert abs(np.linalg.norm(c.direction) - 1.0) < 1e-12
        assert abs(c.direction @ c.angular_velocity) < 1e-12
        assert isinstance(c.tension, float) and c.tension == tension[i]


def test_observe_into_is_observe_as_one_row(system, model):
    from cbf_transport_common.observation import fields, layout
    four = SystemParams(attachment_points=((0.4, 0.3, 0.2), (-0.4, 0.3, 0.2), (-0.4, -0.3, 0.2), (0.4, -0.3, 0.2)),
                        uav_mass=(1.0,) * 4, cable_length=(1.0,) * 4)
    plant = Plant(four, PaperDisturbances(4), 5_000_000, 5, initial_state_hanging(four),
                  initial_thrust=PayloadCableModel(four).hover_thrust())
    for k in range(30):
        if k == 10:
            plant.release(2)
        plant.step(PayloadCableModel(four).hover_thrust() * (1.0 + 0.3 * math.sin(k)))
    row = plant.observe_into(np.full(layout(4).size, np.nan))
    f = {k: v[0] for k, v in fields(row[None, :], 4).items()}
    payload, cables = plant.observe()
    for name, want in (('x', payload.position), ('v', payload.velocity), ('R', payload.rotation),
                       ('Omega', payload.angular_velocity), ('orientation', payload.orientation),
                       ('q', [c.direction for c in cables]), ('omega', [c.angular_velocity for c in cables]),
                       ('uav_position', [c.uav_position for c in cables]),
                       ('uav_velocity', [c.uav_velocity for c in cables]), ('tension', [c.tension for c in cables]),
                       ('slack', [c.slack for c in cables]), ('status', [c.status for c in cables]),
                       ('attachment_points', plant.attachment_points_world())):
        np.testing.assert_array_equal(f[name], np.asarray(want), err_msg=name)
    assert f['status'][1] != 0 and f['tension'][1] == 0.0 and np.all(f['tension'][[0, 2, 3]] > 0.0)


def test_observe_before_the_first_step(system, model):
    """Stamp 0: the initial state, and the tension under ``initial_thrust`` (zeros by default:
    everything falls together, T = 0; with the hover thrust, the static tensions)."""
    s0 = initial_state_hanging(system)
    payload, cables = Plant(system, ZeroDisturbances(), 5_000_000, 5, s0).observe()
    assert payload.stamp_ns == 0 and np.array_equal(payload.rotation, np.eye(3))
    assert all(abs(c.tension) < 1e-14 for c in cables)
    _, cables = Plant(system, ZeroDisturbances(), 5_000_000, 5, s0, initial_thrust=model.hover_thrust()).observe()
    mg = system.payload_mass * system.gravity
    assert np.allclose([c.tension for c in cables], [mg / 2, mg / 4, mg / 4], atol=1e-12, rtol=0)


def test_two_runs_are_bitwise_equal(system, model):
    a = _run(system, model, 60)
    b = _run(system, model, 60)
    pa, ca = a.observe()
    pb, cb = b.observe()
    for f in ('position', 'velocity', 'rotation', 'angular_velocity'):
        assert np.array_equal(getattr(pa, f), getattr(pb, f))
    for x, y in zip(ca, cb):
        for f in ('direction', 'angular_velocity', 'uav_position', 'uav_velocity'):
            assert np.array_equal(getattr(x, f), getattr(y, f))
        assert x.tension == y.tension
    assert (a.steps, a.slack_steps, a.min_tension, a.stamp_ns) == (b.steps, b.slack_steps, b.min_tension, b.stamp_ns)


def test_slack_steps_are_counted(system, model):
    s0 = initial_state_hanging(system)
    # taut: hover thrust, no disturbances -> no slack, min tension = m_L g / 4
    plant = Plant(system, ZeroDisturbances(), 5_000_000, 5, s0)
    for _ in range(20):
        plant.step(model.hover_thrust())
    assert plant.slack_steps == 0 and plant.steps == 20 and not plant.last_slack
    assert abs(plant.min_tension - system.payload_mass * system.gravity / 4) < 1e-9
    # pulling the UAVs down: the cables would have to push -> T < 0 in every step, all counted
    down = np.tile([0.0, 0.0, -5.0], (3, 1))
    plant.step(down)
    assert plant.last_slack and plant.last_min_tension < 0.0 and plant.slack_steps == 1
    plant.step(down)
    assert plant.slack_steps == 2 and plant.min_tension < 0.0
    # a single slack period between taut ones is counted once
    p2 = Plant(system, ZeroDisturbances(), 5_000_000, 5, s0)
    for k in range(10):
        p2.step(down if k == 4 else model.hover_thrust())
    assert p2.slack_steps == 1 and p2.steps == 10


def test_time_is_integer_nanoseconds(system):
    plant = Plant(system, ZeroDisturbances(), 3_000_000, 3, initial_state_hanging(system))
    for _ in range(7):
        plant.step(np.zeros((3, 3)))
    assert plant.stamp_ns == 21_000_000 and isinstance(plant.stamp_ns, int)
    assert plant.t == 21_000_000 * 1e-9
    assert plant.h == 0.001


def test_bad_thrust_is_refused_and_changes_nothing(system):
    plant = Plant(system, ZeroDisturbances(), 5_000_000, 5, initial_state_hanging(system))
    before = plant.state
    for bad in (np.full((3, 3), np.nan), np.zeros((2, 3)), [[0, 0, np.inf]] * 3):
        with pytest.raises(ValueError):
            plant.step(bad)
    after = plant.state
    assert plant.stamp_ns == 0 and plant.steps == 0
    assert np.array_equal(before.x, after.x) and np.array_equal(before.q, after.q)


def test_bad_constructor_arguments(system):
    s0 = initial_state_hanging(system)
    with pytest.raises(ValueError, match='control_period_ns'):
        Plant(system, ZeroDisturbances(), 0.005, 5, s0)
    with pytest.raises(ValueError, match='substeps'):
        Plant(system, ZeroDisturbances(), 5_000_000, 0, s0)
    bad = s0.copy()
    bad.q[0] = [0.0, 0.0, 2.0]
    with pytest.raises(ValueError, match='unit'):
        Plant(system, ZeroDisturbances(), 5_000_000, 5, bad)


def test_plant_params_defaults_and_reading():
    p = PlantParams.from_section(Section({}, 'config/x.yaml', 'simulator'))
    assert (p.control_rate, p.substeps, p.mode, p.command_timeout, p.max_thrust) == (200.0, 5, 'lockstep', 0.5, 100.0)
    assert p.control_period_ns == 5_000_000 and p.step_seconds == 0.001
    p = PlantParams.from_section(Section({'control_rate': 250, 'substeps': 4, 'mode': 'realtime',
                                          'command_timeout': 0.2, 'max_thrust': 60}, 'config/x.yaml', 'simulator'))
    assert p.control_period_ns == 4_000_000 and p.mode == 'realtime' and p.max_thrust == 60.0
    assert p.thrust_acceptable(np.array([0.0, 30.0, 50.0])) and not p.thrust_acceptable(np.array([0.0, 0.0, 61.0]))
    assert not p.thrust_acceptable(np.array([np.nan, 0.0, 0.0]))


@pytest.mark.parametrize('data, key, words', [
    ({'control_rate': 300}, 'simulator.control_rate', 'whole number of nanoseconds'),
    ({'control_rate': -1}, 'simulator.control_rate', '> 0'),
    ({'substeps': 0}, 'simulator.substeps', '>= 1'),
    ({'substeps': 2.5}, 'simulator.substeps', 'integer'),
    ({'mode': 'fast'}, 'simulator.mode', 'lockstep'),
    ({'command_timeout': 0}, 'simulator.command_timeout', '> 0'),
    ({'max_thrust': 'lots'}, 'simulator.max_thrust', 'number'),
    ({'substep': 5}, 'simulator', 'unknown key'),
])
def test_plant_params_errors(data, key, words):
    with pytest.raises(ConfigError) as e:
        PlantParams.from_section(Section(data, 'config/x.yaml', 'simulator'))
    msg = str(e.value)
    assert msg.startswith('config/x.yaml: ' + key) and words in msg


def test_plant_from_params(system):
    p = PlantParams(control_rate=100.0, substeps=10)
    plant = Plant.from_params(system, p, ZeroDisturbances(), initial_state_hanging(system))
    assert plant.control_period_ns == 10_000_000 and plant.substeps == 10
    with pytest.raises(ValueError, match='nanoseconds'):
        PlantParams(control_rate=300.0)


def test_paper_disturbances_by_hand():
    d_xl, d_xi, d_rl = PaperDisturbances()(0.0)
    assert np.max(np.abs(d_xl - [0.3, 0.4, 0.2])) < 1e-15
    assert np.max(np.abs(d_xi - [0.25, 0.1, 0.1])) < 1e-15 and d_xi.shape == (3, 3)
    assert np.max(np.abs(d_rl - [0.5, 0.15, -0.1])) < 1e-15
    t = 1.0
    d_xl, d_xi, d_rl = PaperDisturbances(n=4, scale=2.0)(t)
    assert d_xi.shape == (4, 3) and np.all(d_xi == d_xi[0])
    assert np.max(np.abs(d_xl - 2 * np.array([0.3 + 0.25 * math.sin(1.8), 0.2 + 0.2 * math.cos(2.2), 0.2 - 0.2 * math.sin(1.9)]))) < 1e-15
    assert np.max(np.abs(d_xi[0] - 2 * np.array([0.25 + 0.15 * math.sin(2.1), 0.2 - 0.1 * math.cos(1.8), 0.1 + 0.1 * math.sin(2.3)]))) < 1e-15
    assert np.max(np.abs(d_rl - 2 * np.array([0.3 + 0.2 * math.cos(1.9), 0.15 + 0.15 * math.sin(1.2), -0.1 - 0.05 * math.sin(1.6)]))) < 1e-15
    # the paper's "max |Delta_xi| ~ 0.48" holds over its first 10 s only; over all time (one
    # 62.8 s period of the profile) the maximum is 0.524 > delta = 0.5
    assert abs(PaperDisturbances().uav_bound(10.0) - 0.4827) < 1e-4
    assert abs(PaperDisturbances().uav_bound() - 0.5243) < 1e-4
    assert abs(PaperDisturbances(scale=0.5).uav_bound() - 0.5 * 0.5243) < 1e-4


def test_zero_disturbances():
    d = ZeroDisturbances(3)(12.3)
    assert all(np.all(a == 0.0) for a in d) and d[1].shape == (3, 3)


def test_disturbances_from_section():
    def read(data):
        return disturbances_from_section(Section(data, 'config/x.yaml', 'disturbances'), n=3)

    d = read({'enabled': True, 'profile': 'paper', 'scale': 0.5})
    assert isinstance(d, PaperDisturbances) and d.scale == 0.5
    assert isinstance(read({}), PaperDisturbances) and read({}).scale == 1.0
    assert isinstance(read({'enabled': False}), ZeroDisturbances)
    assert isinstance(read({'profile': 'zero'}), ZeroDisturbances)
    assert isinstance(read({'scale': 0.0}), ZeroDisturbances)
    for data, key in [({'enabled': 'yes'}, 'disturbances.enabled'), ({'profile': 'wind'}, 'disturbances.profile'),
                      ({'scale': -1}, 'disturbances.scale'), ({'sclae': 1.0}, 'disturbances')]:
        with pytest.raises(ConfigError) as e:
            read(data)
        assert str(e.value).startswith('config/x.yaml: ' + key)


def test_divergence_is_reported_not_hidden(system):
    """An absurd thrust (1e200 N) overflows the state: PlantDiverged, the state is left untouched."""
    from cbf_transport_sim.plant import PlantDiverged
    plant = Plant(system, ZeroDisturbances(), 5_000_000, 5, swinging_state())
    before = plant.state
    with np.errstate(all='ignore'), pytest.raises(PlantDiverged):
        plant.step(np.full((3, 3), 1e200))
    assert plant.steps == 0 and np.array_equal(plant.state.x, before.x)
