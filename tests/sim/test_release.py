"""Releasing a cable (``uav_loss: drop``): a 4-UAV team with UAV 4's cable released moves
exactly like the 3-UAV team of the others (an independent reference: a different model size),
its energy is conserved, the released cable's tension is 0 and its state stays frozen."""

from __future__ import annotations

import numpy as np
import pytest
from sim_cases import swinging_state

from cbf_transport_common.geometry import expm_so3
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.plant import Plant

RHO4 = np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]])


def four_and_three():
    s4 = SystemParams(uav_mass=np.array([1.0, 1.1, 0.9, 1.2]), cable_length=np.array([1.0, 0.9, 1.1, 1.0]),
                      attachment_points=RHO4)
    s3 = SystemParams(uav_mass=s4.uav_mass[:3].copy(), cable_length=s4.cable_length[:3].copy(),
                      attachment_points=RHO4[:3].copy())
    return PayloadCableModel(s4), PayloadCableModel(s3)


def state4() -> PlantState:
    s = swinging_state()
    q4 = expm_so3(np.array([0.1, 0.1, 0.0])) @ np.array([0.0, 0.0, 1.0])
    w4 = np.array([0.3, -0.2, 0.1])
    w4 -= q4 * (q4 @ w4)
    return PlantState(s.x, s.v, s.R, s.Omega, np.vstack([s.q, q4]), np.vstack([s.omega, w4]))


def drop_last(s: PlantState) -> PlantState:
    return PlantState(s.x, s.v, s.R, s.Omega, s.q[:3], s.omega[:3])


def test_released_team_equals_the_smaller_team():
    m4, m3 = four_and_three()
    m4.release(3)
    rng = np.random.default_rng(4)
    s = state4()
    for _ in range(5):
        u4 = rng.normal(0, 5, (4, 3)) + np.array([0, 0, 15.0])
        dx, dxi, dr = rng.normal(0, 1, 3), rng.normal(0, 1, (4, 3)), rng.normal(0, 0.3, 3)
        a4 = m4.accelerations(s, u4, dx, dxi, dr)
        a3 = m3.accelerations(drop_last(s), u4[:3], dx, dxi[:3], dr)
        for x4, x3 in zip(a4, a3):
            x4 = np.asarray(x4)
            x3 = np.asarray(x3)
            # payload terms equal; per-UAV terms equal on the first three
            np.testing.assert_allclose(x4[:3] if x4.ndim and len(x4) == 4 else x4, x3, rtol=0, atol=1e-11)
        assert abs(np.asarray(a4[3])[3]) < 1e-15            # released: no tension
        assert np.max(np.abs(np.asarray(a4[2])[3])) < 1e-15  # released: omega_4' = 0


def test_not_released_the_fourth_cable_matters():
    """The check above could pass if the 4th cable never mattered: it does before release."""
    m4, m3 = four_and_three()
    s = state4()
    u4 = np.tile([0.0, 0.0, 15.0], (4, 1))
    z, z4 = np.zeros(3), np.zeros((4, 3))
    a4 = m4.accelerations(s, u4, z, z4, z)
    a3 = m3.accelerations(drop_last(s), u4[:3], z, z4[:3], z)
    assert np.max(np.abs(np.asarray(a4[0]) - np.asarray(a3[0]))) > 1e-2


def test_energy_is_conserved_after_a_release():
    """Free fall (u = 0, no disturbance) of a spinning 4-team; UAV 2 released at 1 s: the
    energy of what stays attached is constant before and after (drift < 1e-8 J)."""
    m4, _ = four_and_three()
    plant = Plant(m4.system, ZeroDisturbances(4), 5_000_000, 5, state4())
    u = np.zeros((4, 3))
    e0 = plant.energy()
    for _ in range(200):
        plant.step(u)
    assert abs(plant.energy() - e0) < 1e-8
    q2 = plant.state.q[1].copy()
    plant.release(2)
    assert plant.released == {2}
    e1 = plant.energy()
    for _ in range(400):
        plant.step(u)
    assert abs(plant.energy() - e1) < 1e-8
    np.testing.assert_allclose(plant.state.q[1], q2, atol=1e-12)     # frozen
    assert abs(plant.tensions()[1]) < 1e-12
    assert np.linalg.norm(plant.state.Omega) > 0.1                   # it was not a trivial run


def test_release_checks_its_index():
    m4, _ = four_and_three()
    with pytest.raises(ValueError, match='UAV index 4'):
        m4.release(4)
