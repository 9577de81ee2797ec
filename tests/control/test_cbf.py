"""The CBF rows are correct linearisations along the plant's true dynamics (eqs. 1-5)."""

import math

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3, hat
from cbf_transport_common.states import AllocatorCommand, CableState, PayloadState
from cbf_transport_common.system import SystemParams
from cbf_transport_control import cbf
from cbf_transport_control.params import ControllerParams
from cbf_transport_control.uav_controller import UavController
from cbf_transport_sim.dynamics import PayloadCableModel, PlantState
from cbf_transport_sim.integrator import RK4Integrator

SYS = SystemParams()
ALPHA = BETA = 6.0
TAU, GAMMA = 0.15, 6.0
EPS = 1e-4


def unit(v):
    return v / np.linalg.norm(v)


def random_case(rng, tilt_scale):
    n = SYS.n
    R = expm_so3(rng.normal(size=3) * 0.3)
    Om = rng.normal(size=3) * 0.5
    q = np.array([unit(np.array([*(rng.normal(size=2) * tilt_scale), 1.0])) for _ in range(n)])
    w = rng.normal(size=(n, 3)) * 1.5
    w -= q * np.einsum('ij,ij->i', q, w)[:, None]
    state = PlantState(rng.normal(size=3), rng.normal(size=3), R, Om, q, w)
    d = (rng.normal(size=3) * 0.5, rng.normal(size=(n, 3)) * 0.3, rng.normal(size=3) * 0.3)
    mu_d = rng.normal(size=(n, 3)) + [0.0, 0.0, 6.0]
    return state, d, mu_d


def predicted_accelerations(state, d, mu_d):
    """docs/paper/notes.md: with u_par of eq. (11), the payload obeys these exactly (disturbances known)."""
    q, R = state.q, state.R
    f = q * np.einsum('ij,ij->i', q, mu_d)[:, None] + q * np.einsum('ij,ij->i', q, d[1])[:, None]
    xdd = (d[0] + f.sum(axis=0)) / SYS.payload_mass - np.array([0, 0, SYS.gravity])
    J = SYS.payload_inertia
    M = d[2] + sum(hat(r) @ (R.T @ fi) for r, fi in zip(SYS.attachment_points, f)) - np.cross(state.Omega, J @ state.Omega)
    return xdd, np.linalg.solve(J, M)


def thrusts(state, d, mu_d, u_tilde):
    """u_i = u_par + u_ff (from the real UAV controller) + u~_i, u~_i made perpendicular to q_i in
    place (the filter's u~ is: a parallel part would change the tension and the payload's motion)."""
    u_tilde -= state.q * np.einsum('ij,ij->i', state.q, u_tilde)[:, None]
    xdd, Omd = predicted_accelerations(state, d, mu_d)
    payload = PayloadState(0, state.x, state.v, rotation=state.R, angular_velocity=state.Omega)
    params = ControllerParams.preset('printed').with_switches(**{'cbf.enabled': False})
    u = np.zeros((SYS.n, 3))
    z = np.zeros(3)
    for i in range(SYS.n):
        ctl = UavController(i + 1, SYS, params)
        ctl.keep_last = True
        cable = CableState(0, i + 1, state.q[i], state.omega[i], 1.0, z, z, 0.0)
        ctl.step(payload, cable, AllocatorCommand(0, i + 1, mu_d[i], xdd, Omd, z, z, z, z, True))
        u[i] = ctl.last['u_known'] + u_tilde[i]
    return u, xdd, Omd


def flow(state, u, d):
    model = PayloadCableModel(SYS)
    integ = RK4Integrator(model, project=False)
    y0 = integ.pack(state)
    const = lambda t: d
    yp, _ = integ.step_flat(y0, u, const, 0.0, EPS)
    ym, _ = integ.step_flat(y0, u, const, 0.0, -EPS)
    return model, integ, y0, yp, ym


@pytest.mark.parametrize('tilt_scale', [1e-3, 0.1, 0.3], ids=['near-axis', 'in-cone', 'outside'])
def test_hocbf_row_predicts_psi2_of_the_true_dynamics(tilt_scale):
    rng = np.random.default_rng(20)
    cos_tc = math.cos(SYS.cone_half_angle)
    for _ in range(10):
        state, d, mu_d = random_case(rng, tilt_scale)
        u_t = rng.normal(size=(SYS.n, 3)) * 4.0
        u, xdd, Omd = thrusts(state, d, mu_d, u_t)
        model, integ, y0, yp, ym = flow(state, u, d)
        a_true, Om_true, _, _ = model.accelerations(state, u, *d)
        np.testing.assert_allclose(a_true, xdd, atol=1e-10)      # the explicit accelerations are exact
        np.testing.assert_allclose(Om_true, Omd, atol=1e-10)
        for i in range(SYS.n):
            hq = lambda y: integ.view(y).q[i][2] - cos_tc
            h0 = hq(y0)
            hd = (hq(yp) - hq(ym)) / (2 * EPS)
            hdd = (hq(yp) - 2 * h0 + hq(ym)) / EPS ** 2
            psi2_fd = hdd + (ALPHA + BETA) * hd + ALPHA * BETA * h0
            a, b0, bnd = cbf.hocbf_row(state.q[i], state.omega[i], 1.0, 1.0, ALPHA, BETA, cos_tc, 0.5, 'paper')
            psi2_row = b0 - float(a @ (u_t[i] + d[1][i]))
            assert psi2_row == pytest.approx(psi2_fd, abs=2e-5)
            assert hd == pytest.approx(cbf.barrier_rate(state.q[i], state.omega[i]), abs=1e-7)


