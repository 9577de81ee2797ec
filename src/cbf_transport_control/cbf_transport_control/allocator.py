"""The allocator: payload controller, force split, predicted payload accelerations, anti-windup.

One step (docs/architecture.md, step 2), from the team state of t_k: the payload, every cable,
and what the plant applied of each UAV's last command (``feedback``: its disturbance estimate and
CBF-active flag; in lockstep the commands of t_{k-1}):

1. reference ``at(t_k)`` (the trajectory, and the live paths accepted so far:
   :meth:`Allocator.replace_reference`, ``live_reference.py``); the UAVs' estimates ``Delta-bar_xi`` from ``feedback[i].
   disturbance_estimate`` (zeros before a UAV's first command), their parallel parts
   ``Delta-bar_xi^par = q_i q_i^T Delta-bar_xi``;
2. F^d, M^d (eqs. 12-13, ``payload_controller.py``);
3. the split mu_i^d (eq. 17, or the constrained split of the robust variant, ``allocation.py``);
4. the predicted accelerations (docs/paper/notes.md): with ``mu_i = q_i q_i^T mu_i^d`` and the estimates
   in place of the disturbances, eqs. (1)-(2) with ``u_par`` of eq. (11) reduce exactly to::

       x_L''   = (Delta-bar_xL + sum (mu_i + Delta-bar_xi^par)) / m_L - g e3                [world]
       Omega_L' = J_L^-1 (Delta-bar_RL + sum hat(rho_i) R_L^T (mu_i + Delta-bar_xi^par)
                          - Omega_L x J_L Omega_L)                                         [body]

   explicit: no algebraic loop and no numerical differentiation of the state;
5. the anti-windup flag ``hold`` (with ``estimators.hold_on_constraint``): a cone or tension
   constraint of the split binds now, or some UAV's filter changed its nominal input at t_{k-1}
   (``feedback[i].constraint_active``); the same flag pauses the payload estimators here and
   goes to every UAV in ``AllocatorCommand.hold_estimates``;
6. the payload estimators (eqs. 25-26) advance to the value of the next step.

Lost UAVs (a cable whose ``status`` is not ACTIVE in the team state, or
:meth:`Allocator.set_active`): the split is rebuilt over the remaining UAVs' rho_i
(any N >= 3 spans the wrench space unless the points are collinear); a lost UAV gets no command,
and the force its cable still applies to the payload (``tension_j q_j`` from its cable state:
with ``graph.uav_loss: hold`` its mass hangs on the cable; ``drop`` releases it: 0 N) is taken
off the desired wrench
before the split and counted in the predicted accelerations. With fewer than 3 UAVs left the
attitude is uncontrollable: every step is degraded (below) over the remaining UAVs.

Degraded inputs (a wrong number of cable states, or any non-finite number): every UAV is asked
for its hover share of the payload weight, vertical (``mu_i^d = m_L g / N e3``), with zero
predicted accelerations and ``hold_estimates``; status SPLIT_DEGRADED.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from cbf_transport_common.geometry import hat, rotation_to_quaternion
from cbf_transport_common.states import ACTIVE, AllocatorCommand, PathAnswer, PathRequest, TeamState
from cbf_transport_common.system import SystemParams

from .allocation import (
    SPLIT_CONSTRAINED,
    SPLIT_CONSTRAINED_ACTIVE,
    SPLIT_DEGRADED,
    SPLIT_FALLBACK,
    SPLIT_MIN_NORM,
    ConstrainedSplit,
    MinNormSplit,
)
from .live_reference import as_switcher
from .params import ControllerParams, cone_half_angle_for_split
from .path_feasibility import FeasibilityLimits
from .payload_controller import PayloadController


@dataclass
class AllocatorStatusData:
    """Mirror of ``cbf_transport_msgs/AllocatorStatus`` (units and frames as there).

    ``reference_rotation`` is R_L^d (3, 3); :attr:`reference_orientation` gives the message's
    quaternion ``[x, y, z, w]``.
    """

    SPLIT_MIN_NORM = SPLIT_MIN_NORM
    SPLIT_CONSTRAINED = SPLIT_CONSTRAINED
    SPLIT_CONSTRAINED_ACTIVE = SPLIT_CONSTRAINED_ACTIVE
    SPLIT_FALLBACK = SPLIT_FALLBACK
    SPLIT_DEGRADED = SPLIT_DEGRADED

    stamp_ns: int
    reference_position: np.ndarray       # x_L^d [m; world]
    reference_velocity: np.ndarray       # x_L^d' [m/s; world]
    reference_rotation: np.ndarray       # R_L^d, body -> world (3, 3)
    desired_force: np.ndarray            # F^d [N; world]
    desired_moment: np.ndarray           # M^d [N m; body]
    wrench_residual: float               # |P nu - [R^T F^d; M^d]| [N, N m]
    split_status: int                    # SPLIT_*
    solve_time: float                    # wall time of the split [s]
    payload_force_disturbance_estimate: np.ndarray   # Delta-bar_xL [N; world]
    payload_moment_disturbance_estimate: np.ndarray  # Delta-bar_RL [N m; body]
    estimates_held: bool
    active_uavs: list[int] = field(default_factory=list)

    @property
    def reference_orientation(self) -> np.ndarray:
        """R_L^d as the message's unit quaternion ``[x, y, z, w]``."""
        return rotation_to_quaternion(self.reference_rotation)


