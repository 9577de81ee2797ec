"""Disturbance estimators (eqs. 25-27): rates, explicit Euler on the stamps, hold, clamp."""

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3, hat
from cbf_transport_control.estimators import EulerEstimate, rate_RL, rate_xi, rate_xL

MS = 1_000_000


def test_euler_on_stamps_hold_and_clamp():
    est = EulerEstimate(3)
    r = np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(est.advance(0, r, False), 0.0)          # first step: no interval yet
    np.testing.assert_allclose(est.advance(5 * MS, r, False), r * 0.005)  # D_1 = D_0 + h r
    np.testing.assert_allclose(est.advance(10 * MS, r, True), r * 0.005)  # held: unchanged
    np.testing.assert_allclose(est.advance(20 * MS, r, False), r * 0.015)  # h from the stamps (10 ms)
    np.testing.assert_allclose(est.advance(20 * MS, r, False), r * 0.015)  # repeated stamp: h = 0
    np.testing.assert_allclose(est.advance(25 * MS, np.array([np.nan, 0, 0]), False), r * 0.015)
    c = EulerEstimate(3, max_norm=0.1)
    for k in range(1, 100):
        v = c.advance(k * 5 * MS, np.array([3.0, 4.0, 0.0]), False)
    assert np.linalg.norm(v) == pytest.approx(0.1)
    np.testing.assert_allclose(v / np.linalg.norm(v), [0.6, 0.8, 0.0])


def test_rates_are_the_printed_laws():
    rng = np.random.default_rng(30)
    e_x, e_v, e_R, e_W, e_q, e_w = rng.normal(size=(6, 3))
    q = rng.normal(size=3)
    q /= np.linalg.norm(q)
    R = expm_so3(rng.normal(size=3))
    rho = np.array([0.4, 0.0, 0.2])
    np.testing.assert_allclose(rate_xL(2.0, 1.8, e_x, e_v, 1.5), 2.0 / 1.8 * (e_v + 1.5 * e_x))
    np.testing.assert_allclose(rate_RL(0.7, e_R, e_W, 2.0), 0.7 * (e_W + 2.0 * e_R))
    g, mL, m, l, cx, cR, cq = 4.0, 1.8, 1.0, 1.0, 2.0, 2.0, 2.0
    expected = g * np.outer(q, q) @ ((e_v + cx * e_x) / mL - R @ hat(rho) @ (e_W + cR * e_R)) \
        - g / (m * l) * hat(q) @ (e_w + cq * e_q)
    np.testing.assert_allclose(rate_xi(g, mL, m, l, q, R, rho, e_x, e_v, e_R, e_W, e_q, e_w, cx, cR, cq), expected)
