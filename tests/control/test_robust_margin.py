"""The measurement-robust and sampled-data margins (docs/paper/measurement_robust_cbf.md), checked
by sampling: true states in and around the cone, estimates anywhere in the error ball, the worst
disturbance, the input on the boundary of the tightened row; the true barrier condition is
computed independently (``cbf.tilt_rate_condition`` and the HOCBF's psi_2 from q'', not the
rows) and, for the hold, along the integrated true cable motion."""

import math

import numpy as np
import pytest

from cbf_transport_common.geometry import expm_so3
from cbf_transport_control import cbf

THETA = math.pi / 16
C_TILT = cbf.RowConstants('tilt')
C_HOCBF = cbf.RowConstants('hocbf', bound='tight')
C_HOCBF_PAPER = cbf.RowConstants('hocbf', bound='paper')


def unit(v):
    return v / np.linalg.norm(v)


def cross(a, b):
    """``a x b`` of 3-vectors (np.cross costs 60 us a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def true_condition(q, w, F, c):
    """The exact condition at ``(q, omega)`` under the relative force ``F`` [N]:
    ``m l omega' = q x F``; tilt: B' + gamma B; hocbf: psi_2 = h'' + (alpha + beta) h' + alpha beta h."""
    w_dot = cross(q, F) / (c.m * c.l)
    if cbf.uses_tilt(q, c):
        return cbf.tilt_rate_condition(q, w, w_dot, c.tau, c.gamma, c.sin_theta_c)
    qd = cross(w, q)
    qdd = cross(w_dot, q) + cross(w, qd)
    return qdd[2] + (c.alpha + c.beta) * qd[2] + c.alpha * c.beta * (q[2] - c.cos_theta_c)


def sample_state(rng, max_angle=1.3 * THETA, max_rate=1.5):
    """A unit q within ``max_angle`` of e3 and an omega perpendicular to it."""
    axis = unit(np.array([*rng.normal(size=2), 0.0]))
    q = expm_so3(axis * max_angle * math.sqrt(rng.uniform())) @ np.array([0.0, 0.0, 1.0])
    w = rng.normal(size=3)
    w -= q * float(q @ w)
    return q, w * (rng.uniform(0.0, max_rate) / np.linalg.norm(w))


def sample_estimate(rng, q, w, eps_q, eps_w):
    """(q^, omega^) with |q - q^| <= eps_q, |omega - omega^| <= eps_w; omega^ perpendicular to q^
    (as the estimator gives it) in about half the cases."""
    while True:
        q_hat = unit(q + rng.normal(size=3) * eps_q * rng.uniform())
        w_hat = w + unit(rng.normal(size=3)) * eps_w * rng.uniform() ** 0.3
        if rng.uniform() < 0.5:
            w_hat = w_hat - q_hat * float(q_hat @ w_hat)
        if eps_q == 0.0 and eps_w == 0.0:
            return q.copy(), w.copy()
        if np.linalg.norm(q_hat - q) <= eps_q and np.linalg.norm(w_hat - w) <= eps_w:
            return q_hat, w_hat


def input_on_boundary(rng, a, b, u_bound):
    """A u~ with |u~| <= u_bound and a . u~ = b (or as deep inside as the ball allows)."""
    na = np.linalg.norm(a)
    if na == 0.0:
        return unit(rng.normal(size=3)) * u_bound * rng.uniform()
    u0 = a * (b / na ** 2)
    if np.linalg.norm(u0) > u_bound:
        return -a * (u_bound / na)
    t = rng.normal(size=3)
    t -= a * float(a @ t) / na ** 2
    room = math.sqrt(max(u_bound ** 2 - float(u0 @ u0), 0.0))
    return u0 + unit(t) * room * rng.uniform() ** 0.3


