"""Force allocation: split the desired wrench (F^d, M^d) into desired cable forces mu_i^d.

Minimum-norm split (eqs. 14-17), for N >= 3 cables. In body coordinates ``nu_i = R_L^T mu_i^d``::

    P nu = w,   P = [[I, ..., I], [hat(rho_1), ..., hat(rho_N)]]  (6 x 3N),   w = [R_L^T F^d; M^d]
    nu = P^T (P P^T)^-1 w,   mu_i^d = R_L nu_i                                            (17)

``P`` is constant (body frame), so its pseudo-inverse is computed once. Because ``R_L`` is
orthogonal, ``|mu| = |nu|`` and this is also the least-norm solution in world coordinates.

Constrained split (robust variant), :class:`ConstrainedSplit`. Constraints on every cable::

    mu_i^d inside the cone of half-angle theta_a = theta_c - margin around e3   (desired directions
        q_i^d = mu_i^d / |mu_i^d| kept inside the CBF's cone, with a margin to track into)
    e3 . mu_i^d >= T_min                                                         (tension floor)

The cone is replaced by its polyhedral inner approximation with K faces (the inscribed regular
K-gon of every horizontal section: ``n_k . [mu_x, mu_y] <= tan(theta_a) cos(pi/K) mu_z`` with
``n_k = [cos(2 pi k/K), sin(2 pi k/K)]``), so every feasible ``mu_i^d`` is inside the exact cone
of half-angle theta_a (the approximation loses at most ``1 - cos(pi/K)`` of the radius: 1.9 %
for K = 16). With the cone, the floor gives ``|mu_i^d| >= T_min``; the tension the cable then
carries is ``q_i . mu_i^d + q_i . Delta_xi`` (eq. 11).

Formulation, in body coordinates (so that the Hessian is constant and only the constraint
matrix changes with R_L)::

    minimise   |S (P nu - w)|^2 + eps |nu - nu_mn|^2      S = diag(1, 1, 1, s_M, s_M, s_M)
    subject to G R_L nu_i <= 0 (K faces),  e3^T R_L nu_i >= T_min,   i = 1..N

``s_M^2`` is ``moment_weight`` [1/m^2] (force error in N, moment error in N m). The regulariser
``eps |nu - nu_mn|^2`` picks, among the wrench-error minimisers, the split nearest the
minimum-norm one, makes the QP strictly convex, and -- because ``P nu_mn = w`` -- has the
minimum-norm split as its exact solution whenever that split is feasible. So:

* if the minimum-norm split satisfies every constraint it is returned exactly (no QP solve;
  status ``SPLIT_CONSTRAINED``);
* otherwise the QP is solved, by default (``solver: active_set``) exactly with the dual
  active-set method of Goldfarb and Idnani (:class:`DualActiveSetQP`; the Hessian is constant,
  so its inverse is computed once). It is warm-started: the previous step's optimal active set is
  tried first by one KKT solve, accepted only if the KKT conditions hold (multipliers >= 0,
  every constraint satisfied); otherwise the method runs from the unconstrained minimiser.
  ``solver: osqp`` solves the same QP with OSQP (set up once, matrix updated in place,
  warm-started); the binding solutions sit on the polygon's vertices, the slow regime for ADMM
  (docs/results/split_solvers.md compares the two). Either way the result is projected per cable onto the
  constraint set (a change of the order of round-off) so that every constraint holds exactly;
  status ``SPLIT_CONSTRAINED_ACTIVE``;
* the QP is always feasible (e.g. ``mu_i^d = T_min e3``) and strictly convex, so a solver can
  only fail numerically (iteration limit, non-finite output). Then the fallback is the
  minimum-norm split projected per cable onto the constraint set (``mu_z`` raised to ``T_min``,
  the horizontal part shrunk radially until no face is violated), status ``SPLIT_FALLBACK``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from cbf_transport_common.geometry import hat

from . import allocator_kernels as AK
from .params import QpParams

SPLIT_MIN_NORM = 0
SPLIT_CONSTRAINED = 1
SPLIT_CONSTRAINED_ACTIVE = 2
SPLIT_FALLBACK = 3
SPLIT_DEGRADED = 4


def _t(v) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def polygon_tangent(cone_half_angle: float, facets: int) -> float:
    """``tan(theta_a) cos(pi/K)``: the slope of the K-gon inscribed in the cone of half-angle
    theta_a (every horizontal section's largest inscribed circle), the split's inner cone."""
    return math.tan(cone_half_angle) * math.cos(math.pi / facets)


def wrench_matrix(rho: np.ndarray) -> np.ndarray:
    """``P`` of eq. (15) for N attachment points (6 x 3N)."""
    rho = np.asarray(rho, dtype=float)
    return np.vstack([np.hstack([np.eye(3)] * len(rho)), np.hstack([hat(r) for r in rho])])


def min_norm_split(R: np.ndarray, F_d: np.ndarray, M_d: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Eq. (17): the minimum-norm ``mu_i^d`` [N; world] as an (N, 3) array (N >= 3)."""
    P = wrench_matrix(rho)
    if P.shape[1] < 9:
        raise ValueError(f'need at least 3 attachment points, got {len(rho)}')
    w = np.concatenate([R.T @ F_d, M_d])
    nu = P.T @ np.linalg.solve(P @ P.T, w)
    return nu.reshape(-1, 3) @ R.T


def wrench_of(R: np.ndarray, mu: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force [world] and moment [body] of cable forces ``mu`` (N, 3) [world]: eq. (14)."""
    nu = mu @ R
    m = (rho[:, [1, 2, 0]] * nu[:, [2, 0, 1]] - rho[:, [2, 0, 1]] * nu[:, [1, 2, 0]]).sum(axis=0)
    return mu.sum(axis=0), m


class DualActiveSetQP:
    """Goldfarb-Idnani dual active-set method (Math. Prog. 27, 1983) for a small dense QP::

        minimise 1/2 x^T G x + a^T x   subject to   n_j . x >= b_j,  j = 1..m

    with G symmetric positive definite (``G_inv`` given: our Hessian is constant). It starts at
    the unconstrained minimiser ``-G^-1 a`` and adds the most violated constraint one at a time,
    dropping an active constraint whenever its multiplier would turn negative; the iterates stay
    dual feasible, so it stops at the exact optimum (to round-off) after finitely many steps, or
    proves the constraints infeasible. Constraints may be appended after a solve and the solve
    continued from the current optimum (:meth:`add`, :meth:`solve`): that is how the tangent cuts
    of the exact cone are added. Projections are recomputed densely (the active set has at most
    ``len(x)`` members).
    """

    def __init__(self, G_inv: np.ndarray, max_constraints: int = 64):
        self.G_inv = G_inv
        self.n = G_inv.shape[0]
        self.N = np.zeros((self.n, max_constraints))
        self.b = np.zeros(max_constraints)
        self.m = 0

    def start(self, a: np.ndarray) -> None:
        """New problem with linear term ``a`` and no constraints."""
        self.x = -(self.G_inv @ a)
        self.active: list[int] = []
        self.u = np.zeros(0)
        self.m = 0
        self.iterations = 0

    def add(self, normal: np.ndarray, bound: float) -> None:
        if self.m == self.N.shape[1]:
            self.N = np.hstack([self.N, np.zeros_like(self.N)])
            self.b = np.concatenate([self.b, np.zeros_like(self.b)])
        self.N[:, self.m] = normal
        self.b[self.m] = bound
        self.m += 1

    def solve(self, tol: float = 1e-10, max_iter: int = 200) -> bool:
        """Continue to the optimum of the current constraint set; False if infeasible or the
        iteration limit is reached (``x`` is then the last iterate).

        ``G^-1 N`` and ``N^T G^-1 N`` are formed once per call, so an iteration is a handful of
        small products and one solve of the size of the active set.
        """
        x, active = self.x, self.active
        u = list(self.u)
        N, b = self.N[:, :self.m], self.b[:self.m]
        GN = self.G_inv @ N                       # (n, m)
        NGN = N.T @ GN                            # (m, m)
        try:
            while True:
                s = N.T @ x - b
                p = int(np.argmin(s))
                if s[p] >= -tol:
                    return True
                u.append(0.0)                      # multiplier of p (last entry)
                while True:
                    self.iterations += 1
                    if self.iterations > max_iter:
                        u.pop()
                        return False
                    if active:
                        c = NGN[active, p]
                        try:
                            r = np.linalg.solve(NGN[np.ix_(active, active)], c)
                        except np.linalg.LinAlgError:
                            # p is linearly dependent on the active set (degenerate faces);
                            # give up: the caller falls back to the projected min-norm split
                            u.pop()
                            return False
                        z = GN[:, p] - GN[:, active] @ r
                        zn = float(NGN[p, p] - c @ r)
                        rl = r.tolist()
                    else:
                        z = GN[:, p]
                        zn = float(NGN[p, p])
                        rl = []
                    t1, k = math.inf, -1
                    for j, rj in enumerate(rl):
                        if rj > 1e-12:
                            ratio = u[j] / rj
                            if ratio < t1:
                                t1, k = ratio, j
                    t2 = -(float(N[:, p] @ x) - b[p]) / zn if zn > 1e-14 else math.inf
                    t = min(t1, t2)
                    if t == math.inf:
                        u.pop()
                        return False                                   # infeasible
                    for j, rj in enumerate(rl):
                        u[j] -= t * rj
                    u[-1] += t
                    if t2 == math.inf:                                 # dual step only
                        active.pop(k)
                        u.pop(k)
                        continue
                    x = x + t * z
                    if t == t2:                                        # full step: p joins
                        active.append(p)
                        break
                    active.pop(k)                                      # partial step: k leaves
                    u.pop(k)
        finally:
            self.x, self.active, self.u = x, active, np.array(u)


@dataclass
class SplitResult:
    """``mu`` (N, 3) [N; world], ``status`` (SPLIT_*), ``residual`` |P nu - w| [N, N m],
    ``active`` (a cone or tension constraint binds), ``solve_time`` [s], ``iterations``."""

    mu: np.ndarray
    status: int
    residual: float
    active: bool
    solve_time: float
    iterations: int = 0


class MinNormSplit:
    """Eq. (17) with the pseudo-inverse of the constant ``P`` computed once."""

    def __init__(self, rho: np.ndarray):
        self.rho = np.array(rho, dtype=float)
        self.n = len(self.rho)
        if self.n < 3:
            raise ValueError(f'need at least 3 cables, got {self.n}')
        self.P = wrench_matrix(self.rho)
        self.Pplus = np.ascontiguousarray(self.P.T @ np.linalg.inv(self.P @ self.P.T))
        self._w = np.zeros(6)
        self._nu = np.zeros(3 * self.n)
        self._mu = np.zeros(3 * self.n)

    def solve(self, R: np.ndarray, F_d: np.ndarray, M_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``nu`` (3N,) [body] and ``mu`` (N, 3) [world] (``allocator_kernels.min_norm_split``, which
        the allocator's step runs); keeps ``w`` in ``self._w``."""
        R = np.asarray(R, dtype=float)
        AK.min_norm_split(self.Pplus, (_t(R[0]), _t(R[1]), _t(R[2])), _t(F_d), _t(M_d), self._w, self._nu,
                          self._mu)
        return self._nu.copy(), self._mu.reshape(self.n, 3).copy()

    def body(self, R: np.ndarray, F_d: np.ndarray, M_d: np.ndarray) -> np.ndarray:
        """``nu`` (3N,) of :meth:`solve`."""
        return self.solve(R, F_d, M_d)[0]

    def __call__(self, R: np.ndarray, F_d: np.ndarray, M_d: np.ndarray) -> SplitResult:
        t0 = time.perf_counter()
        mu = self.solve(R, F_d, M_d)[1]
        return SplitResult(mu, SPLIT_MIN_NORM, 0.0, False, time.perf_counter() - t0)


class ConstrainedSplit:
    """The constrained split (see the module docstring).

    Parameters:
        rho: attachment points (N, 3) [m; body].
        cone_half_angle: theta_a [rad] (theta_c minus the margin).
        facets: K, faces of the polyhedral cone.
        tension_min: T_min [N].
        moment_weight: s_M^2 [1/m^2].
        regularization: eps.
        qp: OSQP tolerances (``osqp`` solver).
        solver: ``active_set`` (default) or ``osqp`` (see the module docstring).
    """

    def __init__(self, rho: np.ndarray, cone_half_angle: float, facets: int = 16,
                 tension_min: float = 2.0, moment_weight: float = 4.0,
                 regularization: float = 1e-4, qp: QpParams | None = None,
                 solver: str = 'active_set'):
        qp = qp or QpParams()
        if solver not in ('active_set', 'osqp'):
            raise ValueError(f"solver must be 'active_set' or 'osqp', got {solver!r}")
        self.mn = MinNormSplit(rho)
        self.n = n = self.mn.n
        self.K = int(facets)
        self.tan_in = polygon_tangent(cone_half_angle, self.K)
        self.T_min = float(tension_min)
        ang = 2.0 * math.pi * np.arange(self.K) / self.K
        # rows act on mu (world): n_k . mu_xy - tan_in mu_z <= 0 (K faces); last row: mu_z >= T_min
        self.G = np.column_stack([np.cos(ang), np.sin(ang), -self.tan_in * np.ones(self.K)])
        self.Gf = np.vstack([self.G, [0.0, 0.0, 1.0]])          # (K+1, 3): faces, then mu_z
        rows = self.rows = self.K + 1
        S = np.diag([1.0, 1.0, 1.0] + [moment_weight] * 3)
        self.eps = float(regularization)
        PtS = self.mn.P.T @ S
        H = PtS @ self.mn.P + self.eps * np.eye(3 * n)
        self._PtS = PtS
        self.H_inv = np.linalg.inv(H)
        self._q = np.zeros(3 * n)
        # constraints N^T nu >= b of the active-set solver: per cable K faces, then the floor
        self._N = np.zeros((3 * n, n * rows))
        self._b = np.tile(np.concatenate([np.zeros(self.K), [self.T_min]]), n)
        self.gi = DualActiveSetQP(self.H_inv, n * rows)
        self._last_active: list[int] = []
        Hu = sp.triu(sp.csc_matrix(H), format='csc')
        # OSQP: A block diagonal, block i = Gf R (rows x 3); explicit structure (zeros kept)
        indices, indptr = [], [0]
        for i in range(n):
            for _ in range(3):
                indices.extend(range(i * rows, (i + 1) * rows))
                indptr.append(len(indices))
        self._Ax = np.ones(len(indices))
        self.solver = None
        if solver == 'osqp':
            A = sp.csc_matrix((self._Ax.copy(), np.array(indices), np.array(indptr)),
                              shape=(n * rows, 3 * n))
            l = np.tile(np.concatenate([np.full(self.K, -np.inf), [self.T_min]]), n)
            u = np.tile(np.concatenate([np.zeros(self.K), [np.inf]]), n)
            self.solver = osqp.OSQP()
            self.solver.setup(Hu, self._q, A, l, u, verbose=False, eps_abs=qp.eps_abs,
                              eps_rel=qp.eps_rel, polishing=False, warm_starting=True,
                              max_iter=qp.max_iter)

    def feasible(self, mu: np.ndarray, tol: float = 0.0) -> bool:
        """Every ``mu_i`` (N, 3; world) inside the polyhedral cone and above the floor."""
        if float(mu[:, 2].min()) < self.T_min - tol:
            return False
        return float((mu @ self.G.T).max()) <= tol

    def project(self, mu: np.ndarray) -> np.ndarray:
        """Per cable onto a subset of the constraint set: ``mu_z`` raised to T_min, then the
        horizontal part shrunk radially until no face is violated. Moves a solution that is
        feasible to round-off by the order of the round-off."""
        out = np.array(mu, dtype=float)
        out[:, 2] = np.maximum(out[:, 2], self.T_min)
        worst = (out[:, :2] @ self.G[:, :2].T).max(axis=1)
        lim = self.tan_in * out[:, 2]
        over = worst > lim
        if over.any():
            out[over, :2] *= (lim[over] / worst[over])[:, None]
        return out

    def _constraints(self, R: np.ndarray) -> None:
        faces = -(self.G @ R).T                      # (3, K): -g_k . (R nu_i) >= 0
        floor = R[2, :]                              # e3 . (R nu_i) >= T_min
        N, rows, K = self._N, self.rows, self.K
        for i in range(self.n):
            N[3 * i:3 * i + 3, i * rows:i * rows + K] = faces
            N[3 * i:3 * i + 3, i * rows + K] = floor

    def _try_active_set(self, active: list[int]) -> np.ndarray | None:
        """Exact solution if ``active`` is the optimal active set (KKT verified), else None."""
        if not active:
            return None
        N, b, Hi, q = self._N, self._b, self.H_inv, self._q
        NA = N[:, active]
        HN = Hi @ NA
        try:
            lam = np.linalg.solve(NA.T @ HN, b[active] + HN.T @ q)
        except np.linalg.LinAlgError:
            return None
        if np.any(lam < -1e-9):
            return None
        x = HN @ lam - Hi @ q
        if np.min(N.T @ x - b) < -1e-9 * max(1.0, float(np.max(np.abs(x)))):
            return None
        return x

    def __call__(self, R: np.ndarray, F_d: np.ndarray, M_d: np.ndarray) -> SplitResult:
        t0 = time.perf_counter()
        nu_mn, mu_mn = self.mn.solve(R, F_d, M_d)
        if self.feasible(mu_mn):
            self._last_active = []
            return SplitResult(mu_mn, SPLIT_CONSTRAINED, 0.0, False, time.perf_counter() - t0)
        w = self.mn._w
        self._q[:] = -(self._PtS @ w) - self.eps * nu_mn
        if self.solver is None:
            self._constraints(R)
            x = self._try_active_set(self._last_active)
            if x is not None:
                ok, iters = True, 0
            else:
                gi = self.gi
                gi.start(self._q)
                for j in range(self._N.shape[1]):
                    gi.add(self._N[:, j], self._b[j])
                ok = gi.solve()
                x, iters = gi.x, gi.iterations
                self._last_active = list(gi.active) if ok else []
        else:
            block = self.Gf @ R        # rows act on nu_i: Gf mu_i = Gf R nu_i (same R for every cable)
            # CSC data of the block diagonal: per UAV, column-major block (rows x 3)
            self._Ax[:] = np.tile(block.T.ravel(), self.n)
            self.solver.update(q=self._q, Ax=self._Ax)
            res = self.solver.solve(raise_error=False)
            x = res.x
            iters = int(res.info.iter)
            ok = res.info.status_val in (osqp.SolverStatus.OSQP_SOLVED,
                                         osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        if ok and x is not None and np.all(np.isfinite(x)):
            mu = self.project(np.asarray(x).reshape(self.n, 3) @ R.T)
            status = SPLIT_CONSTRAINED_ACTIVE
        else:
            mu = self.project(mu_mn)
            status = SPLIT_FALLBACK
        F, M = wrench_of(R, mu, self.mn.rho)
        resid = math.sqrt(float(np.sum((F - F_d) ** 2) + np.sum((M - M_d) ** 2)))
        return SplitResult(mu, status, resid, True, time.perf_counter() - t0, iters)
