"""The UAV controller's step in compiled scalar code: eqs. (10)-(11), (18)-(24) with the filtered
differentiator of q^d, the CBF rows (eq. 35 and the tilt barrier), the safety filter's cheap
cases, eq. (27) and the safe hold. What each step computes and why is in ``uav_controller.py``
(the steps 1-9 referred to below), ``cbf.py`` (the rows) and ``estimators.py`` (eq. 27); this
file is their only implementation, called by those modules and by ``UavController``.

Compiled by numba (``jit.kernel``; ``CBF_CONTROL_JIT=0`` runs it interpreted). 3-vectors are
tuples of floats inside the kernels; the buffers are flat float64 (and int64) arrays:

* ``P`` -- the constants of one UAV (``P_*`` offsets; ``UavController._constants``);
* ``buf`` -- its float state and scratch (``B_*``): ``Delta-bar_xi`` used at this step and the
  held q^d (``B_ST``, 6), the q^d differentiator (``B_DS``: z, z', z'', the last input; 12), rows
  0-2 of the differentiator's transition matrix over the interval ``buf[B_PHI_DT]`` [ns]
  (``B_PHI``: 3 x 5, row-major; ``QdDifferentiator``), the intermediate values (``B_WORK``, below);
  ``ibuf`` (int64) -- whether the estimate has a last stamp and that stamp [ns] (0, 1), whether
  the differentiator has run and its last stamp (2, 3);
* ``obs`` -- the team observation (``cbf_transport_common.observation``): R_L at 6:15
  (row-major), Omega_L at 15:18, q_i at 18 + 3i, omega_i at 18 + 3N + 3i;
* ``cmd`` -- the allocator's command to this UAV (``C_*``: mu^d, x_L'', Omega_L', e_x, e_v, e_R,
  e_Omega, hold), as ``allocator_kernels`` writes it;
* ``work`` (``buf[B_WORK:]``) -- intermediate values (``W_*``): the nominal u~ and u~*, u_known, q^d, omega^d,
  omega^d', e_q, e_omega, a_i, the row, the box, Delta-bar used, the QP's outcome;
* ``out`` -- the step's result (``O_*``): u_i, the next estimate, the CBF flag, h, h', the row's
  margin, the relaxation, the SafetyStatus.QP_* status, the QP's wall time, |u~* - u~_nom|.
"""

from __future__ import annotations

import math

from cbf_transport_common.states import SafetyStatus

from .jit import inline, kernel

# P: constants of one UAV
P_M, P_L, P_ML, P_RHO, P_G, P_ML_PAYLOAD, P_COS, P_SIN, P_KQ, P_KW = 0, 1, 2, 3, 6, 7, 8, 9, 10, 11
P_CBF, P_TILT, P_ALPHA, P_BETA, P_TAU, P_GAMMA, P_DELTA, P_TIGHT = 12, 13, 14, 15, 16, 17, 18, 19
P_LIMITS, P_UMIN, P_UMAX, P_SKIP = 20, 21, 24, 27
P_EST, P_GAMMA_XI, P_CX, P_CR, P_CQ, P_EST_MAX, P_HOLD_ON_CONSTRAINT, P_USAFE = 28, 29, 30, 31, 32, 33, 34, 35
# the robust margin (margins.py): on, eps_q, eps_omega, eps_a, hold + latency, tension bound, force rate
P_MR, P_EPSQ, P_EPSW, P_EPSA, P_TH, P_TMAX, P_FRATE = 38, 39, 40, 41, 42, 43, 44
P_SIZE = 45
# cmd: the allocator's command
C_MU, C_XDD, C_OMD, C_EX, C_EV, C_ER, C_EW, C_HOLD, C_SIZE = 0, 3, 6, 9, 12, 15, 18, 21, 22
# work
W_UN, W_UT, W_UK, W_QD, W_WD, W_WDD, W_EQ, W_EW, W_AI, W_A = 0, 3, 6, 9, 12, 15, 18, 21, 24, 27
W_B0, W_BND, W_B, W_LO, W_HI, W_DUSED, W_SLACK, W_STATUS, W_TSOLVE, W_SIZE = 30, 31, 32, 33, 36, 39, 42, 43, 44, 45
# out
O_U, O_D, O_ACTIVE, O_H, O_HDOT, O_MARGIN, O_SLACK, O_STATUS, O_TSOLVE, O_CORR, O_SIZE = (
    0, 3, 6, 7, 8, 9, 10, 11, 12, 13, 14)
