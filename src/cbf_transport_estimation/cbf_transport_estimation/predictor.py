"""The mean of the latency compensation: the coupled payload-and-cables model (``cbf_transport_sim``:
eqs. 1-5, RK4 with its projection) integrated over the commanded thrusts applied in between.

The commands are held from their stamps (as the plant applies them: the command stamped t_k
acts on ``[t_k, t_k+1)``); before the first command the ``initial`` thrust applies (hover by
default). No disturbances: what the model does not know is the filters' process noise. With
``lag`` > 0 (``estimator.actuator_lag``: the estimator's model of the vehicles' motors, which the
controllers do not know) the force applied follows each command with that first-order lag, as
the plant's actuators apply it, evaluated at every RK4 stage time (the samples
``actuators.LaggedDisturbances`` gives the plant's integrator).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.integrator import RK4Integrator


class CommandHistory:
    """Commanded thrusts ``u`` (N, 3) [N; world] with their stamps [ns], held from their stamps."""

    def __init__(self, initial: np.ndarray, lag: float = 0.0):
        self.initial = np.array(initial, dtype=float)
        self.lag = float(lag)
        self._stamps: list[int] = []
        self._u: list[np.ndarray] = []
        self._f: list[np.ndarray] = []      # the applied force at each command's stamp (with a lag)

    def __len__(self) -> int:
        return len(self._stamps)

    def add(self, stamp_ns: int, u: np.ndarray) -> None:
        """Record the command stamped ``stamp_ns`` (a second one with the same stamp replaces it)."""
        u = np.array(u, dtype=float).reshape(self.initial.shape)
        if not np.all(np.isfinite(u)):
            raise ValueError(f'CommandHistory.add: the command stamped {stamp_ns} ns is not finite: {u.tolist()}')
        k = bisect.bisect_left(self._stamps, int(stamp_ns))
        if k < len(self._stamps) and self._stamps[k] == stamp_ns:
            self._u[k] = u
        else:
            f0 = self.applied(int(stamp_ns))
            self._stamps.insert(k, int(stamp_ns))
            self._u.insert(k, u)
            self._f.insert(k, f0)
        for j in range(k + 1, len(self._stamps)):       # a command out of order: later starts follow
            self._f[j] = self._lagged(j - 1, self._stamps[j])

    def _lagged(self, k: int, t_ns: int) -> np.ndarray:
        """The force applied at ``t_ns`` under command ``k`` (from its stamp's applied force)."""
        u, f0 = self._u[k], self._f[k]
        if self.lag <= 0.0:
            return u
        return u + (f0 - u) * math.exp(-(t_ns - self._stamps[k]) * 1e-9 / self.lag)

    def applied(self, t_ns: int) -> np.ndarray:
        """The force applied at ``t_ns``: the command in force, or with ``lag`` its lagged value."""
        if self.lag <= 0.0:
            return self.at(t_ns)
        k = bisect.bisect_right(self._stamps, int(t_ns)) - 1
        return self.initial if k < 0 else self._lagged(k, int(t_ns))

    def at(self, t_ns: int) -> np.ndarray:
        """The command in force at ``t_ns``."""
        k = bisect.bisect_right(self._stamps, int(t_ns)) - 1
        return self.initial if k < 0 else self._u[k]

    def segments(self, t0_ns: int, t1_ns: int) -> list[tuple[int, int, np.ndarray]]:
        """``[(a, b, u)]``: the pieces of ``[t0, t1]`` [ns] with one command ``u`` each."""
        out = []
        a = int(t0_ns)
        k = bisect.bisect_right(self._stamps, a)
        while a < t1_ns:
            b = min(int(t1_ns), self._stamps[k]) if k < len(self._stamps) else int(t1_ns)
            if b > a:
                out.append((a, b, self.at(a)))
            a = b
            k += 1
        return out

    def prune(self, t_ns: int) -> None:
        """Forget the commands superseded before ``t_ns`` (the one in force then is kept)."""
        k = bisect.bisect_right(self._stamps, int(t_ns)) - 1
        if k > 0:
            del self._stamps[:k]
            del self._u[:k]
            del self._f[:k]


class ModelPredictor:
    """The coupled model integrated over the commands (module docstring); RK4 steps of at most
    ``step`` s, equal within each command's piece."""

    def __init__(self, model: PayloadCableModel, step: float):
        self.model = model
        self.integrator = RK4Integrator(model)
        self.step = float(step)

    def predict(self, state: PlantState, t0_ns: int, t1_ns: int, commands: CommandHistory) -> PlantState:
        """The state at ``t1_ns`` from ``state`` at ``t0_ns`` [ns] (``t1 >= t0``; a new object):
        every command's piece in one kernel call (``RK4Integrator.pieces_flat``)."""
        it = self.integrator
        pieces = []
        for a, b, u in commands.segments(t0_ns, t1_ns):
            dt = (b - a) * 1e-9
            steps = max(1, math.ceil(dt / self.step - 1e-9))
            pieces.append((dt / steps, steps, u, commands.applied(a) - u))
        if not pieces:
            return it.unpack(it.pack(state))
        y, _ = it.pieces_flat(it.pack(state), pieces, commands.lag)
        return it.unpack(np.asarray(y, dtype=float))

    def tensions(self, state: PlantState, u: np.ndarray) -> np.ndarray:
        """The model's tensions (N,) [N] at ``state`` under the thrust ``u`` and no disturbance."""
        z = np.zeros(3)
        return self.model.tensions(state, u, z, np.zeros((self.model.n, 3)), z)

    def kinematics(self, state: PlantState) -> tuple[np.ndarray, np.ndarray]:
        """UAV positions and velocities (N, 3) [m, m/s; world] of ``state`` (on the cables)."""
        k = self.model.kinematics(state)
        return k[1], k[2]
