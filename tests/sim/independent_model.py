"""An independent model of the payload-and-cables system, for cross-checking ``dynamics.py``.

Written without eqs. (1)-(3) and without importing anything from ``cbf_transport_sim``: the
payload is a free rigid body (Newton-Euler), each UAV a free point mass, and each cable a
holonomic constraint ``phi_i = (|x_i - x_L - R rho_i|^2 - l_i^2) / 2 = 0`` enforced by a
Lagrange multiplier. Each evaluation solves the (6 + 3N + N) KKT system

    [ M   J^T ] [ nu' ]   [ F                           ]
    [ J   0   ] [ lam ] = [ gamma - 2 a phi' - a^2 phi  ]

with ``nu = [v_L, Omega (body), v_1 .. v_N]``, ``M = blockdiag(m_L I, J_L, m_i I)``,
``F = [Delta_xL - m_L g e3, Delta_RL - Omega x J_L Omega, u_i + Delta_xi - m_i g e3]``,
``J`` the constraint Jacobian and ``gamma = -d/dt(J) nu`` (Baumgarte stabilisation with rate
``a``), i.e. ``M nu' = F - J^T lam``. The constraint force on UAV i is ``-lam_i d_i`` with
``d_i = x_i - x_L - R rho_i`` (and ``+lam_i d_i`` on the payload at ``R rho_i``), so the tension
along ``q_i = d_i / l_i`` is ``T_i = lam_i l_i``.

The attitude is a unit quaternion ``p = [w, x, y, z]`` (scalar first, body -> world) with
``p' = p (x) [0, Omega] / 2``; it is renormalised after each step. The integrator is a plain
RK4 on ``(x_L, v_L, p, Omega, x_i, v_i)`` with the thrust held over the step and the
disturbances evaluated at the stage times.

Frame: world e3 up, gravity -g e3; ``Delta_RL`` is a body-frame moment.
"""

from __future__ import annotations

import numpy as np