# buf: state and scratch of one UAV
B_ST, B_DS, B_PHI, B_PHI_DT, B_WORK = 0, 6, 18, 33, 34
B_SIZE = B_WORK + W_SIZE
# return codes of uav_begin
DONE, NEEDS_QP, NEEDS_PHI = 0, 1, 2

_SOLVED = SafetyStatus.QP_SOLVED
_DISABLED = SafetyStatus.QP_DISABLED
_SAFE_HOLD = SafetyStatus.QP_SAFE_HOLD


@inline
def cross(a, b):
    """``a x b`` of two 3-tuples."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@inline
def dot(a, b):
    """``a . b`` of two 3-tuples (summed left to right)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@inline
def _vec(buf, k):
    return (buf[k], buf[k + 1], buf[k + 2])


@inline
def _put(buf, k, v):
    buf[k] = v[0]
    buf[k + 1] = v[1]
    buf[k + 2] = v[2]


# --- the CBF rows (cbf.py) ----------------------------------------------------------------------
@kernel
def hocbf_row(q, omega, m, l, alpha, beta, cos_theta_c, delta, tight):
    """The HOCBF row of eq. (35), ``a . u~ <= b0 - bnd``: returns ``(a, b0, bnd)`` (``a`` a 3-tuple);
    ``tight`` selects the tight bound (else the paper's, eq. 34)."""
    qx, qy, qz = q
    wx, wy, wz = omega
    ml = m * l
    a = (qx * qz / ml, qy * qz / ml, (qz * qz - 1.0) / ml)
    h = qz - cos_theta_c
    hd = wx * qy - wy * qx
    # e3 . hat(omega)^2 q = w_z (omega . q) - q_z |omega|^2
    w2q_z = wz * (wx * qx + wy * qy + wz * qz) - qz * (wx * wx + wy * wy + wz * wz)
    b0 = w2q_z + (alpha + beta) * hd + alpha * beta * h
    if tight:
        bnd = math.sqrt(max(1.0 - qz * qz, 0.0)) * delta / ml
    else:
        bnd = 2.0 * delta / ml
    return a, b0, bnd


@kernel
def tilt_row(q, omega, m, l, tau, gamma, sin_theta_c, delta, tight):
    """The tilt barrier's row ``a . u~ <= b0 - bnd`` (``B' + gamma B = b0 - a . (u~ + Delta)``):
    returns ``(a, b0, bnd)``; ``tight`` selects ``|a| delta`` (else the eq.-34-style bound)."""
    qx, qy, qz = q
    wx, wy, wz = omega
    ml = m * l
    rdx = wy * qz - wz * qy                     # r' = [omega x q]_xy
    rdy = wz * qx - wx * qz
    px, py = qx + tau * rdx, qy + tau * rdy
    qp = qx * px + qy * py                      # q . [p; 0]
    k = 2.0 * tau / ml
    a = ((px - qx * qp) * k, (py - qy * qp) * k, -qz * qp * k)
    wq = wx * qx + wy * qy + wz * qz
    ww = wx * wx + wy * wy + wz * wz
    w2qx, w2qy = wx * wq - qx * ww, wy * wq - qy * ww     # [hat(omega)^2 q]_xy
    b0 = (-2.0 * (px * rdx + py * rdy) - 2.0 * tau * (px * w2qx + py * w2qy)
          + gamma * (sin_theta_c * sin_theta_c - px * px - py * py))
    if tight:
        bnd = math.sqrt(dot(a, a)) * delta
    else:
        bnd = 2.0 * k * math.hypot(px, py) * delta
    return a, b0, bnd


