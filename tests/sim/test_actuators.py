"""The actuators of the plant (``actuators.py``): the lag of the applied force, the per-axis limits,
and the plant without them exactly as before."""

import math

import numpy as np
import pytest
from sim_cases import swinging_state, wobbly_thrust

from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_sim.actuators import ActuatorParams, Actuators
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances
from cbf_transport_sim.plant import Plant, initial_state_hanging
from cbf_transport_sim.sensors import SensorParams

PERIOD = 5_000_000      # 200 Hz
TAU = 0.03


def momentum(plant):
    """Total linear momentum m_L v_L + sum m_i v_i [N s; world]."""
    s = plant.state
    vi = plant.model.uav_velocities(s)
    return plant.model.m_L * s.v + plant.model.m @ vi


def test_step_response_is_the_first_order_lag(system):
    """From rest with no applied force, u held: f = u (1 - exp(-t/tau)) (exact), and the system's
    momentum follows its integral, sum u_i (t - tau (1 - exp(-t/tau))) - M g t, to the RK4 error."""
    u = np.full((system.n, 3), 0.0)
    u[:, 2] = 40.0 / 3.0
    u[:, 0] = [1.0, -2.0, 0.5]
    plant = Plant(system, ZeroDisturbances(), PERIOD, 5, initial_state_hanging(system),
                  actuators=ActuatorParams(lag=TAU))
    M = plant.model.m_L + float(np.sum(plant.model.m))
    g = system.gravity * np.array([0.0, 0.0, 1.0])
    for _ in range(40):
        plant.step(u)
        t = plant.t
        np.testing.assert_allclose(plant.applied_force, u * (1.0 - math.exp(-t / TAU)), rtol=1e-12, atol=1e-12)
        expect = u.sum(axis=0) * (t - TAU * (1.0 - math.exp(-t / TAU))) - M * g * t
        np.testing.assert_allclose(momentum(plant), expect, rtol=0, atol=1e-9)
    # the motion is that of the lagged force, not of the command
    held = Plant(system, ZeroDisturbances(), PERIOD, 5, initial_state_hanging(system))
    for _ in range(40):
        held.step(u)
    assert np.linalg.norm(momentum(held) - momentum(plant)) > 1.0


class LagAsDisturbance:
    """The lagged force written independently as a UAV force disturbance (f(t) - u_sat)."""

    def __init__(self, base, t0, f0, u, tau):
        self.base, self.t0, self.f0, self.u, self.tau = base, t0, f0, u, tau

    def __call__(self, t):
        d_xl, d_xi, d_rl = self.base(t)
        return d_xl, d_xi + (self.f0 - self.u) * math.exp(-(t - self.t0) / self.tau), d_rl


def test_lag_matches_an_independent_fine_integration(system, model):
    """The plant's lag (stage-time evaluation, 1 ms RK4 steps) against the same physics integrated
    with 0.1 ms steps, the lagged force given as a time-varying disturbance: RK4's accuracy."""
    dist = PaperDisturbances(system.n)
    s0 = swinging_state()
    plant = Plant(system, dist, PERIOD, 5, s0, initial_thrust=model.hover_thrust(), actuators=ActuatorParams(lag=TAU))
    ref = Plant(system, dist, PERIOD, 50, s0)
    f = model.hover_thrust()
    for k in range(100):
        u = wobbly_thrust(model, plant.t) + (3.0 if k % 20 < 10 else -3.0)      # steps in the command
        ref.disturbances = LagAsDisturbance(dist, ref.t, f, u, TAU)
        ref.step(u)
        plant.step(u)
        f = u + (f - u) * math.exp(-PERIOD * 1e-9 / TAU)
    np.testing.assert_allclose(plant.applied_force, f, rtol=1e-12)
    a, b = plant.state, ref.state
    for name in ('x', 'v', 'R', 'Omega', 'q', 'omega'):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=2e-9, err_msg=name)
    err = plant.constraint_errors()
    assert max(err.values()) < 1e-12


def test_limits_clip_per_axis(system, model):
    p = ActuatorParams(limits=True, force_min=[-1.0, -2.0, 0.0], force_max=[1.0, 2.0, 14.0])
    act = Actuators(p, 3)
    u = np.array([[3.0, -5.0, 20.0], [-0.5, 1.5, -1.0], [-4.0, 4.0, 7.0]])
    np.testing.assert_array_equal(act.saturate(u), [[1.0, -2.0, 14.0], [-0.5, 1.5, 0.0], [-1.0, 2.0, 7.0]])
    # in the plant: the momentum gained is that of the clipped force (no lag: applied at once)
    plant = Plant(system, ZeroDisturbances(), PERIOD, 5, initial_state_hanging(system), actuators=p)
    for _ in range(20):
        plant.step(u)
    M = plant.model.m_L + float(np.sum(plant.model.m))
    expect = (act.saturate(u).sum(axis=0) - M * system.gravity * np.array([0.0, 0.0, 1.0])) * plant.t
    np.testing.assert_allclose(momentum(plant), expect, atol=1e-9)
    np.testing.assert_array_equal(plant.applied_force, act.saturate(u))


