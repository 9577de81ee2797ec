"""Equations of motion of the payload, N rigid cables and N point-mass UAVs (eqs. 1-5).

Frame and conventions (``docs/paper/notes.md``): world ``e3`` points up, gravity is
``-g e3``; ``q_i`` is the unit vector from the attachment point ``x_L + R rho_i`` to UAV i, so
``x_i = x_L + R rho_i + l_i q_i``; the cable tension ``T_i`` pulls the payload along ``+q_i``
and UAV i along ``-q_i``; ``R`` maps body to world, ``Omega`` is in the body frame, ``omega_i``
in the world frame with ``omega_i . q_i = 0`` and ``q_i' = omega_i x q_i``.

Equations (the paper's (1)-(3), derived again here; see "Derivation" below). With
``a = x_L'' + g e3`` and ``b_i = (R^T q_i) x rho_i`` (so that ``q_i^T R hat(rho_i) = b_i^T``)::

    M_q a - sum m_i q_i b_i^T Omega'                       = Delta_xL + sum s_i q_i           (1)
    -sum m_i b_i q_i^T a + (J + sum m_i b_i b_i^T) Omega'  = Delta_RL - Omega x J Omega
                                                             - sum s_i b_i                    (2)
    s_i = q_i . (u_i + Delta_xi) + m_i l_i |omega_i|^2 - m_i q_i . R (Omega x (Omega x rho_i))
    omega_i' = (1/l_i) q_i x [ (u_i + Delta_xi)/m_i - a - R (Omega' x rho_i)
                               - R (Omega x (Omega x rho_i)) ]                                (3)
    T_i = s_i - m_i q_i . a + m_i b_i . Omega'                                               (T)

(1)-(2) are the paper's (1)-(2) term by term: ``-sum m_i q_i q_i^T R hat(rho_i) Omega'`` is
``-sum m_i q_i b_i^T Omega'``, ``-sum m_i hat(rho_i) R^T q_i q_i^T R hat(rho_i)`` is
``+sum m_i b_i b_i^T`` and ``sum hat(rho_i) R^T q_i (.)`` is ``-sum b_i (.)``. The 6 x 6 matrix
``[[M_q, -sum m q b^T], [-sum m b q^T, J + sum m b b^T]]`` is symmetric positive definite (it is
the payload's mass matrix with the UAV masses lumped along the cables) and is solved as one
linear system: no coupling term is dropped.

The print of (1) and (3) reads ``R_L hat(rho_i) hat(Omega_L)`` where the derivation gives
``R_L hat(rho_i) Omega_L'`` (a dot read as a hat; a matrix there would not even typecheck
against a vector equation). Everything else of (1)-(5) holds as printed in this frame.

Derivation of (T) and (1)-(3). UAV i: ``m_i x_i'' = u_i + Delta_xi - m_i g e3 - T_i q_i``;
payload: ``m_L x_L'' = Delta_xL - m_L g e3 + sum T_i q_i`` and
``J Omega' + Omega x J Omega = Delta_RL + sum rho_i x (R^T T_i q_i)`` (Delta_RL a body-frame
moment). Kinematics: ``x_i'' = x_L'' + R (Omega' x rho_i) + R (Omega x (Omega x rho_i))
+ l_i (omega_i' x q_i - |omega_i|^2 q_i)`` (using ``omega_i . q_i = 0``). Dotting UAV i's law
with ``q_i`` gives (T) (``q_i . (omega_i' x q_i) = 0``); substituting (T) into the payload's
laws gives (1)-(2); crossing UAV i's law with ``q_i`` (and ``omega_i' . q_i = 0``, which follows
from differentiating ``omega_i . q_i = 0``) gives (3).

Units SI.

Implementation. The equations above are evaluated by :func:`_derivative`, written out in scalar
arithmetic (one loop over the UAVs, the 6 x 6 system solved by a Cholesky factorisation written
out for 6 x 6): for 3-vectors and 6 x 6 matrices that is several times cheaper than numpy calls,
whose fixed cost (~1 us each) dominated. The same function body runs in one of two ways
(``JIT``): compiled by numba when it is installed (``CBF_PLANT_JIT=0`` in the environment switches
that off), on flat float64 arrays; or by the interpreter, on flat lists of Python floats. The two
agree to round-off (``tests/sim/test_plant_reference.py`` runs both). The RK4 step with its
projection (:func:`_rk4_step`, used by ``integrator.RK4Integrator``) is compiled the same way and
lives here, next to the derivative it calls, because numba's on-disk cache of a compiled function
only notices edits to the file that defines it.

Flat layouts (the integrator's, see ``integrator.py``): state ``y = [x_L, v_L, R (row-major),
Omega, q_1..q_N, omega_1..omega_N]`` (18 + 6N); one disturbance sample ``d = [Delta_xL,
Delta_RL, Delta_x1..Delta_xN]`` (6 + 3N); model constants ``P`` (see :meth:`PayloadCableModel.__init__`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.jit import compiler
from cbf_transport_common.states import ACTIVE, RELEASED

#: True when the kernels below are compiled by numba (flat float64 arrays in and out); False when
#: the interpreter runs them (flat lists of Python floats in and out); ``CBF_PLANT_JIT=0`` in the
#: environment switches compilation off (``cbf_transport_common/jit.py``)
JIT, _kernel, _ = compiler('CBF_PLANT_JIT')


#: offset of UAV i's constants in P: P[_P0 + _PK i : ...] = m_i, l_i, m_i l_i, 1/m_i, 1/l_i, rho_i,
#: a_i (1 = attached, 0 = its cable released: m_i, m_i l_i, 1/m_i are then 0 too)
_P0 = 11
_PK = 9
_NAN = math.nan


@dataclass
class PlantState:
    """Configuration and velocities of the payload-and-cables system.

    Attributes:
        x: payload centre of mass x_L (3,) [m; world].
        v: payload velocity v_L (3,) [m/s; world].
        R: payload attitude R_L (3, 3), body -> world.
        Omega: payload angular velocity Omega_L (3,) [rad/s; body].
        q: cable directions (N, 3), unit, payload attachment point -> UAV [-; world].
        omega: cable angular velocities (N, 3), ``omega_i . q_i = 0`` [rad/s; world].
    """

    x: np.ndarray
    v: np.ndarray
    R: np.ndarray
    Omega: np.ndarray
    q: np.ndarray
    omega: np.ndarray

    def copy(self) -> 'PlantState':
        """A deep copy (fresh arrays)."""
        return PlantState(self.x.copy(), self.v.copy(), self.R.copy(), self.Omega.copy(),
                          self.q.copy(), self.omega.copy())




# --- the kernels -----------------------------------------------------------------------------
@_kernel
def _derivative(y, u, d, do, P, n, dy, T):
    """``dy = y'`` (eqs. 1-5) and the tensions ``T`` (N) at the flat state ``y`` under the thrust
    ``u`` (3N, flat) and the disturbance sample ``d[do:do + 6 + 3N]``; writes ``dy`` and ``T``.

    Eqs. (1)-(2) are assembled as ``A [a; Omega'] = rhs`` with ``G_i = [q_i; c_i]``,
    ``c_i = -b_i = rho_i x (R^T q_i)``: ``A = blockdiag(m_L I, J) + sum m_i G_i G_i^T``,
    ``rhs = [Delta_xL; Delta_RL - Omega x J Omega] + sum s_i G_i``. A non-positive pivot (only
    from a non-finite state or input) gives NaN results, never an exception.
    """
    m_L = P[0]
    g = P[1]
    j00, j01, j02, j10, j11, j12, j20, j21, j22 = P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = y[6], y[7], y[8], y[9], y[10], y[11], y[12], y[13], y[14]
    o0, o1, o2 = y[15], y[16], y[17]
    oo = o0 * o0 + o1 * o1 + o2 * o2
    iq = 18
    iw = 18 + 3 * n
    idx = do + 6
    # upper triangle of A and rhs, accumulated over the UAVs
    a00 = a01 = a02 = a03 = a04 = a05 = a11 = a12 = a13 = a14 = a15 = 0.0
    a22 = a23 = a24 = a25 = a33 = a34 = a35 = a44 = a45 = a55 = 0.0
    b0 = b1 = b2 = b3 = b4 = b5 = 0.0
    for i in range(n):
        p = _P0 + _PK * i
        mi, mli, p0, p1, p2, ai = P[p], P[p + 2], P[p + 5], P[p + 6], P[p + 7], P[p + 8]
        k = 3 * i
        q0, q1, q2 = y[iq + k], y[iq + k + 1], y[iq + k + 2]
        w0, w1, w2 = y[iw + k], y[iw + k + 1], y[iw + k + 2]
        f0 = (u[k] + d[idx + k]) * ai                       # u_i + Delta_xi (0 once released)
        f1 = (u[k + 1] + d[idx + k + 1]) * ai
        f2 = (u[k + 2] + d[idx + k + 2]) * ai
        t0 = r00 * q0 + r10 * q1 + r20 * q2                 # R^T q_i
        t1 = r01 * q0 + r11 * q1 + r21 * q2
        t2 = r02 * q0 + r12 * q1 + r22 * q2
        c0 = p1 * t2 - p2 * t1                              # c_i = -b_i = rho_i x (R^T q_i)
        c1 = p2 * t0 - p0 * t2
        c2 = p0 * t1 - p1 * t0
        op = o0 * p0 + o1 * p1 + o2 * p2                    # e_i = Omega x (Omega x rho_i)
        e0 = o0 * op - p0 * oo
        e1 = o1 * op - p1 * oo
        e2 = o2 * op - p2 * oo
        # s_i = q_i . (u_i + Delta_xi) + m_i l_i |omega_i|^2 - m_i q_i . R e_i, q_i . R e_i = (R^T q_i) . e_i
        s = (q0 * f0 + q1 * f1 + q2 * f2) + mli * (w0 * w0 + w1 * w1 + w2 * w2) - mi * (t0 * e0 + t1 * e1 + t2 * e2)
        g0, g1, g2, g3, g4, g5 = mi * q0, mi * q1, mi * q2, mi * c0, mi * c1, mi * c2
        a00 += g0 * q0
        a01 += g0 * q1
        a02 += g0 * q2
        a03 += g0 * c0
        a04 += g0 * c1
        a05 += g0 * c2
        a11 += g1 * q1
        a12 += g1 * q2
        a13 += g1 * c0
        a14 += g1 * c1
        a15 += g1 * c2
        a22 += g2 * q2
        a23 += g2 * c0
        a24 += g2 * c1
        a25 += g2 * c2
        a33 += g3 * c0
        a34 += g3 * c1
        a35 += g3 * c2
        a44 += g4 * c1
        a45 += g4 * c2
        a55 += g5 * c2
        b0 += s * q0
        b1 += s * q1
        b2 += s * q2
        b3 += s * c0
        b4 += s * c1
        b5 += s * c2
    a00 += m_L
    a11 += m_L
    a22 += m_L
    a33 += j00
    a34 += j01
    a35 += j02
    a44 += j11
    a45 += j12
    a55 += j22
    jo0 = j00 * o0 + j01 * o1 + j02 * o2                    # J Omega
    jo1 = j10 * o0 + j11 * o1 + j12 * o2
    jo2 = j20 * o0 + j21 * o1 + j22 * o2
    b0 += d[do]
    b1 += d[do + 1]
    b2 += d[do + 2]
    b3 += d[do + 3] - (o1 * jo2 - o2 * jo1)                 # Delta_RL - Omega x J Omega
    b4 += d[do + 4] - (o2 * jo0 - o0 * jo2)
    b5 += d[do + 5] - (o0 * jo1 - o1 * jo0)
    # A = L L^T (Cholesky), then L z = rhs and L^T [a; Omega'] = z
    v = a00
    l00 = math.sqrt(v) if v > 0.0 else _NAN
    i0 = 1.0 / l00
    l10, l20, l30, l40, l50 = a01 * i0, a02 * i0, a03 * i0, a04 * i0, a05 * i0
    v = a11 - l10 * l10
    l11 = math.sqrt(v) if v > 0.0 else _NAN
    i1 = 1.0 / l11
    l21 = (a12 - l20 * l10) * i1
    l31 = (a13 - l30 * l10) * i1
    l41 = (a14 - l40 * l10) * i1
    l51 = (a15 - l50 * l10) * i1
    v = a22 - l20 * l20 - l21 * l21
    l22 = math.sqrt(v) if v > 0.0 else _NAN
    i2 = 1.0 / l22
    l32 = (a23 - l30 * l20 - l31 * l21) * i2
    l42 = (a24 - l40 * l20 - l41 * l21) * i2
    l52 = (a25 - l50 * l20 - l51 * l21) * i2
    v = a33 - l30 * l30 - l31 * l31 - l32 * l32
    l33 = math.sqrt(v) if v > 0.0 else _NAN
    i3 = 1.0 / l33
    l43 = (a34 - l40 * l30 - l41 * l31 - l42 * l32) * i3
    l53 = (a35 - l50 * l30 - l51 * l31 - l52 * l32) * i3
    v = a44 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    l44 = math.sqrt(v) if v > 0.0 else _NAN
    i4 = 1.0 / l44
    l54 = (a45 - l50 * l40 - l51 * l41 - l52 * l42 - l53 * l43) * i4
    v = a55 - l50 * l50 - l51 * l51 - l52 * l52 - l53 * l53 - l54 * l54
    l55 = math.sqrt(v) if v > 0.0 else _NAN
    i5 = 1.0 / l55
    z0 = b0 * i0
    z1 = (b1 - l10 * z0) * i1
    z2 = (b2 - l20 * z0 - l21 * z1) * i2
    z3 = (b3 - l30 * z0 - l31 * z1 - l32 * z2) * i3
    z4 = (b4 - l40 * z0 - l41 * z1 - l42 * z2 - l43 * z3) * i4
    z5 = (b5 - l50 * z0 - l51 * z1 - l52 * z2 - l53 * z3 - l54 * z4) * i5
    x5 = z5 * i5                                            # Omega'
    x4 = (z4 - l54 * x5) * i4
    x3 = (z3 - l43 * x4 - l53 * x5) * i3
    x2 = (z2 - l32 * x3 - l42 * x4 - l52 * x5) * i2         # a = x_L'' + g e3
    x1 = (z1 - l21 * x2 - l31 * x3 - l41 * x4 - l51 * x5) * i1
    x0 = (z0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4 - l50 * x5) * i0
    dy[0] = y[3]                                            # x_L' = v_L
    dy[1] = y[4]
    dy[2] = y[5]
    dy[3] = x0                                              # v_L' = x_L''
    dy[4] = x1
    dy[5] = x2 - g
    dy[6] = r01 * o2 - r02 * o1                             # R' = R hat(Omega)   (4)
    dy[7] = r02 * o0 - r00 * o2
    dy[8] = r00 * o1 - r01 * o0
    dy[9] = r11 * o2 - r12 * o1
    dy[10] = r12 * o0 - r10 * o2
    dy[11] = r10 * o1 - r11 * o0
    dy[12] = r21 * o2 - r22 * o1
    dy[13] = r22 * o0 - r20 * o2
    dy[14] = r20 * o1 - r21 * o0
    dy[15] = x3                                             # Omega'
    dy[16] = x4
    dy[17] = x5
    for i in range(n):
        p = _P0 + _PK * i
        mi, mli, imi, ili, p0, p1, p2 = P[p], P[p + 2], P[p + 3], P[p + 4], P[p + 5], P[p + 6], P[p + 7]
        ili = ili * P[p + 8]                                # a released cable does not turn
        k = 3 * i
        q0, q1, q2 = y[iq + k], y[iq + k + 1], y[iq + k + 2]
        w0, w1, w2 = y[iw + k], y[iw + k + 1], y[iw + k + 2]
        op = o0 * p0 + o1 * p1 + o2 * p2
        h0 = x4 * p2 - x5 * p1 + (o0 * op - p0 * oo)        # Omega' x rho_i + Omega x (Omega x rho_i)
        h1 = x5 * p0 - x3 * p2 + (o1 * op - p1 * oo)
        h2 = x3 * p1 - x4 * p0 + (o2 * op - p2 * oo)
        # rel = (u_i + Delta_xi)/m_i - [a + R (Omega' x rho_i) + R (Omega x (Omega x rho_i))]
        rl0 = (u[k] + d[idx + k]) * imi - x0 - (r00 * h0 + r01 * h1 + r02 * h2)
        rl1 = (u[k + 1] + d[idx + k + 1]) * imi - x1 - (r10 * h0 + r11 * h1 + r12 * h2)
        rl2 = (u[k + 2] + d[idx + k + 2]) * imi - x2 - (r20 * h0 + r21 * h1 + r22 * h2)
        dy[iq + k] = w1 * q2 - w2 * q1                      # q_i' = omega_i x q_i   (5)
        dy[iq + k + 1] = w2 * q0 - w0 * q2
        dy[iq + k + 2] = w0 * q1 - w1 * q0
        dy[iw + k] = (q1 * rl2 - q2 * rl1) * ili            # omega_i' = (1/l_i) q_i x rel   (3)
        dy[iw + k + 1] = (q2 * rl0 - q0 * rl2) * ili
        dy[iw + k + 2] = (q0 * rl1 - q1 * rl0) * ili
        # (T) is UAV i's law dotted with q_i: T_i = m_i q_i . rel + m_i l_i |omega_i|^2
        T[i] = mi * (q0 * rl0 + q1 * rl1 + q2 * rl2) + mli * (w0 * w0 + w1 * w1 + w2 * w2)   # 0 released


@_kernel
def _project(y, n):
    """Project the flat state ``y`` onto SO(3) x (TS^2)^N in place (see ``integrator.py``).

    ``R`` goes to its orthogonal polar factor, the nearest rotation, by Newton-Schulz steps
    ``R <- R (3 I - R^T R) / 2``: each squares the error ``E = R^T R - I`` (``E -> 3/4 E^2 + ...``),
    so one step takes an RK4 step's O(h^5) error to round-off; further steps are taken while
    ``max |E| > 1e-9`` (a state set from outside may be 1e-6 off; at most 30 steps). Then
    ``q_i <- q_i / |q_i|`` and ``omega_i <- omega_i - q_i (q_i . omega_i)``.
    """
    for _ in range(30):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = y[6], y[7], y[8], y[9], y[10], y[11], y[12], y[13], y[14]
        e00 = r00 * r00 + r10 * r10 + r20 * r20 - 1.0       # E = R^T R - I (symmetric)
        e11 = r01 * r01 + r11 * r11 + r21 * r21 - 1.0
        e22 = r02 * r02 + r12 * r12 + r22 * r22 - 1.0
        e01 = r00 * r01 + r10 * r11 + r20 * r21
        e02 = r00 * r02 + r10 * r12 + r20 * r22
        e12 = r01 * r02 + r11 * r12 + r21 * r22
        err = max(abs(e00), abs(e11), abs(e22), abs(e01), abs(e02), abs(e12))
        # R (I - E/2)
        y[6] = r00 - 0.5 * (r00 * e00 + r01 * e01 + r02 * e02)
        y[7] = r01 - 0.5 * (r00 * e01 + r01 * e11 + r02 * e12)
        y[8] = r02 - 0.5 * (r00 * e02 + r01 * e12 + r02 * e22)
        y[9] = r10 - 0.5 * (r10 * e00 + r11 * e01 + r12 * e02)
        y[10] = r11 - 0.5 * (r10 * e01 + r11 * e11 + r12 * e12)
        y[11] = r12 - 0.5 * (r10 * e02 + r11 * e12 + r12 * e22)
        y[12] = r20 - 0.5 * (r20 * e00 + r21 * e01 + r22 * e02)
        y[13] = r21 - 0.5 * (r20 * e01 + r21 * e11 + r22 * e12)
        y[14] = r22 - 0.5 * (r20 * e02 + r21 * e12 + r22 * e22)
        if err <= 1e-9:
            break
    for k in range(18, 18 + 3 * n, 3):
        q0, q1, q2 = y[k], y[k + 1], y[k + 2]
        nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if not nq > 0.0:          # q_i = 0 (a degenerate state): NaN, as numpy's 0/0, no exception
            nq = _NAN
        q0 /= nq
        q1 /= nq
        q2 /= nq
        y[k], y[k + 1], y[k + 2] = q0, q1, q2
        j = k + 3 * n
        w0, w1, w2 = y[j], y[j + 1], y[j + 2]
        qw = q0 * w0 + q1 * w1 + q2 * w2
        y[j], y[j + 1], y[j + 2] = w0 - q0 * qw, w1 - q1 * qw, w2 - q2 * qw


@_kernel
def _rk4_step_at(y, u, d, do, h, P, n, project, ys, K, T, out):
    """One RK4 step of length ``h`` from ``y`` into ``out`` (then projected if ``project``).

    ``d[do:]`` holds the disturbance samples at ``t``, ``t + h/2`` and ``t + h`` one after the
    other; ``ys`` (18 + 6N), ``K`` (4 rows of 18 + 6N: the stage derivatives k1..k4) and ``T``
    (N) are scratch. Returns the smallest tension of the four stages (of the attached cables).
    (One call site of :func:`_derivative` in a loop over the stages keeps numba's compile time
    down.)
    """
    size = 18 + 6 * n
    nd = 6 + 3 * n
    t_min = math.inf
    for st in range(4):
        if st == 0:
            _derivative(y, u, d, do, P, n, K[0], T)                  # k1 = f(t, y)
        else:
            c = h if st == 3 else 0.5 * h                           # y + h/2 k1, y + h/2 k2, y + h k3
            kp = K[st - 1]
            for j in range(size):
                ys[j] = y[j] + c * kp[j]
            _derivative(ys, u, d, do + (st + 1) // 2 * nd, P, n, K[st], T)  # t, t+h/2, t+h/2, t+h
        for i in range(n):
            if T[i] < t_min and P[_P0 + _PK * i + 8] > 0.0:        # released cables do not count
                t_min = T[i]
    k1, k2, k3, k4 = K[0], K[1], K[2], K[3]
    h6 = h / 6.0
    for j in range(size):
        out[j] = y[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
    if project:
        _project(out, n)
    return t_min


@_kernel
def _rk4_step(y, u, d, h, P, n, project, ys, K, T, out):
    """:func:`_rk4_step_at` with the samples at the start of ``d``."""
    return _rk4_step_at(y, u, d, 0, h, P, n, project, ys, K, T, out)


@_kernel
def _rk4_steps(y, u, d, h, P, n, project, steps, ys, K, T, a, b, out):
    """``steps`` RK4 steps of length ``h`` from ``y`` (thrust held) into ``out``: the same
    arithmetic as ``steps`` calls of :func:`_rk4_step`, in one call. ``d`` holds the three
    samples of each step one step after the other; ``a``, ``b`` are scratch states. Returns the
    smallest stage tension over all steps."""
    nd3 = 3 * (6 + 3 * n)
    t_min = math.inf
    src = y
    for j in range(steps):
        dst = out if j == steps - 1 else (a if j % 2 == 0 else b)
        tm = _rk4_step_at(src, u, d, j * nd3, h, P, n, project, ys, K, T, dst)
        if tm < t_min:
            t_min = tm
        src = dst
    return t_min


@_kernel
def _rk4_pieces(y, us, devs, hs, counts, lag, P, n, project, pieces, ys, K, T, a, b, d, out):
    """RK4 steps from ``y`` into ``out`` over ``pieces`` pieces of time: piece ``p`` takes
    ``counts[p]`` steps of ``hs[p]`` with the thrust ``us[p]`` (3N) held and, on the UAVs' forces,
    the deviation ``devs[p] exp(-s / lag)`` at ``s`` seconds into the piece (a first-order lag of
    time constant ``lag`` from the applied force ``us[p] + devs[p]`` at its start; none with
    ``lag`` <= 0); no other disturbance. ``d`` (3 (6 + 3N)) is scratch for one step's samples.
    Returns the smallest stage tension."""
    nd = 6 + 3 * n
    total = 0
    for p in range(pieces):
        total += counts[p]
    for k in range(3 * nd):
        d[k] = 0.0
    t_min = math.inf
    src = y
    j_all = 0
    for p in range(pieces):
        h = hs[p]
        dev = devs[p]
        for j in range(counts[p]):
            if lag > 0.0:
                for st in range(3):         # the samples at the step's start, middle and end
                    w = math.exp(-(j * h + 0.5 * st * h) / lag)
                    for k in range(3 * n):
                        d[st * nd + 6 + k] = dev[k] * w
            dst = out if j_all == total - 1 else (a if j_all % 2 == 0 else b)
            tm = _rk4_step_at(src, us[p], d, 0, h, P, n, project, ys, K, T, dst)
            if tm < t_min:
                t_min = tm
            src = dst
            j_all += 1
    return t_min


@_kernel
def _kinematics(y, P, n, out):
    """Where the cables end, at the flat state ``y``: writes ``out[0:3N]`` = the attachment points
    ``x_L + R rho_i``, ``out[3N:6N]`` = the UAV positions ``x_i = x_L + R rho_i + l_i q_i`` and
    ``out[6N:9N]`` = their velocities ``v_i = v_L + R (Omega x rho_i) + l_i omega_i x q_i``
    (each [m] or [m/s]; world)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = y[6], y[7], y[8], y[9], y[10], y[11], y[12], y[13], y[14]
    o0, o1, o2 = y[15], y[16], y[17]
    iq = 18
    iw = 18 + 3 * n
    for i in range(n):
        p = _P0 + _PK * i
        li, p0, p1, p2 = P[p + 1], P[p + 5], P[p + 6], P[p + 7]
        k = 3 * i
        q0, q1, q2 = y[iq + k], y[iq + k + 1], y[iq + k + 2]
        w0, w1, w2 = y[iw + k], y[iw + k + 1], y[iw + k + 2]
        a0 = y[0] + (r00 * p0 + r01 * p1 + r02 * p2)
        a1 = y[1] + (r10 * p0 + r11 * p1 + r12 * p2)
        a2 = y[2] + (r20 * p0 + r21 * p1 + r22 * p2)
        out[k], out[k + 1], out[k + 2] = a0, a1, a2
        j = 3 * n + k
        out[j], out[j + 1], out[j + 2] = a0 + li * q0, a1 + li * q1, a2 + li * q2
        c0 = o1 * p2 - o2 * p1                              # Omega x rho_i
        c1 = o2 * p0 - o0 * p2
        c2 = o0 * p1 - o1 * p0
        j = 6 * n + k
        out[j] = y[3] + (r00 * c0 + r01 * c1 + r02 * c2) + li * (w1 * q2 - w2 * q1)
        out[j + 1] = y[4] + (r10 * c0 + r11 * c1 + r12 * c2) + li * (w2 * q0 - w0 * q2)
        out[j + 2] = y[5] + (r20 * c0 + r21 * c1 + r22 * c2) + li * (w0 * q1 - w1 * q0)


@_kernel
def _observe(y, u, d, P, n, dy, T, out, o_att, o_tension, o_slack, o_status):
    """The plant's part of one observation row (``cbf_transport_common.observation``): the flat
    state ``y`` (its first 18 + 6N entries), the attachment points, UAV positions and velocities
    (:func:`_kinematics`) from ``o_att``, the tensions under the thrust ``u`` and the disturbance
    sample ``d`` (:func:`_derivative`) at ``o_tension``, slack (1 for an attached cable with
    tension <= 0) at ``o_slack`` and the status (``states.ACTIVE``, ``RELEASED``) at ``o_status``."""
    for j in range(18 + 6 * n):
        out[j] = y[j]
    _kinematics(y, P, n, out[o_att:o_att + 9 * n])
    _derivative(y, u, d, 0, P, n, dy, T)
    for i in range(n):
        attached = P[_P0 + _PK * i + 8] > 0.0
        out[o_tension + i] = T[i]
        out[o_slack + i] = 1.0 if (T[i] <= 0.0 and attached) else 0.0
        out[o_status + i] = ACTIVE if attached else RELEASED


# --- conversions between the public arrays and the kernels' flat buffers -----------------------
def _flat(*parts) -> np.ndarray | list:
    """The arrays ``parts`` (any shapes) as one flat buffer of the kernels' kind, for reading
    (with one float64 C-contiguous part under ``JIT``, a view of it, else a new buffer)."""
    if len(parts) == 1:
        a = np.ascontiguousarray(parts[0], dtype=np.float64).reshape(-1)
    else:
        try:       # the usual case: float64 arrays
            a = np.concatenate([p.reshape(-1) for p in parts], dtype=np.float64)
        except AttributeError:
            a = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1) for p in parts])
    return a if JIT else a.tolist()


def _from_list(values: list) -> np.ndarray | list:
    """A flat list of floats as a buffer of the kernels' kind, for reading."""
    return np.fromiter(values, np.float64, len(values)) if JIT else values


def _buffer(size: int, rows: int = 0) -> np.ndarray | list:
    """A scratch buffer of the kernels' kind: ``size`` zeros, or ``rows`` rows of them."""
    if rows:
        return np.zeros((rows, size)) if JIT else [[0.0] * size for _ in range(rows)]
    return np.zeros(size) if JIT else [0.0] * size