# --- eq. (27) (estimators.py) -------------------------------------------------------------------
@kernel
def rate_xi(gamma, m_L, m_i, l_i, q, R0, R1, R2, rho, e_x, e_v, e_R, e_Omega, e_q, e_omega, c_x, c_R, c_q):
    """Eq. (27) [N/s; world] from 3-tuples (``R0..R2`` the rows of R_L)."""
    t = cross(rho, (e_Omega[0] + c_R * e_R[0], e_Omega[1] + c_R * e_R[1], e_Omega[2] + c_R * e_R[2]))
    lin = ((e_v[0] + c_x * e_x[0]) / m_L - dot(R0, t), (e_v[1] + c_x * e_x[1]) / m_L - dot(R1, t),
           (e_v[2] + c_x * e_x[2]) / m_L - dot(R2, t))
    ql = gamma * dot(q, lin)
    r2 = cross(q, (e_omega[0] + c_q * e_q[0], e_omega[1] + c_q * e_q[1], e_omega[2] + c_q * e_q[2]))
    k2 = gamma / (m_i * l_i)
    return (q[0] * ql - r2[0] * k2, q[1] * ql - r2[1] * k2, q[2] * ql - r2[2] * k2)


# --- the q^d differentiator (uav_controller.QdDifferentiator) -----------------------------------
@kernel
def qd_advance(ds, dsi, stamp, u, phi):
    """Advance the differentiator to ``stamp`` [ns] with the input ramping to ``u`` (3-tuple);
    ``phi`` is the transition over ``stamp - dsi[1]`` (used only when that is in (0, 1 s]).
    The first call, or a gap of more than 1 s, restarts it at ``z = u``, ``z' = z'' = 0``."""
    if dsi[0] == 0 or stamp - dsi[1] > 1_000_000_000:
        for j in range(3):
            ds[j] = u[j]
            ds[3 + j] = 0.0
            ds[6 + j] = 0.0
    elif stamp > dsi[1]:
        dt = (stamp - dsi[1]) * 1e-9
        for j in range(3):
            s0, s1, s2, s3 = ds[j], ds[3 + j], ds[6 + j], ds[9 + j]
            s4 = (u[j] - s3) / dt
            ds[j] = phi[0] * s0 + phi[1] * s1 + phi[2] * s2 + phi[3] * s3 + phi[4] * s4
            ds[3 + j] = phi[5] * s0 + phi[6] * s1 + phi[7] * s2 + phi[8] * s3 + phi[9] * s4
            ds[6 + j] = phi[10] * s0 + phi[11] * s1 + phi[12] * s2 + phi[13] * s3 + phi[14] * s4
    ds[9], ds[10], ds[11] = u[0], u[1], u[2]
    dsi[0] = 1
    dsi[1] = stamp


# --- the step -------------------------------------------------------------------------------------
@kernel
def _safe_hold(P, st, q, om, out):
    """The safe hold input (this UAV's hover share, vertical, within the limits), the estimate
    kept; h and h' from the cable state when finite (-2 and 0 otherwise)."""
    h = q[2] - P[P_COS]
    hd = om[0] * q[1] - om[1] * q[0]
    for j in range(3):
        out[O_U + j] = P[P_USAFE + j]
        out[O_D + j] = st[j]
    out[O_ACTIVE] = 1.0
    out[O_H] = h if math.isfinite(h) else -2.0
    out[O_HDOT] = hd if math.isfinite(hd) else 0.0
    out[O_MARGIN] = 0.0
    out[O_SLACK] = 0.0
    out[O_STATUS] = _SAFE_HOLD
    out[O_TSOLVE] = 0.0
    out[O_CORR] = 0.0


