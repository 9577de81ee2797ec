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

Steps 1-6 run in the compiled kernels of ``allocator_kernels.py`` on flat buffers (one call with
the minimum-norm split; the constrained split runs in Python between two calls).
:meth:`Allocator.step_arrays` is the step on the team observation
(``cbf_transport_common.observation``) and the feedback rows; :meth:`Allocator.step` packs a
``TeamState`` into them and unpacks the result into the message objects.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from cbf_transport_common.geometry import rotation_to_quaternion
from cbf_transport_common.observation import layout, pack
from cbf_transport_common.states import ACTIVE, AllocatorCommand, PathAnswer, PathRequest, TeamState, stamp_to_seconds
from cbf_transport_common.system import SystemParams

from . import allocator_kernels as K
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
    solve_time: float                    # wall time of the constrained split [s] (0 for the min-norm split)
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
        self.n = n = system.n
        self.rho = np.array(system.attachment_points, dtype=float)
        self.m_L = float(system.payload_mass)
        self.ctrl = PayloadController(system, params)
        self.split = self._make_split(self.rho)
        self.active = list(range(1, n + 1))
        self.full_split = self.split
        self.PA = np.zeros(K.A_SIZE)
        self.ctrl.constants(self.PA)
        self.rho_flat = np.ascontiguousarray(self.rho.ravel())
        self.mask = np.ones(n)                    # 1 for the UAVs the split is over
        self.L = layout(n)
        self.work = np.zeros(K.work_size(n))
        # step()'s buffers: the observation, the feedback rows, the status, the commands
        self._obs = np.zeros(self.L.size)
        self._fb = np.zeros((n, K.F_SIZE))
        self._aout = np.zeros(K.S_SIZE)
        self._cmds = np.zeros((n, K.C_SIZE))
        self._warm()

    def _warm(self) -> None:
        """Run this split's kernels once on scratch copies, at rest: numba compiles them on their
        first call on a machine (seconds; cached on disk beside ``allocator_kernels.py``), so do it
        here rather than in the first step. The allocator's state is not touched."""
        n, L = self.n, self.L
        obs = np.zeros(L.size)
        obs[L.R:L.R + 9:4] = 1.0
        obs[L.Q + 2:L.W:3] = 1.0
        aout, cmds, fb, work = np.zeros(K.S_SIZE), np.zeros((n, K.C_SIZE)), np.zeros((n, K.F_SIZE)), self.work.copy()
        aout[K.R_R:K.R_R + 9:4] = 1.0
        ex, er = self.ctrl.est_xL, self.ctrl.est_RL
        est = (ex.value.copy(), ex.si.copy(), er.value.copy(), er.si.copy())
        if type(self.split) is MinNormSplit:
            sp = MinNormSplit(self.rho)
            K.alloc_step_min_norm(self.PA, self.rho_flat, sp.Pplus, n, obs, L.TENSION, L.STATUS, fb, self.mask.copy(),
                                  aout, *est, 0, work, sp._w, sp._nu, sp._mu, cmds)
        else:
            K.alloc_begin(self.PA, self.rho_flat, n, obs, L.TENSION, L.STATUS, fb, self.mask.copy(), aout, est[0],
                          est[2], work)
            K.alloc_end(self.PA, self.rho_flat, n, obs, L.TENSION, fb, self.mask.copy(), False, aout, *est, 0, work,
                        cmds)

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
        self.mask[:] = 0.0
        self.mask[[i - 1 for i in active]] = 1.0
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

    # ------------------------------------------------------------------------------------
    def step_arrays(self, stamp: int, obs: np.ndarray, fb: np.ndarray, aout: np.ndarray,
                    cmds: np.ndarray) -> bool:
        """One step at ``stamp`` [ns] on the team observation ``obs`` and the feedback rows ``fb``
        ((N, ``allocator_kernels.F_SIZE``)); writes the status row ``aout`` (``S_*``, the
        reference in its first ``R_SIZE`` entries) and the command row of every active UAV into
        ``cmds`` ((N, ``C_SIZE``)). Returns False for a degraded step."""
        self.last_stamp_ns = stamp
        self.traj.at_into(stamp_to_seconds(stamp), aout[:K.R_SIZE])
        L, n = self.L, self.n
        est_xL, est_RL = self.ctrl.est_xL, self.ctrl.est_RL
        while True:
            if len(self.active) < 3:
                return self._degraded_arrays(aout, cmds)
            split = self.split
            if type(split) is MinNormSplit:
                code = K.alloc_step_min_norm(self.PA, self.rho_flat, split.Pplus, n, obs, L.TENSION, L.STATUS, fb,
                                             self.mask, aout, est_xL.value, est_xL.si, est_RL.value, est_RL.si,
                                             stamp, self.work, split._w, split._nu, split._mu, cmds)
            else:
                code = K.alloc_begin(self.PA, self.rho_flat, n, obs, L.TENSION, L.STATUS, fb, self.mask, aout,
                                     est_xL.value, est_RL.value, self.work)
            if code != K.CABLE_LOST:
                break
            status = obs[L.STATUS:L.STATUS + n]
            self.set_active([i for i in self.active if status[i - 1] == ACTIVE])
        if code == K.NOT_FINITE:
            return self._degraded_arrays(aout, cmds)
        if type(split) is MinNormSplit:
            aout[K.S_SPLIT] = SPLIT_MIN_NORM
            return True
        w = self.work
        res = split(obs[6:15].reshape(3, 3), w[K.K_FREST:K.K_FREST + 3], w[K.K_MREST:K.K_MREST + 3])
        mu_d = w[K.K_DPAR + 3 * n:K.K_DPAR + 6 * n].reshape(n, 3)
        if len(self.active) == n:
            mu_d[:] = res.mu
        else:
            mu_d[:] = 0.0
            mu_d[[i - 1 for i in self.active]] = res.mu
        aout[K.S_RESIDUAL] = res.residual
        aout[K.S_SPLIT] = res.status
        aout[K.S_SPLIT_TIME] = res.solve_time
        K.alloc_end(self.PA, self.rho_flat, n, obs, L.TENSION, fb, self.mask, bool(res.active), aout,
                    est_xL.value, est_xL.si, est_RL.value, est_RL.si, stamp, w, cmds)
        return True

    def _degraded_arrays(self, aout: np.ndarray, cmds: np.ndarray) -> bool:
        t0 = time.perf_counter()
        k = max(len(self.active), 1)
        share = self.m_L * self.sys.gravity / k
        aout[K.R_SIZE:] = 0.0
        aout[K.S_F + 2] = share * k
        aout[K.S_SPLIT] = SPLIT_DEGRADED
        aout[K.S_DXL:K.S_DXL + 3] = self.ctrl.est_xL.value
        aout[K.S_DRL:K.S_DRL + 3] = self.ctrl.est_RL.value
        aout[K.S_HELD] = 1.0
        for i in self.active:
            cmds[i - 1] = 0.0
            cmds[i - 1, K.C_MU + 2] = share
            cmds[i - 1, K.C_HOLD] = 1.0
        aout[K.S_SPLIT_TIME] = time.perf_counter() - t0
        return False

    def step(self, team: TeamState) -> tuple[list[AllocatorCommand], AllocatorStatusData]:
        payload, cables = team.payload, team.cables
        stamp = payload.stamp_ns
        n = self.n
        aout, cmds = self._aout, self._cmds
        if len(cables) != n:
            lost = {c.uav_index for c in cables if c.status != ACTIVE}
            if lost - (set(range(1, n + 1)) - set(self.active)):
                self.set_active([i for i in self.active if i not in lost])
            self.last_stamp_ns = stamp
            self.traj.at_into(payload.t, aout[:K.R_SIZE])
            self._degraded_arrays(aout, cmds)
        else:
            obs = pack(payload, cables, self._obs)
            fb = self._fb
            fb[:] = 0.0
            for f in team.feedback:
                if f.command_valid and 1 <= f.uav_index <= n:
                    r = fb[f.uav_index - 1]
                    r[K.F_VALID] = 1.0
                    r[K.F_D:K.F_D + 3] = f.disturbance_estimate
                    r[K.F_ACTIVE] = 1.0 if f.constraint_active else 0.0
            self.step_arrays(stamp, obs, fb, aout, cmds)
        return self.commands_of(stamp, cmds), self.status_of(stamp, aout)

    def commands_of(self, stamp: int, cmds: np.ndarray) -> list[AllocatorCommand]:
        """The command rows of the active UAVs as ``AllocatorCommand`` objects."""
        out = []
        for i in self.active:
            c = cmds[i - 1]
            out.append(AllocatorCommand(stamp, i, c[0:3].copy(), c[3:6].copy(), c[6:9].copy(), c[9:12].copy(),
                                        c[12:15].copy(), c[15:18].copy(), c[18:21].copy(), bool(c[K.C_HOLD])))
        return out

    def status_of(self, stamp: int, aout: np.ndarray) -> AllocatorStatusData:
        """The status row as an ``AllocatorStatusData``."""
        a = aout
        return AllocatorStatusData(stamp, a[K.R_X:K.R_X + 3].copy(), a[K.R_V:K.R_V + 3].copy(),
                                   a[K.R_R:K.R_R + 9].reshape(3, 3).copy(), a[K.S_F:K.S_F + 3].copy(),
                                   a[K.S_M:K.S_M + 3].copy(), float(a[K.S_RESIDUAL]), int(a[K.S_SPLIT]),
                                   float(a[K.S_SPLIT_TIME]), a[K.S_DXL:K.S_DXL + 3].copy(),
                                   a[K.S_DRL:K.S_DRL + 3].copy(), bool(a[K.S_HELD]), list(self.active))