def _hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_to_rot(p):
    """Scalar-first unit quaternion -> rotation matrix (body -> world)."""
    w, x, y, z = p / np.linalg.norm(p)
    return np.array([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def rot_to_quat(r):
    """Rotation matrix -> scalar-first unit quaternion (via the largest of the four candidates)."""
    cands = np.array([1 + r[0, 0] + r[1, 1] + r[2, 2], 1 + r[0, 0] - r[1, 1] - r[2, 2],
                      1 - r[0, 0] + r[1, 1] - r[2, 2], 1 - r[0, 0] - r[1, 1] + r[2, 2]])
    k = int(np.argmax(cands))
    s = 2.0 * np.sqrt(cands[k])
    if k == 0:
        p = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif k == 1:
        p = [(r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif k == 2:
        p = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s]
    else:
        p = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4]
    p = np.array(p)
    return p / np.linalg.norm(p)


class MultibodyModel:
    """Payload + N point masses + N distance constraints, by Lagrange multipliers.

    Args: g, m_L, J (3, 3), m (N,), l (N,), rho (N, 3) and the Baumgarte rate ``baumgarte`` [1/s].
    State: dict with ``xL, vL, p (quaternion w,x,y,z), Om, X (N, 3), V (N, 3)``.
    """

    def __init__(self, g, m_L, J, m, l, rho, baumgarte=20.0):
        self.g = float(g)
        self.m_L = float(m_L)
        self.J = np.array(J, dtype=float)
        self.m = np.array(m, dtype=float)
        self.l = np.array(l, dtype=float)
        self.rho = np.array(rho, dtype=float)
        self.n = len(self.m)
        self.a = float(baumgarte)
        n = self.n
        self.nv = 6 + 3 * n
        self.M = np.zeros((self.nv, self.nv))
        self.M[:3, :3] = self.m_L * np.eye(3)
        self.M[3:6, 3:6] = self.J
        for i in range(n):
            self.M[6 + 3 * i:9 + 3 * i, 6 + 3 * i:9 + 3 * i] = self.m[i] * np.eye(3)

    # state <-> vector
    def pack(self, st):
        return np.concatenate([st['xL'], st['vL'], st['p'], st['Om'], st['X'].ravel(), st['V'].ravel()])

    def unpack(self, y):
        n = self.n
        return {'xL': y[0:3], 'vL': y[3:6], 'p': y[6:10], 'Om': y[10:13],
                'X': y[13:13 + 3 * n].reshape(n, 3), 'V': y[13 + 3 * n:13 + 6 * n].reshape(n, 3)}

    def solve(self, st, u, dist):
        """Returns ``(nu', lam)`` at state ``st`` for thrust ``u`` and disturbances ``dist``."""
        d_xl, d_xi, d_rl = dist
        n, nv = self.n, self.nv
        R = quat_to_rot(st['p'])
        Om = st['Om']
        e3 = np.array([0.0, 0.0, 1.0])
        F = np.zeros(nv)
        F[:3] = d_xl - self.m_L * self.g * e3
        F[3:6] = d_rl - np.cross(Om, self.J @ Om)
        for i in range(n):
            F[6 + 3 * i:9 + 3 * i] = u[i] + d_xi[i] - self.m[i] * self.g * e3
        Jc = np.zeros((n, nv))
        rhs_c = np.zeros(n)
        for i in range(n):
            d = st['X'][i] - st['xL'] - R @ self.rho[i]
            dd = st['V'][i] - st['vL'] - R @ np.cross(Om, self.rho[i])
            Jc[i, :3] = -d
            Jc[i, 3:6] = -np.cross(self.rho[i], R.T @ d)
            Jc[i, 6 + 3 * i:9 + 3 * i] = d
            phi = 0.5 * (d @ d - self.l[i] ** 2)
            phid = d @ dd
            # d/dt(J) nu = dd.dd - d . R (Om x (Om x rho))
            gamma = -(dd @ dd) + d @ (R @ np.cross(Om, np.cross(Om, self.rho[i])))
            rhs_c[i] = gamma - 2.0 * self.a * phid - self.a ** 2 * phi
        K = np.zeros((nv + n, nv + n))
        K[:nv, :nv] = self.M
        K[:nv, nv:] = Jc.T
        K[nv:, :nv] = Jc
        sol = np.linalg.solve(K, np.concatenate([F, rhs_c]))
        return sol[:nv], sol[nv:]

    def tensions(self, st, u, dist):
        """Cable tensions T_i = lam_i l_i [N]."""
        return self.solve(st, u, dist)[1] * self.l

    def derivative(self, y, u, dist):
        st = self.unpack(y)
        nud, _ = self.solve(st, u, dist)
        n = self.n
        p = st['p']
        Om = st['Om']
        w, v = p[0], p[1:]
        pdot = 0.5 * np.concatenate([[-v @ Om], w * Om + np.cross(v, Om)])
        return np.concatenate([st['vL'], nud[:3], pdot, nud[3:6], st['V'].ravel(), nud[6:6 + 3 * n]])

    def step(self, y, u, disturbances, t, h):
        """One RK4 step; thrust held, disturbances at the stage times; quaternion renormalised."""
        k1 = self.derivative(y, u, disturbances(t))
        k2 = self.derivative(y + 0.5 * h * k1, u, disturbances(t + 0.5 * h))
        k3 = self.derivative(y + 0.5 * h * k2, u, disturbances(t + 0.5 * h))
        k4 = self.derivative(y + h * k3, u, disturbances(t + h))
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[6:10] /= np.linalg.norm(y[6:10])
        return y

    # conversions to the cable-direction description
    def cable_coordinates(self, st):
        """``(R, q (N, 3), omega (N, 3))`` of state ``st``: ``q_i = d_i / |d_i|``,
        ``omega_i = q_i x d_i' / |d_i|``."""
        R = quat_to_rot(st['p'])
        q = np.zeros((self.n, 3))
        om = np.zeros((self.n, 3))
        for i in range(self.n):
            d = st['X'][i] - st['xL'] - R @ self.rho[i]
            dd = st['V'][i] - st['vL'] - R @ np.cross(st['Om'], self.rho[i])
            ln = np.linalg.norm(d)
            q[i] = d / ln
            om[i] = np.cross(q[i], dd) / ln
        return R, q, om

    def constraint_violation(self, st):
        R = quat_to_rot(st['p'])
        d = st['X'] - st['xL'] - self.rho @ R.T
        return float(np.max(np.abs(np.linalg.norm(d, axis=1) - self.l)))