def worst_case(rng, c, with_margin=True, tilt_scale=1.3, rate=1.5):
    """One sample of section 3: the true condition at t_k for the input on the boundary of the
    row tightened by the measurement margin (or by nothing), the disturbance and the
    feed-forward error pushing where they hurt most."""
    q, w = sample_state(rng, tilt_scale * THETA, rate)
    e = cbf.ErrorBounds(eps_q=rng.uniform(0.0, 0.01), eps_omega=rng.uniform(0.0, 0.1),
                        eps_accel=rng.uniform(0.0, 0.3), tension_cmd=rng.uniform(0.0, 10.0))
    q_hat, w_hat = sample_estimate(rng, q, w, e.eps_q, e.eps_omega)
    u_bound = rng.uniform(0.1, 8.0)
    a_hat, b0_hat, bnd_hat = cbf.row(q_hat, w_hat, c)
    m = cbf.robust_margin(q_hat, w_hat, u_bound, c, e).measurement if with_margin else 0.0
    u = input_on_boundary(rng, a_hat, b0_hat - bnd_hat - m, u_bound)
    if float(a_hat @ u) > b0_hat - bnd_hat - m + 1e-12:
        return None                      # the tightened row cannot be met within the ball
    a_true = cbf.row(q, w, c)[0]
    worst = unit(a_true) if np.linalg.norm(a_true) > 0 else unit(rng.normal(size=3))
    F = u + c.delta * worst + e.tension_cmd * q_hat + c.m * e.eps_accel * worst
    return true_condition(q, w, F, c)


@pytest.mark.parametrize('c', [C_TILT, C_HOCBF, C_HOCBF_PAPER], ids=['tilt', 'hocbf', 'hocbf-paper'])
def test_the_tightened_row_at_the_estimate_gives_the_true_condition(c):
    rng = np.random.default_rng(11)
    values = [v for v in (worst_case(rng, c) for _ in range(4000)) if v is not None]
    assert len(values) > 800          # the rest: the tightened row cannot be met within |u~| <= U
    assert min(values) >= -1e-12, min(values)


@pytest.mark.parametrize('c', [C_TILT, C_HOCBF], ids=['tilt', 'hocbf'])
def test_without_the_margin_the_true_condition_fails(c):
    """The same samples with M = 0: the row at the estimate does not protect the true state."""
    rng = np.random.default_rng(11)
    values = np.array([v for v in (worst_case(rng, c, with_margin=False) for _ in range(2000)) if v is not None])
    assert np.mean(values < 0.0) > 0.3


def test_the_row_formula_is_the_condition_for_any_force():
    """phi = b0 - a . F for any F (parallel parts included): the basis of section 2."""
    rng = np.random.default_rng(3)
    for c in (C_TILT, C_HOCBF):
        for _ in range(200):
            q, w = sample_state(rng)
            F = rng.normal(size=3) * 10.0
            a, b0, _ = cbf.row(q, w, c)
            np.testing.assert_allclose(b0 - a @ F, true_condition(q, w, F, c), rtol=1e-10, atol=1e-10)


# --- the hold ----------------------------------------------------------------------------------
def integrate_hold(q, w, F_of_t, t0, t1, ml, steps):
    """RK4 of q' = omega x q, m l omega' = q x F(t) from t0 to t1; returns the states at the
    step boundaries [(t, q, omega)] (q renormalised after every step)."""
    def f(t, y):
        qq, ww = y[:3], y[3:]
        return np.concatenate((cross(ww, qq), cross(qq, F_of_t(t)) / ml))
    y = np.concatenate((q, w))
    h = (t1 - t0) / steps
    out = [(t0, y[:3].copy(), y[3:].copy())]
    for j in range(steps):
        t = t0 + j * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[:3] /= np.linalg.norm(y[:3])
        out.append((t + h, y[:3].copy(), y[3:].copy()))
    return out