class Allocator:
    """The allocator of one control step (see the module docstring)."""

    def __init__(self, system: SystemParams, params: ControllerParams, trajectory):
        self.sys = system
        self.p = params
        self.traj = as_switcher(trajectory, FeasibilityLimits.from_params(system, params))
        self.last_stamp_ns: int | None = None    # the last step computed
        self.n = system.n
        self.rho = np.array(system.attachment_points, dtype=float)
        self.m_L = float(system.payload_mass)
        self.J = np.array(system.payload_inertia, dtype=float)
        self.J_inv = np.linalg.inv(self.J)
        self.g_e3 = np.array([0.0, 0.0, system.gravity])
        self.ctrl = PayloadController(system, params)
        self.split = self._make_split(self.rho)
        self._zeros = np.zeros((self.n, 3))
        self.active = list(range(1, self.n + 1))
        self.full_split = self.split
        # [hat(rho_1) ... hat(rho_N)] (3 x 3N): sum_i rho_i x v_i = Hrho @ v.ravel()
        self.Hrho = np.hstack([hat(r) for r in self.rho])

    def _make_split(self, rho: np.ndarray):
        """The split of ``controller.split.mode`` over the attachment points ``rho`` (M, 3)."""
        sp = self.p.split
        if sp.mode == 'constrained':
            return ConstrainedSplit(rho, cone_half_angle_for_split(self.sys.cone_half_angle, sp), sp.facets,
                                    sp.tension_min, sp.moment_weight, sp.regularization, self.p.qp, sp.solver)
        return MinNormSplit(rho)

    def set_active(self, active) -> bool:
        """Split over the UAVs ``active`` (1-based) only; False when fewer than 3 remain
        (every later step is degraded: the payload attitude cannot be controlled)."""
        active = sorted(set(int(i) for i in active))
        if active == self.active:
            return len(active) >= 3
        self.active = active
        if len(active) == self.n:
            self.split = self.full_split
        elif len(active) >= 3:
            self.split = self._make_split(self.rho[[i - 1 for i in active]])
        return len(active) >= 3

    def replace_reference(self, request: PathRequest) -> PathAnswer:
        """A live path (``live_reference.ReferenceSwitcher.submit``), decided at the last step
        computed: accepted (the reference switches at the answer's ``switch_ns``) or rejected
        with the reason (the reference is unchanged)."""
        return self.traj.submit(request, self.last_stamp_ns)

    def step(self, team: TeamState) -> tuple[list[AllocatorCommand], AllocatorStatusData]:
        payload, cables = team.payload, team.cables
        stamp = payload.stamp_ns
        self.last_stamp_ns = stamp
        ref = self.traj.at(payload.t)
        n = self.n
        lost = {c.uav_index for c in cables if c.status != ACTIVE}
        if lost - (set(range(1, n + 1)) - set(self.active)):
            self.set_active([i for i in self.active if i not in lost])
        D = self._zeros.copy()
        fresh = [f for f in team.feedback if f.command_valid and f.uav_index in self.active]
        for f in fresh:
            D[f.uav_index - 1] = f.disturbance_estimate
        x, v, R, Om = payload.position, payload.velocity, payload.rotation, payload.angular_velocity
        if len(cables) != n or len(self.active) < 3:
            return self._degraded(stamp, ref)
        Q = np.array([c.direction for c in cables])                   # (N, 3)
        W = np.array([c.angular_velocity for c in cables])
        if not math.isfinite(float(D.sum() + x.sum() + v.sum() + R.sum() + Om.sum() + Q.sum() + W.sum())):
            return self._degraded(stamp, ref)
        Dpar = Q * np.einsum('ij,ij->i', Q, D)[:, None]               # q q^T Delta-bar_xi
        par_F = Dpar.sum(axis=0)
        par_M = self.Hrho @ (Dpar @ R).ravel()                        # sum hat(rho_i) R^T D^par
        F, M, err = self.ctrl.wrench(x, v, R, Om, ref, par_F, par_M)
        full = len(self.active) == n
        if full:
            res = self.split(R, F, M)
            mu_d = res.mu
        else:
            lost = [j for j in range(n) if j + 1 not in self.active]
            f_lost = np.array([cables[j].tension * Q[j] for j in lost])
            f_lost = np.where(np.isfinite(f_lost), f_lost, 0.0)
            F_rest = F - f_lost.sum(axis=0)
            M_rest = M - sum(np.cross(self.rho[j], R.T @ f) for j, f in zip(lost, f_lost))
            res = self.split(R, F_rest, M_rest)
            mu_d = np.zeros((n, 3))
            mu_d[[i - 1 for i in self.active]] = res.mu
        # predicted accelerations (explicit, from mu_i = q_i q_i^T mu_i^d and the estimates)
        mu = Q * np.einsum('ij,ij->i', Q, mu_d)[:, None]
        if not full:
            for j, f in zip(lost, f_lost):
                mu[j] = f
        f_c = mu + Dpar
        D_xL = self.ctrl.est_xL.value
        D_RL = self.ctrl.est_RL.value
        xdd = (D_xL + f_c.sum(axis=0)) / self.m_L - self.g_e3
        JO = self.J @ Om
        Md = D_RL + self.Hrho @ (f_c @ R).ravel() - np.array([
            Om[1] * JO[2] - Om[2] * JO[1], Om[2] * JO[0] - Om[0] * JO[2], Om[0] * JO[1] - Om[1] * JO[0]])
        Omd = self.J_inv @ Md
        held = False
        if self.p.estimators.hold_on_constraint:
            held = res.active or self.ctrl.limited or any(f.constraint_active for f in fresh)
        status = AllocatorStatusData(stamp, ref.x, ref.v, ref.R, F, M, res.residual, res.status,
                                     res.solve_time, D_xL.copy(), D_RL.copy(), held,
                                     list(self.active))
        self.ctrl.update_estimates(stamp, err, held)
        cmds = [AllocatorCommand(stamp, i, mu_d[i - 1].copy(), xdd, Omd, err.e_x, err.e_v, err.e_R,
                                 err.e_Omega, held) for i in self.active]
        return cmds, status

    def _degraded(self, stamp: int, ref) -> tuple[list[AllocatorCommand], AllocatorStatusData]:
        t0 = time.perf_counter()
        k = max(len(self.active), 1)
        share = np.array([0.0, 0.0, self.m_L * self.sys.gravity / k])
        z = np.zeros(3)
        cmds = [AllocatorCommand(stamp, i, share.copy(), z.copy(), z.copy(), z.copy(), z.copy(),
                                 z.copy(), z.copy(), True) for i in self.active]
        status = AllocatorStatusData(stamp, ref.x, ref.v, ref.R, share * k, z.copy(), 0.0,
                                     SPLIT_DEGRADED, time.perf_counter() - t0,
                                     self.ctrl.est_xL.value.copy(), self.ctrl.est_RL.value.copy(),
                                     True, list(self.active))
        return cmds, status
