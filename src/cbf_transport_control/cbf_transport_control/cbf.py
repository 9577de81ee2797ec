"""The conic control barrier function of section 4 and its rows for the per-UAV QP.

Frame and notation: ``e3`` up, ``q`` the unit cable direction from the payload to the UAV,
``omega`` the cable's angular velocity (world, ``omega . q = 0``), ``u~`` the free input of
eq. (22), so that the closed cable loop is (eq. 24, exact with the feed-forward of eq. 22)::

    omega' = hat(q) (u~ + Delta) / (m l),   q'' = (I - q q^T)(u~ + Delta) / (m l) + hat(omega)^2 q.

Every row is returned as ``(a, b0, bnd)``: the constraint on ``u~`` is ``a . u~ <= b0 - bnd``,
where ``b0 - a . (u~ + Delta)`` is *exactly* the constrained quantity (psi_2 for the HOCBF,
``B' + gamma B`` for the tilt barrier) for a disturbance ``Delta``, and ``bnd`` >= ``-a . Delta``
for every ``|Delta| <= delta`` (worst case, the paper's eq. 34 or the tight bound).

``hocbf`` -- the paper (eqs. 30-35, corrected in docs/paper/notes.md): ``h = q . e3 - cos(theta_c)``,
``psi_1 = h' + alpha h``, ``psi_2 = h'' + (alpha + beta) h' + alpha beta h >= 0``::

    a  = hat(q)^2 e3 / (m l) = (q q_z - e3) / (m l)
    b0 = e3 . hat(omega)^2 q + (alpha + beta) e3 . (omega x q) + alpha beta h
    bnd = 2 delta / (m l)  ('paper', eq. 34)   or   |(I - q q^T) e3| delta / (m l)  ('tight').

Its failure mode (docs/paper/findings.md): ``|a| = sin(angle(q, e3)) / (m l)`` vanishes at the cone's axis,
where ``psi_2 = -|omega|^2 + alpha beta (1 - cos theta_c) - bnd`` whatever the input: a cable
crossing the axis faster than ``sqrt(alpha beta (1 - cos theta_c))`` (0.83 rad/s) makes the row
demand an unbounded input, and with the paper's bound the row is infeasible at the axis even at
rest unless ``alpha beta > 2 delta / (m l (1 - cos theta_c))`` (52 for the 5.1 numbers). This is
not a tuning problem: on the sphere every smooth function of ``q_z`` has zero gradient at the
axis, so the second-order condition cannot be met there by any input.

``tilt`` -- the robust variant's barrier. With ``r = [q_x, q_y]`` the horizontal part of ``q``
(``q_z > 0``: the cone is ``|r| <= R = sin(theta_c)``) and a horizon ``tau``::

    p = r + tau r',     B = R^2 - |p|^2 >= 0,     B' + gamma B >= 0.

* ``B >= 0`` keeps the cone invariant: ``tau r' + r = p`` is a stable first-order filter, so
  ``r(t)`` is a convex combination of ``r(0)`` and past values of ``p``; all lie in the disc of
  radius ``R``, hence ``|r(t)| <= R``, i.e. ``h >= 0`` (exact cone, no polyhedral loss).
* Relative degree one in ``u~``, with ``a = 2 tau (I - q q^T) [p; 0] / (m l)``:
  ``|a| >= 2 tau |p| cos(theta_c) / (m l)`` inside the cone, so the input authority vanishes only
  where ``p = 0`` -- where ``B = R^2`` is maximal and the row (``b0 = gamma R^2 > 0``) holds with
  any input. Every other term of ``b0`` is O(|p|), so the correction the row demands is bounded
  by ``m l (|r'| / tau + |omega|^2 |r|) / cos(theta_c) + delta`` -- a few newtons, never 1,579 N::

    b0 = -2 p . r' - 2 tau p . [hat(omega)^2 q]_xy + gamma (R^2 - |p|^2)
       = -2 p . r' + 2 tau |omega|^2 p . r + gamma (R^2 - |p|^2)      (omega . q = 0)
         (from r'' = [(I - q q^T)(u~ + Delta) / (m l) + hat(omega)^2 q]_xy)
    bnd = |a| delta ('tight')   or   2 (2 tau |p| / (m l)) delta ('paper'-style, as eq. 34).

  The tilt barrier needs ``q_z > 0``; below the horizontal the caller falls back to the HOCBF row.
* ``tau`` is the braking horizon: the tilt predicted ``tau`` seconds ahead must stay in the cone.

The rows are computed by the compiled kernels of ``uav_kernels.py`` (the UAV's step calls them
there); the functions here return ``a`` as a (3,) array. ``barrier``, ``barrier_rate``,
``tilt_state``, ``tilt_barrier`` and ``tilt_rate_condition`` are references for the tests.

The measurement-robust and sampled-data margins (docs/paper/measurement_robust_cbf.md) are here as
reference functions: :func:`robust_margin` (the tightening ``M``), :func:`certified_row` (the
tightened row with its certified bound on ``|u~|``) and :func:`feedforward_accel_bound`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import uav_kernels as K


def barrier(q, cos_theta_c: float) -> float:
    """``h = q . e3 - cos(theta_c)`` (eq. 30)."""
    return float(q[2]) - cos_theta_c


def barrier_rate(q, omega) -> float:
    """``h' = e3 . (omega x q)``."""
    return float(omega[0] * q[1] - omega[1] * q[0])