@pytest.mark.parametrize('actuators, sensors', [
    (ActuatorParams(), None),                                                      # lag 0, no limits
    (ActuatorParams(limits=True, force_min=[-50, -50, -50], force_max=[50, 50, 50]), None),   # never binding
    (None, SensorParams(enabled=True, rate=120.0)),                                # frames captured
    (ActuatorParams(), SensorParams(enabled=True, rate=333.0, latency=0.0)),
], ids=['lag0', 'wide-limits', 'sensor', 'both'])
def test_without_lag_the_plant_is_bit_identical(system, model, actuators, sensors):
    dist = PaperDisturbances(system.n)
    a = Plant(system, dist, PERIOD, 5, swinging_state(), model.hover_thrust())
    b = Plant(system, dist, PERIOD, 5, swinging_state(), model.hover_thrust(), actuators=actuators, sensors=sensors)
    for _ in range(60):
        u = wobbly_thrust(model, a.t)
        a.step(u)
        b.step(u)
        assert np.array_equal(a._y, b._y)
        assert np.array_equal(a.observe_into(np.zeros(200)), b.observe_into(np.zeros(200)))
        assert a.last_min_tension == b.last_min_tension
    if sensors is not None:
        assert b.sensor.captured == math.ceil((0.3 + 0.0005) * sensors.rate)    # ideal instants before 0.3 s + h/2


def test_energy_follows_the_work_of_the_lagged_force(system, model):
    """No disturbances: E(t) - E(0) = integral of sum f_i . v_i (1 ms periods, trapezoid rule), and
    the constraint errors stay at round-off."""
    plant = Plant(system, ZeroDisturbances(), 1_000_000, 1, swinging_state(), initial_thrust=model.hover_thrust(),
                  actuators=ActuatorParams(lag=0.02))
    e0 = plant.energy()
    work = 0.0
    tau = 0.02
    for k in range(300):
        u = wobbly_thrust(model, plant.t) * (1.3 if k < 150 else 0.8)
        f0 = plant.applied_force
        v0 = plant.model.uav_velocities(plant.state)
        plant.step(u)
        f1, v1 = plant.applied_force, plant.model.uav_velocities(plant.state)
        np.testing.assert_allclose(f1, u + (f0 - u) * math.exp(-1e-3 / tau), rtol=1e-12)
        work += 0.5e-3 * (np.sum(f0 * v0) + np.sum(f1 * v1))
    de = plant.energy() - e0
    assert abs(de - work) < 1e-4 * max(1.0, abs(work))
    assert max(plant.constraint_errors().values()) < 1e-12


def test_mean_force_is_the_exact_average():
    act = Actuators(ActuatorParams(lag=0.05), 3, initial=np.ones((3, 3)))
    u = np.full((3, 3), 4.0)
    t = np.linspace(0.002, 0.007, 20001)
    f = np.array([act.force_at(u, x) for x in t])
    np.testing.assert_allclose(act.mean_force(u, 0.002, 0.007), np.trapezoid(f, t, axis=0) / 0.005, rtol=1e-9)


def test_actuator_params_reading_and_errors():
    p = ActuatorParams.from_section(Section({}, 'config/x.yaml', 'actuators'))
    assert p.lag == 0.0 and not p.limits and not p.active
    p = ActuatorParams.from_section(Section({'lag': 0.04, 'limits': True, 'force_max': [10, 10, 30]},
                                            'config/x.yaml', 'actuators'))
    assert p.active and p.force_max.tolist() == [10.0, 10.0, 30.0] and p.force_min.tolist() == [-20.0, -20.0, 0.0]


@pytest.mark.parametrize('data, key, words', [
    ({'lag': -0.01}, 'actuators.lag', '>= 0'),
    ({'lag': 'slow'}, 'actuators.lag', 'number'),
    ({'limits': True, 'force_min': [0, 0, 10], 'force_max': [1, 1, 5]}, 'actuators.force_max', 'axis z'),
    ({'limits': True, 'force_max': [1, 2]}, 'actuators.force_max', 'shape 3'),
    ({'force_max': [1, 2, 3]}, 'actuators', 'unknown key'),          # limits not on: the key means nothing
    ({'lagg': 0.1}, 'actuators', 'unknown key'),
])
def test_actuator_params_errors(data, key, words):
    with pytest.raises(ConfigError) as e:
        ActuatorParams.from_section(Section(data, 'config/x.yaml', 'actuators'))
    msg = str(e.value)
    assert msg.startswith('config/x.yaml: ' + key) and words in msg, msg
    with pytest.raises(ValueError):
        ActuatorParams(lag=-1.0)
