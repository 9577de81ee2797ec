"""The mean of the latency compensation: the coupled payload-and-cables model (``cbf_transport_sim``:
eqs. 1-5, RK4 with its projection) integrated over the commanded thrusts applied in between.

The commands are held from their stamps (as the plant applies them: the command stamped t_k
acts on ``[t_k, t_k+1)``); before the first command the ``initial`` thrust applies (hover by
default). No disturbances: what the model does not know is the filters' process noise. The
model does not know the actuators' lag either (the controllers do not).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import ZeroDisturbances
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.integrator import RK4Integrator


class CommandHistory:
    """Commanded thrusts ``u`` (N, 3) [N; world] with their stamps [ns], held from their stamps."""

    def __init__(self, initial: np.ndarray):
        self.initial = np.array(initial, dtype=float)
        self._stamps: list[int] = []
        self._u: list[np.ndarray] = []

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
            self._stamps.insert(k, int(stamp_ns))
            self._u.insert(k, u)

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


class ModelPredictor:
    """The coupled model integrated over the commands (module docstring); RK4 steps of at most
    ``step`` s, equal within each command's piece."""

    def __init__(self, model: PayloadCableModel, step: float):
        self.model = model
        self.integrator = RK4Integrator(model)
        self.step = float(step)
        self._zero = ZeroDisturbances(model.n)

    def predict(self, state: PlantState, t0_ns: int, t1_ns: int, commands: CommandHistory) -> PlantState:
        """The state at ``t1_ns`` from ``state`` at ``t0_ns`` [ns] (``t1 >= t0``; a new object)."""
        it = self.integrator
        y = it.pack(state)
        for a, b, u in commands.segments(t0_ns, t1_ns):
            dt = (b - a) * 1e-9
            steps = max(1, math.ceil(dt / self.step - 1e-9))
            y, _ = it.steps_flat(y, u, self._zero, a * 1e-9, dt / steps, steps)
            y = np.asarray(y, dtype=float)
        return it.unpack(y)

    def tensions(self, state: PlantState, u: np.ndarray) -> np.ndarray:
        """The model's tensions (N,) [N] at ``state`` under the thrust ``u`` and no disturbance."""
        z = np.zeros(3)
        return self.model.tensions(state, u, z, np.zeros((self.model.n, 3)), z)

    def kinematics(self, state: PlantState) -> tuple[np.ndarray, np.ndarray]:
        """UAV positions and velocities (N, 3) [m, m/s; world] of ``state`` (on the cables)."""
        return self.model.uav_positions(state), self.model.uav_velocities(state)
