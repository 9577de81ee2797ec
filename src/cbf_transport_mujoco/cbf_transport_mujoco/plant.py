"""The MuJoCo plant: the interface of ``cbf_transport_sim.plant.Plant`` on the model of ``model.py``.

Cables are tendon length limits (slack allowed), UAVs are translating cylinders that collide
with each other and with the payload. One control period = ``substeps`` MuJoCo steps of
``h = control_period_ns * 1e-9 / substeps`` with the thrust held. Time is integer nanoseconds
(``stamp_ns``), seconds are ``stamp_ns * 1e-9``, as in the project's plant.

Forces (all held over one MuJoCo step, sampled at its midpoint ``t + h/2``: MuJoCo cannot
change an applied force between the stages of its RK4 step; the midpoint sample keeps the
force's integral over the step exact to second order):

* thrust ``u_i`` + the disturbance ``Delta_xi``: a world force at UAV i's centre
  (``xfrc_applied`` of its body);
* ``Delta_xL``: a world force at the payload's centre of mass (``xfrc_applied``);
* ``Delta_RL``: a **body-frame** moment on the payload, written to the generalized force of the
  free joint's rotational degrees of freedom (``qfrc_applied``), whose axes are the body axes:
  exact in the body frame however the payload turns within the step.

What it reports:

* ``tension`` of cable i: the force of its tendon-limit constraint (``efc_force`` of its
  ``mjCNSTR_LIMIT_TENDON`` row, read through the model's ``tendonlimitfrc`` sensor) [N], >= 0;
  a cable without a row (shorter than its limit) or with zero force is **slack**: tension 0,
  ``slack[i]`` true -- never a negative number.
* the cable state as the project's messages define it: ``q_i`` the unit vector from the
  attachment point to the UAV's centre, ``omega_i = q_i x (v_i - v_ai) / |x_i - a_i|``, and
  ``length`` the actual distance ``|x_i - a_i|`` (l_i plus the soft limit's stretch of a few
  micrometres when taut, less when slack), so that ``x_i = a_i + length q_i`` holds exactly.
* contacts: every pair of geoms that touched at the end of any MuJoCo step of the last control
  period (UAV-UAV, UAV-payload) with its deepest penetration, plus the cable-UAV pairs whose
  straight cable passed through a UAV at the end of the period (``proximity.py``; detected,
  not resolved: MuJoCo tendons have no collision geometry); ``contact_summary()`` words the
  first one for ``/plant/status``.
* ``observe()`` sets each cable's ``slack`` flag (tension 0) and ``status`` (RELEASED for a
  released cable, reported frozen as it was at the release).

Counters for ``/plant/status`` as in the project's plant: ``steps``, ``slack_steps`` (periods in
which some attached cable was slack at the end of some MuJoCo step), ``min_tension``,
``last_min_tension`` (>= 0), ``last_slack``; and ``contact_steps``, ``max_penetration``,
``first_contact``.

No rclpy: a node only has to drive this object the way the simulator node drives ``Plant``.
"""

from __future__ import annotations

import logging
import math

import mujoco
import numpy as np

from cbf_transport_common.observation import pack
from cbf_transport_common.states import ACTIVE, RELEASED, CableState, PayloadState, stamp_to_seconds
from cbf_transport_common.system import SystemParams
from cbf_transport_sim.actuators import ActuatorParams, Actuators
from cbf_transport_sim.cable_model import PayloadCableModel
from cbf_transport_sim.dynamics import PlantState
from cbf_transport_sim.integrator import DisturbanceFn
from cbf_transport_sim.plant import PlantDiverged, PlantParams

from .checks import check_counts, checked_state, checked_thrust, cross_rows
from .devices import PlantDevices
from .model import Layout, MujocoParams, build_mjcf
from .proximity import cable_uav_distances, cable_uav_penetrations
from .summary import CABLE_UAV, UAV_PAYLOAD, UAV_UAV, Contact, StepReport, contact_line, system_energy

