"""The allocator's step in compiled scalar code: eqs. (12)-(13) with the bounded PD, the
minimum-norm split (eq. 17), the predicted payload accelerations, the anti-windup flag and the
payload estimators (eqs. 25-26). What each computes and why is in ``allocator.py`` (steps 1-6),
``payload_controller.py`` (eqs. 12-13), ``allocation.py`` (eq. 17) and ``estimators.py``
(eqs. 25-26); this file is their only implementation, called by those modules.

Compiled by numba (``jit.kernel``; ``CBF_CONTROL_JIT=0`` runs it interpreted). 3-vectors are
tuples of floats inside the kernels; the buffers are flat float64 (and int64) arrays:

* ``PA`` -- the constants (``A_*``; ``Allocator._constants``); ``rho`` -- the N attachment points
  (3N, body);
* ``obs`` -- the team observation of N UAVs (``cbf_transport_common.observation``): x_L 0:3,
  v_L 3:6, R_L 6:15 (row-major), Omega_L 15:18, q_i at 18 + 3i, omega_i at 18 + 3N + 3i, the
  tensions at ``ot``, the cable statuses (``states.ACTIVE`` ...) at ``ostat``;
* ``fb`` -- what the plant applied of each UAV's last command ((N, ``F_SIZE``): a command was
  applied, its Delta-bar_xi, its CBF flag); ``active`` -- 1 for the UAVs the split is over;
* ``ref`` -- the reference (``R_*``: x^d, v^d, a^d, R^d row-major, Omega^d, Omega^d'); it is the
  first ``R_SIZE`` entries of ``aout``, the allocator's status (``S_*``);
* ``work`` -- intermediate values (``K_*``): Delta-bar_xi^par, the errors, the wrench left for
  the split, the split's mu^d; ``xl``/``rl`` -- the payload estimates Delta-bar_xL,
  Delta-bar_RL with their stamps ``xli``/``rli`` (``estimators.EulerEstimate``);
* ``cmds`` -- one command row per UAV ((N, ``C_SIZE``), ``uav_kernels.C_*``: mu_i^d, x_L'', Omega_L', e_x, e_v,
  e_R, e_Omega, hold).
"""

from __future__ import annotations

import math

from cbf_transport_common.states import ACTIVE

from .jit import inline, kernel

# PA: constants
A_ML, A_G, A_J, A_JINV, A_KX, A_KV, A_KR, A_KW = 0, 1, 2, 11, 20, 21, 22, 23
A_LIMITS, A_APPROACH, A_VMAX, A_MINFRAC, A_CAP = 24, 25, 26, 27, 28
A_EST, A_GXL, A_GRL, A_CX, A_CR, A_MAXXL, A_MAXRL, A_HOLD_ON_CONSTRAINT, A_SIZE = 29, 30, 31, 32, 33, 34, 35, 36, 37
# the reference (the first entries of the status row)
R_X, R_V, R_A, R_R, R_W, R_WD, R_SIZE = 0, 3, 6, 9, 18, 21, 24
# aout: the status row
S_F, S_M, S_RESIDUAL, S_SPLIT, S_SPLIT_TIME, S_DXL, S_DRL, S_HELD, S_LIMITED, S_SIZE = (
    24, 27, 30, 31, 32, 33, 36, 39, 40, 41)
# fb: per UAV
F_VALID, F_D, F_ACTIVE, F_SIZE = 0, 1, 4, 5
# work: K_DPAR (3N) follows the fixed part
K_EX, K_EV, K_ER, K_EW, K_FREST, K_MREST, K_DPAR = 0, 3, 6, 9, 12, 15, 18
# cmds: per UAV (the layout of uav_kernels.C_*)
C_MU, C_XDD, C_OMD, C_EX, C_HOLD, C_SIZE = 0, 3, 6, 9, 21, 22
# alloc_begin's return codes
OK, NOT_FINITE, CABLE_LOST = 0, 1, 2


def work_size(n: int) -> int:
    """Entries of ``work`` for N UAVs (the split's mu^d at ``K_DPAR + 3N``)."""
    return K_DPAR + 6 * n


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


@inline
def _mat(buf, k):
    """The 3 x 3 matrix at ``buf[k:k + 9]`` (row-major) as its three rows."""
    return _vec(buf, k), _vec(buf, k + 3), _vec(buf, k + 6)


