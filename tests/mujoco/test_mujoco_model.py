"""The MJCF built from ``SystemParams``, the ``mujoco`` config section, and the cable-UAV geometry.

- the compiled model carries the system's numbers: payload mass and full inertia (a
  non-diagonal J_L too), box size, UAV masses, cylinder radius s/2 and half-height w/2, cable
  ranges [0, l_i], anchor sites at rho_i, gravity, the step, the solver settings and the cable
  limits' solref (2 h, 1), solimp (with the automatic width g (2 h)^2 / 40) and margin;
- the UAV bodies only translate (3 slide joints each, no rotational DOF);
- ``MujocoParams``: defaults, errors on bad values in code, ``from_section`` errors naming the
  file, the key and the fix, unknown keys rejected; refsafe is switched off only below 2 h; a
  scenario file's ``mujoco:`` section is checked with the rest and reaches the plant node only;
- ``proximity``: the signed distance to a cylinder at hand-computed points; the segment
  distances against brute-force dense sampling (random cases) within the stated grid bound;
  ``cable_uav_penetrations`` returns exactly the negative entries of ``cable_uav_distances``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from mj_cases import RHO4

from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError, Section
from cbf_transport_mujoco.model import Layout, MujocoParams, build_mjcf
from cbf_transport_mujoco.proximity import (
    GRID,
    cable_uav_distances,
    cable_uav_penetrations,
    cylinder_signed_distance,
    segment_cylinder_distance,
)
from cbf_transport_scenario.scenario_file import load_config


def odd_system() -> SystemParams:
    j = np.array([[0.078, 0.004, -0.002], [0.004, 0.12, 0.003], [-0.002, 0.003, 0.15]])
    return SystemParams(gravity=9.8, payload_mass=2.1, payload_inertia=j, payload_size=np.array([0.9, 0.7, 0.3]),
                        uav_mass=np.array([1.0, 1.1, 0.9, 1.2]), cable_length=np.array([1.0, 0.9, 1.1, 1.05]),
                        attachment_points=RHO4 * 0.9, uav_size=0.25, uav_thickness=0.12)


def test_the_model_carries_the_system():
    s = odd_system()
    p = MujocoParams(integrator='Euler', solver='CG', iterations=33, tolerance=1e-9, cone='elliptic', impratio=2.0)
    m = mujoco.MjModel.from_xml_string(build_mjcf(s, 0.0005, p))
    lay = Layout.of(m, s)
    assert m.opt.timestep == 0.0005 and m.opt.gravity[2] == -9.8
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER and m.opt.solver == mujoco.mjtSolver.mjSOL_CG
    assert m.opt.iterations == 33 and m.opt.tolerance == 1e-9
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 2.0
    b = lay.payload_body
    assert m.body_mass[b] == pytest.approx(2.1, rel=1e-12)
    np.testing.assert_allclose(m.body_ipos[b], 0.0, atol=1e-12)
    # MuJoCo diagonalises the inertia: R diag(I) R^T must give back J_L
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, m.body_iquat[b])
    r = r.reshape(3, 3)
    np.testing.assert_allclose(r @ np.diag(m.body_inertia[b]) @ r.T, s.payload_inertia, atol=1e-12)
    np.testing.assert_allclose(m.geom_size[lay.payload_geom], 0.5 * s.payload_size, rtol=1e-12)
    for i in range(s.n):
        assert m.body_mass[lay.uav_body[i]] == pytest.approx(s.uav_mass[i], rel=1e-12)
        assert m.geom_type[lay.uav_geom[i]] == mujoco.mjtGeom.mjGEOM_CYLINDER
        np.testing.assert_allclose(m.geom_size[lay.uav_geom[i], :2], [0.125, 0.06], rtol=1e-12)
        assert m.tendon_limited[lay.cable[i]] == 1 and m.tendon_margin[lay.cable[i]] == p.cable_margin
        np.testing.assert_allclose(m.tendon_solref_lim[lay.cable[i]], [0.001, 1.0], rtol=1e-12)
        np.testing.assert_allclose(m.tendon_solimp_lim[lay.cable[i]], [0.8, 0.99, 9.8 * 0.001 ** 2 / 40, 0.5, 2.0],
                                   rtol=1e-12)
        np.testing.assert_allclose(m.tendon_range[lay.cable[i]], [0.0, s.cable_length[i]], rtol=1e-12)
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f'anchor{i + 1}')
        np.testing.assert_allclose(m.site_pos[site], s.attachment_points[i], rtol=1e-12)
        assert m.site_bodyid[site] == b
        dofs = [j for j in range(m.njnt) if m.jnt_bodyid[j] == lay.uav_body[i]]
        assert [m.jnt_type[j] for j in dofs] == [mujoco.mjtJoint.mjJNT_SLIDE] * 3
    assert m.nv == 6 + 3 * s.n


def test_params_defaults_and_errors():
    p = MujocoParams()
    assert (p.integrator, p.solver, p.cable_impedance) == ('RK4', 'Newton', (0.8, 0.99, 0.0))
    assert p.cable_solimp(0.001, 10.0) == pytest.approx((0.8, 0.99, 1e-6), rel=1e-12)
    assert p.cable_solref(0.001) == (0.002, 1.0) and p.refsafe(0.001)
    assert not MujocoParams(cable_timeconst=0.001).refsafe(0.001)
    for bad in ({'integrator': 'rk4'}, {'iterations': 0}, {'cable_impedance': (0.8, 1.0, 1e-6)}, {'tolerance': 0.0},
                {'contact_impedance': (0.9, 0.8, 0.001)}, {'cable_timeconst': -1.0}, {'cone': 'round'}):
        with pytest.raises(ValueError, match=f'MujocoParams.{next(iter(bad))}'):
            MujocoParams(**bad)


def test_params_from_section():
    p = MujocoParams.from_section(Section({'integrator': 'Euler', 'cable_impedance': [0.9, 0.95, 1e-5]}, 'x.yaml',
                                          'mujoco'))
    assert p.integrator == 'Euler' and p.cable_impedance == (0.9, 0.95, 1e-5) and p.solver == 'Newton'
    with pytest.raises(ConfigError, match=r'x\.yaml: mujoco\.integrator: must be one of'):
        MujocoParams.from_section(Section({'integrator': 'RK5'}, 'x.yaml', 'mujoco'))
    with pytest.raises(ConfigError, match=r'x\.yaml: mujoco\.cable_impedance'):
        MujocoParams.from_section(Section({'cable_impedance': 0.99}, 'x.yaml', 'mujoco'))
    with pytest.raises(ConfigError, match=r'x\.yaml: mujoco\.cable_impedance: must be \[dmin, dmax, width\]'):
        MujocoParams.from_section(Section({'cable_impedance': [0.99, 0.8, 1e-6]}, 'x.yaml', 'mujoco'))
    with pytest.raises(ConfigError, match=r'x\.yaml: mujoco: unknown key.*cable_stifness'):
        MujocoParams.from_section(Section({'cable_stifness': 1.0}, 'x.yaml', 'mujoco'))


def test_the_scenario_file_carries_a_mujoco_section(tmp_path):
    path = tmp_path / 'scenario.yaml'
    path.write_text('mujoco:\n  integrator: implicitfast\n  iterations: 50\n')
    cfg = load_config(path)
    assert cfg['mujoco'] == MujocoParams(integrator='implicitfast', iterations=50)
    plant = cfg.node_params('plant')
    assert plant['mujoco']['integrator'] == 'implicitfast' and plant['mujoco']['iterations'] == 50
    assert 'mujoco' not in cfg.node_params('allocator') and 'mujoco' not in cfg.node_params('uav')
    path.write_text('mujoco:\n  solver: Jacobi\n')
    with pytest.raises(ConfigError, match=r'scenario\.yaml: mujoco\.solver: must be one of'):
        load_config(path)


def test_cylinder_signed_distance_by_hand():
    c = np.zeros(3)
    pts = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.0, 0.2], [0.2, 0.0, 0.1], [0.05, 0.0, 0.0]])
    want = [-0.075, 0.2, 0.125, math.hypot(0.1, 0.025), -0.05]
    np.testing.assert_allclose(cylinder_signed_distance(pts, c, 0.1, 0.075), want, atol=1e-15)


def test_segment_distance_against_dense_sampling():
    rng = np.random.default_rng(7)
    k = 300
    a = rng.uniform(-0.5, 0.5, (k, 3))
    b = a + rng.uniform(-1.0, 1.0, (k, 3))
    c = rng.uniform(-0.3, 0.3, (k, 3))
    got = segment_cylinder_distance(a, b, c, 0.1, 0.075)
    t = np.linspace(0.0, 1.0, 20001)
    dense = np.min(cylinder_signed_distance(a[:, None, :] + t[None, :, None] * (b - a)[:, None, :],
                                            c[:, None, :], 0.1, 0.075), axis=1)
    bound = np.linalg.norm(b - a, axis=1) / (GRID - 1) ** 2
    length = np.linalg.norm(b - a, axis=1)
    # both are sampled minima, each at most its own bound above the true one
    assert np.all(got >= dense - length / 20000)
    assert np.all(got - dense <= bound)
    assert np.any(got < 0.0) and np.any(got > 0.0)


def test_penetrations_are_the_negative_distances():
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = rng.uniform(-0.4, 0.4, (4, 3)) + [0.0, 0.0, 1.0]
        a = rng.uniform(-0.4, 0.4, (4, 3))
        d = cable_uav_distances(a, x, 0.2, 0.15)
        assert np.all(np.isinf(np.diag(d)))
        want = {(i, j): -d[i, j] for i in range(4) for j in range(4) if d[i, j] < 0.0}
        got = {(i, j): dep for i, j, dep in cable_uav_penetrations(a, x, 0.2, 0.15)}
        assert got.keys() == want.keys()
        for key in want:
            assert got[key] == pytest.approx(want[key], abs=1e-12)
    with pytest.raises(ValueError, match=r'\(N, 3\)'):
        cable_uav_distances(np.zeros((3, 3)), np.zeros((4, 3)), 0.2, 0.15)