def _bound_is_tight(bound: str) -> bool:
    if bound not in ('paper', 'tight'):
        raise ValueError(f"bound must be 'paper' or 'tight', got {bound!r}")
    return bound == 'tight'


def _floats(v) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def hocbf_row(q, omega, m: float, l: float, alpha: float, beta: float, cos_theta_c: float,
              delta: float, bound: str = 'paper') -> tuple[np.ndarray, float, float]:
    """The HOCBF row of eq. (35) (docs/paper/notes.md' derivation): ``a . u~ <= b0 - bnd``.

    ``q``, ``omega``: sequences of 3 floats. Returns ``(a (3,), b0, bnd)``;
    ``psi_2 = b0 - a . (u~ + Delta)``. (``uav_kernels.hocbf_row``, which the UAV's step runs.)
    """
    a, b0, bnd = K.hocbf_row(_floats(q), _floats(omega), float(m), float(l), float(alpha), float(beta),
                             float(cos_theta_c), float(delta), _bound_is_tight(bound))
    return np.array(a), float(b0), float(bnd)


def _cross(a, b) -> np.ndarray:
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def tilt_state(q, omega, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``r`` (horizontal part of q), ``r'`` and ``p = r + tau r'`` (2-vectors)."""
    qd = _cross(omega, q)
    r = np.array([float(q[0]), float(q[1])])
    rd = qd[:2]
    return r, rd, r + tau * rd


def tilt_barrier(q, omega, tau: float, sin_theta_c: float) -> float:
    """``B = sin(theta_c)^2 - |r + tau r'|^2``."""
    _, _, p = tilt_state(q, omega, tau)
    return sin_theta_c * sin_theta_c - float(p @ p)


def tilt_row(q, omega, m: float, l: float, tau: float, gamma: float, sin_theta_c: float,
             delta: float, bound: str = 'tight') -> tuple[np.ndarray, float, float]:
    """The tilt barrier's row ``a . u~ <= b0 - bnd`` (``B' + gamma B = b0 - a . (u~ + Delta)``).

    ``q``, ``omega``: sequences of 3 floats. Returns ``(a (3,), b0, bnd)``.
    (``uav_kernels.tilt_row``, which the UAV's step runs.)
    """
    a, b0, bnd = K.tilt_row(_floats(q), _floats(omega), float(m), float(l), float(tau), float(gamma),
                            float(sin_theta_c), float(delta), _bound_is_tight(bound))
    return np.array(a), float(b0), float(bnd)


def tilt_rate_condition(q, omega, omega_dot, tau: float, gamma: float, sin_theta_c: float) -> float:
    """``B' + gamma B`` from the state and a given ``omega'`` (for tests)."""
    qd = _cross(omega, q)
    qdd = _cross(omega_dot, q) + _cross(omega, qd)
    p = qd[:2] * tau + np.asarray(q, dtype=float)[:2]
    pd = qd[:2] + tau * qdd[:2]
    return -2.0 * float(p @ pd) + gamma * (sin_theta_c ** 2 - float(p @ p))


# --- the measurement-robust and sampled-data margins (docs/paper/measurement_robust_cbf.md) --------
# Reference functions only: the compiled step (uav_kernels.py) does not call them (yet).

@dataclass(frozen=True)
class RowConstants:
    """The constants of one UAV's row (``controller.cbf`` and ``system``; SI units).

    ``barrier``: ``tilt`` (used where the estimate's ``q_z > 0``, else ``hocbf``, as the compiled
    step does) or ``hocbf``; ``m`` [kg], ``l`` [m]; ``delta`` the bound of ``|Delta_xi|`` [N];
    ``bound`` ``tight`` or ``paper``; ``tau`` [s], ``gamma`` [1/s] of the tilt barrier;
    ``alpha``, ``beta`` [1/s] of the HOCBF; ``sin_theta_c``, ``cos_theta_c`` of the cone.
    """

    barrier: str = 'tilt'
    m: float = 1.0
    l: float = 1.0
    delta: float = 0.5
    bound: str = 'tight'
    tau: float = 0.15
    gamma: float = 6.0
    alpha: float = 6.0
    beta: float = 6.0
    sin_theta_c: float = math.sin(math.pi / 16)
    cos_theta_c: float = math.cos(math.pi / 16)


@dataclass(frozen=True)
class ErrorBounds:
    """What the margin covers (the doc's symbols in brackets).

    ``eps_q`` [-]: ``|q - q^|`` (``eps_q``); ``eps_omega`` [rad/s]: ``|omega - omega^|``;
    ``eps_accel`` [m/s^2]: ``|a^ - A|``, the feed-forward acceleration error (``eps_a``,
    :func:`feedforward_accel_bound`); ``tension_cmd`` [N]: ``|c^| = |q^ . mu^d - m l |omega^|^2|``;
    ``hold`` [s]: the hold ``T`` of the command (1 / control rate; 0: no sampled-data margin);
    ``latency`` [s]: latency **not** compensated by the estimator (``T_h = T + L``);
    ``tension_max`` [N]: bound of the tension on the hold (``N = tension_max + m l W^2``);
    ``force_rate`` [N/s]: bound of ``|F'| = |Delta' - m A'|`` on the hold (``F_d``).
    """

    eps_q: float = 0.0
    eps_omega: float = 0.0
    eps_accel: float = 0.0
    tension_cmd: float = 0.0
    hold: float = 0.0
    latency: float = 0.0
    tension_max: float = 20.0
    force_rate: float = 0.0


@dataclass(frozen=True)
class Margin:
    """The tightening ``M = measurement + sampled`` of a row (units of its condition) and the
    bounds it was built from: ``d_b`` (``D_b``), ``d_a`` (``D_a``), ``eps_f`` [N], and the
    rate and perpendicular force bounds on the hold ``omega_max`` [rad/s], ``force_max`` [N]."""

    measurement: float
    sampled: float
    d_b: float
    d_a: float
    eps_f: float
    omega_max: float
    force_max: float

    @property
    def total(self) -> float:
        return self.measurement + self.sampled


def uses_tilt(q, c: RowConstants) -> bool:
    """Whether the compiled step takes the tilt row at ``q`` (tilt barrier and ``q_z > 0``)."""
    if c.barrier not in ('tilt', 'hocbf'):
        raise ValueError(f"barrier must be 'tilt' or 'hocbf', got {c.barrier!r}")
    return c.barrier == 'tilt' and float(q[2]) > 0.0


def row(q, omega, c: RowConstants) -> tuple[np.ndarray, float, float]:
    """``(a, b0, bnd)`` of the row the compiled step imposes at ``(q, omega)`` (:func:`tilt_row`
    or :func:`hocbf_row` by :func:`uses_tilt`)."""
    if uses_tilt(q, c):
        return tilt_row(q, omega, c.m, c.l, c.tau, c.gamma, c.sin_theta_c, c.delta, c.bound)
    return hocbf_row(q, omega, c.m, c.l, c.alpha, c.beta, c.cos_theta_c, c.delta, c.bound)


def _norm(v) -> float:
    return math.sqrt(float(np.dot(v, v)))


def _hold_bounds(w0: float, p0: float, th: float, ml: float, e: ErrorBounds) -> tuple[float, float]:
    """The least fixed point ``(W, P)`` of section 4 (bounds of ``|omega|`` [rad/s] and of the
    perpendicular force [N] on a hold of ``th`` s), or ``(inf, inf)`` when it does not settle."""
    w, p = w0, p0
    for _ in range(200):
        w_n = w0 + th * p / ml
        p_n = p0 + th * (w * (e.tension_max + ml * w * w + p) + e.force_rate)
        if not (w_n < 1e6 and p_n < 1e9):
            break
        if abs(w_n - w) <= 1e-13 * (1.0 + w_n) and abs(p_n - p) <= 1e-13 * (1.0 + p_n):
            return w_n, p_n
        w, p = w_n, p_n
    return math.inf, math.inf


def robust_margin(q_hat, omega_hat, u_bound: float, c: RowConstants, e: ErrorBounds) -> Margin:
    """The margin ``M`` of (R) in docs/paper/measurement_robust_cbf.md: if the row at the
    estimate ``(q^, omega^)`` holds as ``a^ . u~ <= b0^ - bnd^ - M`` with ``|u~| <= u_bound`` [N],
    the barrier condition of the true state holds at ``t_k`` (``Margin.measurement``, eq. MR) and
    on the whole hold ``T_h = hold + latency`` (``Margin.sampled``, eq. SD), under the
    assumptions of section 7. ``q_hat`` unit (3,), ``omega_hat`` [rad/s; world] (3,).
    """
    q = np.asarray(q_hat, dtype=float).reshape(3)
    w = np.asarray(omega_hat, dtype=float).reshape(3)
    eq, ew = float(e.eps_q), float(e.eps_omega)
    ml = c.m * c.l
    W = _norm(w)
    s = np.cross(w, q)                              # q' at the estimate
    g = w * float(w @ q) - q * float(w @ w)          # hat(omega)^2 q
    e_s = ew + W * eq
    e_g = (W + ew) ** 2 * eq + (2.0 * W + ew) * ew
    eps_f = abs(e.tension_cmd) * eq + c.m * e.eps_accel
    a, _, bnd = row(q, w, c)
    tilt = uses_tilt(q, c)
    if tilt:
        k = 2.0 * c.tau / ml
        p = q[:2] + c.tau * s[:2]
        pn = _norm(p)
        e_p = eq + c.tau * e_s
        d_b = (2.0 * (pn * e_s + e_p * _norm(s[:2]) + e_p * e_s)
               + 2.0 * c.tau * (pn * e_g + e_p * _norm(g[:2]) + e_p * e_g)
               + c.gamma * (2.0 * pn * e_p + e_p * e_p))
        d_a = k * (e_p + eq * pn)
        a_sup = math.inf
    else:
        d_b = e_g + (c.alpha + c.beta) * e_s + c.alpha * c.beta * eq
        d_a = eq / ml
        a_sup = 1.0 / ml
    m_mr = max(0.0, d_b + d_a * u_bound + min(_norm(a) + d_a, a_sup) * (c.delta + eps_f) - bnd)
    th = float(e.hold) + float(e.latency)
    w_max, p_max = W + ew, u_bound + c.delta + eps_f
    if th <= 0.0:
        return Margin(m_mr, 0.0, d_b, d_a, eps_f, w_max, p_max)
    w_max, p_max = _hold_bounds(w_max, p_max, th, ml, e)
    if not math.isfinite(w_max):
        return Margin(m_mr, math.inf, d_b, d_a, eps_f, w_max, p_max)
    n_par = e.tension_max + ml * w_max * w_max
    q2 = math.sqrt((p_max / ml) ** 2 + w_max ** 4)
    q3 = (w_max * (n_par + 3.0 * p_max) + e.force_rate) / ml + w_max ** 3
    if tilt:
        p1 = w_max + c.tau * q2
        p2 = q2 + c.tau * q3
        p0 = pn + e_p + th * p1
        phi1 = 2.0 * p1 * p1 + 2.0 * p0 * p2 + 2.0 * c.gamma * p0 * p1
    else:
        phi1 = q3 + (c.alpha + c.beta) * q2 + c.alpha * c.beta * w_max
    return Margin(m_mr, th * phi1, d_b, d_a, eps_f, w_max, p_max)


@dataclass(frozen=True)
class CertifiedRow:
    """The tightened row ``a . u~ <= b`` (``b = b0 - bnd - margin.total``) and the bound
    ``u_bound`` [N] on ``|u~|`` it assumed; ``certified``: the projection of the nominal input
    onto the row satisfies ``|u~*| <= u_bound`` (section 5), so the row's guarantee applies to
    it. A QP whose box moves the solution must check ``|u~*| <= u_bound`` again."""

    a: np.ndarray
    b: float
    margin: Margin
    u_bound: float
    certified: bool


def certified_row(q_hat, omega_hat, u_nom, c: RowConstants, e: ErrorBounds,
                  max_iter: int = 100) -> CertifiedRow:
    """Section 5 of docs/paper/measurement_robust_cbf.md: the row at the estimate tightened by
    :func:`robust_margin` with the smallest bound ``U`` found by ``U <- g(U)`` from ``|u~_nom|``,
    ``g(U) = |u~_nom| + max(0, a . u~_nom - b(U)) / |a|`` (the norm of the projection of
    ``u~_nom`` [N] onto the row is at most ``g(U)``); certified when ``g(U) <= U``."""
    u_nom = np.asarray(u_nom, dtype=float).reshape(3)
    a, b0, bnd = row(q_hat, omega_hat, c)
    na, un = _norm(a), _norm(u_nom)
    u_bound = un
    for _ in range(max_iter):
        m = robust_margin(q_hat, omega_hat, u_bound, c, e)
        b = b0 - bnd - m.total
        excess = max(0.0, float(a @ u_nom) - b)
        if not math.isfinite(b) or (excess > 0.0 and na == 0.0):
            return CertifiedRow(a, b, m, u_bound, False)
        g = un + (excess / na if excess > 0.0 else 0.0)
        if g <= u_bound:
            return CertifiedRow(a, b, m, u_bound, True)
        u_bound = g * (1.0 + 1e-9) + 1e-12
    return CertifiedRow(a, b, m, u_bound, False)


def feedforward_accel_bound(rho, Omega_hat, Omega_dot, eps_R: float, eps_Omega: float,
                            eps_xdd: float = 0.0, eps_Omega_dot: float = 0.0) -> float:
    """A bound of ``|a^ - A|`` [m/s^2] (``eps_a`` of the doc, section 1): the error of eq. (10)'s
    ``x_L'' + g e3 + R (Omega x (Omega x rho) + Omega' x rho)`` when ``R`` is off by at most the
    angle ``eps_R`` [rad], ``Omega`` by ``eps_Omega`` [rad/s; body], the predicted ``x_L''`` by
    ``eps_xdd`` [m/s^2] and ``Omega'`` by ``eps_Omega_dot`` [rad/s^2] (``rho`` [m; body],
    ``Omega_hat`` [rad/s], ``Omega_dot`` [rad/s^2]: the controller's values)."""
    r = _norm(rho)
    w = _norm(Omega_hat)
    wd = _norm(Omega_dot)
    return (eps_xdd + eps_R * r * ((w + eps_Omega) ** 2 + wd + eps_Omega_dot)
            + r * ((2.0 * w + eps_Omega) * eps_Omega + eps_Omega_dot))
