"""Both plants side by side in one process: the MuJoCo plant against the project's rigid plant.

Where the two models agree -- every cable taut, no contact -- they must give the same motion.
:func:`run_pair` drives both from the hanging start with the same thrusts and disturbances and
returns the largest differences. Used by ``tests/mujoco/test_agreement.py`` and by the benchmark
(``bench.py``), which also sweeps the MuJoCo step and integrator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbf_transport_common.system import SystemParams
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances
from cbf_transport_sim.plant import Plant, initial_state_hanging

from .model import MujocoParams
from .plant import MujocoPlant

PERIOD_NS = 5_000_000                      # 200 Hz, the paper config's control rate
#: the 4-UAV team: the 5.1 payload with attachment points [+-0.4, +-0.3, 0.2] [m; body]
RHO4 = np.array([[0.4, 0.3, 0.2], [-0.4, 0.3, 0.2], [-0.4, -0.3, 0.2], [0.4, -0.3, 0.2]])


def system(n: int) -> SystemParams:
    """N = 3: section 5.1 of the paper; N = 4: the same payload and UAVs on :data:`RHO4`."""
    if n == 3:
        return SystemParams()
    if n == 4:
        return SystemParams(uav_mass=np.ones(4), cable_length=np.ones(4), attachment_points=RHO4.copy())
    raise ValueError(f'compare.system: N must be 3 or 4, got {n}')


def taut_thrust(model: PayloadCableModel, t: float) -> np.ndarray:
    """Thrust (N, 3) [N; world] at ``t`` [s]: ``model.swaying_thrust`` (the hover share plus
    sinusoids of 0.45-0.9 N). Under the 5.1 disturbances the team drifts and swings for seconds
    with every cable taut and the UAVs apart (the test checks both)."""
    return model.swaying_thrust(t)


@dataclass
class PairRun:
    """Largest differences between the plants over a run (max over control steps), and the plants."""

    x_err: float            # max |x_L difference|, any component [m]
    q_err: float            # max |q_i difference|, any component, any cable [-]
    R_err: float            # max |R_L difference|, any entry [-]
    tension_err: float      # max |tension difference| [N]
    min_tension_sim: float  # the project's plant: smallest RK-stage tension of the run [N]
    ref: Plant
    mj: MujocoPlant


def run_pair(n: int, duration: float = 3.0, substeps: int = 5, mj_system: SystemParams | None = None,
             params: MujocoParams | None = None, extra: np.ndarray | None = None) -> PairRun:
    """Both plants of :func:`system` ``(n)`` from the hanging start for ``duration`` [s] at 200 Hz
    under :func:`taut_thrust` and the disturbances of section 5.1.

    ``substeps`` and ``params`` set the MuJoCo plant's step and settings; ``mj_system`` builds it
    from other physical parameters (a wrong model, to show that the comparison notices). The
    project's plant always runs at its configured 5 RK4 substeps (1 ms). ``extra`` (N, 3) [N] is
    added to every thrust (e.g. less lift on one UAV: a lightly loaded cable).
    """
    sysp = system(n)
    model = PayloadCableModel(sysp)
    dist = PaperDisturbances(n)
    start = initial_state_hanging(sysp)
    ref = Plant(sysp, dist, PERIOD_NS, 5, start, model.hover_thrust())
    mj = MujocoPlant(mj_system or sysp, dist, PERIOD_NS, substeps, start, model.hover_thrust(), params)
    xe = qe = re = te = 0.0
    for _ in range(int(round(duration / (PERIOD_NS * 1e-9)))):
        u = taut_thrust(model, ref.t) if extra is None else taut_thrust(model, ref.t) + extra
        ref.step(u)
        mj.step(u)
        pa, ca = ref.observe()
        pb, cb = mj.observe()
        xe = max(xe, float(np.max(np.abs(pa.position - pb.position))))
        re = max(re, float(np.max(np.abs(pa.rotation - pb.rotation))))
        qe = max(qe, max(float(np.max(np.abs(a.direction - b.direction))) for a, b in zip(ca, cb)))
        te = max(te, max(abs(a.tension - b.tension) for a, b in zip(ca, cb)))
    return PairRun(xe, qe, re, te, ref.min_tension, ref, mj)