@inline
def _mv(M, v):
    """``M v`` (M given by rows)."""
    return (dot(M[0], v), dot(M[1], v), dot(M[2], v))


@inline
def _mtv(M, v):
    """``M^T v`` (M given by rows)."""
    return (M[0][0] * v[0] + M[1][0] * v[1] + M[2][0] * v[2], M[0][1] * v[0] + M[1][1] * v[1] + M[2][1] * v[2],
            M[0][2] * v[0] + M[1][2] * v[1] + M[2][2] * v[2])


# --- eqs. (12)-(13) (payload_controller.py) --------------------------------------------------------
@kernel
def attitude_errors(R, Omega, Rd, Omega_d, Omega_d_dot):
    """``e_R = ((R^d)^T R - R^T R^d)^vee / 2``, ``e_Omega = Omega - Omega_b^d``, ``Omega_b^d =
    R^T R^d Omega^d``, ``Omega_b^d' = R^T R^d Omega^d'`` (matrices by rows, body frame)."""
    c0, c1, c2 = _mtv(R, (Rd[0][0], Rd[1][0], Rd[2][0])), _mtv(R, (Rd[0][1], Rd[1][1], Rd[2][1])), \
        _mtv(R, (Rd[0][2], Rd[1][2], Rd[2][2]))                      # columns of A = R^T R^d
    A = ((c0[0], c1[0], c2[0]), (c0[1], c1[1], c2[1]), (c0[2], c1[2], c2[2]))
    e_R = (0.5 * (A[1][2] - A[2][1]), 0.5 * (A[2][0] - A[0][2]), 0.5 * (A[0][1] - A[1][0]))
    wd = _mv(A, Omega_d)
    return e_R, (Omega[0] - wd[0], Omega[1] - wd[1], Omega[2] - wd[2]), wd, _mv(A, Omega_d_dot)


@kernel
def pd_feedback(PA, e_x, e_v, a_d):
    """The PD part of eq. (12) per unit mass [m/s^2], ``-k_x e_x - k_v e_v``, or its bounded form
    (``params.PayloadLimits``); returns ``(a, limited)``, ``limited`` when the bound changed it."""
    kx, kv = PA[A_KX], PA[A_KV]
    if PA[A_LIMITS] == 0.0:
        return (-kx * e_x[0] - kv * e_v[0], -kx * e_x[1] - kv * e_v[1], -kx * e_x[2] - kv * e_v[2]), False
    limited = False
    # desired approach velocity -y(e_x): linear (k_x / k_v) e_x near the reference, the
    # braking curve sqrt(2 A (|e| - d/2)) beyond d = A / (k_x / k_v)^2, at most V
    A, V = PA[A_APPROACH], PA[A_VMAX]
    pg = kx / kv
    ne = math.sqrt(dot(e_x, e_x))
    d_lin = A / (pg * pg)
    if ne > d_lin:
        speed = math.sqrt(2.0 * A * (ne - 0.5 * d_lin))
        c = (V if V < speed else speed) / ne
        y = (e_x[0] * c, e_x[1] * c, e_x[2] * c)
        limited = True
    else:
        y = (e_x[0] * pg, e_x[1] * pg, e_x[2] * pg)
        if pg * ne > V:
            c = V / (pg * ne)
            y = (y[0] * c, y[1] * c, y[2] * c)
            limited = True
    a = (-kv * (e_v[0] + y[0]), -kv * (e_v[1] + y[1]), -kv * (e_v[2] + y[2]))
    # keep the total horizontal demand |a_d,xy + s a_xy| inside the cap (largest s in [0, 1])
    cap = PA[A_CAP]
    dx, dy, fx, fy = a_d[0], a_d[1], a[0], a[1]
    ff = fx * fx + fy * fy
    if ff > 0.0 and (dx + fx) * (dx + fx) + (dy + fy) * (dy + fy) > cap * cap:
        df = dx * fx + dy * fy
        disc = df * df - ff * (dx * dx + dy * dy - cap * cap)
        s = (-df + math.sqrt(disc)) / ff if disc > 0.0 else 0.0
        s_min = PA[A_MINFRAC] * cap / math.sqrt(ff)
        if s_min > s:
            s = s_min
        if 1.0 < s:
            s = 1.0
        a = (a[0] * s, a[1] * s, a[2])
        limited = True
    return a, limited


