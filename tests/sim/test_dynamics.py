"""Eqs. (1)-(5) of the plant (``cbf_transport_sim.dynamics``) at single states.

What is checked, with the tolerance of each check:
- statics of the 5.1 geometry: tensions m_L g/2, m_L g/4, m_L g/4 and zero accelerations (1e-12);
- free fall from rest with u = 0: x_L'' = -g e3, everything else and the tensions zero (1e-14);
- the tensions and accelerations satisfy every body's own Newton(-Euler) law (1e-11);
- the module's form of (1)-(3) is the printed one (read with Omega' for the printed hat(Omega)) (1e-11);
- the accelerations agree with the independent Lagrange-multiplier model (1e-10);
- omega_i' . q_i = 0 (1e-13); uav_velocities is the time derivative of uav_positions (1e-7, finite difference);
- energy and constraint_errors on hand-made states (1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest
from independent_model import MultibodyModel, rot_to_quat
from sim_cases import swinging_state, wobbly_thrust

from cbf_transport_common.geometry import expm_so3, hat, rot_z
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.plant import initial_state_hanging

E3 = np.array([0.0, 0.0, 1.0])
Z3 = np.zeros(3)
Z33 = np.zeros((3, 3))


def _random_case(rng, model):
    """A swinging state with random extra tilt/rates, random thrusts and disturbances."""
    s = swinging_state()
    s.R = expm_so3(rng.normal(size=3)) @ s.R
    s.Omega = s.Omega + rng.normal(scale=0.5, size=3)
    s.q = np.array([expm_so3(0.2 * rng.normal(size=3)) @ qi for qi in s.q])
    w = rng.normal(scale=0.7, size=(model.n, 3))
    s.omega = w - s.q * np.sum(s.q * w, axis=1)[:, None]
    u = model.hover_thrust() + rng.normal(scale=3.0, size=(model.n, 3))
    d = (rng.normal(scale=0.5, size=3), rng.normal(scale=0.5, size=(model.n, 3)), rng.normal(scale=0.3, size=3))
    return s, u, d


@pytest.mark.parametrize('yaw, x_l', [(0.0, [0.0, 0.0, 0.0]), (0.9, [1.0, -2.0, 3.0])])
def test_statics_of_the_5_1_geometry(system, model, yaw, x_l):
    """Vertical cables held still: T = m_L g [1/2, 1/4, 1/4] (by hand: moments of rho about the
    centre of mass), u_i = (m_i g + T_i) e3, every acceleration zero. Tolerance 1e-12."""
    s = initial_state_hanging(system, x_L=np.array(x_l), R=rot_z(yaw))
    t_hand = system.payload_mass * system.gravity * np.array([0.5, 0.25, 0.25])
    u = (system.uav_mass * system.gravity + t_hand)[:, None] * E3
    xdd, om_dot, w_dot, tension = model.accelerations(s, u, Z3, Z33, Z3)
    assert np.max(np.abs(tension - t_hand)) < 1e-12
    assert np.max(np.abs(xdd)) < 1e-12
    assert np.max(np.abs(om_dot)) < 1e-12
    assert np.max(np.abs(w_dot)) < 1e-12
    # the helper used elsewhere gives the same thrusts
    assert np.max(np.abs(model.hover_thrust() - u)) < 1e-12


def test_free_fall_from_rest(system, model):
    """u = 0, no disturbances, at rest: everything falls together at -g e3, cables slack-free at
    zero tension, no rotation starts. Tolerance 1e-14."""
    s = initial_state_hanging(system)
    xdd, om_dot, w_dot, tension = model.accelerations(s, np.zeros((3, 3)), Z3, Z33, Z3)
    assert np.max(np.abs(xdd + system.gravity * E3)) < 1e-14
    assert np.max(np.abs(om_dot)) < 1e-14
    assert np.max(np.abs(w_dot)) < 1e-14
    assert np.max(np.abs(tension)) < 1e-14


def test_every_body_obeys_its_own_newton_law(model):
    """The derivation of the tension (module docstring): with the returned accelerations and T_i,
    - UAV i: m_i x_i'' = u_i + Delta_xi - m_i g e3 - T_i q_i, with x_i'' from the kinematics
      x_L'' + R (Omega' x rho_i) + R (Omega x (Omega x rho_i)) + l_i (omega_i' x q_i - |omega_i|^2 q_i);
    - payload: m_L x_L'' = Delta_xL - m_L g e3 + sum T_i q_i and
      J Omega' + Omega x J Omega = Delta_RL + sum rho_i x R^T T_i q_i.
    Tolerance 1e-11 (forces of order 10 N)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        s, u, (d_xl, d_xi, d_rl) = _random_case(rng, model)
        xdd, om_dot, w_dot, t = model.accelerations(s, u, d_xl, d_xi, d_rl)
        R, Om = s.R, s.Omega
        for i in range(model.n):
            rho, q, w = model.rho[i], s.q[i], s.omega[i]
            acc = (xdd + R @ np.cross(om_dot, rho) + R @ np.cross(Om, np.cross(Om, rho))
                   + model.l[i] * (np.cross(w_dot[i], q) - (w @ w) * q))
            res = model.m[i] * acc - (u[i] + d_xi[i] - model.m[i] * model.g * E3 - t[i] * q)
            assert np.max(np.abs(res)) < 1e-11
        res_f = model.m_L * xdd - (d_xl - model.m_L * model.g * E3 + t @ s.q)
        res_m = model.J @ om_dot + np.cross(Om, model.J @ Om) - (
            d_rl + sum(np.cross(model.rho[i], R.T @ (t[i] * s.q[i])) for i in range(model.n)))
        assert np.max(np.abs(res_f)) < 1e-11
        assert np.max(np.abs(res_m)) < 1e-11