def hold_case(rng, c, latency, sampled=True, exact=None):
    """One sample of section 4: the input on the boundary of the row tightened by M_mr (+ M_sd),
    held while the true cable moves (the disturbance drifting at the assumed rate); returns the
    smallest true condition on [t_k, t_k + T] for that input (after ``latency`` s of the
    previous input when the latency is not compensated). ``exact``: the estimate is the true
    state (then M_mr = 0 and the condition starts at exactly 0); default: in half the cases."""
    ml, T = c.m * c.l, 0.005
    q, w = sample_state(rng, 1.1 * THETA, 1.5)
    exact = rng.uniform() < 0.5 if exact is None else exact
    k = 0.0 if exact else 1.0
    e = cbf.ErrorBounds(eps_q=k * rng.uniform(0.0, 0.005), eps_omega=k * rng.uniform(0.0, 0.05),
                        eps_accel=k * rng.uniform(0.0, 0.2), tension_cmd=rng.uniform(2.0, 10.0),
                        hold=T, latency=latency, force_rate=rng.uniform(0.0, 20.0))
    u_bound = rng.uniform(0.5, 6.0)
    e = cbf.ErrorBounds(**{**e.__dict__, 'tension_max': u_bound + e.tension_cmd + c.m * e.eps_accel + c.delta})
    q_hat, w_hat = sample_estimate(rng, q, w, e.eps_q, e.eps_omega)
    a_hat, b0_hat, bnd_hat = cbf.row(q_hat, w_hat, c)
    marg = cbf.robust_margin(q_hat, w_hat, u_bound, c, e)
    m = marg.total if sampled else marg.measurement
    u = input_on_boundary(rng, a_hat, b0_hat - bnd_hat - m, u_bound)
    if float(a_hat @ u) > b0_hat - bnd_hat - m + 1e-12:
        return None
    th = T + latency
    a_true = cbf.row(q, w, c)[0]
    worst = unit(a_true) if np.linalg.norm(a_true) > 0 else unit(rng.normal(size=3))
    d1 = unit(rng.normal(size=3)) * e.force_rate                      # |Delta'| = F_d
    d0 = worst * max(c.delta - th * e.force_rate, 0.0)                # |Delta| <= delta on the hold
    f_new = u + e.tension_cmd * q_hat + c.m * e.eps_accel * worst
    F_new = lambda t: f_new + d0 + d1 * t
    states = []
    if latency > 0.0:                     # the previous command, also within the bounds
        u_old = unit(rng.normal(size=3)) * u_bound * rng.uniform()
        f_old = u_old + e.tension_cmd * q_hat + c.m * e.eps_accel * worst
        q, w = integrate_hold(q, w, lambda t: f_old + d0 + d1 * t, 0.0, latency, ml, 20)[-1][1:]
    states = integrate_hold(q, w, F_new, latency, th, ml, 50)
    return min(true_condition(qq, ww, F_new(t), c) for t, qq, ww in states)


@pytest.mark.parametrize('c, latency, feasible', [(C_TILT, 0.0, 250), (C_TILT, 0.01, 150), (C_HOCBF, 0.0, 150),
                                                   (C_HOCBF, 0.01, 10)],
                         ids=['tilt', 'tilt-latency-10ms', 'hocbf', 'hocbf-latency-10ms'])
def test_the_condition_holds_over_the_whole_hold(c, latency, feasible):
    """(With 10 ms of uncompensated latency the HOCBF's margin is about its whole row: few of
    the samples can meet it.)"""
    rng = np.random.default_rng(5)
    values = [v for v in (hold_case(rng, c, latency) for _ in range(600)) if v is not None]
    assert len(values) > feasible
    assert min(values) >= -1e-9, min(values)


@pytest.mark.parametrize('c', [C_TILT, C_HOCBF], ids=['tilt', 'hocbf'])
@pytest.mark.parametrize('latency', [0.0, 0.01], ids=['compensated', 'latency-10ms'])
def test_without_the_sampled_data_margin_the_hold_breaks_it(c, latency):
    """Exact states: the row holds at t_k with equality, and the hold alone takes the condition
    below 0 in many cases."""
    rng = np.random.default_rng(5)
    values = np.array([v for v in (hold_case(rng, c, latency, sampled=False, exact=True) for _ in range(300))
                       if v is not None])
    assert len(values) > 150 and np.mean(values < 0.0) > 0.2


