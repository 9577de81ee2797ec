"""Shared cases for the MuJoCo plant tests (a plain module with a unique name, not a conftest):
the systems, a forcing that keeps every cable taut, and a side-by-side run of both plants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.system import SystemParams
from cbf_transport_mujoco.model import MujocoParams
from cbf_transport_mujoco.plant import MujocoPlant
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.dynamics import PayloadCableModel
from cbf_transport_sim.plant import Plant, initial_state_hanging

PERIOD_NS = 5_000_000                      # 200 Hz, the paper config's control rate
RHO4 = np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]])


def system(n: int) -> SystemParams:
    """N = 3: section 5.1; N = 4: the same payload with attachment points [+-0.4, +-0.3, 0.2]."""
    if n == 3:
        return SystemParams()
    return SystemParams(uav_mass=np.ones(4), cable_length=np.ones(4), attachment_points=RHO4.copy())


def taut_thrust(model: PayloadCableModel, t: float) -> np.ndarray:
    """The hover share of every UAV plus smooth sinusoids of 0.45-0.9 N, different per UAV and
    axis: the team moves and swings, every cable stays taut (min tension > 2 N, checked) and
    the UAVs stay apart."""
    k = np.arange(model.n)
    u = model.hover_thrust()
    u[:, 0] += 0.6 * np.sin(1.3 * t + k)
    u[:, 1] += 0.45 * np.cos(0.9 * t + 2.0 * k)
    u[:, 2] += 0.9 * np.sin(2.1 * t + 0.7 * k)
    return u


@dataclass
class PairRun:
    """Largest differences between the plants over a run, and what each saw."""

    x_err: float            # max |x_L difference| [m]
    q_err: float            # max |q_i difference| (any component, any cable) [-]
    R_err: float            # max |R_L difference| (any entry) [-]
    tension_err: float      # max |tension difference| [N]
    min_tension_sim: float  # the project's plant, smallest RK-stage tension [N]
    mj: MujocoPlant


def run_pair(n: int, duration: float = 3.0, substeps: int = 5, mj_system: SystemParams | None = None,
             params: MujocoParams | None = None) -> PairRun:
    """Both plants from the hanging start under :func:`taut_thrust` and the 5.1 disturbances.

    ``mj_system`` builds the MuJoCo plant from other parameters (to show that a wrong model
    breaks the agreement); the project's plant always runs at 5 RK4 substeps (1 ms).
    """
    sysp = system(n)
    model = PayloadCableModel(sysp)
    dist = PaperDisturbances(n)
    start = initial_state_hanging(sysp)
    ref = Plant(sysp, dist, PERIOD_NS, 5, start, model.hover_thrust())
    mj = MujocoPlant(mj_system or sysp, dist, PERIOD_NS, substeps, start, model.hover_thrust(), params)
    xe = qe = re = te = 0.0
    for _ in range(int(round(duration / (PERIOD_NS * 1e-9)))):
        u = taut_thrust(model, ref.t)
        ref.step(u)
        mj.step(u)
        pa, ca = ref.observe()
        pb, cb = mj.observe()
        assert pa.stamp_ns == pb.stamp_ns
        xe = max(xe, float(np.max(np.abs(pa.position - pb.position))))
        re = max(re, float(np.max(np.abs(pa.rotation - pb.rotation))))
        qe = max(qe, max(float(np.max(np.abs(a.direction - b.direction))) for a, b in zip(ca, cb)))
        te = max(te, max(abs(a.tension - b.tension) for a, b in zip(ca, cb)))
    return PairRun(xe, qe, re, te, ref.min_tension, mj)