@kernel
def payload_wrench(PA, x, v, R, Omega, ref, D_xL, D_RL, par_F, par_M):
    """F^d [N; world] and M^d [N m; body] of eqs. (12)-(13) with the errors: returns ``(F, M,
    e_x, e_v, e_R, e_Omega, limited)``. ``par_F = sum_i Delta-bar_xi^par`` [world], ``par_M = sum_i
    hat(rho_i) R^T Delta-bar_xi^par`` [body]."""
    e_R, e_W, wd, wd_dot = attitude_errors(R, Omega, _mat(ref, R_R), _vec(ref, R_W), _vec(ref, R_WD))
    xr, vr, ar = _vec(ref, R_X), _vec(ref, R_V), _vec(ref, R_A)
    e_x = (x[0] - xr[0], x[1] - xr[1], x[2] - xr[2])
    e_v = (v[0] - vr[0], v[1] - vr[1], v[2] - vr[2])
    afb, limited = pd_feedback(PA, e_x, e_v, ar)
    m_L, g = PA[A_ML], PA[A_G]
    F = (m_L * (afb[0] + ar[0] + 0.0) - D_xL[0] - par_F[0], m_L * (afb[1] + ar[1] + 0.0) - D_xL[1] - par_F[1],
         m_L * (afb[2] + ar[2] + g) - D_xL[2] - par_F[2])
    J = _mat(PA, A_J)
    wxJw = cross(wd, _mv(J, wd))                                   # hat(Omega_b^d) J Omega_b^d
    Jwd = _mv(J, wd_dot)
    kR, kW = PA[A_KR], PA[A_KW]
    M = (-D_RL[0] - kR * e_R[0] - kW * e_W[0] + wxJw[0] + Jwd[0] - par_M[0],
         -D_RL[1] - kR * e_R[1] - kW * e_W[1] + wxJw[1] + Jwd[1] - par_M[1],
         -D_RL[2] - kR * e_R[2] - kW * e_W[2] + wxJw[2] + Jwd[2] - par_M[2])
    return F, M, e_x, e_v, e_R, e_W, limited