@kernel
def robust_margin(q, w, U, P, tilt, tension_cmd, a_norm, bnd):
    """The row's margin M (``cbf.robust_margin``, the reference this equals; docs/paper/
    measurement_robust_cbf.md eqs. MR and SD) for the estimate ``(q, w)``, a bound ``U`` [N] of
    |u~|, the row's ``|a|`` and disturbance term ``bnd``, ``tension_cmd`` = |q . mu^d - m l |w|^2|."""
    eq, ew, ea = P[P_EPSQ], P[P_EPSW], P[P_EPSA]
    m, ml = P[P_M], P[P_ML]
    tau, gamma, delta = P[P_TAU], P[P_GAMMA], P[P_DELTA]
    ab = P[P_ALPHA] + P[P_BETA]
    W = math.sqrt(dot(w, w))
    s = cross(w, q)
    wq, ww = dot(w, q), dot(w, w)
    g0, g1 = w[0] * wq - q[0] * ww, w[1] * wq - q[1] * ww
    e_s = ew + W * eq
    e_g = (W + ew) ** 2 * eq + (2.0 * W + ew) * ew
    eps_f = tension_cmd * eq + m * ea
    pn = 0.0
    e_p = eq + tau * e_s
    if tilt:
        pn = math.hypot(q[0] + tau * s[0], q[1] + tau * s[1])
        d_b = (2.0 * (pn * e_s + e_p * math.hypot(s[0], s[1]) + e_p * e_s)
               + 2.0 * tau * (pn * e_g + e_p * math.hypot(g0, g1) + e_p * e_g)
               + gamma * (2.0 * pn * e_p + e_p * e_p))
        d_a = 2.0 * tau / ml * (e_p + eq * pn)
        a_term = a_norm + d_a
    else:
        d_b = e_g + ab * e_s + P[P_ALPHA] * P[P_BETA] * eq
        d_a = eq / ml
        a_term = min(a_norm + d_a, 1.0 / ml)
    m_mr = max(0.0, d_b + d_a * U + a_term * (delta + eps_f) - bnd)
    th = P[P_TH]
    if th <= 0.0:
        return m_mr
    # the least fixed point (W, P) of the bounds of |omega| and of the perpendicular force on the hold
    t_max, f_rate = P[P_TMAX], P[P_FRATE]
    w0, p0 = W + ew, U + delta + eps_f
    wm, pm = w0, p0
    settled = False
    for _ in range(200):
        w_n = w0 + th * pm / ml
        p_n = p0 + th * (wm * (t_max + ml * wm * wm + pm) + f_rate)
        if not (w_n < 1e6 and p_n < 1e9):
            break
        if abs(w_n - wm) <= 1e-13 * (1.0 + w_n) and abs(p_n - pm) <= 1e-13 * (1.0 + p_n):
            wm, pm, settled = w_n, p_n, True
            break
        wm, pm = w_n, p_n
    if not settled:
        return math.inf
    q2 = math.sqrt((pm / ml) ** 2 + wm ** 4)
    q3 = (wm * (t_max + ml * wm * wm + 3.0 * pm) + f_rate) / ml + wm ** 3
    if tilt:
        p1 = wm + tau * q2
        p2 = q2 + tau * q3
        pp = pn + e_p + th * p1
        phi1 = 2.0 * p1 * p1 + 2.0 * pp * p2 + 2.0 * gamma * pp * p1
    else:
        phi1 = q3 + ab * q2 + P[P_ALPHA] * P[P_BETA] * wm
    return m_mr + th * phi1


#: the largest margin the row takes (a larger one, or an unbounded one, is the row's relaxation's)
MARGIN_CAP = 1e3


