"""The numpy-facing model of the payload, N rigid cables and N point-mass UAVs: eqs. (1)-(5) of
``dynamics.py`` (derivation there) for one ``SystemParams``, its accelerations, tensions,
kinematics, energy and constraint errors, over the compiled kernels of ``dynamics.py``."""

from __future__ import annotations

import numpy as np

from cbf_transport_common.system import SystemParams

from .dynamics import PlantState, _buffer, _derivative, _flat, _kinematics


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
        self.attached = np.ones(self.n)        # 0 once a UAV's cable is released (release())
        self._P = self._constants()
        self._dy = _buffer(18 + 6 * self.n)
        self._T = _buffer(self.n)
        # compile (or load from numba's cache) the kernel now rather than in the first call
        y = np.zeros(18 + 6 * self.n)
        y[6:15:4] = 1.0
        _derivative(_flat(y), _buffer(3 * self.n), _buffer(6 + 3 * self.n), 0, self._P, self.n, self._dy, self._T)

    def _constants(self):
        """The kernels' constants P: m_L, g, J (row-major; the 6 x 6 matrix uses its upper
        triangle, J being symmetric), then per UAV m_i, l_i, m_i l_i, 1/m_i, 1/l_i, rho_i, a_i
        (a released UAV: a_i = 0 and its m_i, m_i l_i, 1/m_i enter as 0)."""
        a = self.attached
        per_uav = np.column_stack((self.m * a, self.l, self.ml * a, a / self.m, 1.0 / self.l, self.rho, a))
        return _flat([self.m_L, self.g], self.J, per_uav)

    def release(self, i: int) -> None:
        """Release UAV ``i``'s cable (0-based) from the payload: from now on the payload and the
        other cables move as if UAV ``i`` were not in the team (exactly the equations of the
        N - 1 team; its thrust and disturbance do nothing, its tension is 0), and its state
        entries are kept but frozen once its omega_i is zeroed (``Plant.release`` does that).
        Irreversible."""
        if not 0 <= i < self.n:
            raise ValueError(f'PayloadCableModel.release: UAV index {i} is not in 0..{self.n - 1}')
        if self.n - int(np.sum(self.attached)) >= self.n - 1 and self.attached[i]:
            raise ValueError('PayloadCableModel.release: at least one cable must stay attached')
        self.attached[i] = 0.0
        self._P = self._constants()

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
        n = self.n
        self._evaluate(_flat(state.x, state.v, state.R, state.Omega, state.q, state.omega), u,
                       _flat(d_xL, d_RL, d_xi), 'PayloadCableModel.accelerations')
        dy, iw = self._dy, 18 + 3 * n
        return (np.array(dy[3:6]), np.array(dy[15:18]), np.array(dy[iw:iw + 3 * n]).reshape(n, 3),
                np.array(self._T))

    def _evaluate(self, y, u, d, where: str) -> None:
        """:func:`_derivative` at the flat state ``y`` under the thrust ``u`` (any array-like) and
        one flat disturbance sample ``d``, into ``self._dy`` and ``self._T``. The sizes are checked
        first: the compiled kernel does not check its indices."""
        n = self.n
        y, u = _flat(y), _flat(u)
        if len(y) != 18 + 6 * n or len(u) != 3 * n or len(d) != 6 + 3 * n:
            raise ValueError(f'{where}: need a state of N = {n} UAVs, thrusts ({n}, 3) and disturbances (3,), '
                             f'({n}, 3), (3,); got {len(y)}, {len(u)} and {len(d)} numbers')
        _derivative(y, u, d, 0, self._P, n, self._dy, self._T)

    def tensions(self, state: PlantState, u: np.ndarray, d_xL: np.ndarray, d_xi: np.ndarray,
                 d_RL: np.ndarray) -> np.ndarray:
        """Cable tensions T_i (N,) [N] at ``state`` under thrust ``u`` and the given disturbances."""
        return self.accelerations(state, u, d_xL, d_xi, d_RL)[3]

    def _tensions_flat(self, y, u, d) -> np.ndarray:
        """:meth:`tensions` at the flat state ``y`` with one flat disturbance sample ``d`` (the
        same numbers: the same kernel on the same inputs)."""
        self._evaluate(y, u, d, 'Plant.tensions')
        return np.array(self._T)

    # --- derived quantities ----------------------------------------------------------------
    def _kinematics_flat(self, y) -> np.ndarray:
        """Attachment points, UAV positions and UAV velocities at the flat state ``y``
        (``integrator.py``'s layout): one new array (3, N, 3), see :func:`_kinematics`."""
        y = _flat(y)
        if len(y) != 18 + 6 * self.n:
            raise ValueError(f'PayloadCableModel: need a state of N = {self.n} UAVs ({18 + 6 * self.n} numbers), '
                             f'got {len(y)} numbers')
        out = _buffer(9 * self.n)
        _kinematics(y, self._P, self.n, out)
        return np.asarray(out, dtype=np.float64).reshape(3, self.n, 3)

    def _kinematics_of(self, state: PlantState) -> np.ndarray:
        return self._kinematics_flat(np.concatenate((state.x, state.v, np.reshape(state.R, 9), state.Omega,
                                                    np.reshape(state.q, -1), np.reshape(state.omega, -1))))

    def kinematics(self, state: PlantState) -> np.ndarray:
        """Attachment points ``x_L + R rho_i``, UAV positions and UAV velocities of ``state``:
        one new array (3, N, 3) [m, m, m/s; world] (the three methods below in one evaluation)."""
        return self._kinematics_of(state)

    def attachment_points_world(self, state: PlantState) -> np.ndarray:
        """``x_L + R rho_i`` (N, 3) [m; world]."""
        return self._kinematics_of(state)[0]

    def uav_positions(self, state: PlantState) -> np.ndarray:
        """``x_i = x_L + R rho_i + l_i q_i`` (N, 3) [m; world]."""
        return self._kinematics_of(state)[1]

    def uav_velocities(self, state: PlantState) -> np.ndarray:
        """``v_i = v_L + R (Omega x rho_i) + l_i omega_i x q_i`` (N, 3) [m/s; world]."""
        return self._kinematics_of(state)[2]

    def energy(self, state: PlantState) -> float:
        """Kinetic + gravitational potential energy of the payload and the point-mass UAVs [J]
        (UAVs whose cable was released are not part of it).

        The zero of the potential is at height 0. Thrust and disturbances are not included.
        """
        vi = self.uav_velocities(state)
        xi = self.uav_positions(state)
        m = self.m * self.attached                 # a released UAV has left the system
        kin = (0.5 * self.m_L * float(state.v @ state.v) + 0.5 * float(state.Omega @ self.J @ state.Omega)
               + 0.5 * float(np.sum(m * np.einsum('ij,ij->i', vi, vi))))
        pot = self.g * (self.m_L * float(state.x[2]) + float(m @ xi[:, 2]))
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
        ``sum rho_i x (T_i e3) = 0`` (``SystemParams.hover_tensions``). A helper for tests and
        start-ups; ``state`` is accepted for symmetry and ignored.
        """
        t = self.system.hover_tensions()
        u = np.zeros((self.n, 3))
        u[:, 2] = self.m * self.g + t
        return u

    def swaying_thrust(self, t: float, amplitude=(0.6, 0.45, 0.9)) -> np.ndarray:
        """An open-loop test input (N, 3) [N; world] at ``t`` [s]: :meth:`hover_thrust` plus
        sinusoids of ``amplitude`` [N] per axis (x, y, z) at 1.3, 0.9, 2.1 rad/s, phased per UAV,
        so the team drifts and swings with every cable taut (tests, benchmarks, plant comparisons)."""
        k = np.arange(self.n)
        ax, ay, az = amplitude
        u = self.hover_thrust()
        u[:, 0] += ax * np.sin(1.3 * t + k)
        u[:, 1] += ay * np.cos(0.9 * t + 2.0 * k)
        u[:, 2] += az * np.sin(2.1 * t + 0.7 * k)
        return u