@pytest.mark.parametrize('tilt_scale', [1e-3, 0.1, 0.3], ids=['near-axis', 'in-cone', 'outside'])
def test_tilt_row_predicts_the_barrier_rate_of_the_true_dynamics(tilt_scale):
    rng = np.random.default_rng(21)
    s = math.sin(SYS.cone_half_angle)
    for _ in range(10):
        state, d, mu_d = random_case(rng, tilt_scale)
        u_t = rng.normal(size=(SYS.n, 3)) * 4.0
        u, _, _ = thrusts(state, d, mu_d, u_t)
        model, integ, y0, yp, ym = flow(state, u, d)
        for i in range(SYS.n):
            B = lambda y: cbf.tilt_barrier(integ.view(y).q[i], integ.view(y).omega[i], TAU, s)
            Bd = (B(yp) - B(ym)) / (2 * EPS)
            cond_fd = Bd + GAMMA * B(y0)
            a, b0, bnd = cbf.tilt_row(state.q[i], state.omega[i], 1.0, 1.0, TAU, GAMMA, s, 0.5, 'tight')
            assert b0 - float(a @ (u_t[i] + d[1][i])) == pytest.approx(cond_fd, abs=1e-5)
            # and the same through the closed form with omega' from eq. (24)
            wdot = np.cross(state.q[i], u_t[i] + d[1][i]) / 1.0
            assert cbf.tilt_rate_condition(state.q[i], state.omega[i], wdot, TAU, GAMMA, s) == pytest.approx(cond_fd, abs=1e-5)


def _psi2(q, w, wdot, cos_tc):
    """psi_2 = h'' + (alpha + beta) h' + alpha beta h from the state and omega' (paper notes)."""
    qd = np.cross(w, q)
    qdd = np.cross(wdot, q) + np.cross(w, qd)
    return qdd[2] + (ALPHA + BETA) * qd[2] + ALPHA * BETA * (q[2] - cos_tc)


def test_bounds_cover_every_disturbance_and_tight_is_tighter():
    """The most a disturbance |Delta| <= delta can take off the constrained quantity (psi_2, or
    B' + gamma B), computed from the dynamics omega' = q x (u~ + Delta) / (m l): the quantity is
    affine in Delta, so that is delta |g| with g from three evaluations along the axes. The
    tight bound is exactly it, the paper's is at least as large."""
    rng = np.random.default_rng(22)
    delta, ml = 0.5, 1.0
    cos_tc, s = math.cos(SYS.cone_half_angle), math.sin(SYS.cone_half_angle)

    def hocbf_q(q, w, wdot):
        return _psi2(q, w, wdot, cos_tc)

    def tilt_q(q, w, wdot):
        return cbf.tilt_rate_condition(q, w, wdot, TAU, GAMMA, s)
    for _ in range(40):
        q = unit(np.array([*(rng.normal(size=2) * 0.2), 1.0]))
        w = rng.normal(size=3)
        w -= q * (q @ w)
        u = rng.normal(size=3)
        for row, kw, quantity in ((cbf.hocbf_row, (ml, 1.0, ALPHA, BETA, cos_tc, delta), hocbf_q),
                                  (cbf.tilt_row, (ml, 1.0, TAU, GAMMA, s, delta), tilt_q)):
            _, _, b_paper = row(q, w, *kw, bound='paper')
            _, _, b_tight = row(q, w, *kw, bound='tight')
            clean = quantity(q, w, np.cross(q, u) / ml)
            g = np.array([clean - quantity(q, w, np.cross(q, u + e) / ml) for e in np.eye(3)])
            worst = delta * np.linalg.norm(g)
            assert b_tight == pytest.approx(worst, rel=1e-6, abs=1e-12), (row.__name__, worst, b_tight)
            assert b_tight <= b_paper + 1e-15


def test_hocbf_row_has_no_authority_at_the_axis_but_the_tilt_row_does():
    q, w = np.array([0.0, 0.0, 1.0]), np.array([1.5, 0.0, 0.0])    # crossing the axis at 1.5 rad/s
    cos_tc, s = math.cos(SYS.cone_half_angle), math.sin(SYS.cone_half_angle)
    a, b0, bnd = cbf.hocbf_row(q, w, 1.0, 1.0, ALPHA, BETA, cos_tc, 0.5, 'paper')
    assert np.linalg.norm(a) == 0.0 and b0 - bnd < 0.0               # 0 . u <= negative: infeasible
    a, b0, bnd = cbf.tilt_row(q, w, 1.0, 1.0, TAU, GAMMA, s, 0.5, 'tight')
    assert np.linalg.norm(a) > 0.05 and max(0.0, bnd - b0) / np.linalg.norm(a) < 20.0   # bounded correction [N]
