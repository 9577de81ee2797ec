"""The MuJoCo plant takes the rigid plant's actuators (``cbf_transport_sim.actuators``, one
implementation): lag 0 and no limits change nothing, the lagged force's momentum is exact."""

import math

import numpy as np
from mj_cases import PERIOD_NS, swinging, system

from cbf_transport_mujoco.plant import MujocoPlant
from cbf_transport_sim.actuators import ActuatorParams, Actuators
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances


def momentum(mj):
    s = mj.system
    x_l, v_l, _, _ = mj._payload()
    _, v = mj._uavs()
    return s.payload_mass * v_l + np.asarray(s.uav_mass) @ v


def test_lag_zero_is_bit_identical_and_the_lag_is_the_rigid_plants():
    s = system(3)
    u0 = PayloadCableModel(s).hover_thrust()
    a = MujocoPlant(s, PaperDisturbances(3), PERIOD_NS, 5, swinging(), u0)
    b = MujocoPlant(s, PaperDisturbances(3), PERIOD_NS, 5, swinging(), u0, actuators=ActuatorParams())
    for k in range(20):
        u = u0 + np.sin(0.3 * k)
        a.step(u)
        b.step(u)
        assert np.array_equal(a.mj_data.qpos, b.mj_data.qpos) and np.array_equal(a.mj_data.qvel, b.mj_data.qvel)
    c = MujocoPlant(s, ZeroDisturbances(3), PERIOD_NS, 5, swinging(), u0, actuators=ActuatorParams(lag=0.03))
    assert isinstance(c.actuators, Actuators)


def test_step_response_momentum():
    """From the hover force, a step of the command: the applied force is u + (f0 - u) exp(-t/tau)
    and the team's momentum grows by its exact integral (the MuJoCo steps hold its exact mean)."""
    s = system(3)
    tau = 0.03
    f0 = PayloadCableModel(s).hover_thrust()
    mj = MujocoPlant(s, ZeroDisturbances(3), PERIOD_NS, 5, swinging(), f0, actuators=ActuatorParams(lag=tau))
    u = f0 + np.array([[1.0, -0.5, 2.0], [0.0, 1.0, 1.5], [-1.0, 0.0, 2.5]])
    p0 = momentum(mj)
    M = s.payload_mass + float(np.sum(s.uav_mass))
    g = np.array([0.0, 0.0, s.gravity])
    for _ in range(30):
        mj.step(u)
        t = mj.t
        np.testing.assert_allclose(mj.applied_force, u + (f0 - u) * math.exp(-t / tau), rtol=1e-12)
        impulse = (u * t + (f0 - u) * tau * (1.0 - math.exp(-t / tau))).sum(axis=0)
        np.testing.assert_allclose(momentum(mj) - p0, impulse - M * g * t, atol=1e-6)