_LOG = logging.getLogger('cbf_transport_mujoco')
# MuJoCo's own warnings (e.g. "Nan, Inf or huge value in QACC") go to this logger instead of a
# MUJOCO_LOG.TXT in the working directory, unless the process installed its own handler
if mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(lambda msg: _LOG.warning('MuJoCo: %s', msg))


class MujocoPlant(PlantDevices):
    """The system in MuJoCo, advanced one control period at a time (see the module docstring).

    ``slack_is_modelled`` (True): a slack cable is a state of this model, not a failure of it
    (``PlantNode`` words its warning accordingly).

    Args:
        system: physical parameters (``cbf_transport_common.system.SystemParams``).
        disturbances: ``d(t) -> (d_xL, d_xi, d_RL)`` (``cbf_transport_sim.disturbances``).
        control_period_ns: one control period [ns] (integer > 0).
        substeps: MuJoCo steps per control period (>= 1).
        initial_state: the state at ``stamp_ns = 0`` (a ``PlantState``; placed as :meth:`set_state` does).
        initial_thrust: the thrust (N, 3) "last applied" before the first :meth:`step`; default zeros.
        params: MuJoCo settings (:class:`MujocoParams`; default: its defaults).
        actuators, sensors: the ``actuators`` and ``sensors`` sections, as on the rigid plant
            (``devices.py``; each MuJoCo step holds the applied force's exact mean over it).
    """

    slack_is_modelled = True

    def __init__(self, system: SystemParams, disturbances: DisturbanceFn, control_period_ns: int,
                 substeps: int, initial_state: PlantState, initial_thrust: np.ndarray | None = None,
                 params: MujocoParams | None = None, actuators: ActuatorParams | None = None, sensors=None):
        check_counts(control_period_ns, substeps)
        self.system = system
        self.params = MujocoParams() if params is None else params
        self.disturbances = disturbances
        self.n = n = int(system.n)
        self.control_period_ns = int(control_period_ns)
        self.substeps = int(substeps)
        self.h = self.control_period_ns * 1e-9 / self.substeps
        self.mjcf = build_mjcf(system, self.h, self.params)
        self.mj_model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.mj_data = mujoco.MjData(self.mj_model)
        self.layout = Layout.of(self.mj_model, system)
        lay = self.layout
        self._rho = np.asarray(system.attachment_points, dtype=float).reshape(n, 3)
        self._l = np.asarray(system.cable_length, dtype=float).reshape(n)
        self._m = np.asarray(system.uav_mass, dtype=float).reshape(n)
        self._uq = (lay.uav_qpos[:, None] + np.arange(3)).reshape(-1)     # qpos of x_1 .. x_N
        self._ud = (lay.uav_dof[:, None] + np.arange(3)).reshape(-1)      # qvel of v_1 .. v_N
        self._ts = slice(lay.tension_adr, lay.tension_adr + n)          # the tension sensors
        self._uav_of_geom = {int(g): i + 1 for i, g in enumerate(lay.uav_geom)}
        self._attached = np.ones(n, dtype=bool)
        self._all_attached = True
        self._live = [True] * n          # the same as plain Python, for the inner loop
        # -hat(rho_i): R (Omega x rho_i) = R (-hat(rho_i) Omega)
        r = self._rho
        z = np.zeros(n)
        self._minus_hat_rho = -np.stack([np.stack([z, -r[:, 2], r[:, 1]], 1), np.stack([r[:, 2], z, -r[:, 0]], 1),
                                         np.stack([-r[:, 1], r[:, 0], z], 1)], 1)
        self.stamp_ns = 0
        self.last_thrust = np.zeros((n, 3)) if initial_thrust is None else self._check_thrust(initial_thrust)
        self.actuators = Actuators(actuators, n, self.last_thrust) if actuators is not None and actuators.active else None
        if self.actuators is not None:
            self.last_thrust = self.actuators.applied
        self._make_sensor(sensors)
        self.steps = 0
        self.slack_steps = 0
        self.min_tension = math.inf
        self.last_min_tension = math.inf
        self.last_slack = False
        self.contact_steps = 0
        self.max_penetration = 0.0
        self.last_contacts: tuple = ()
        self.first_contact: tuple | None = None    # (stamp_ns at the end of its period, Contact)
        self._frozen: dict[int, tuple] = {}        # released cable (0-based) -> (q_i, length) at the release
        self._tension = np.zeros(n)
        # views into MuJoCo's input buffers (the UAV bodies are consecutive, see Layout)
        ub = int(lay.uav_body[0])
        self._xf_uav = self.mj_data.xfrc_applied[ub:ub + n, 0:3]
        self._xf_payload = self.mj_data.xfrc_applied[lay.payload_body, 0:3]
        self._qf_moment = self.mj_data.qfrc_applied[lay.payload_dof + 3:lay.payload_dof + 6]
        self.set_state(initial_state)

    @classmethod
    def from_params(cls, system: SystemParams, params: PlantParams, disturbances: DisturbanceFn,
                    initial_state: PlantState, initial_thrust: np.ndarray | None = None,
                    mujoco: MujocoParams | None = None, actuators: ActuatorParams | None = None,
                    sensors=None) -> 'MujocoPlant':
        """A plant of the ``simulator``, ``mujoco``, ``actuators`` and ``sensors`` sections."""
        return cls(system, disturbances, params.control_period_ns, params.substeps, initial_state,
                   initial_thrust, mujoco, actuators, sensors)

    # --- state -----------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Plant time [s] = ``stamp_ns * 1e-9``."""
        return stamp_to_seconds(self.stamp_ns)

    def _payload(self):
        """``(x_L, v_L, R, Omega)`` from qpos/qvel (fresh arrays; Omega in the body frame)."""
        d, lay = self.mj_data, self.layout
        pq, pd = lay.payload_qpos, lay.payload_dof
        r = np.zeros(9)
        quat = d.qpos[pq + 3:pq + 7]
        mujoco.mju_quat2Mat(r, quat / np.linalg.norm(quat))
        return d.qpos[pq:pq + 3].copy(), d.qvel[pd:pd + 3].copy(), r.reshape(3, 3), d.qvel[pd + 3:pd + 6].copy()

    def _uavs(self):
        """``(x_i, v_i)``, each (N, 3) [m, m/s; world]."""
        d = self.mj_data
        return self.layout.uav_origin + d.qpos[self._uq].reshape(self.n, 3), d.qvel[self._ud].reshape(self.n, 3)

    def _cables(self):
        """Everything along the cables: ``(a, va, x, v, length, q, omega)`` (see the module docstring)."""
        x_l, v_l, r, om = self._payload()
        a = x_l + self._rho @ r.T                            # x_L + R rho_i, (N, 3)
        va = v_l + (self._minus_hat_rho @ om) @ r.T          # v_L + R (Omega x rho_i)
        x, v = self._uavs()
        d = x - a
        length = np.sqrt(np.einsum('ij,ij->i', d, d))
        inv = (1.0 / length)[:, None]
        q = d * inv
        omega = cross_rows(q, v - va) * inv
        return a, va, x, v, length, q, omega

    @property
    def state(self) -> PlantState:
        """The current state as a ``PlantState`` (q, omega of the straight cable segments)."""
        x_l, v_l, r, om = self._payload()
        _, _, _, _, _, q, omega = self._cables()
        return PlantState(x_l, v_l, r, om, q, omega)

    def set_state(self, state: PlantState) -> None:
        """Replace the state; time and counters unchanged.

        Every cable lies along ``q_i``, at its length ``l_i`` plus the stretch at which its soft
        limit pulls with the rigid model's tension for this state, the last applied thrust and
        ``d(t)`` (a few micrometres; :meth:`_settle`): the plant starts in the equilibrium of its
        limits, so the first tensions and motion are not a transient of the limits filling up. A
        cable whose rigid tension is <= 0 is left at ``l_i`` (it goes slack).
        """
        vals = checked_state(state, self.n)
        q, r = vals['q'], vals['R']
        d, lay = self.mj_data, self.layout
        pq, pd = lay.payload_qpos, lay.payload_dof
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(r).reshape(9))
        d.qpos[pq:pq + 3] = vals['x']
        d.qpos[pq + 3:pq + 7] = quat / np.linalg.norm(quat)
        d.qvel[pd:pd + 3] = vals['v']
        d.qvel[pd + 3:pd + 6] = vals['Omega']
        a = vals['x'] + self._rho @ r.T
        va = vals['v'] + cross_rows(vals['Omega'], self._rho) @ r.T
        d.qpos[self._uq] = (a + self._l[:, None] * q - lay.uav_origin).reshape(-1)
        d.qvel[self._ud] = (va + self._l[:, None] * cross_rows(vals['omega'], q)).reshape(-1)
        d.qacc_warmstart[:] = 0.0
        d.time = self.t
        length = self._l + self._settle(PlantState(vals['x'], vals['v'], r, vals['Omega'], q, vals['omega']), a)
        d.qvel[self._ud] = (va + length[:, None] * cross_rows(vals['omega'], q)).reshape(-1)
        self._refresh(self.last_thrust)

    def _settle(self, state: PlantState, anchors: np.ndarray, iterations: int = 40) -> np.ndarray:
        """Stretch each taut cable of ``state`` (attachment points ``anchors``) along ``q_i`` until
        its limit's force equals the rigid model's tension (bisection on the stretch, all cables
        at once, ``iterations`` evaluations; the force grows with the stretch). Sets the UAV
        positions; returns the stretches (N,) [m]."""
        rigid = PayloadCableModel(self.system)
        for i in np.flatnonzero(~self._attached):
            rigid.release(int(i))
        d_xl, d_xi, d_rl = self.disturbances(self.t)
        target = rigid.tensions(state, self.last_thrust, d_xl, d_xi, d_rl)
        taut = (target > 0.0) & self._attached
        if not taut.any():
            return np.zeros(self.n)
        d, q, lay = self.mj_data, state.q, self.layout
        self._xf_uav[:], self._xf_payload[:], self._qf_moment[:] = (
            x[0] for x in self._forces(self.last_thrust, [self.t]))

        def short(stretch):       # the limits pull less than the rigid tension at this stretch
            d.qpos[self._uq] = (anchors + (self._l + stretch)[:, None] * q - lay.uav_origin).reshape(-1)
            mujoco.mj_forward(self.mj_model, d)
            return self._read_tensions() < target

        lo, hi = np.zeros(self.n), np.where(taut, 1e-5, 0.0)  # [m]
        for _ in range(6):                                    # up to 1 cm for absurd tensions
            more = taut & short(hi)
            if not more.any():
                break
            lo, hi = np.where(more, hi, lo), np.where(more, 10.0 * hi, hi)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            low = short(mid)
            lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
        mid = np.where(taut, 0.5 * (lo + hi), 0.0)
        d.qpos[self._uq] = (anchors + (self._l + mid)[:, None] * q - lay.uav_origin).reshape(-1)
        return mid

    # --- stepping --------------------------------------------------------------------------
    def step(self, u: np.ndarray) -> None:
        """Integrate one control period with thrust ``u`` (N, 3) [N; world] held, advance ``stamp_ns``.

        Raises ValueError for a malformed or non-finite ``u`` (the state is left untouched) and
        ``PlantDiverged`` if the state becomes non-finite or MuJoCo reports a bad state (it
        would reset the simulation on its own; the plant refuses to go on instead).
        """
        u = self._check_thrust(u)
        t0 = self.t
        h, steps, act = self.h, self.substeps, self.actuators
        applied = u if act is None else act.step_means(u, steps, h)     # (N, 3) held, or (steps, N, 3)
        f_uav, f_payload, moment = self._forces(applied, [t0 + (j + 0.5) * h for j in range(steps)])
        depth: dict = {}
        t_min = self._integrate(f_uav, f_payload, moment, depth)
        self._check_finite(t0 + steps * h, t0, u)
        slack = t_min <= 0.0
        self.stamp_ns += self.control_period_ns
        if act is not None:
            act.advance(act.saturate(u), steps * h)
        self.last_thrust = u if act is None else act.applied
        self._refresh(self.last_thrust, depth)
        live = self._tension[self._attached]
        t_min = min(t_min, float(live.min()))
        slack = slack or t_min <= 0.0
        self.steps += 1
        self.last_min_tension = t_min
        self.last_slack = slack
        if slack:
            self.slack_steps += 1
        if t_min < self.min_tension:
            self.min_tension = t_min
        self.last_contacts = tuple(Contact(k[0], k[1], k[2], v) for k, v in sorted(depth.items()))
        if self.last_contacts:
            self.contact_steps += 1
            if self.first_contact is None:
                self.first_contact = (self.stamp_ns, max(self.last_contacts, key=lambda c: c.depth))
            self.max_penetration = max(self.max_penetration, max(c.depth for c in self.last_contacts))

    def _integrate(self, f_uav: np.ndarray, f_payload: np.ndarray, moment: np.ndarray, depth: dict) -> float:
        """One MuJoCo step per row of the forces (see :meth:`_forces`); returns the smallest
        tension seen at the end of a step and adds the contacts seen to ``depth``."""
        m, d = self.mj_model, self.mj_data
        t_min = math.inf
        for j in range(len(f_uav)):
            self._xf_uav[:] = f_uav[j]
            self._xf_payload[:] = f_payload[j]
            self._qf_moment[:] = moment[j]
            mujoco.mj_step(m, d)
            self._capture_if_due(j + 1)
            t_min = min(t_min, self._min_tension())
            if d.ncon:
                self._collect_contacts(depth)
        return t_min

    def _forces(self, u: np.ndarray, times: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Applied forces at ``times``: UAV forces ``u + Delta_xi`` (T, N, 3) [N; world] (``u``
        (N, 3), or one row per time), the
        payload force ``Delta_xL`` (T, 3) [N; world] and moment ``Delta_RL`` (T, 3) [N m; body].
        A released UAV's force is its weight (it holds its place, see :meth:`release`)."""
        n, k = self.n, len(times)
        flat = getattr(self.disturbances, 'flat_samples', None)
        if flat is not None:            # [d_xL, d_RL, d_x1 .. d_xN] per time, one call
            s = np.array(flat(times), dtype=float).reshape(k, 6 + 3 * n)
            f_payload, moment, d_xi = s[:, 0:3], s[:, 3:6], s[:, 6:].reshape(k, n, 3)
        else:
            parts = [self.disturbances(t) for t in times]
            f_payload = np.array([p[0] for p in parts], dtype=float).reshape(k, 3)
            d_xi = np.array([p[1] for p in parts], dtype=float).reshape(k, n, 3)
            moment = np.array([p[2] for p in parts], dtype=float).reshape(k, 3)
        f_uav = u + d_xi
        if not self._attached.all():
            f_uav[:, ~self._attached, :] = 0.0
            f_uav[:, ~self._attached, 2] = self._m[~self._attached] * self.system.gravity
        return f_uav, f_payload, moment

    def _refresh(self, u: np.ndarray, depth: dict | None = None) -> None:
        """Evaluate the current state under ``u`` and ``d(t)`` (``mj_forward``): tensions, contacts."""
        f_uav, f_payload, moment = self._forces(u, [self.t])
        self._xf_uav[:] = f_uav[0]
        self._xf_payload[:] = f_payload[0]
        self._qf_moment[:] = moment[0]
        mujoco.mj_forward(self.mj_model, self.mj_data)
        self._tension = self._read_tensions()
        if depth is not None:
            self._collect_contacts(depth)
            live = np.flatnonzero(self._attached)
            d, lay = self.mj_data, self.layout          # positions of the evaluation just made
            for i, j, dep in cable_uav_penetrations(d.site_xpos[lay.anchor_site[live]],
                                                    d.site_xpos[lay.uav_site[live]],
                                                    self.system.uav_size, self.system.uav_thickness):
                key = (CABLE_UAV, int(live[i]) + 1, int(live[j]) + 1)
                depth[key] = max(depth.get(key, 0.0), dep)

    def _min_tension(self) -> float:
        """The smallest tension of an attached cable in the last evaluation [N] (0: one is slack)."""
        values = self.mj_data.sensordata[self._ts].tolist()
        return max(0.0, min(v for v, live in zip(values, self._live) if live))

    def _read_tensions(self) -> np.ndarray:
        """Tension of every cable in the last evaluation [N] (>= 0; released cables 0): the
        ``tension<i>`` sensors, i.e. the force of each tendon limit's constraint row."""
        out = np.maximum(self.mj_data.sensordata[self._ts], 0.0)
        if not self._all_attached:
            out[~self._attached] = 0.0
        return out

    def _collect_contacts(self, depth: dict) -> None:
        """Add the contacts of the last evaluation to ``depth`` (key -> deepest penetration)."""
        d = self.mj_data
        for c in range(d.ncon):
            g1, g2 = int(d.contact.geom1[c]), int(d.contact.geom2[c])
            a, b = self._uav_of_geom.get(g1, 0), self._uav_of_geom.get(g2, 0)
            key = (UAV_UAV, min(a, b), max(a, b)) if a and b else (UAV_PAYLOAD, a or b, 0)
            depth[key] = max(depth.get(key, 0.0), max(0.0, -float(d.contact.dist[c])))

    def _check_finite(self, t_expected: float, t0: float, u: np.ndarray) -> None:
        """Raise ``PlantDiverged`` if MuJoCo reset itself (it does on a NaN, inf or huge position,
        velocity or acceleration, after a warning: its clock then went back to 0) or the state is
        not finite."""
        d = self.mj_data
        if abs(d.time - t_expected) > 0.5 * self.h or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise PlantDiverged(f'MuJoCo state became bad in the step from t = {t0:.9f} s (thrust {u.tolist()}); '
                                f'the step h = {self.h} s is too large for the constraint settings or the '
                                f'input absurd')

    # --- release ---------------------------------------------------------------------------
    @property
    def released(self) -> set[int]:
        """1-based indices of the UAVs whose cable was released (``release``)."""
        return {i + 1 for i in range(self.n) if not self._attached[i]}

    def release(self, uav: int) -> None:
        """Release UAV ``uav``'s (1-based) cable: its tendon limit is switched off (tension 0 from
        now on), its UAV leaves the contact set, stops and holds its place (its thrust is
        ignored and replaced by its weight). Its cable is reported frozen as it was at the release
        (``observe``: direction and length of that moment, omega 0), as the project's plant
        freezes a released cable. Irreversible; at least one cable must stay attached."""
        i = int(uav) - 1
        if not 0 <= i < self.n:
            raise ValueError(f'MujocoPlant.release: UAV index {uav} is not in 1..{self.n}')
        if self._attached[i] and int(np.sum(self._attached)) <= 1:
            raise ValueError('MujocoPlant.release: at least one cable must stay attached')
        lay = self.layout
        if self._attached[i]:
            _, _, _, _, length, q, _ = self._cables()
            self._frozen[i] = (q[i].copy(), float(length[i]))
        self._attached[i] = False
        self._all_attached = False
        self._live[i] = False
        self.mj_model.tendon_limited[lay.cable[i]] = 0
        self.mj_model.geom_contype[lay.uav_geom[i]] = 0
        self.mj_model.geom_conaffinity[lay.uav_geom[i]] = 0
        self.mj_data.qvel[lay.uav_dof[i]:lay.uav_dof[i] + 3] = 0.0
        self._refresh(self.last_thrust)

    # --- observation -----------------------------------------------------------------------
    def tensions(self) -> np.ndarray:
        """Tensions (N,) at the current state under the last applied thrust and ``d(t)`` [N] (>= 0)."""
        return self._tension.copy()

    @property
    def slack(self) -> np.ndarray:
        """(N,) bool: cable i is slack at the current state (tension 0; released cables too)."""
        return ~(self._tension > 0.0)

    def observe(self) -> tuple[PayloadState, list[CableState]]:
        """The payload and cable states a controller would decode from this step's messages.

        As ``Plant.observe``: ``orientation`` is the payload's unit quaternion [x, y, z, w]
        (w >= 0) and ``rotation`` is decoded from it (``PayloadState``); ``tension`` is the
        tension at the current state under the **last applied** thrust and ``d(t)``. The cable
        fields are those of the module docstring (``length`` the actual distance); ``slack`` is
        ``tension == 0`` for an attached cable, ``status`` RELEASED for a released one (ACTIVE
        otherwise: which UAVs are lost is the node's business). A released cable is reported as
        it was at the release (:meth:`release`); its UAV holds its place.
        """
        d, pq, pd = self.mj_data, self.layout.payload_qpos, self.layout.payload_dof
        w, x, y, z = d.qpos[pq + 3:pq + 7] / np.linalg.norm(d.qpos[pq + 3:pq + 7])
        quat = np.array([x, y, z, w]) if w >= 0.0 else -np.array([x, y, z, w])
        payload = PayloadState(self.stamp_ns, d.qpos[pq:pq + 3].copy(), d.qvel[pd:pd + 3].copy(),
                               orientation=quat, angular_velocity=d.qvel[pd + 3:pd + 6].copy())
        _, _, xi, vi, length, q, omega = self._cables()
        for i, (q_i, length_i) in self._frozen.items():
            q[i], omega[i], length[i] = q_i, 0.0, length_i
        att = self._attached
        cables = [CableState(self.stamp_ns, i + 1, q[i].copy(), omega[i].copy(), float(length[i]), xi[i].copy(),
                             vi[i].copy(), float(self._tension[i]), bool(att[i] and not self._tension[i] > 0.0),
                             ACTIVE if att[i] else RELEASED) for i in range(self.n)]
        return payload, cables

    def observe_into(self, out: np.ndarray) -> np.ndarray:
        """:meth:`observe` (and the attachment points) as one flat row into ``out`` (``Plant.observe_into``)."""
        return pack(*self.observe(), out, self.attachment_points_world())

    def contact_summary(self) -> str:
        """One line for ``/plant/status`` (``summary.contact_line``); '' while there was no contact."""
        return contact_line(self.first_contact, self.contact_steps, self.max_penetration)

    def uav_positions(self) -> np.ndarray:
        """x_i (N, 3) at the current state [m; world]."""
        return self._uavs()[0]

    def attachment_points_world(self) -> np.ndarray:
        """x_L + R rho_i (N, 3) at the current state [m; world]."""
        x_l, _, r, _ = self._payload()
        return x_l + self._rho @ r.T

    def cable_lengths(self) -> np.ndarray:
        """|x_i - a_i| (N,) at the current state [m]."""
        return self._cables()[4]

    def cable_uav_distance(self) -> np.ndarray:
        """(N, N) signed distance of cable i to UAV j at the current state [m]
        (``proximity.cable_uav_distances``); pairs with a released UAV are +inf."""
        dist = cable_uav_distances(self.attachment_points_world(), self.uav_positions(), self.system.uav_size,
                                   self.system.uav_thickness)
        dist[~self._attached, :] = np.inf
        dist[:, ~self._attached] = np.inf
        return dist

    def report(self) -> StepReport:
        """The :class:`StepReport` of the current state and the last control period."""
        length = self.cable_lengths()
        return StepReport(self.stamp_ns, self._tension.copy(), self.slack, length, length - self._l,
                          self.last_min_tension, self.last_slack, self.last_contacts, self.cable_uav_distance())

    def energy(self) -> float:
        """Kinetic + gravitational potential energy of the payload and the attached UAVs [J]
        (the same definition as ``PayloadCableModel.energy``: zero of the potential at height 0;
        thrust, disturbances and the limits' soft-constraint work not included)."""
        x_l, v_l, _, om = self._payload()
        return system_energy(self.system, x_l, v_l, om, *self._uavs(), self._m * self._attached)

    # --- checks ----------------------------------------------------------------------------
    def _check_thrust(self, u) -> np.ndarray:
        return checked_thrust(u, self.n)
