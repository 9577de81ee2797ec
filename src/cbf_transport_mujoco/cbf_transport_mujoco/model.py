"""The MuJoCo model (MJCF) of the payload, the N UAVs and their cables, from ``SystemParams``.

Frames and conventions are the project's (``/work/shared/paper-notes.md``): world ``e3`` up,
gravity ``-g e3``, the payload's body frame at its centre of mass, ``rho_i`` in that frame.

What the model holds (names 1-based, as the messages count UAVs):

* ``payload``: a free body with the payload's mass ``m_L`` and full inertia ``J_L`` about its
  centre of mass (``<inertial>``, so the geometry adds no mass), a box geom ``payload`` of
  ``payload_size`` centred there, and one site ``anchor<i>`` at ``rho_i`` per cable.
* ``uav<i>``: a body of mass ``m_i`` with three **slide joints** ``uav<i>_x/_y/_z`` along the
  world axes and no rotational degree of freedom (a free joint without its ball): the UAVs are
  fully actuated and their attitude is held by their own autopilots, so the body only
  translates and its orientation cannot matter (a contact's moment about the centre is taken by
  the missing rotation, the thrust acts at the centre). Its cylinder geom ``uav<i>`` has
  diameter ``s`` (``uav_size``) and height ``w`` (``uav_thickness``), axis vertical, centred on
  the site ``uav<i>`` where the cable ends. The body rests at ``x_L + rho_i + l_i e3`` (the
  hanging start); slide positions are displacements from there [m; world].
* ``cable<i>``: a spatial tendon from ``anchor<i>`` to the site ``uav<i>``, ``limited`` with
  range ``[0, l_i]``: a **length limit**, not a rigid joint. While the distance is below
  ``l_i - margin`` the tendon exerts nothing (slack); at the limit a unilateral constraint pulls
  the UAV and the payload together (tension >= 0, read from the constraint force). MuJoCo adds
  the limit's row only while ``range - length < margin``, and drives the length to
  ``l_i - margin``: the default margin (1e-9 m) puts a cable that is exactly at ``l_i`` (the
  hanging start) in the active set without changing its length measurably.
* Contacts: the payload and every UAV collide with one another (UAV-UAV, UAV-payload); there
  is nothing else in the world (no floor). A tendon has no collision geometry in MuJoCo, so a
  cable passes through UAVs: the cable-UAV proximity is computed geometrically by the plant
  (``proximity.py``) and reported, not resolved.
* Sensors ``tension<i>`` (``tendonlimitfrc``): the force of cable i's limit constraint [N],
  i.e. its tension (0 when slack).

The soft-constraint settings (``solref``/``solimp`` of the cable limits and of the contacts)
and the solver settings come from :class:`MujocoParams`; see its docstring for what each one does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.schema import Schema, spec, validate
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import Section

INTEGRATORS = ('RK4', 'implicitfast', 'implicit', 'Euler')
SOLVERS = ('Newton', 'CG', 'PGS')
CONES = ('pyramidal', 'elliptic')


@dataclass(frozen=True)
class MujocoParams(Schema):
    """Settings of the MuJoCo plant (a ``mujoco`` section of a config file).

    The step is not here: it is the project plant's, ``simulator.control_rate`` and
    ``simulator.substeps`` (one control period = ``substeps`` MuJoCo steps of ``h``).

    Attributes:
        integrator: MuJoCo's integrator: ``RK4`` (4th order; the default: it agrees with the
            project's RK4 plant), ``implicitfast``, ``implicit`` or ``Euler`` (semi-implicit
            Euler; both implicit ones and Euler are first order in ``h``).
        solver: constraint solver (``Newton``, ``CG`` or ``PGS``).
        iterations: most solver iterations per evaluation.
        tolerance: the solver's stopping tolerance (relative cost improvement).
        cable_timeconst: time constant of a cable limit's reference dynamics [s] (``solref[0]``):
            how fast a stretch of the limit is pulled back (a critically damped spring-damper of
            this time constant). 0 = ``2 h``, the smallest value MuJoCo accepts with its
            ``refsafe`` flag on. A value below ``2 h`` switches ``refsafe`` off for the model
            (MuJoCo would otherwise raise it to ``2 h`` silently); this also lets contacts below
            ``2 h`` through.
        cable_dampratio: damping ratio of that reference (``solref[1]``; 1 = critical).
        cable_impedance: ``solimp[0:3]`` of the cable limits: ``dmin``, ``dmax``, ``width`` [m]
            (``width`` 0 = ``g tc^2 / 40`` with ``tc`` the cable time constant: 1e-6 m at 2 ms,
            so that the shape of the limit follows its stretch, which scales with ``tc^2``).
            The impedance ``d`` in (0, 1) is the share of the constraint enforced per evaluation
            (``1 - d`` is the softness); it rises from ``dmin`` at the limit to ``dmax`` once the
            cable is stretched by ``width``. A taut cable rests stretched by about
            ``(1 - d) / d`` times its load over the limit's stiffness: the soft ``dmin`` keeps a
            lightly loaded cable stretched enough that the inner stages of an RK4 step stay
            beyond the limit (else the cable leaves the active set for a stage and reads 0 N for
            a substep: a false slack), the stiff ``dmax`` keeps loaded cables close to rigid.
        cable_margin: the limit's margin [m] (see the module docstring).
        contact_timeconst: ``solref[0]`` of the contacts [s] (0 = ``2 h``).
        contact_dampratio: ``solref[1]`` of the contacts.
        contact_impedance: ``solimp[0:3]`` of the contacts: ``dmin``, ``dmax``, width [m].
        friction: sliding friction coefficient of every geom (torsional and rolling: MuJoCo's
            defaults 0.005, 0.0001).
        cone: friction cone, ``pyramidal`` (MuJoCo's default) or ``elliptic``.
        impratio: ratio of frictional to normal constraint impedance (elliptic cones); 1 = MuJoCo's
            default. Neither ``cone`` nor ``impratio`` acts on the cables (frictionless limits).
    """

    integrator: str = spec('RK4', choices=INTEGRATORS, what="MuJoCo's integrator; RK4 agrees with the project's plant")
    solver: str = spec('Newton', choices=SOLVERS, what='constraint solver')
    iterations: int = spec(100, lo=1, what='solver iterations per evaluation')
    tolerance: float = spec(1e-10, lo=0.0, lo_open=True, what='solver tolerance')
    cable_timeconst: float = spec(0.0, lo=0.0, what='cable limit time constant in s; 0 = twice the step')
    cable_dampratio: float = spec(1.0, lo=0.0, lo_open=True, what='cable limit damping ratio, 1 = critical')
    cable_impedance: tuple = spec((0.8, 0.99, 0.0), shape=(3,), what=(
        '[dmin, dmax, width] of the cable limits, width 0 = automatic'))
    cable_margin: float = spec(1e-9, lo=0.0, what='cable limit margin in m')
    contact_timeconst: float = spec(0.0, lo=0.0, what='contact time constant in s; 0 = twice the step')
    contact_dampratio: float = spec(1.0, lo=0.0, lo_open=True, what='contact damping ratio, 1 = critical')
    contact_impedance: tuple = spec((0.9, 0.95, 0.001), shape=(3,), what='[dmin, dmax, width] of the contacts')
    friction: float = spec(0.5, lo=0.0, what='sliding friction coefficient')
    cone: str = spec('pyramidal', choices=CONES, what='friction cone')
    impratio: float = spec(1.0, lo=0.0, lo_open=True, what='frictional / normal impedance ratio')

    def __post_init__(self):
        validate(self)       # the checks of a config file, for parameters built in code

    def check(self, sec: Section) -> None:
        """``[dmin, dmax, width]``: 0 < dmin <= dmax < 1 and width > 0 (cables: or 0, automatic)."""
        for name, auto in (('cable_impedance', True), ('contact_impedance', False)):
            dmin, dmax, width = getattr(self, name)
            if not (0.0 < dmin <= dmax < 1.0 and (width > 0.0 or (auto and width == 0.0))):
                raise sec.error(name, 'must be [dmin, dmax, width] with 0 < dmin <= dmax < 1, width > 0'
                                + (' (or 0: automatic)' if auto else '') + f', got {list(getattr(self, name))}')

    def cable_solref(self, h: float) -> tuple[float, float]:
        """``solref`` of the cable limits at the step ``h`` [s]."""
        return (self.cable_timeconst or 2.0 * h, self.cable_dampratio)

    def cable_solimp(self, h: float, gravity: float) -> tuple[float, float, float]:
        """``solimp[0:3]`` of the cable limits at the step ``h`` [s] (the automatic width resolved)."""
        dmin, dmax, width = self.cable_impedance
        return (dmin, dmax, width or gravity * self.cable_solref(h)[0] ** 2 / 40.0)

    def contact_solref(self, h: float) -> tuple[float, float]:
        """``solref`` of the contacts at the step ``h`` [s]."""
        return (self.contact_timeconst or 2.0 * h, self.contact_dampratio)

    def refsafe(self, h: float) -> bool:
        """MuJoCo's ``refsafe`` flag: on unless a time constant below ``2 h`` was asked for."""
        tc = min(self.cable_solref(h)[0], self.contact_solref(h)[0])
        return tc >= 2.0 * h * (1.0 - 1e-12)


def _f(x) -> str:
    """A float as MJCF text (repr: no digit lost)."""
    return repr(float(x))


def _v(xs) -> str:
    return ' '.join(_f(x) for x in np.asarray(xs, dtype=float).reshape(-1))


def uav_origins(system: SystemParams) -> np.ndarray:
    """Where each UAV body rests in the model, ``rho_i + l_i e3`` (N, 3) [m; world]: slide
    joint positions are displacements from these."""
    rho = np.asarray(system.attachment_points, dtype=float).reshape(system.n, 3)
    out = rho.copy()
    out[:, 2] += np.asarray(system.cable_length, dtype=float).reshape(system.n)
    return out


def build_mjcf(system: SystemParams, timestep: float, params: MujocoParams | None = None) -> str:
    """The MJCF text of the model (see the module docstring) with MuJoCo step ``timestep`` [s]."""
    p = MujocoParams() if params is None else params
    if not (math.isfinite(timestep) and timestep > 0.0):
        raise ValueError(f'build_mjcf: timestep must be > 0 s, got {timestep!r}')
    n = system.n
    h = float(timestep)
    J = np.asarray(system.payload_inertia, dtype=float).reshape(3, 3)
    size = np.asarray(system.payload_size, dtype=float).reshape(3)
    rho = np.asarray(system.attachment_points, dtype=float).reshape(n, 3)
    m = np.asarray(system.uav_mass, dtype=float).reshape(n)
    length = np.asarray(system.cable_length, dtype=float).reshape(n)
    origins = uav_origins(system)
    c_ref = _v(p.cable_solref(h))
    c_imp = f'{_v(p.cable_solimp(h, system.gravity))} 0.5 2'
    k_ref = _v(p.contact_solref(h))
    k_imp = f'{_v(p.contact_impedance)} 0.5 2'
    friction = f'{_f(p.friction)} 0.005 0.0001'
    lines = [
        '<mujoco model="cbf_transport">',
        '  <compiler angle="radian" autolimits="false"/>',
        f'  <option timestep="{_f(h)}" gravity="0 0 {_f(-system.gravity)}" integrator="{p.integrator}" '
        f'solver="{p.solver}" iterations="{p.iterations}" ls_iterations="50" tolerance="{_f(p.tolerance)}" '
        f'cone="{p.cone}" impratio="{_f(p.impratio)}">',
        f'    <flag refsafe="{"enable" if p.refsafe(h) else "disable"}"/>',
        '  </option>',
        '  <default>',
        f'    <geom contype="1" conaffinity="1" condim="3" friction="{friction}" solref="{k_ref}" solimp="{k_imp}"/>',
        '  </default>',
        '  <worldbody>',
        '    <body name="payload" pos="0 0 0">',
        '      <freejoint name="payload"/>',
        f'      <inertial pos="0 0 0" mass="{_f(system.payload_mass)}" '
        f'fullinertia="{_v([J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])}"/>',
        f'      <geom name="payload" type="box" size="{_v(0.5 * size)}" mass="0"/>',
    ]
    lines += [f'      <site name="anchor{i + 1}" pos="{_v(rho[i])}" size="0.01"/>' for i in range(n)]
    lines.append('    </body>')
    for i in range(n):
        k = i + 1
        # the rotational inertia is never used (no rotational DOF); MuJoCo needs a positive one
        lines += [
            f'    <body name="uav{k}" pos="{_v(origins[i])}">',
            f'      <joint name="uav{k}_x" type="slide" axis="1 0 0" limited="false"/>',
            f'      <joint name="uav{k}_y" type="slide" axis="0 1 0" limited="false"/>',
            f'      <joint name="uav{k}_z" type="slide" axis="0 0 1" limited="false"/>',
            f'      <inertial pos="0 0 0" mass="{_f(m[i])}" diaginertia="1 1 1"/>',
            f'      <geom name="uav{k}" type="cylinder" size="{_f(0.5 * system.uav_size)} '
            f'{_f(0.5 * system.uav_thickness)}" mass="0"/>',
            f'      <site name="uav{k}" pos="0 0 0" size="0.01"/>',
            '    </body>',
        ]
    lines.append('  </worldbody>')
    lines.append('  <tendon>')
    for i in range(n):
        k = i + 1
        lines += [
            f'    <spatial name="cable{k}" limited="true" range="0 {_f(length[i])}" margin="{_f(p.cable_margin)}" '
            f'solreflimit="{c_ref}" solimplimit="{c_imp}" width="0.003">',
            f'      <site site="anchor{k}"/>',
            f'      <site site="uav{k}"/>',
            '    </spatial>',
        ]
    lines.append('  </tendon>')
    lines.append('  <sensor>')
    lines += [f'    <tendonlimitfrc name="tension{i + 1}" tendon="cable{i + 1}"/>' for i in range(n)]
    lines += ['  </sensor>', '</mujoco>', '']
    return '\n'.join(lines)


@dataclass(frozen=True)
class Layout:
    """Where things are in a compiled model of :func:`build_mjcf` (0-based ids).

    Attributes:
        payload_body, payload_geom: ids.
        uav_body, uav_geom, cable: (N,) ids of UAV i's body, geom and tendon.
        payload_qpos: address of the payload's free joint in ``qpos`` (position 3, then the
            quaternion w, x, y, z); ``payload_dof``: its address in ``qvel`` (world linear
            velocity 3, then the body-frame angular velocity 3).
        uav_qpos, uav_dof: (N,) address of UAV i's x slide in ``qpos`` / ``qvel`` (x, y, z follow).
        uav_origin: (N, 3) rest positions (:func:`uav_origins`) [m; world].
        anchor_site, uav_site: (N,) ids of the sites ``anchor<i>`` and ``uav<i>``.
        tension_adr: address of ``tension1`` in ``sensordata`` (the N tensions follow in order).
    """

    payload_body: int
    payload_geom: int
    uav_body: np.ndarray
    uav_geom: np.ndarray
    cable: np.ndarray
    payload_qpos: int
    payload_dof: int
    uav_qpos: np.ndarray
    uav_dof: np.ndarray
    uav_origin: np.ndarray
    anchor_site: np.ndarray
    uav_site: np.ndarray
    tension_adr: int

    @classmethod
    def of(cls, model, system: SystemParams) -> 'Layout':
        """The layout of ``model`` (an ``mujoco.MjModel`` built by :func:`build_mjcf` for ``system``)."""
        import mujoco
        n = system.n

        def ident(kind, name):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise ValueError(f'Layout: the model has no {kind.name} named {name!r}; build it with build_mjcf')
            return i

        obj = mujoco.mjtObj
        pj = ident(obj.mjOBJ_JOINT, 'payload')
        bodies = np.array([ident(obj.mjOBJ_BODY, f'uav{i + 1}') for i in range(n)])
        if np.any(np.diff(bodies) != 1):
            raise ValueError(f'Layout: the UAV bodies must be consecutive (build the model with build_mjcf), '
                             f'got ids {bodies.tolist()}')
        xj = [ident(obj.mjOBJ_JOINT, f'uav{i + 1}_x') for i in range(n)]
        return cls(
            payload_body=ident(obj.mjOBJ_BODY, 'payload'),
            payload_geom=ident(obj.mjOBJ_GEOM, 'payload'),
            uav_body=bodies,
            uav_geom=np.array([ident(obj.mjOBJ_GEOM, f'uav{i + 1}') for i in range(n)]),
            cable=np.array([ident(obj.mjOBJ_TENDON, f'cable{i + 1}') for i in range(n)]),
            payload_qpos=int(model.jnt_qposadr[pj]),
            payload_dof=int(model.jnt_dofadr[pj]),
            uav_qpos=np.array([int(model.jnt_qposadr[j]) for j in xj]),
            uav_dof=np.array([int(model.jnt_dofadr[j]) for j in xj]),
            uav_origin=uav_origins(system),
            anchor_site=np.array([ident(obj.mjOBJ_SITE, f'anchor{i + 1}') for i in range(n)]),
            uav_site=np.array([ident(obj.mjOBJ_SITE, f'uav{i + 1}') for i in range(n)]),
            tension_adr=_consecutive_sensors(model, [ident(obj.mjOBJ_SENSOR, f'tension{i + 1}') for i in range(n)]),
        )


def _consecutive_sensors(model, ids: list[int]) -> int:
    """The ``sensordata`` address of the first of the scalar sensors ``ids``, checked to follow
    one another."""
    adr = [int(model.sensor_adr[i]) for i in ids]
    if any(int(model.sensor_dim[i]) != 1 for i in ids) or adr != list(range(adr[0], adr[0] + len(adr))):
        raise ValueError(f'Layout: the tension sensors must be scalars stored one after the other, got '
                         f'addresses {adr}; build the model with build_mjcf')
    return adr[0]
