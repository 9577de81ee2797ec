"""Equations of motion of the payload, N rigid cables and N point-mass UAVs (eqs. 1-5).

Frame and conventions (``/work/shared/paper-notes.md``): world ``e3`` points up, gravity is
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

Units SI; everything vectorised over the UAVs (arrays ``(N, 3)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import hat
from cbf_transport_common.system import SystemParams

#: Levi-Civita symbol: ``einsum('ijk,nj,nk->ni', _EPS, a, b)`` is the row-wise ``a_n x b_n``
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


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


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product ``a_n x b_n`` of two (N, 3) arrays (faster than np.cross for small N)."""
    return np.einsum('ijk,nj,nk->ni', _EPS, a, b)


class PayloadCableModel:
    """Eqs. (1)-(5) for ``system`` (N >= 3 UAVs), see the module docstring.

    All constants (masses, lengths, attachment points, inertia) are copied into arrays here
    once; :meth:`accelerations` only does the state-dependent work.
    """

    def __init__(self, system: SystemParams):
        self.system = system
        self.n = int(system.n)
        if self.n < 3:
            raise ValueError(f'PayloadCableModel needs at least 3 UAVs, got {self.n}')
        self.g = float(system.gravity)
        self.m_L = float(system.payload_mass)
        self.J = np.array(system.payload_inertia, dtype=float).reshape(3, 3)
        self.m = np.array(system.uav_mass, dtype=float).reshape(self.n)
        self.l = np.array(system.cable_length, dtype=float).reshape(self.n)
        self.rho = np.array(system.attachment_points, dtype=float).reshape(self.n, 3)
        if self.rho.shape != (self.n, 3) or self.l.shape != (self.n,):
            raise ValueError('system: uav_mass, cable_length and attachment_points disagree on N')
        self.ml = self.m * self.l
        self.ml_col = self.ml[:, None]
        self.m_col = self.m[:, None]
        self.inv_m_col = 1.0 / self.m_col
        self.inv_l_col = 1.0 / self.l[:, None]
        self.ge3 = np.array([0.0, 0.0, self.g])
        self.m_total = self.m_L + float(np.sum(self.m))
        # blockdiag(m_L I, J), the payload's own part of the 6 x 6 matrix
        self._A0 = np.zeros((6, 6))
        self._A0[:3, :3] = self.m_L * np.eye(3)
        self._A0[3:, 3:] = self.J
        # block-diagonal of hat(rho_i): -b_i = rho_i x (R^T q_i) = hat(rho_i) (R^T q_i), all i at once
        self._hat_rho = np.zeros((3 * self.n, 3 * self.n))
        for i, r in enumerate(self.rho):
            self._hat_rho[3 * i:3 * i + 3, 3 * i:3 * i + 3] = hat(r)
        self._G = np.empty((self.n, 6))

    # --- dynamics --------------------------------------------------------------------------
    def accelerations(self, state: PlantState, u: np.ndarray, d_xL: np.ndarray, d_xi: np.ndarray,
                      d_RL: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Accelerations and cable tensions at ``state``.

        Args:
            state: the current state (R and q need not be exactly on SO(3)/S^2: the formulas
                are the smooth extension used by the integrator's stages).
            u: thrusts u_i (N, 3) [N; world].
            d_xL: force disturbance on the payload (3,) [N; world].
            d_xi: force disturbances on the UAVs (N, 3) [N; world].
            d_RL: moment disturbance on the payload (3,) [N m; body].

        Returns:
            ``(xdd, Omega_dot, omega_dot, tension)``: x_L'' (3,) [m/s^2; world], Omega_L' (3,)
            [rad/s^2; body], omega_i' (N, 3) [rad/s^2; world], T_i (N,) [N] (> 0: taut).
            Fresh arrays (the model keeps scratch space, so one model must not be shared
            between threads).
        """
        return self._accelerations(state.R, state.Omega, state.q, state.omega, u, d_xL, d_xi, d_RL)

    def _accelerations(self, R, Om, q, w, u, d_xL, d_xi, d_RL):
        # The 6 x 6 system of eqs. (1)-(2) is written with G = [q_i^T, -b_i^T] (N, 6):
        # A = A0 + G^T diag(m) G with A0 = blockdiag(m_L I, J), rhs = [d_xL; d_RL - Om x J Om] + G^T s,
        # and (T) is T = s - diag(m) G [a; Omega'].
        n = self.n
        f = u + d_xi                                          # forces on the UAVs but gravity
        G = self._G
        G[:, :3] = q
        G[:, 3:] = (self._hat_rho @ (q @ R).reshape(-1)).reshape(n, 3)   # -b_i = rho_i x (R^T q_i)
        o0, o1, o2 = Om.tolist()
        h_om = np.array([[0.0, -o2, o1], [o2, 0.0, -o0], [-o1, o0, 0.0]])
        h_om2 = h_om @ h_om
        cen = self.rho @ (R @ h_om2).T                        # R (Omega x (Omega x rho_i))
        s = (q * (f - self.m_col * cen) + self.ml_col * (w * w)).sum(axis=1)   # s_i
        mG = self.m_col * G
        A = mG.T @ G
        A += self._A0
        rhs = s @ G
        rhs[:3] += d_xL
        rhs[3:] += d_RL - h_om @ (self.J @ Om)
        sol = np.linalg.solve(A, rhs)
        a = sol[:3]                                           # x_L'' + g e3
        om_dot = sol[3:]                                      # Omega_L'
        tension = s - mG @ sol                                # (T)
        p0, p1, p2 = om_dot.tolist()
        h_omd = np.array([[0.0, -p2, p1], [p2, 0.0, -p0], [-p1, p0, 0.0]])
        # (u_i + Delta_xi)/m_i minus the attachment point's acceleration (+ g e3):
        # a + R (Omega' x rho_i) + R (Omega x (Omega x rho_i))
        rel = f * self.inv_m_col - a - self.rho @ (R @ (h_omd + h_om2)).T
        w_dot = np.einsum('ijk,nj,nk->ni', _EPS, q, rel) * self.inv_l_col   # eq. (3)
        return a - self.ge3, om_dot, w_dot, tension

    def tensions(self, state: PlantState, u: np.ndarray, d_xL: np.ndarray, d_xi: np.ndarray,
                 d_RL: np.ndarray) -> np.ndarray:
        """Cable tensions T_i (N,) [N] at ``state`` under thrust ``u`` and the given disturbances."""
        return self.accelerations(state, u, d_xL, d_xi, d_RL)[3]

    # --- derived quantities ----------------------------------------------------------------
    def attachment_points_world(self, state: PlantState) -> np.ndarray:
        """``x_L + R rho_i`` (N, 3) [m; world]."""
        return state.x + self.rho @ state.R.T

    def uav_positions(self, state: PlantState) -> np.ndarray:
        """``x_i = x_L + R rho_i + l_i q_i`` (N, 3) [m; world]."""
        return state.x + self.rho @ state.R.T + self.l[:, None] * state.q

    def uav_velocities(self, state: PlantState) -> np.ndarray:
        """``v_i = v_L + R (Omega x rho_i) + l_i omega_i x q_i`` (N, 3) [m/s; world]."""
        return (state.v + np.cross(state.Omega, self.rho) @ state.R.T
                + self.l[:, None] * cross_rows(state.omega, state.q))

    def energy(self, state: PlantState) -> float:
        """Kinetic + gravitational potential energy of the payload and the point-mass UAVs [J].

        The zero of the potential is at height 0. Thrust and disturbances are not included.
        """
        vi = self.uav_velocities(state)
        xi = self.uav_positions(state)
        kin = (0.5 * self.m_L * float(state.v @ state.v) + 0.5 * float(state.Omega @ self.J @ state.Omega)
               + 0.5 * float(np.sum(self.m * np.einsum('ij,ij->i', vi, vi))))
        pot = self.g * (self.m_L * float(state.x[2]) + float(self.m @ xi[:, 2]))
        return kin + pot

    def constraint_errors(self, state: PlantState) -> dict[str, float]:
        """How far ``state`` is off the configuration manifold.

        Returns a dict with ``unit_q`` = max_i | |q_i| - 1 |, ``q_dot_omega`` = max_i |q_i . omega_i|,
        ``det_R`` = |det R - 1| and ``orth_R`` = max-abs entry of ``R^T R - I``.
        """
        q = state.q
        return {
            'unit_q': float(np.max(np.abs(np.sqrt(np.einsum('ij,ij->i', q, q)) - 1.0))),
            'q_dot_omega': float(np.max(np.abs(np.einsum('ij,ij->i', q, state.omega)))),
            'det_R': abs(float(np.linalg.det(state.R)) - 1.0),
            'orth_R': float(np.max(np.abs(state.R.T @ state.R - np.eye(3)))),
        }

    def hover_thrust(self, state: PlantState | None = None) -> np.ndarray:
        """Thrusts (N, 3) that hold the hanging 5.1-type geometry still with vertical cables.

        ``u_i = (m_i g + T_i) e3`` with the static tensions ``T`` solving ``sum T_i = m_L g`` and
        ``sum rho_i x (T_i e3) = 0`` (minimum-norm solution, R = I). A helper for tests and
        start-ups; ``state`` is accepted for symmetry and ignored.
        """
        a = np.vstack([np.ones(self.n), self.rho[:, 1], -self.rho[:, 0]])
        rhs = np.array([self.m_L * self.g, 0.0, 0.0])
        t = np.linalg.lstsq(a, rhs, rcond=None)[0]
        u = np.zeros((self.n, 3))
        u[:, 2] = self.m * self.g + t
        return u