def test_printed_equations_1_to_3(model):
    """Eqs. (1)-(3) as printed (hat(rho_i) hat(Omega_L) read as hat(rho_i) Omega_L', see dynamics.py)
    evaluated term by term with the returned accelerations: residuals below 1e-11."""
    rng = np.random.default_rng(2)
    for _ in range(10):
        s, u, (d_xl, d_xi, d_rl) = _random_case(rng, model)
        xdd, om_dot, w_dot, _ = model.accelerations(s, u, d_xl, d_xi, d_rl)
        R, Om, J = s.R, s.Omega, model.J
        a = xdd + model.g * E3
        Mq = model.m_L * np.eye(3) + sum(model.m[i] * np.outer(s.q[i], s.q[i]) for i in range(model.n))
        lhs1 = Mq @ a
        lhs2 = J @ om_dot + hat(Om) @ J @ Om
        rhs1 = d_xl.copy()
        rhs2 = d_rl.copy()
        for i in range(model.n):
            q, w, m, l, rho = s.q[i], s.omega[i], model.m[i], model.l[i], model.rho[i]
            qq = np.outer(q, q)
            lhs1 -= m * qq @ R @ hat(rho) @ om_dot
            lhs2 += -m * hat(rho) @ R.T @ qq @ R @ hat(rho) @ om_dot + m * hat(rho) @ R.T @ qq @ a
            br = qq @ u[i] + qq @ d_xi[i] + m * l * (w @ w) * q - m * qq @ R @ hat(Om) @ hat(Om) @ rho
            rhs1 += br
            rhs2 += hat(rho) @ R.T @ br
            u_perp = u[i] - qq @ u[i]
            d_perp = d_xi[i] - qq @ d_xi[i]
            w_dot_3 = (-(1.0 / l) * hat(q) @ (a - R @ hat(rho) @ om_dot + R @ hat(Om) @ hat(Om) @ rho)
                       + hat(q) @ (u_perp + d_perp) / (m * l))
            assert np.max(np.abs(w_dot_3 - w_dot[i])) < 1e-11
        assert np.max(np.abs(lhs1 - rhs1)) < 1e-11
        assert np.max(np.abs(lhs2 - rhs2)) < 1e-11


def test_agrees_with_the_lagrange_multiplier_model(system, model):
    """Payload accelerations, UAV accelerations and tensions against the independent KKT model
    (``independent_model.py``) at random states on the constraint manifold: 1e-10."""
    mb = MultibodyModel(system.gravity, system.payload_mass, system.payload_inertia, system.uav_mass,
                        system.cable_length, system.attachment_points)
    rng = np.random.default_rng(3)
    for _ in range(10):
        s, u, d = _random_case(rng, model)
        xdd, om_dot, w_dot, t = model.accelerations(s, u, *d)
        st = {'xL': s.x, 'vL': s.v, 'p': rot_to_quat(s.R), 'Om': s.Omega,
              'X': model.uav_positions(s), 'V': model.uav_velocities(s)}
        nud, lam = mb.solve(st, u, d)
        assert np.max(np.abs(nud[:3] - xdd)) < 1e-10
        assert np.max(np.abs(nud[3:6] - om_dot)) < 1e-10
        assert np.max(np.abs(lam * model.l - t)) < 1e-10
        for i in range(model.n):
            q, w = s.q[i], s.omega[i]
            acc = (xdd + s.R @ np.cross(om_dot, model.rho[i]) + s.R @ np.cross(s.Omega, np.cross(s.Omega, model.rho[i]))
                   + model.l[i] * (np.cross(w_dot[i], q) - (w @ w) * q))
            assert np.max(np.abs(nud[6 + 3 * i:9 + 3 * i] - acc)) < 1e-10