# --- eq. (17) (allocation.py) ----------------------------------------------------------------------
@kernel
def min_norm_split(Pplus, R, F, M, w, nu, mu):
    """Eq. (17): ``w = [R^T F^d; M^d]``, ``nu = P^+ w`` (3M, body) and ``mu_i^d = R nu_i`` (3M,
    world) for the M cables of ``P^+`` (3M x 6)."""
    _put(w, 0, _mtv(R, F))
    _put(w, 3, M)
    for r in range(Pplus.shape[0]):
        s = 0.0
        for c in range(6):
            s += Pplus[r, c] * w[c]
        nu[r] = s
    for k in range(Pplus.shape[0] // 3):
        _put(mu, 3 * k, _mv(R, _vec(nu, 3 * k)))


# --- eqs. (25)-(26) (estimators.py) ----------------------------------------------------------------
@kernel
def rate_xL(gamma, m_L, e_x, e_v, c_x):
    """Eq. (25) [N/s; world]."""
    k = gamma / m_L
    return ((e_v[0] + c_x * e_x[0]) * k, (e_v[1] + c_x * e_x[1]) * k, (e_v[2] + c_x * e_x[2]) * k)


@kernel
def rate_RL(gamma, e_R, e_Omega, c_R):
    """Eq. (26) [N m/s; body]."""
    return ((e_Omega[0] + c_R * e_R[0]) * gamma, (e_Omega[1] + c_R * e_R[1]) * gamma,
            (e_Omega[2] + c_R * e_R[2]) * gamma)


@kernel
def euler_advance(value, si, stamp, rate, hold, max_norm):
    """``D_{k+1} = D_k + h rate`` into ``value`` (``estimators.EulerEstimate``): ``h`` the interval
    since the stamp in ``si`` (0 at the first call or for a stamp not later); skipped when
    ``hold``, ``h = 0`` or the rate is not finite; projected onto the ball of radius
    ``max_norm`` (inf: none)."""
    has, last = si[0] != 0, si[1]
    h = (stamp - last) * 1e-9 if has and stamp > last else 0.0
    if not has or stamp > last:
        si[0] = 1
        si[1] = stamp
    if hold or h == 0.0:
        return
    for j in range(len(value)):
        if not math.isfinite(rate[j]):
            return
    nn = 0.0
    for j in range(len(value)):
        value[j] = value[j] + rate[j] * h
        nn += value[j] * value[j]
    nrm = math.sqrt(nn)
    if nrm > max_norm:
        for j in range(len(value)):
            value[j] *= max_norm / nrm


# --- the step (allocator.py) -----------------------------------------------------------------------
@kernel
def alloc_begin(PA, rho, n, obs, ot, ostat, fb, active, aout, xl, rl, work):
    """Steps 1-2: Delta-bar_xi^par, the errors, F^d and M^d (into ``aout``), and the wrench left
    for the split over the active UAVs, F^d and M^d less what the lost UAVs' cables apply
    (``tension_j q_j``, 0 if not finite). Returns CABLE_LOST if an active UAV's cable status is
    not ACTIVE (nothing computed), NOT_FINITE if an input is not finite, else OK."""
    iq = 18
    for i in range(n):
        if active[i] != 0.0 and obs[ostat + i] != ACTIVE:
            return CABLE_LOST
    total = 0.0
    for k in range(18 + 6 * n):
        total += obs[k]
    for i in range(n):
        if fb[i, F_VALID] != 0.0 and active[i] != 0.0:
            total += fb[i, F_D] + fb[i, F_D + 1] + fb[i, F_D + 2]
    if not math.isfinite(total):
        return NOT_FINITE
    R = _mat(obs, 6)
    par_F = (0.0, 0.0, 0.0)
    par_M = (0.0, 0.0, 0.0)
    for i in range(n):
        q = _vec(obs, iq + 3 * i)
        D = (0.0, 0.0, 0.0)
        if fb[i, F_VALID] != 0.0 and active[i] != 0.0:
            D = (fb[i, F_D], fb[i, F_D + 1], fb[i, F_D + 2])
        qD = dot(q, D)
        Dpar = (q[0] * qD, q[1] * qD, q[2] * qD)                  # q q^T Delta-bar_xi
        _put(work, K_DPAR + 3 * i, Dpar)
        par_F = (par_F[0] + Dpar[0], par_F[1] + Dpar[1], par_F[2] + Dpar[2])
        c = cross(_vec(rho, 3 * i), _mtv(R, Dpar))                  # hat(rho_i) R^T D^par
        par_M = (par_M[0] + c[0], par_M[1] + c[1], par_M[2] + c[2])
    F, M, e_x, e_v, e_R, e_W, limited = payload_wrench(PA, _vec(obs, 0), _vec(obs, 3), R, _vec(obs, 15), aout,
                                                       _vec(xl, 0), _vec(rl, 0), par_F, par_M)
    _put(aout, S_F, F)
    _put(aout, S_M, M)
    aout[S_LIMITED] = 1.0 if limited else 0.0
    _put(work, K_EX, e_x)
    _put(work, K_EV, e_v)
    _put(work, K_ER, e_R)
    _put(work, K_EW, e_W)
    for j in range(n):
        if active[j] == 0.0:
            T = obs[ot + j]
            f = _vec(obs, iq + 3 * j)
            f = (T * f[0], T * f[1], T * f[2])
            f = (f[0] if math.isfinite(f[0]) else 0.0, f[1] if math.isfinite(f[1]) else 0.0,
                 f[2] if math.isfinite(f[2]) else 0.0)
            c = cross(_vec(rho, 3 * j), _mtv(R, f))
            F = (F[0] - f[0], F[1] - f[1], F[2] - f[2])
            M = (M[0] - c[0], M[1] - c[1], M[2] - c[2])
    _put(work, K_FREST, F)
    _put(work, K_MREST, M)
    return OK


@kernel
def alloc_min_norm(Pplus, n, obs, active, work, w, nu, mu):
    """The minimum-norm split (eq. 17) of the wrench left in ``work`` over the active UAVs, into
    the mu^d of ``work`` (zeros for the others)."""
    min_norm_split(Pplus, _mat(obs, 6), _vec(work, K_FREST), _vec(work, K_MREST), w, nu, mu)
    k = 0
    base = K_DPAR + 3 * n
    for i in range(n):
        if active[i] != 0.0:
            _put(work, base + 3 * i, _vec(mu, 3 * k))
            k += 1
        else:
            _put(work, base + 3 * i, (0.0, 0.0, 0.0))


@kernel
def alloc_end(PA, rho, n, obs, ot, fb, active, split_active, aout, xl, xli, rl, rli, stamp, work, cmds):
    """Steps 4-6 from the split's mu^d in ``work``: the predicted accelerations, the anti-windup
    flag, the status's estimates (the values used at this step), the payload estimators advanced
    to the next step, and one command row per active UAV."""
    iq = 18
    base = K_DPAR + 3 * n
    R = _mat(obs, 6)
    Om = _vec(obs, 15)
    sF = (0.0, 0.0, 0.0)
    sM = (0.0, 0.0, 0.0)
    for i in range(n):
        q = _vec(obs, iq + 3 * i)
        if active[i] != 0.0:
            qm = dot(q, _vec(work, base + 3 * i))
            mu = (q[0] * qm, q[1] * qm, q[2] * qm)                 # mu_i = q_i q_i^T mu_i^d
        else:
            T = obs[ot + i]
            mu = (T * q[0], T * q[1], T * q[2])
            mu = (mu[0] if math.isfinite(mu[0]) else 0.0, mu[1] if math.isfinite(mu[1]) else 0.0,
                  mu[2] if math.isfinite(mu[2]) else 0.0)
        Dpar = _vec(work, K_DPAR + 3 * i)
        f = (mu[0] + Dpar[0], mu[1] + Dpar[1], mu[2] + Dpar[2])
        sF = (sF[0] + f[0], sF[1] + f[1], sF[2] + f[2])
        c = cross(_vec(rho, 3 * i), _mtv(R, f))
        sM = (sM[0] + c[0], sM[1] + c[1], sM[2] + c[2])
    D_xL, D_RL = _vec(xl, 0), _vec(rl, 0)
    m_L = PA[A_ML]
    xdd = ((D_xL[0] + sF[0]) / m_L, (D_xL[1] + sF[1]) / m_L, (D_xL[2] + sF[2]) / m_L - PA[A_G])
    J = _mat(PA, A_J)
    wJw = cross(Om, _mv(J, Om))
    Md = (D_RL[0] + sM[0] - wJw[0], D_RL[1] + sM[1] - wJw[1], D_RL[2] + sM[2] - wJw[2])
    Omd = _mv(_mat(PA, A_JINV), Md)
    held = False
    if PA[A_HOLD_ON_CONSTRAINT] != 0.0:
        held = split_active or aout[S_LIMITED] != 0.0
        for i in range(n):
            if fb[i, F_VALID] != 0.0 and active[i] != 0.0 and fb[i, F_ACTIVE] != 0.0:
                held = True
    _put(aout, S_DXL, D_xL)
    _put(aout, S_DRL, D_RL)
    aout[S_HELD] = 1.0 if held else 0.0
    e_x, e_v, e_R, e_W = _vec(work, K_EX), _vec(work, K_EV), _vec(work, K_ER), _vec(work, K_EW)
    if PA[A_EST] != 0.0:
        euler_advance(xl, xli, stamp, rate_xL(PA[A_GXL], m_L, e_x, e_v, PA[A_CX]), held, PA[A_MAXXL])
        euler_advance(rl, rli, stamp, rate_RL(PA[A_GRL], e_R, e_W, PA[A_CR]), held, PA[A_MAXRL])
    for i in range(n):
        if active[i] != 0.0:
            for j in range(3):
                cmds[i, C_MU + j] = work[base + 3 * i + j]
                cmds[i, C_XDD + j] = xdd[j]
                cmds[i, C_OMD + j] = Omd[j]
            for j in range(12):
                cmds[i, C_EX + j] = work[K_EX + j]
            cmds[i, C_HOLD] = 1.0 if held else 0.0


@kernel
def alloc_step_min_norm(PA, rho, Pplus, n, obs, ot, ostat, fb, active, aout, xl, xli, rl, rli, stamp, work, w, nu,
                        mu, cmds):
    """The whole step with the minimum-norm split: :func:`alloc_begin`, :func:`alloc_min_norm`,
    :func:`alloc_end`; returns :func:`alloc_begin`'s code (nothing more is done unless OK)."""
    code = alloc_begin(PA, rho, n, obs, ot, ostat, fb, active, aout, xl, rl, work)
    if code != OK:
        return code
    alloc_min_norm(Pplus, n, obs, active, work, w, nu, mu)
    aout[S_RESIDUAL] = 0.0
    aout[S_SPLIT_TIME] = 0.0
    alloc_end(PA, rho, n, obs, ot, fb, active, False, aout, xl, xli, rl, rli, stamp, work, cmds)
    return OK
