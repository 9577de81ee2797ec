"""Force allocation: the minimum-norm split (eq. 17) and the constrained split."""

import math

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3
from cbf_transport_control.allocation import (
    SPLIT_CONSTRAINED,
    SPLIT_CONSTRAINED_ACTIVE,
    ConstrainedSplit,
    DualActiveSetQP,
    MinNormSplit,
    min_norm_split,
    wrench_matrix,
    wrench_of,
)
from cbf_transport_control.params import QpParams

RHO3 = np.array([[0.4, 0.0, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2]])
RHO4 = np.array([[0.4, 0.3, 0.2], [0.4, -0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.1]])
THETA_A = math.pi / 16 - 0.02


def cases(rng, n, spread=1.0, tilt=0.3):
    for _ in range(n):
        R = expm_so3(rng.normal(size=3) * tilt)
        F = rng.normal(size=3) * 6.0 * spread + [0.0, 0.0, 17.7]
        M = rng.normal(size=3) * spread
        yield R, F, M


@pytest.mark.parametrize('rho', [RHO3, RHO4], ids=['N=3', 'N=4'])
def test_min_norm_split_is_exact_and_least_norm(rho):
    rng = np.random.default_rng(1)
    split = MinNormSplit(rho)
    assert wrench_matrix(rho).shape == (6, 3 * len(rho))
    for R, F, M in cases(rng, 50):
        mu = min_norm_split(R, F, M, rho)
        Fa, Ma = wrench_of(R, mu, rho)
        np.testing.assert_allclose(Fa, F, atol=1e-12)
        np.testing.assert_allclose(Ma, M, atol=1e-12)
        # numpy's least-norm solution of the world-frame system
        A = wrench_matrix(rho) @ np.kron(np.eye(len(rho)), R.T)
        x = np.linalg.lstsq(A, np.concatenate([R.T @ F, M]), rcond=None)[0]
        np.testing.assert_allclose(mu.ravel(), x, atol=1e-12)
        np.testing.assert_allclose(split(R, F, M).mu, mu, atol=1e-12)


def test_constrained_split_equals_min_norm_when_nothing_binds():
    rng = np.random.default_rng(2)
    cs = ConstrainedSplit(RHO3, THETA_A, tension_min=2.0)
    hits = 0
    for R, F, M in cases(rng, 200, spread=0.05, tilt=0.05):
        r = cs(R, F, M)
        if r.status == SPLIT_CONSTRAINED:
            hits += 1
            np.testing.assert_allclose(r.mu, min_norm_split(R, F, M, RHO3), atol=1e-12)
            assert not r.active and r.residual == 0.0
    assert hits > 150


@pytest.mark.parametrize('rho', [RHO3, RHO4], ids=['N=3', 'N=4'])
def test_constrained_split_satisfies_every_constraint(rho):
    rng = np.random.default_rng(3)
    T_min = 2.0
    cs = ConstrainedSplit(rho, THETA_A, tension_min=T_min)
    active = 0
    for R, F, M in cases(rng, 150, spread=1.5):
        r = cs(R, F, M)
        mu = r.mu
        assert np.all(mu[:, 2] >= T_min - 1e-12)
        # inside the exact cone of half-angle theta_a (the polygon is inscribed in it)
        ang = np.arctan2(np.hypot(mu[:, 0], mu[:, 1]), mu[:, 2])
        assert np.all(ang <= THETA_A + 1e-12)
        assert cs.feasible(mu, 1e-12)
        if r.status == SPLIT_CONSTRAINED_ACTIVE:
            active += 1
            assert r.active and r.residual > 0.0
            Fa, Ma = wrench_of(R, mu, rho)
            assert r.residual == pytest.approx(math.sqrt(np.sum((Fa - F) ** 2) + np.sum((Ma - M) ** 2)))
    assert active > 50


def objective(cs, R, F, M, mu):
    nu = (mu @ R).ravel()
    w = np.concatenate([R.T @ F, M])
    e = cs.mn.P @ nu - w
    s = np.array([1, 1, 1, 4, 4, 4.0])
    return float(e @ (s * e) + cs.eps * np.sum((nu - cs.mn.Pplus @ w) ** 2))


def test_active_set_split_is_the_qp_optimum():
    """The exact dual active-set solution agrees with OSQP wherever OSQP reports convergence, and is
    never worse than OSQP's answer in objective."""
    rng = np.random.default_rng(4)
    exact = ConstrainedSplit(RHO3, THETA_A)
    ref = ConstrainedSplit(RHO3, THETA_A, qp=QpParams(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000), solver='osqp')
    compared = 0
    for R, F, M in cases(rng, 60, spread=1.0):
        a = exact(R, F, M)
        b = ref(R, F, M)
        if a.status != SPLIT_CONSTRAINED_ACTIVE:
            continue
        ob = objective(exact, R, F, M, b.mu)
        assert objective(exact, R, F, M, a.mu) <= ob + 1e-7 * abs(ob) + 1e-6
        if b.status == SPLIT_CONSTRAINED_ACTIVE:
            compared += 1
            np.testing.assert_allclose(a.mu, b.mu, atol=1e-4)
    assert compared >= 20


def test_dual_active_set_qp_small_cases():
    # minimise |x - c|^2 / 2 subject to x >= 0 (componentwise): the solution is max(c, 0)
    qp = DualActiveSetQP(np.eye(3))
    c = np.array([1.0, -2.0, 0.5])
    qp.start(-c)
    for j in range(3):
        qp.add(np.eye(3)[j], 0.0)
    assert qp.solve()
    np.testing.assert_allclose(qp.x, [1.0, 0.0, 0.5], atol=1e-14)
    # infeasible: x1 >= 1 and -x1 >= 0
    qp.start(np.zeros(3))
    qp.add(np.array([1.0, 0, 0]), 1.0)
    qp.add(np.array([-1.0, 0, 0]), 0.0)
    assert not qp.solve()