# --- the bound on |u~| ---------------------------------------------------------------------------
def test_certified_row_bounds_the_projected_input():
    """The projection of u~_nom onto the certified row satisfies the row and |u~*| <= U."""
    rng = np.random.default_rng(8)
    certified = 0
    for _ in range(1000):
        q, w = sample_state(rng, 1.2 * THETA, 1.5)
        e = cbf.ErrorBounds(eps_q=rng.uniform(0, 0.01), eps_omega=rng.uniform(0, 0.1), tension_cmd=6.0,
                            hold=0.005, force_rate=2.0, tension_max=15.0)
        u_nom = rng.normal(size=3) * rng.uniform(0.0, 6.0)
        r = cbf.certified_row(q, w, u_nom, C_TILT, e)
        if not r.certified:
            continue
        certified += 1
        na2 = float(r.a @ r.a)
        lam = max(0.0, float(r.a @ u_nom) - r.b) / na2 if na2 > 0 else 0.0
        u_star = u_nom - lam * r.a
        assert float(r.a @ u_star) <= r.b + 1e-9
        assert np.linalg.norm(u_star) <= r.u_bound * (1 + 1e-9)
        np.testing.assert_allclose(r.margin.total, cbf.robust_margin(q, w, r.u_bound, C_TILT, e).total, rtol=1e-12)
    assert certified > 900


def test_margin_sizes_quoted_in_the_doc():
    """Section 5 and 7 of the doc: the box bound is far too conservative with the default limits,
    the certified few-newton bound is not (eps_q = 3e-3, eps_omega = 0.05 rad/s, a cable at the
    cone's edge moving at 0.5 rad/s)."""
    q = expm_so3(np.array([0.0, THETA, 0.0])) @ np.array([0.0, 0.0, 1.0])
    w = np.array([0.0, 0.5, 0.0])                   # tilting further out
    e = cbf.ErrorBounds(eps_q=3e-3, eps_omega=0.05, tension_cmd=6.0, hold=0.005, tension_max=15.0, force_rate=2.0)
    full = C_TILT.gamma * C_TILT.sin_theta_c ** 2
    u_box = math.sqrt(20.0 ** 2 + 20.0 ** 2 + 29.0 ** 2)
    box = cbf.robust_margin(q, w, u_box, C_TILT, e)
    few = cbf.robust_margin(q, w, 3.0, C_TILT, e)
    assert 0.5 * full < box.d_a * u_box < full
    assert few.total < 0.75 * full and few.d_a * 3.0 < 0.1 * full
    # no error and no hold: no margin beyond the tight bound
    zero = cbf.robust_margin(q, w, 3.0, C_TILT, cbf.ErrorBounds())
    assert zero.total == 0.0


def test_feedforward_accel_bound_by_sampling():
    rng = np.random.default_rng(4)
    for _ in range(2000):
        rho = rng.normal(size=3) * 0.4
        R = expm_so3(rng.normal(size=3))
        Om, Omd = rng.normal(size=3), rng.normal(size=3) * 3.0
        eps_R, eps_O, eps_Od = rng.uniform(0, 0.05), rng.uniform(0, 0.2), rng.uniform(0, 0.5)
        Rt = R @ expm_so3(unit(rng.normal(size=3)) * eps_R * rng.uniform())
        Omt = Om + unit(rng.normal(size=3)) * eps_O * rng.uniform()
        Omdt = Omd + unit(rng.normal(size=3)) * eps_Od * rng.uniform()
        a = lambda R_, O_, Od_: R_ @ (np.cross(O_, np.cross(O_, rho)) + np.cross(Od_, rho))
        err = np.linalg.norm(a(Rt, Omt, Omdt) - a(R, Om, Omd))
        assert err <= cbf.feedforward_accel_bound(rho, Om, Omd, eps_R, eps_O, 0.0, eps_Od) + 1e-12