@kernel
def certified_margin(q, w, un, a, b, bnd, tension_cmd, P, tilt):
    """The margin of the row ``a . u~ <= b`` at the nominal input ``un``, with the bound U of |u~| it
    assumes certified for the projection of ``un`` onto the tightened row (section 5 of the doc:
    ``U <- |un| + max(0, a . un - (b - M(U))) / |a|``, three rounds from ``U = |un|``)."""
    a_norm = math.sqrt(dot(a, a))
    un_norm = math.sqrt(dot(un, un))
    U = un_norm
    M = 0.0
    for _ in range(3):
        M = robust_margin(q, w, U, P, tilt, tension_cmd, a_norm, bnd)
        if not M < MARGIN_CAP:
            return MARGIN_CAP
        if a_norm <= 0.0:
            break
        U = un_norm + max(0.0, dot(a, un) - (b - M)) / a_norm
    if a_norm > 0.0:
        M = robust_margin(q, w, U, P, tilt, tension_cmd, a_norm, bnd)
    return M if M < MARGIN_CAP else MARGIN_CAP       # an unbounded (or NaN) margin is capped too


@kernel
def uav_begin(P, buf, ibuf, obs, n, i, cmd, stamp, out):
    """Steps 1-7 of UAV ``i`` (0-based) of ``n`` at ``stamp`` [ns]. Returns DONE when the step is
    complete (``out`` written: safe hold, CBF off, or the nominal input inside the row and the
    box), NEEDS_QP when the QP must be solved on the work area's nominal input, row and box (then
    :func:`uav_end` completes the step from ``W_UT``, ``W_SLACK``, ``W_STATUS``, ``W_TSOLVE``), and
    NEEDS_PHI, with nothing changed, when the differentiator's transition over this interval is
    not in ``buf`` (the caller puts it there and calls again)."""
    st, ds, phi, work = buf[B_ST:B_DS], buf[B_DS:B_PHI], buf[B_PHI:B_PHI_DT], buf[B_WORK:]
    kq, kw = 18 + 3 * i, 18 + 3 * n + 3 * i
    q, om = _vec(obs, kq), _vec(obs, kw)
    R0, R1, R2, Om = _vec(obs, 6), _vec(obs, 9), _vec(obs, 12), _vec(obs, 15)
    mu_d, xdd, Omd = _vec(cmd, C_MU), _vec(cmd, C_XDD), _vec(cmd, C_OMD)
    total = 0.0
    for k in range(3):
        total += q[k] + om[k] + R0[k] + R1[k] + R2[k] + Om[k]
    for k in range(C_HOLD):
        total += cmd[k]
    if not math.isfinite(total):
        _safe_hold(P, st, q, om, out)
        return DONE
    dt = stamp - ibuf[3]
    if ibuf[2] != 0 and 0 < dt <= 1_000_000_000 and dt != buf[B_PHI_DT]:
        return NEEDS_PHI
    m, ml, g = P[P_M], P[P_ML], P[P_G]
    # 1-2: a_i, mu_i, u_par (eqs. 10, 18, 11)
    rho = _vec(P, P_RHO)
    w1 = cross(Om, rho)
    w2v = cross(Om, w1)
    w3 = cross(rho, Omd)
    v = (w2v[0] - w3[0], w2v[1] - w3[1], w2v[2] - w3[2])
    a_i = (xdd[0] + dot(R0, v), xdd[1] + dot(R1, v), xdd[2] + g + dot(R2, v))
    qmu = dot(q, mu_d)
    qa = dot(q, a_i)
    ww = dot(om, om)
    cpar = qmu - ml * ww + m * qa
    # u_known = u_par + u_ff = q (qmu - m l |w|^2 + m qa) + m (a_i - q qa)
    uk = (q[0] * cpar + m * (a_i[0] - q[0] * qa), q[1] * cpar + m * (a_i[1] - q[1] * qa),
          q[2] * cpar + m * (a_i[2] - q[2] * qa))
    # 3-5: q^d and its derivatives
    nmu = math.sqrt(dot(mu_d, mu_d))
    if nmu > 1e-6:
        _put(st, 3, (mu_d[0] / nmu, mu_d[1] / nmu, mu_d[2] / nmu))
    qd = _vec(st, 3)
    qd_advance(ds, ibuf[2:4], stamp, qd, phi)
    w_d = cross(qd, _vec(ds, 3))
    w_d_dot = cross(qd, _vec(ds, 6))
    # 6: errors and the nominal input (eq. 23)
    e_q = cross(qd, q)
    qwd = dot(q, w_d)
    e_w = (om[0] - (w_d[0] - q[0] * qwd), om[1] - (w_d[1] - q[1] * qwd), om[2] - (w_d[2] - q[2] * qwd))
    q_dot = cross(om, q)
    qwdd = dot(q, w_d_dot)
    kq_, kw_ = P[P_KQ], P[P_KW]
    X = (-kq_ * e_q[0] - kw_ * e_w[0] - qwd * q_dot[0] + (w_d_dot[0] - q[0] * qwdd),
         -kq_ * e_q[1] - kw_ * e_w[1] - qwd * q_dot[1] + (w_d_dot[1] - q[1] * qwdd),
         -kq_ * e_q[2] - kw_ * e_w[2] - qwd * q_dot[2] + (w_d_dot[2] - q[2] * qwdd))
    qX = cross(q, X)
    D = _vec(st, 0)
    qD = dot(q, D)
    un = (-ml * qX[0] - (D[0] - q[0] * qD), -ml * qX[1] - (D[1] - q[1] * qD), -ml * qX[2] - (D[2] - q[2] * qD))
    # 7: the row and the box
    if P[P_TILT] != 0.0 and q[2] > 0.0:
        a, b0, bnd = tilt_row(q, om, m, P[P_L], P[P_TAU], P[P_GAMMA], P[P_SIN], P[P_DELTA], P[P_TIGHT] != 0.0)
    else:
        a, b0, bnd = hocbf_row(q, om, m, P[P_L], P[P_ALPHA], P[P_BETA], P[P_COS], P[P_DELTA], P[P_TIGHT] != 0.0)
    b = b0 - bnd
    if P[P_MR] != 0.0 and P[P_CBF] != 0.0:
        b -= certified_margin(q, om, un, a, b, bnd, abs(qmu - ml * ww), P, P[P_TILT] != 0.0 and q[2] > 0.0)
    limits = P[P_LIMITS] != 0.0
    inside = dot(a, un) <= b
    for j in range(3):
        lo = P[P_UMIN + j] - uk[j]
        hi = P[P_UMAX + j] - uk[j]
        work[W_LO + j] = lo
        work[W_HI + j] = hi
        if limits and not (lo <= un[j] <= hi):
            inside = False
    _put(work, W_UN, un)
    _put(work, W_UK, uk)
    _put(work, W_QD, qd)
    _put(work, W_WD, w_d)
    _put(work, W_WDD, w_d_dot)
    _put(work, W_EQ, e_q)
    _put(work, W_EW, e_w)
    _put(work, W_AI, a_i)
    _put(work, W_A, a)
    _put(work, W_DUSED, D)
    work[W_B0] = b0
    work[W_BND] = bnd
    work[W_B] = b
    work[W_SLACK] = 0.0
    work[W_TSOLVE] = 0.0
    if P[P_CBF] != 0.0:
        if not (inside and P[P_SKIP] != 0.0):
            return NEEDS_QP
        _put(work, W_UT, un)
        work[W_STATUS] = _SOLVED
    else:
        for j in range(3):
            x = un[j]
            if limits:
                if x < work[W_LO + j]:
                    x = work[W_LO + j]
                if x > work[W_HI + j]:
                    x = work[W_HI + j]
            work[W_UT + j] = x
        work[W_STATUS] = _DISABLED
    uav_end(P, buf, ibuf, obs, n, i, cmd, stamp, out)
    return DONE


