"""The per-UAV safety QP of eq. (36), solved with OSQP (set up once, updated in place).

Decision variable ``x = [u~ (3), s (1, only with relaxation)]``::

    minimise   |u~ - u~_nom|^2 + W s^2 + c s
    subject to a . u~ - s <= b                 (the CBF row; s only with relaxation)
               lo <= u~ <= hi                  (per-axis thrust limits, only when enabled)
               s >= 0

The thrust limits are on the TOTAL thrust ``u = u_known + u~`` (``u_known = u_par`` of eq. 11 plus
the feed-forward ``-m hat(q)^2 a_i`` of eq. 22), so the caller passes ``lo = u_min - u_known`` and
``hi = u_max - u_known``; that box is never empty. Without relaxation the QP can be infeasible
(printed variant: at the cone's axis the row reads ``0 . u~ <= b`` with ``b < 0``); with
relaxation it is always feasible (``u~`` anywhere in the box, ``s`` large enough) and bounded
(strictly convex in ``u~``, ``W > 0`` in ``s``). ``W`` is heavy (1e4) so the slack is used only when
the box leaves no other choice.

Solving:

* ``skip_when_feasible``: if ``u~_nom`` satisfies the row and the box it is the unique minimiser;
  OSQP is not called (exact, and the common case).
* otherwise OSQP with tight tolerances (eps 1e-9), warm-started from the previous solution
  (called through the solver object behind ``osqp.OSQP``: the same update and solve without the
  wrapper's bookkeeping; ``tests/control/test_kernels.py`` checks that the solutions are the
  wrapper's bit for bit),
  polishing off: OSQP 1.x prints "Polishing not needed" on every solve with polishing on, and at
  eps 1e-9 it is not needed -- on 300 random rows the unpolished solution matches the closed-form
  projection to 7e-10 (the tests require 1e-6), in about 50 ADMM iterations (200 at most in the
  closed loop). The returned status is checked before the solution is used:

  ===================================== ========================= ===============================
  OSQP status                            SafetyStatus              input used
  ===================================== ========================= ===============================
  solved                                 QP_SOLVED                 OSQP's x, clipped into the box
  solved inaccurate, finite x            QP_SOLVED_INACCURATE      OSQP's x, clipped into the box
  primal infeasible (accurate or not)    QP_INFEASIBLE_FALLBACK    fallback (below)
  anything else, or a non-finite x       QP_ERROR_FALLBACK         fallback (below)
  ===================================== ========================= ===============================

  Fallback: the closed-form projection of ``u~_nom`` onto the row's half-space (the QP's exact
  solution without the box) when ``|a|^2 > 1e-12``, else ``u~_nom``; then clipped into the box
  (the limits are physical and win over the row). Never NaN: if even that is not finite, the
  box-clipped nominal (or zero) is returned.

:func:`project_halfspace` and :func:`project_halfspace_relaxed` are the closed forms of the QP
without the box (used by the tests as references and by the fallback).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from cbf_transport_common.states import SafetyStatus

from .params import QpParams

_SOLVED = osqp.SolverStatus.OSQP_SOLVED
_INACCURATE = osqp.SolverStatus.OSQP_SOLVED_INACCURATE
_INFEASIBLE = (osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE, osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE)


@dataclass
class QpResult:
    """Outcome of one QP: ``u`` = u~* (3,), ``slack`` s* (0 without relaxation), ``status`` (a
    SafetyStatus.QP_* constant), ``solve_time`` [s] (wall time of update + solve, 0 if skipped),
    ``iterations`` (OSQP's, 0 if skipped), ``used_osqp``."""

    u: np.ndarray
    slack: float
    status: int
    solve_time: float
    iterations: int
    used_osqp: bool


def project_halfspace(u_nom: np.ndarray, a: np.ndarray, b: float,
                      min_norm_sq: float = 1e-12) -> tuple[np.ndarray, bool]:
    """Closed-form ``argmin |u - u_nom|^2 s.t. a . u <= b``. Returns ``(u, feasible)``; when
    ``|a|^2 <= min_norm_sq`` and the row is violated the problem is treated as infeasible and
    ``u_nom`` is returned with ``feasible = False``."""
    viol = float(a @ u_nom) - b
    if viol <= 0.0:
        return u_nom.copy(), True
    aa = float(a @ a)
    if aa <= min_norm_sq:
        return u_nom.copy(), False
    return u_nom - a * (viol / aa), True


def project_halfspace_relaxed(u_nom: np.ndarray, a: np.ndarray, b: float, weight: float,
                              linear: float = 0.0) -> tuple[np.ndarray, float]:
    """Closed form of ``argmin |u - u_nom|^2 + W s^2 + c s  s.t.  a . u - s <= b, s >= 0``.

    KKT with multiplier ``lam`` of the row: ``u = u_nom - lam a / 2``, and either ``s = 0`` with
    ``lam = 2 v / |a|^2`` (if that ``lam <= c``), or ``s = (lam - c) / (2 W)`` with
    ``lam = (v + c / (2 W)) / (|a|^2 / 2 + 1 / (2 W))``, where ``v = a . u_nom - b > 0``.
    """
    v = float(a @ u_nom) - b
    if v <= 0.0:
        return u_nom.copy(), 0.0
    aa = float(a @ a)
    if aa > 0.0:
        lam = 2.0 * v / aa
        if lam <= linear:
            return u_nom - a * (0.5 * lam), 0.0
    lam = (v + linear / (2.0 * weight)) / (0.5 * aa + 0.5 / weight)
    return u_nom - a * (0.5 * lam), (lam - linear) / (2.0 * weight)


class CbfQp:
    """One UAV's QP, set up once; :meth:`solve` updates it in place and warm-starts OSQP.

    Parameters:
        qp: tolerances and the skip switch.
        relaxation: add the slack ``s`` (robust variant).
        weight, linear: ``W`` and ``c`` of the slack's cost.
        limits: include the box ``lo <= u~ <= hi``.
    """

    def __init__(self, qp: QpParams, relaxation: bool = False, weight: float = 1e4,
                 linear: float = 0.0, limits: bool = False):
        self.relaxation = bool(relaxation)
        self.limits = bool(limits)
        self.skip = qp.skip_when_feasible
        self.weight = float(weight)
        self.linear = float(linear)
        n = 3 + (1 if self.relaxation else 0)
        self.n = n
        # constraint rows: 0 the CBF row, 1..3 the box (if limits), last the slack's s >= 0
        rows_box = [1, 2, 3] if self.limits else []
        row_s = (4 if self.limits else 1) if self.relaxation else None
        self.m = 1 + len(rows_box) + (1 if self.relaxation else 0)
        indices, indptr, data = [], [0], []
        self._a_pos = []
        for j in range(3):
            self._a_pos.append(len(data))
            indices.append(0)
            data.append(1.0)
            if self.limits:
                indices.append(rows_box[j])
                data.append(1.0)
            indptr.append(len(data))
        if self.relaxation:
            indices += [0, row_s]
            data += [-1.0, 1.0]
            indptr.append(len(data))
        self._Ax = np.array(data)
        self._a_pos = np.array(self._a_pos)
        A = sp.csc_matrix((np.array(data), np.array(indices), np.array(indptr)), shape=(self.m, n))
        pdiag = [2.0, 2.0, 2.0] + ([2.0 * self.weight] if self.relaxation else [])
        P = sp.csc_matrix((np.array(pdiag), np.arange(n), np.arange(n + 1)), shape=(n, n))
        self._q = np.zeros(n)
        if self.relaxation:
            self._q[3] = self.linear
        self._l = np.full(self.m, -np.inf)
        self._u = np.full(self.m, np.inf)
        if self.relaxation:
            self._l[row_s] = 0.0
        self._u[0] = 0.0
        self._row_s = row_s
        self.solver = osqp.OSQP()
        self.solver.setup(P, self._q, A, self._l, self._u, verbose=False, eps_abs=qp.eps_abs,
                          eps_rel=qp.eps_rel, polishing=False, warm_starting=True,
                          max_iter=qp.max_iter)
        # the solver object behind osqp.OSQP: its update/solve are the same calls without the
        # wrapper's bookkeeping (which costs about 40 us of the 65 us of a solve); the wrapper
        # clips the bounds to +-OSQP_INFTY before passing them on, so the bounds are kept clipped
        self._ext = getattr(self.solver, '_solver', None)
        if not all(hasattr(self._ext, f) for f in ('update_data_vec', 'update_data_mat', 'solve', 'info', 'solution')):
            raise RuntimeError(f'osqp {getattr(osqp, "__version__", "?")}: osqp.OSQP has no _solver with '
                               'update_data_vec/update_data_mat/solve; install the version pinned in '
                               'ros2_ws/requirements.lock')
        self._inf = float(self.solver.constant('OSQP_INFTY'))
        np.maximum(self._l, -self._inf, out=self._l)
        np.minimum(self._u, self._inf, out=self._u)
        self.solves = 0

    def solve(self, u_nom: np.ndarray, a: np.ndarray, b: float, lo: np.ndarray | None = None,
              hi: np.ndarray | None = None) -> QpResult:
        """Solve for ``u~*``; ``lo``/``hi`` are required when the QP was built with limits."""
        if self.limits and (lo is None or hi is None):
            raise ValueError('this QP was set up with thrust limits: pass lo and hi')
        if self.skip and float(a @ u_nom) <= b and (not self.limits or (
                np.all(u_nom >= lo) and np.all(u_nom <= hi))):
            return QpResult(u_nom.copy(), 0.0, SafetyStatus.QP_SOLVED, 0.0, 0, False)
        t0 = time.perf_counter()
        inf = self._inf
        self._Ax[self._a_pos] = a
        np.multiply(u_nom, -2.0, out=self._q[:3])
        self._u[0] = min(b, inf)
        if self.limits:
            np.maximum(lo, -inf, out=self._l[1:4])
            np.minimum(hi, inf, out=self._u[1:4])
        ext = self._ext
        ext.update_data_vec(q=self._q, l=self._l, u=self._u)
        ext.update_data_mat(P_x=None, P_i=None, A_x=self._Ax, A_i=None)
        ext.solve()
        info = ext.info
        st, iters = info.status_val, int(info.iter)
        x = ext.solution.x
        dt = time.perf_counter() - t0
        self.solves += 1
        if st in (_SOLVED, _INACCURATE) and x is not None and np.isfinite(x).all():
            u = x[:3]                                    # x is a fresh array
            if self.limits:
                np.minimum(np.maximum(u, lo, out=u), hi, out=u)
            s = max(float(x[3]), 0.0) if self.relaxation else 0.0
            status = SafetyStatus.QP_SOLVED if st == _SOLVED else SafetyStatus.QP_SOLVED_INACCURATE
            return QpResult(u, s, status, dt, iters, True)
        status = SafetyStatus.QP_INFEASIBLE_FALLBACK if st in _INFEASIBLE else SafetyStatus.QP_ERROR_FALLBACK
        u = self.fallback(u_nom, a, b, lo, hi)
        s = max(float(a @ u) - b, 0.0) if self.relaxation else 0.0
        return QpResult(u, s, status, dt, iters, True)

    def fallback(self, u_nom, a, b, lo, hi) -> np.ndarray:
        """Closed-form half-space projection (or the nominal), clipped into the box; finite."""
        u, _ = project_halfspace(u_nom, a, b)
        if not np.all(np.isfinite(u)):
            u = u_nom.copy() if np.all(np.isfinite(u_nom)) else np.zeros(3)
        if self.limits:
            np.clip(u, lo, hi, out=u)
        return u


__all__ = ['CbfQp', 'QpResult', 'project_halfspace', 'project_halfspace_relaxed']
