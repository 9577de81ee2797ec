"""The estimator's test drive (a plain module with a unique name, not a conftest): the rigid plant
with its motion-capture sensor, the frames and the commands fed to a ``TeamEstimator`` as a
node would, and the errors of every estimate against the plant's true state at that time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cbf_transport_common.geometry import expm_so3
from cbf_transport_common.system import SystemParams
from cbf_transport_estimation.kalman import log_so3
from cbf_transport_estimation.params import EstimatorParams
from cbf_transport_estimation.team_estimator import TeamEstimator
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.disturbances import PaperDisturbances, ZeroDisturbances
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.plant import Plant, initial_state_hanging
from cbf_transport_sim.sensors import SensorParams

SYSTEM = SystemParams()
PERIOD_NS = 5_000_000                  # 200 Hz control steps, 5 RK4 substeps (1 ms grid)
LAB = SensorParams(enabled=True, rate=120.0, latency=0.010, position_noise=0.001,
                   attitude_noise=math.radians(0.5), dropout=0.01, seed=1)
EXACT = SensorParams(enabled=True, rate=120.0, latency=0.0, position_noise=0.0, attitude_noise=0.0, dropout=0.0)


def swinging_state() -> PlantState:
    """Cables tilted 6-11 degrees and swinging, the payload moving and turning."""
    e3 = np.array([0.0, 0.0, 1.0])
    q = np.array([expm_so3(np.array(a)) @ e3 for a in ([0.12, 0.05, 0.0], [-0.1, 0.1, 0.0], [0.05, -0.15, 0.0])])
    om = np.array([[0.4, -0.3, 0.2], [-0.2, 0.5, 0.1], [0.3, 0.3, -0.4]])
    om -= q * np.sum(q * om, axis=1)[:, None]
    return PlantState(np.array([0.1, -0.2, 0.3]), np.array([0.3, 0.2, -0.1]), expm_so3(np.array([0.05, -0.03, 0.2])),
                      np.array([0.2, -0.1, 0.3]), q, om)


def wobbly(model: PayloadCableModel, t: float) -> np.ndarray:
    """Hover thrust plus a few newtons of smooth wobble, different on every UAV and axis."""
    k = np.arange(model.n)
    u = model.hover_thrust()
    u[:, 0] += 2.0 * np.sin(1.3 * t + k)
    u[:, 1] += 1.5 * np.cos(0.9 * t + 2.0 * k)
    u[:, 2] += 3.0 * np.sin(2.1 * t + 0.7 * k)
    return u


@dataclass
class Drive:
    """Errors of the estimates at the control times after ``warm`` s (rows per step): ``x``,
    ``v`` [m, m/s], ``R`` (body rotation vector) [rad], ``Omega`` [rad/s], ``q``, ``omega`` (N, 3);
    the uncompensated ones (the filters at their own time, taken as the state at t_k): ``x_late``,
    ``q_late``; the estimates' ``info`` dicts; the estimator and the plant."""

    x: list = field(default_factory=list)
    v: list = field(default_factory=list)
    R: list = field(default_factory=list)
    Omega: list = field(default_factory=list)
    q: list = field(default_factory=list)
    omega: list = field(default_factory=list)
    x_late: list = field(default_factory=list)
    q_late: list = field(default_factory=list)
    info: list = field(default_factory=list)
    estimator: TeamEstimator | None = None
    plant: Plant | None = None

    def rms(self, name: str) -> float:
        """RMS of the error norms of ``name`` (every UAV pooled for q and omega)."""
        a = np.asarray(getattr(self, name), dtype=float).reshape(-1, 3)
        return math.sqrt(float(np.mean(np.sum(a * a, axis=1))))


def drive(duration: float, sensors: SensorParams = LAB, params: EstimatorParams | None = None,
          disturbances: bool = True, moving: bool = False, warm: float = 0.5, stop_frames: float | None = None) -> Drive:
    """Run the plant ``duration`` s: hover thrust from rest (``moving``: the wobbly thrust from the
    swinging state), the paper's disturbances (or none); every step the frames arrived by then
    go to the estimator, it estimates the state at the step's time, and the step's command is
    recorded. ``stop_frames``: no frame is given to the estimator from that time on [s]."""
    model = PayloadCableModel(SYSTEM)
    hover = model.hover_thrust()
    plant = Plant(SYSTEM, PaperDisturbances(3) if disturbances else ZeroDisturbances(3), PERIOD_NS, 5,
                  swinging_state() if moving else initial_state_hanging(SYSTEM), hover, sensors=sensors)
    est = TeamEstimator(SYSTEM, params)
    out = Drive(estimator=est, plant=plant)
    for _ in range(int(round(duration / (PERIOD_NS * 1e-9)))):
        t = plant.stamp_ns
        frames = plant.frames_due(t)
        if stop_frames is None or plant.t < stop_frames:
            for f in frames:
                est.add_frame(f)
        if est.ready and plant.t >= warm:
            p, c, info = est.estimate(t)
            tp, tc = plant.observe()
            out.x.append(p.position - tp.position)
            out.v.append(p.velocity - tp.velocity)
            out.R.append(log_so3(tp.rotation.T @ p.rotation))
            out.Omega.append(p.angular_velocity - tp.angular_velocity)
            out.q.append([c[i].direction - tc[i].direction for i in range(3)])
            out.omega.append([c[i].angular_velocity - tc[i].angular_velocity for i in range(3)])
            out.info.append(info)
            pl, cl, _ = est.estimate(info['filter_ns'])
            out.x_late.append(pl.position - tp.position)
            out.q_late.append([cl[i].direction - tc[i].direction for i in range(3)])
        u = wobbly(model, plant.t) if moving else hover
        est.add_command(t, u)
        plant.step(u)
    return out
