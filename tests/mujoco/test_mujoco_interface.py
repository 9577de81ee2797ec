"""``MujocoPlant`` has the interface of the project's ``Plant`` and behaves as a plant must.

- every public method and attribute of ``Plant`` that the simulator node and the reference run
  use exists on ``MujocoPlant`` (the only ones missing are the rigid model's internals);
- observe(): x_i = a_i + length q_i, |q_i| = 1, omega_i . q_i = 0 and the perpendicular part of
  v_i - v_ai equal to length * omega_i x q_i (1e-12); the decoded R_L equals MuJoCo's own body
  rotation (1e-12); stamps, indices; tension = the tension the plant reports = the force of the
  cable's tendon-limit row in MuJoCo's constraint forces (``efc_force``);
- set_state / state round trip (1e-12 for everything but the cable lengths, which the limits'
  settled stretch makes longer than l_i by less than 1e-5 m); at stamp 0 the tensions equal the
  rigid model's for that state and thrust (1e-3 N): the plant starts in the limits' equilibrium;
- time: stamp_ns advances by exactly the period;
- determinism: two plants fed the same thrusts are bitwise equal, and observing a plant (observe,
  report) does not change its trajectory;
- a malformed or non-finite thrust is refused and leaves the state untouched; a model that
  blows up (a cable time constant 100x below the step) raises ``PlantDiverged``, and MuJoCo's
  warning goes to the Python logger, not to a file in the working directory;
- the project's control loop runs on it unchanged: the in-process reference run of the paper's
  scenario (2 s, robust variant, CBF on) with ``MujocoPlant`` in place of ``Plant`` tracks the
  run on ``Plant`` to 1e-4 m.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from mj_cases import PERIOD_NS, swinging, system, taut_thrust

from cbf_transport_inprocess import closed_loop
from cbf_transport_mujoco.model import MujocoParams
from cbf_transport_mujoco.plant import MujocoPlant
from cbf_transport_scenario.options import default_config
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.plant import Plant, PlantDiverged, initial_state_hanging

#: Plant's public names that the MuJoCo plant does not have: the rigid model's internals
RIGID_ONLY = {'model', 'integrator', 'constraint_errors'}


def make(n=3, state=None, dist=None, params=None):
    s = system(n)
    u = PayloadCableModel(s).hover_thrust()
    return MujocoPlant(s, dist or PaperDisturbances(n), PERIOD_NS, 5,
                       initial_state_hanging(s) if state is None else state, u, params)


def test_the_interface_of_plant():
    s = system(3)
    ref = Plant(s, PaperDisturbances(3), PERIOD_NS, 5, initial_state_hanging(s))
    names = {k for k in set(dir(ref)) | set(vars(ref)) if not k.startswith('_')}
    mj = make()
    missing = {k for k in names if not hasattr(mj, k)}
    assert missing <= RIGID_ONLY, f'MujocoPlant lacks {sorted(missing - RIGID_ONLY)}'
    assert MujocoPlant.from_params.__func__.__code__.co_varnames[:6] == \
        Plant.from_params.__func__.__code__.co_varnames[:6]


def test_observe_is_consistent():
    mj = make(state=swinging())
    model = PayloadCableModel(mj.system)
    for _ in range(40):
        mj.step(taut_thrust(model, mj.t))
    payload, cables = mj.observe()
    assert payload.stamp_ns == mj.stamp_ns == 40 * PERIOD_NS and payload.t == mj.stamp_ns * 1e-9
    assert payload.orientation[3] >= 0.0
    mujoco.mj_kinematics(mj.mj_model, mj.mj_data)
    np.testing.assert_allclose(payload.rotation, mj.mj_data.xmat[mj.layout.payload_body].reshape(3, 3), atol=1e-12)
    a = mj.attachment_points_world()
    va = payload.velocity + np.cross(payload.angular_velocity, mj.system.attachment_points) @ payload.rotation.T
    for i, c in enumerate(cables):
        assert c.uav_index == i + 1 and c.stamp_ns == mj.stamp_ns
        np.testing.assert_allclose(c.uav_position, a[i] + c.length * c.direction, atol=1e-12)
        assert abs(np.linalg.norm(c.direction) - 1.0) < 1e-12 and abs(c.direction @ c.angular_velocity) < 1e-12
        w = c.uav_velocity - va[i]
        np.testing.assert_allclose(w - c.direction * (c.direction @ w),
                                   c.length * np.cross(c.angular_velocity, c.direction), atol=1e-12)
        assert c.tension == mj.tensions()[i] > 0.0
    np.testing.assert_allclose([c.uav_position for c in cables], mj.uav_positions(), atol=0)
    d = mj.mj_data
    rows = [r for r in range(d.nefc) if d.efc_type[r] == mujoco.mjtConstraint.mjCNSTR_LIMIT_TENDON]
    by_cable = {int(np.flatnonzero(mj.layout.cable == d.efc_id[r])[0]): float(d.efc_force[r]) for r in rows}
    assert sorted(by_cable) == [0, 1, 2]
    assert [by_cable[i] for i in range(3)] == [c.tension for c in cables]


def test_state_round_trip():
    s = swinging()
    mj = make(state=s)
    st = mj.state
    for name in ('x', 'v', 'R', 'Omega', 'q', 'omega'):
        np.testing.assert_allclose(getattr(st, name), getattr(s, name), atol=1e-12, err_msg=name)
    stretch = mj.cable_lengths() - mj.system.cable_length
    assert np.all(stretch > 0.0) and np.all(stretch < 1e-5)
    rigid = PayloadCableModel(mj.system)
    want = rigid.tensions(s, rigid.hover_thrust(), *PaperDisturbances(3)(0.0))
    np.testing.assert_allclose(mj.tensions(), want, atol=1e-3)
    assert np.all(mj.observe()[1][0].tension == mj.tensions()[0])


def test_deterministic_and_observation_free():
    a, b, c = make(state=swinging()), make(state=swinging()), make(state=swinging())
    model = PayloadCableModel(a.system)
    for k in range(100):
        u = taut_thrust(model, a.t)
        for p in (a, b, c):
            p.step(u)
        a.observe()
        a.report()
        a.cable_uav_distance()
        assert a.stamp_ns == (k + 1) * PERIOD_NS
    assert np.array_equal(a.mj_data.qpos, b.mj_data.qpos) and np.array_equal(a.mj_data.qvel, c.mj_data.qvel)
    assert np.array_equal(a.tensions(), c.tensions()) and a.slack_steps == c.slack_steps == 0


def test_bad_thrust_is_refused():
    mj = make()
    qpos = mj.mj_data.qpos.copy()
    for bad in (np.zeros((2, 3)), np.full((3, 3), np.nan), [[0, 0, np.inf]] * 3):
        with pytest.raises(ValueError, match='MujocoPlant.step: thrust'):
            mj.step(bad)
    assert np.array_equal(mj.mj_data.qpos, qpos) and mj.steps == 0 and mj.stamp_ns == 0


def test_a_blow_up_raises_plant_diverged(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    mj = make(params=MujocoParams(cable_timeconst=1e-5, cable_impedance=(0.9999, 0.9999, 1e-6)))
    model = PayloadCableModel(mj.system)
    with pytest.raises(PlantDiverged, match='MuJoCo state became bad'):
        for _ in range(200):
            mj.step(taut_thrust(model, mj.t))
    assert not list(tmp_path.iterdir()), 'MuJoCo wrote its log into the working directory'
    assert any('MuJoCo' in r.getMessage() for r in caplog.records)


def test_the_in_process_loop_runs_on_it():
    cfg = closed_loop.load(default_config(), closed_loop.overrides_for(duration=2.0))
    rigid = closed_loop.run(cfg)
    # the plant the scenario names, found in the plants the packages declare (registration.py)
    mj = closed_loop.load(default_config(), closed_loop.overrides_for(duration=2.0, sets={'launch': {'plant': {
        'package': 'cbf_transport_mujoco', 'executable': 'mujoco_plant'}}}))
    soft = closed_loop.run(mj)
    assert type(soft).__name__ == type(rigid).__name__
    assert not rigid.diverged and not soft.diverged
    assert len(soft.t) == len(rigid.t) == 400
    assert np.max(np.abs(soft.x - rigid.x)) < 1e-4
    assert np.max(np.abs(soft.q - rigid.q)) < 1e-4
    assert not np.any(soft.slack)