@kernel
def uav_end(P, buf, ibuf, obs, n, i, cmd, stamp, out):
    """Steps 8-9 from the work area (the filtered input u~* and the QP's outcome): u_i (eq. 37),
    the estimate of the next step (eq. 27, clamped), h, h' and the row's margin, into ``out``."""
    st, sti, work = buf[B_ST:B_DS], ibuf[0:2], buf[B_WORK:]
    kq, kw = 18 + 3 * i, 18 + 3 * n + 3 * i
    q, om = _vec(obs, kq), _vec(obs, kw)
    un, ut, uk = _vec(work, W_UN), _vec(work, W_UT), _vec(work, W_UK)
    u = (uk[0] + ut[0], uk[1] + ut[1], uk[2] + ut[2])
    if not math.isfinite(u[0] + u[1] + u[2]):
        _safe_hold(P, st, q, om, out)
        return
    dx, dy, dz = ut[0] - un[0], ut[1] - un[1], ut[2] - un[2]
    corr = math.sqrt(dx * dx + dy * dy + dz * dz)
    active = corr > 1e-9
    # 9: eq. (27) -- the estimate of the next step
    D = _vec(st, 0)
    D_next = D
    has, last = sti[0] != 0, sti[1]
    h_est = (stamp - last) * 1e-9 if has and stamp > last else 0.0
    if not has or stamp > last:
        sti[0] = 1
        sti[1] = stamp
    hold = cmd[C_HOLD] != 0.0 or (P[P_HOLD_ON_CONSTRAINT] != 0.0 and active)
    if P[P_EST] != 0.0 and h_est > 0.0 and not hold:
        r = rate_xi(P[P_GAMMA_XI], P[P_ML_PAYLOAD], P[P_M], P[P_L], q, _vec(obs, 6), _vec(obs, 9), _vec(obs, 12),
                    _vec(P, P_RHO), _vec(cmd, C_EX), _vec(cmd, C_EV), _vec(cmd, C_ER), _vec(cmd, C_EW),
                    _vec(work, W_EQ), _vec(work, W_EW), P[P_CX], P[P_CR], P[P_CQ])
        Dn = (D[0] + h_est * r[0], D[1] + h_est * r[1], D[2] + h_est * r[2])
        nD = math.sqrt(dot(Dn, Dn))
        est_max = P[P_EST_MAX]
        if nD > est_max:
            Dn = (Dn[0] * (est_max / nD), Dn[1] * (est_max / nD), Dn[2] * (est_max / nD))
        if math.isfinite(nD):
            D_next = Dn
    _put(st, 0, D_next)
    _put(out, O_U, u)
    _put(out, O_D, D_next)
    out[O_ACTIVE] = 1.0 if active else 0.0
    out[O_H] = q[2] - P[P_COS]
    out[O_HDOT] = om[0] * q[1] - om[1] * q[0]
    out[O_MARGIN] = work[W_B] - dot(_vec(work, W_A), ut)
    out[O_SLACK] = work[W_SLACK]
    out[O_STATUS] = work[W_STATUS]
    out[O_TSOLVE] = work[W_TSOLVE]
    out[O_CORR] = corr


@kernel
def uav_team_begin(P, buf, ibuf, obs, n, cmds, stamp, outs, codes):
    """:func:`uav_begin` of every UAV of the team (row i of ``P``, ``buf``, ``ibuf``, ``cmds``,
    ``outs``), each code in ``codes``; returns the bit mask of the UAVs whose code is not DONE."""
    mask = 0
    for i in range(n):
        c = uav_begin(P[i], buf[i], ibuf[i], obs, n, i, cmds[i], stamp, outs[i])
        codes[i] = c
        if c != DONE:
            mask |= 1 << i
    return mask
