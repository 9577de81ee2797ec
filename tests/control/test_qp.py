"""The per-UAV QP (eq. 36) with OSQP against closed forms, with thrust limits and relaxation."""


import numpy as np
import pytest
from scipy.optimize import minimize

from cbf_transport_common.states import SafetyStatus
from cbf_transport_control.params import QpParams
from cbf_transport_control.qp import CbfQp, project_halfspace, project_halfspace_relaxed

QP = QpParams(skip_when_feasible=False)     # always call OSQP in these tests


def random_rows(rng, n):
    for _ in range(n):
        yield rng.normal(size=3) * 5.0, rng.normal(size=3) * rng.choice([0.01, 0.3, 1.0, 3.0]), rng.normal() * 2.0


def test_osqp_equals_the_halfspace_projection():
    rng = np.random.default_rng(10)
    qp = CbfQp(QP)
    active = 0
    for u_nom, a, b in random_rows(rng, 300):
        res = qp.solve(u_nom, a, b)
        ref, ok = project_halfspace(u_nom, a, b)
        assert ok and res.status == SafetyStatus.QP_SOLVED and res.used_osqp
        np.testing.assert_allclose(res.u, ref, atol=1e-6)
        active += float(a @ u_nom) > b
    assert active > 100


def test_relaxed_osqp_equals_its_closed_form():
    rng = np.random.default_rng(11)
    W, c = 1e4, 1e2
    qp = CbfQp(QP, relaxation=True, weight=W, linear=c)
    used_slack = 0
    for u_nom, a, b in random_rows(rng, 300):
        a = a * rng.choice([1e-3, 1e-2, 1.0])          # include rows with almost no authority
        res = qp.solve(u_nom, a, b)
        ref_u, ref_s = project_halfspace_relaxed(u_nom, a, b, W, c)
        assert res.status == SafetyStatus.QP_SOLVED
        np.testing.assert_allclose(res.u, ref_u, atol=1e-6)
        assert res.slack == pytest.approx(ref_s, abs=1e-6)
        used_slack += ref_s > 1e-6
    assert used_slack > 20


def brute_force(u_nom, a, b, lo, hi, W=None, c=0.0):
    """Reference solution with scipy (SLSQP), slack last when relaxed."""
    if W is None:
        f = lambda x: float(np.sum((x - u_nom) ** 2))
        cons = [{'type': 'ineq', 'fun': lambda x: b - a @ x}]
        x0 = np.clip(u_nom, lo, hi)
        bounds = list(zip(lo, hi))
    else:
        f = lambda x: float(np.sum((x[:3] - u_nom) ** 2) + W * x[3] ** 2 + c * x[3])
        cons = [{'type': 'ineq', 'fun': lambda x: b + x[3] - a @ x[:3]}]
        x0 = np.append(np.clip(u_nom, lo, hi), 10.0)
        bounds = list(zip(lo, hi)) + [(0.0, None)]
    r = minimize(f, x0, method='SLSQP', bounds=bounds, constraints=cons, options={'ftol': 1e-14, 'maxiter': 500})
    return r


def test_thrust_limits_hold_and_the_solution_is_optimal():
    rng = np.random.default_rng(12)
    W, c = 1e4, 1e2
    qp = CbfQp(QP, relaxation=True, weight=W, linear=c, limits=True)
    for _ in range(60):
        u_nom = rng.normal(size=3) * 15.0
        a = rng.normal(size=3)
        b = rng.normal() * 5.0
        known = rng.normal(size=3) * 10.0                         # u_par + feed-forward
        u_min, u_max = np.array([-20.0, -20.0, 0.0]), np.array([20.0, 20.0, 45.0])
        lo, hi = u_min - known, u_max - known
        res = qp.solve(u_nom, a, b, lo, hi)
        assert res.status in (SafetyStatus.QP_SOLVED, SafetyStatus.QP_SOLVED_INACCURATE)
        total = known + res.u
        assert np.all(total >= u_min - 1e-9) and np.all(total <= u_max + 1e-9)
        assert float(a @ res.u) - res.slack <= b + 1e-6
        ref = brute_force(u_nom, a, b, lo, hi, W, c)
        obj = float(np.sum((res.u - u_nom) ** 2) + W * res.slack ** 2 + c * res.slack)
        assert obj <= ref.fun + 1e-6 * max(1.0, abs(ref.fun))


def test_thrust_limits_without_relaxation():
    rng = np.random.default_rng(13)
    qp = CbfQp(QP, limits=True)
    for _ in range(60):
        u_nom = rng.normal(size=3) * 15.0
        a, b = rng.normal(size=3), rng.normal() * 5.0
        lo, hi = -np.full(3, 8.0), np.full(3, 8.0)
        res = qp.solve(u_nom, a, b, lo, hi)
        assert np.all(res.u >= lo - 1e-12) and np.all(res.u <= hi + 1e-12)     # always, even in fallback
        if res.status == SafetyStatus.QP_SOLVED:
            assert float(a @ res.u) <= b + 1e-6
            ref = brute_force(u_nom, a, b, lo, hi)
            assert float(np.sum((res.u - u_nom) ** 2)) <= ref.fun + 1e-6 * max(1.0, ref.fun)
        else:                                   # the box misses the half-space: documented fallback
            assert res.status == SafetyStatus.QP_INFEASIBLE_FALLBACK
            assert float(np.where(a > 0, lo, hi) @ a) > b - 1e-6     # no point of the box meets the row


def test_infeasible_row_falls_back_without_nan():
    qp = CbfQp(QP)
    u_nom = np.array([1.0, -2.0, 3.0])
    res = qp.solve(u_nom, np.zeros(3), -0.3)          # the printed row at the axis: 0 . u <= -0.3
    assert res.status == SafetyStatus.QP_INFEASIBLE_FALLBACK
    np.testing.assert_array_equal(res.u, u_nom)
    assert np.all(np.isfinite(res.u))


def test_skip_when_feasible_is_exact():
    qp = CbfQp(QpParams(), relaxation=True, limits=True)
    u_nom = np.array([1.0, 2.0, 3.0])
    res = qp.solve(u_nom, np.array([0.1, 0.0, 0.0]), 5.0, -np.full(3, 10.0), np.full(3, 10.0))
    assert not res.used_osqp and res.solve_time == 0.0
    np.testing.assert_array_equal(res.u, u_nom)