def test_cable_angular_acceleration_stays_tangent(model):
    """omega_i' . q_i = 0 (so omega_i . q_i = 0 is preserved): 1e-13."""
    rng = np.random.default_rng(4)
    for _ in range(10):
        s, u, d = _random_case(rng, model)
        w_dot = model.accelerations(s, u, *d)[2]
        assert np.max(np.abs(np.sum(w_dot * s.q, axis=1))) < 1e-13


def test_uav_velocities_are_the_derivative_of_uav_positions(model):
    """Central difference of x_i along the exact kinematic flow (R exp(hat(Omega) t),
    q_i rotated by exp(hat(omega_i) t), x_L + v t), step 1e-5 s: agreement to 1e-7."""
    s = swinging_state()
    eps = 1e-5

    def moved(dt):
        return PlantState(s.x + s.v * dt, s.v, s.R @ expm_so3(s.Omega * dt), s.Omega,
                          np.array([expm_so3(w * dt) @ q for q, w in zip(s.q, s.omega)]), s.omega)

    fd = (model.uav_positions(moved(eps)) - model.uav_positions(moved(-eps))) / (2 * eps)
    assert np.max(np.abs(fd - model.uav_velocities(s))) < 1e-7
    # positions: x_i = x_L + R rho_i + l_i q_i, by hand for UAV 1
    x1 = s.x + s.R @ model.rho[0] + model.l[0] * s.q[0]
    assert np.max(np.abs(model.uav_positions(s)[0] - x1)) < 1e-15


def test_energy_by_hand(system, model):
    """Hanging at rest at height z: E = g z (m_L + sum m_i) + g sum m_i (rho_iz + l_i).
    Moving payload with vertical cables, no rotation: E adds (m_L + sum m_i) |v|^2 / 2. 1e-12."""
    s = initial_state_hanging(system, x_L=np.array([0.0, 0.0, 2.0]))
    m_tot = system.payload_mass + np.sum(system.uav_mass)
    e_hand = system.gravity * (2.0 * m_tot + np.sum(system.uav_mass * (system.attachment_points[:, 2] + system.cable_length)))
    assert abs(model.energy(s) - e_hand) < 1e-12
    s.v = np.array([1.0, -2.0, 0.5])
    assert abs(model.energy(s) - e_hand - 0.5 * m_tot * (s.v @ s.v)) < 1e-12
    # a spin about e3 adds Omega_z^2 J_zz / 2 + sum m_i |Omega x rho_i|^2 / 2 (cables carried along)
    s.v = np.zeros(3)
    s.Omega = np.array([0.0, 0.0, 0.7])
    s.omega = np.zeros((3, 3))  # cables stay vertical, carried along by the attachment points
    vi = np.cross(s.Omega, system.attachment_points)
    e_spin = 0.5 * 0.7 ** 2 * system.payload_inertia[2, 2] + 0.5 * np.sum(system.uav_mass * np.sum(vi * vi, axis=1))
    assert abs(model.energy(s) - e_hand - e_spin) < 1e-12


def test_constraint_errors(system, model):
    """Zero (to 1e-15) on a clean state; each entry picks up its own perturbation exactly (1e-12)."""
    s = swinging_state()
    assert max(model.constraint_errors(s).values()) < 1e-15
    bad = s.copy()
    bad.q[1] *= 1.001
    bad.omega[2] += 0.01 * bad.q[2]
    bad.R = bad.R * 1.0005
    e = model.constraint_errors(bad)
    assert abs(e['unit_q'] - 1e-3) < 1e-12
    assert abs(e['q_dot_omega'] - 0.01) < 1e-12
    assert abs(e['det_R'] - (1.0005 ** 3 - 1.0)) < 1e-12
    assert abs(e['orth_R'] - (1.0005 ** 2 - 1.0)) < 1e-12


def test_state_copy_is_deep():
    s = swinging_state()
    c = s.copy()
    c.x[0] += 1.0
    c.q[0, 0] += 1.0
    c.R[0, 0] += 1.0
    assert s.x[0] != c.x[0] and s.q[0, 0] != c.q[0, 0] and s.R[0, 0] != c.R[0, 0]


def test_needs_three_uavs():
    sp = SystemParams(uav_mass=np.ones(2), cable_length=np.ones(2), attachment_points=np.array([[0.4, 0, 0.2], [-0.4, 0, 0.2]]))
    with pytest.raises(ValueError, match='at least 3'):
        PayloadCableModel(sp)


def test_paper_disturbances_and_thrusts_accepted(model):
    """Shapes and finiteness of the outputs for the 5.1 disturbance profile (a smoke check)."""
    d = PaperDisturbances()(0.3)
    out = model.accelerations(swinging_state(), wobbly_thrust(model, 0.3), *d)
    assert [o.shape for o in out] == [(3,), (3,), (3, 3), (3,)]
    assert all(np.all(np.isfinite(o)) for o in out)
