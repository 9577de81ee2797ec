"""Parameters of the controllers, read from the ``controller:`` section of a config file.

The paper gives the physical numbers of section 5.1 (``SystemParams``) and ``theta_c``,
``delta``; it gives **no gains**. Every gain, rate, filter and limit below is ours, chosen for the
scenario of section 5.1 (starting point: the hand-tuned prototype of ``docs/paper/findings.md``), and
the same in both variants.

Two variants, one code base. ``variant`` selects a *preset* of every robustness switch; each
switch can also be set on its own (an explicit key overrides the preset). Both variants split
the desired wrench with the paper's minimum-norm split (eq. 17): keeping every cable in its cone
is the job of each UAV's own CBF, not of the central allocator.

============================== ============ =========== ==========================================
switch                          printed      robust      closes (docs/paper/findings.md)
============================== ============ =========== ==========================================
cbf.barrier                     hocbf        tilt        the HOCBF row loses all input authority at
                                                         the cone's axis (see ``cbf.py``)
cbf.bound                       paper        tight       2 delta makes the row infeasible at the axis
cbf.relaxation                  false        true        QP always feasible and bounded
thrust_limits.enabled           false        true        1,579 N commands: bounded inputs
estimators.hold_on_constraint   false        true        integrators wind up while a constraint holds
estimators.clamp                false        true        estimates bounded by the known bounds
payload_limits.enabled          false        true        the violent start: bounded PD, no overshoot
============================== ============ =========== ==========================================

``split.mode: constrained`` is an option of either variant: a central safety layer that keeps
every desired cable force inside the cone (minus a margin) with a tension floor. With it the
local CBF has almost nothing left to do (README, "Where the safety sits").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from cbf_transport_common.validation import Section

VARIANTS = ('printed', 'robust')

#: The robustness switches: (sub-section, key) -> its value in each of :data:`VARIANTS`.
SWITCHES: dict[tuple[str, str], tuple[Any, Any]] = {
    ('cbf', 'barrier'): ('hocbf', 'tilt'),
    ('cbf', 'bound'): ('paper', 'tight'),
    ('cbf', 'relaxation'): (False, True),
    ('thrust_limits', 'enabled'): (False, True),
    ('estimators', 'hold_on_constraint'): (False, True),
    ('estimators', 'clamp'): (False, True),
    ('payload_limits', 'enabled'): (False, True),
}
#: Per variant: (sub-section, key) -> value.
PRESETS: dict[str, dict[tuple[str, str], Any]] = {
    v: {key: values[k] for key, values in SWITCHES.items()} for k, v in enumerate(VARIANTS)}


@dataclass(frozen=True)
class PayloadGains:
    """PD gains of the payload controller, eqs. (12)-(13). Not the paper's (it gives none).

    ``k_x`` [1/s^2] and ``k_v`` [1/s] multiply the payload mass (eq. 12): natural frequency
    sqrt(6) = 2.4 rad/s, damping 1.0 -- fast enough to track the 0.1 Hz sine with a cone-limited
    horizontal force (|F_xy| <= tan(theta_c) F_z ~ 0.2 m_L g), slow enough not to ask the cables for
    more than that in normal flight. ``k_R`` [N m] and ``k_Omega`` [N m s] act on J_L ~ 0.1 kg m^2:
    about 4 rad/s, damping ~1.
    """

    k_x: float = 6.0
    k_v: float = 5.0
    k_R: float = 1.5
    k_Omega: float = 0.8


@dataclass(frozen=True)
class CableGains:
    """Gains of the cable-direction controller, eq. (23) (not the paper's): the closed loop of a
    cable is ``e'' = -k_q e - k_omega e'`` (eq. 24): 5.5 rad/s, damping 0.91, well above the
    payload loop (2.4 rad/s) so the cables follow q^d and the time-scale separation holds."""

    k_q: float = 30.0
    k_omega: float = 10.0


@dataclass(frozen=True)
class PayloadLimits:
    """Bounded-input form of the payload PD (robust variant; not in the paper).

    ``F^d = m_L (a_fb + x^d'' + g e3) - ...`` with, when ``enabled``, ``a_fb = -k_v (e_v + y(e_x))``:
    the PD with a desired approach velocity ``y`` that is ``(k_x / k_v) e_x`` near the reference,
    the braking curve ``sqrt(2 A (|e_x| - d / 2))`` beyond ``d = A / (k_x / k_v)^2``, and at most
    ``V`` in magnitude (``A = approach_accel`` [m/s^2], ``V = max_approach_speed`` [m/s]); then
    the horizontal part of ``a_fb`` is scaled by the largest ``s`` in ``[min_fraction a_cap /
    |a_fb,xy|, 1]`` that keeps ``|x^d''_xy + s a_fb,xy| <= a_cap``, with ``a_cap = accel_fraction g
    tan(theta_a')`` and ``tan(theta_a')`` the split's inner-cone slope
    (``allocation.polygon_tangent``): about the most horizontal acceleration the cables can give
    the payload inside their cones. For errors below ``d`` and a demand below the cap this *is*
    the paper's PD (12); it only changes what the controller asks for when the error is large --
    the paper start, where the reference runs away at 1.86 m/s while the payload rests.
    """

    enabled: bool = True
    approach_accel: float = 0.25
    max_approach_speed: float = 2.0
    accel_fraction: float = 1.0
    min_fraction: float = 0.3


@dataclass(frozen=True)
class EstimatorParams:
    """Integral-action disturbance estimators, eqs. (25)-(27) (gains not the paper's).

    The rates are those of the *estimates* (docs/paper/notes.md). Chosen by pole placement on the
    linearised loops (perfect tracking of the cables):

    * position, per horizontal axis: ``s^3 + k_v s^2 + (k_x + g') s + c_x g'`` with
      ``g' = gamma_xL / m_L^2``; ``gamma_xL = 6``, ``c_x = 2`` give real poles -2.1, -2.0, -0.87
      (the integral pole at 0.87 1/s removes the mean of the 5.1 disturbances in a few seconds;
      ``gamma_xL = 2``, ``c_x = 1`` left it at 0.1 1/s and a 2-3 cm bias);
    * vertically the parallel parts of the UAV estimators add: ``g' = (gamma_xL + 3 gamma_xi) /
      m_L^2``, poles -2.0, -1.5 +- 1.8j with ``gamma_xi = 4``;
    * attitude: ``s^3 + (k_Omega/J) s^2 + ((k_R + gamma_RL)/J) s + c_R gamma_RL / J``;
      ``gamma_RL = 1``, ``c_R = 2``: integral pole near -1.15 1/s for every principal moment;
    * cable: ``s^3 + k_omega s^2 + (k_q + gamma_xi/(m l)^2) s + c_q gamma_xi/(m l)^2``;
      ``c_q = 2``: integral pole -0.25 1/s.

    ``hold_on_constraint``: anti-windup -- no integration in a step in which the allocation's cone
    or tension constraint binds, or a UAV's CBF/thrust limits changed its nominal input (the error
    then comes from the constraint, not from a disturbance). ``clamp``: the estimates are
    projected onto balls of radius ``max_xL`` [N], ``max_RL`` [N m], ``max_xi`` [N] (about twice
    the largest 5.1 disturbance; for ``Delta_xi`` 1.5 times the known bound delta = 0.5).
    """

    enabled: bool = True
    gamma_xL: float = 6.0
    gamma_RL: float = 1.0
    gamma_xi: float = 4.0
    c_x: float = 2.0
    c_R: float = 2.0
    c_q: float = 2.0
    hold_on_constraint: bool = True
    clamp: bool = True
    max_xL: float = 1.5
    max_RL: float = 1.0
    max_xi: float = 0.75


@dataclass(frozen=True)
class SplitParams:
    """Force allocation (``allocation.py``).

    mode: ``min_norm`` (eq. 17) or ``constrained`` (the minimum-norm split whenever it satisfies
        the constraints; otherwise a QP: wrench error minimised with every mu_i^d inside the cone
        of half-angle ``theta_c - cone_margin`` and ``e3 . mu_i^d >= tension_min``).
    cone_margin: [rad] kept between the desired cable directions and the CBF's cone (0.02 rad =
        1.1 degrees) so that the cables can track q^d without the CBF fighting the allocation.
    facets: number of faces of the polyhedral inner approximation of that cone (>= 4).
    tension_min: T_min [N] floor on the vertical component of every mu_i^d (with the cone this
        floors |mu_i^d| and the tension q_i . mu_i^d): 2 N, about a third of the hover share.
    moment_weight: weight [1/m^2] of the moment error relative to the force error (the force
        error is in N, the moment error in N m; 4 = 1 / (0.5 m)^2, about the attachment radius).
    regularization: epsilon of ``eps |nu - nu_min_norm|^2``: selects, among the wrench-error
        minimisers, the split nearest to the minimum-norm one (and makes the QP strictly convex).
    solver: ``active_set`` (exact dual active-set method, warm-started from the previous step's
        active set) or ``osqp`` (the same QP with OSQP; docs/results/split_solvers.md).
    """

    mode: str = 'min_norm'
    cone_margin: float = 0.02
    facets: int = 16
    tension_min: float = 2.0
    moment_weight: float = 4.0
    regularization: float = 1e-4
    solver: str = 'active_set'


@dataclass(frozen=True)
class CbfParams:
    """The conic CBF filter (``cbf.py``, ``qp.py``).

    enabled: false sends the nominal input (status QP_DISABLED).
    barrier: ``hocbf`` -- the paper's h = q . e3 - cos(theta_c) with the high-order row of eq. (35);
        ``tilt`` -- the well-posed barrier B = sin^2(theta_c) - |r + tau r'|^2 on the horizontal
        part r of q (relative degree one, full input authority at the axis; see ``cbf.py``).
    alpha, beta: [1/s] the class-K gains of the HOCBF (not the paper's): 6, 6.
    delta: bound on |Delta_xi| [N] (the paper's 0.5, section 5.1).
    bound: ``paper`` (2 delta, eq. 34) or ``tight`` (|(I - q q^T) e3| delta, half as conservative).
    relaxation: add a slack s >= 0 to the row (cost ``relaxation_weight * s^2 + relaxation_linear * s``)
        so that the QP with thrust limits is always feasible; the slack is used only when the limits
        leave no other choice.
    tilt_horizon: tau [s] of the tilt barrier: the predicted tilt r + tau r' is kept in the cone.
    tilt_rate: gamma [1/s] of the tilt barrier: B' >= -gamma B.
    """

    enabled: bool = True
    barrier: str = 'tilt'
    alpha: float = 6.0
    beta: float = 6.0
    delta: float = 0.5
    bound: str = 'tight'
    relaxation: bool = True
    relaxation_weight: float = 1e4
    relaxation_linear: float = 1e2
    tilt_horizon: float = 0.15
    tilt_rate: float = 6.0


@dataclass(frozen=True)
class ThrustLimits:
    """Per-axis limits on the TOTAL thrust u_i [N; world] of each UAV (a fully-actuated hexarotor:
    lateral thrust a fraction of the vertical one). Hover needs about 15.7 N vertical per UAV
    (its weight plus a third of the payload's). Not from the paper."""

    enabled: bool = True
    xy_max: float = 20.0
    z_min: float = 0.0
    z_max: float = 45.0


@dataclass(frozen=True)
class QdFilterParams:
    """Filtered differentiator of q_i^d (``uav_controller.QdDifferentiator``): the third-order
    low-pass ``w^3 / ((s + w)(s^2 + 2 zeta w s + w^2))`` discretised exactly (first-order hold of the
    input over the stamp interval), whose states give (q^d)' and (q^d)''. ``bandwidth`` w = 60 rad/s and
    ``damping`` zeta = 1 (a triple pole): lag (2 zeta + 1) / w = 50 ms, well below the cable
    loop's 5.5 rad/s; the 200 Hz sampling (1257 rad/s) is 20 times faster. Not from the paper
    (it leaves open how (q^d)' and (q^d)'' are obtained)."""

    bandwidth: float = 60.0
    damping: float = 1.0


@dataclass(frozen=True)
class QpParams:
    """OSQP settings of the per-UAV QP and of the constrained split. Tolerances are tight (the
    default 1e-3 returns a bound of 0.5 as 0.50018); polishing is off (it prints on every solve
    and is not needed at these tolerances). ``skip_when_feasible``: when the nominal input
    satisfies every constraint it *is* the QP's unique minimiser, so OSQP is not called (exact)."""

    eps_abs: float = 1e-9
    eps_rel: float = 1e-9
    max_iter: int = 4000
    skip_when_feasible: bool = True


@dataclass(frozen=True)
class ControllerParams:
    """Everything the allocator and the UAV controllers need besides ``SystemParams``."""

    variant: str = 'robust'
    payload: PayloadGains = field(default_factory=PayloadGains)
    cable: CableGains = field(default_factory=CableGains)
    payload_limits: PayloadLimits = field(default_factory=PayloadLimits)
    estimators: EstimatorParams = field(default_factory=EstimatorParams)
    split: SplitParams = field(default_factory=SplitParams)
    cbf: CbfParams = field(default_factory=CbfParams)
    thrust_limits: ThrustLimits = field(default_factory=ThrustLimits)
    qd_filter: QdFilterParams = field(default_factory=QdFilterParams)
    qp: QpParams = field(default_factory=QpParams)

    @classmethod
    def preset(cls, variant: str = 'robust', **changes) -> 'ControllerParams':
        """Defaults with the switches of ``variant``; ``changes`` as in :func:`dataclasses.replace`."""
        return cls.from_section(Section({'variant': variant}, '<preset>', 'controller'), **changes)

    @classmethod
    def from_section(cls, sec: Section, **changes) -> 'ControllerParams':
        """Read the ``controller`` section. ``variant`` picks the preset of every switch; explicit
        keys override it. Unknown keys are rejected (the error names file, key and the known keys)."""
        variant = sec.str('variant', 'robust', choices=VARIANTS,
                          what="'printed' reproduces the paper; 'robust' closes its failure modes")
        preset = PRESETS[variant]

        def default(sub: str, name: str, value):
            return preset.get((sub, name), value)

        s = sec.sub('payload_gains')
        d = PayloadGains()
        payload = PayloadGains(
            k_x=s.float('k_x', d.k_x, lo=0.0, lo_open=True, what='position gain in 1/s^2 (x m_L)'),
            k_v=s.float('k_v', d.k_v, lo=0.0, lo_open=True, what='velocity gain in 1/s (x m_L)'),
            k_R=s.float('k_R', d.k_R, lo=0.0, lo_open=True, what='attitude gain in N m'),
            k_Omega=s.float('k_Omega', d.k_Omega, lo=0.0, lo_open=True, what='angular-velocity gain in N m s'))
        s.finish()

        s = sec.sub('cable_gains')
        d = CableGains()
        cable = CableGains(
            k_q=s.float('k_q', d.k_q, lo=0.0, lo_open=True, what='cable direction gain in 1/s^2'),
            k_omega=s.float('k_omega', d.k_omega, lo=0.0, lo_open=True, what='cable rate gain in 1/s'))
        s.finish()

        s = sec.sub('payload_limits')
        d = PayloadLimits()
        plim = PayloadLimits(
            enabled=s.bool('enabled', default('payload_limits', 'enabled', d.enabled),
                           what='bounded-input form of the payload PD'),
            approach_accel=s.float('approach_accel', d.approach_accel, lo=0.0, lo_open=True,
                                   what='deceleration in m/s^2 the approach to the reference plans with'),
            max_approach_speed=s.float('max_approach_speed', d.max_approach_speed, lo=0.0, lo_open=True,
                                       what='speed in m/s at which a large position error is closed'),
            accel_fraction=s.float('accel_fraction', d.accel_fraction, lo=0.0, hi=1.0, lo_open=True,
                                   what='fraction of g tan(theta) the horizontal acceleration may ask for'),
            min_fraction=s.float('min_fraction', d.min_fraction, lo=0.0, hi=1.0,
                                 what='feedback share kept when the reference alone uses the cap'))
        s.finish()

        s = sec.sub('estimators')
        d = EstimatorParams()
        pos = dict(lo=0.0, lo_open=True)
        est = EstimatorParams(
            enabled=s.bool('enabled', d.enabled, what='integrate the disturbance estimates (eqs. 25-27)'),
            gamma_xL=s.float('gamma_xL', d.gamma_xL, lo=0.0, what='integral gain of eq. (25)'),
            gamma_RL=s.float('gamma_RL', d.gamma_RL, lo=0.0, what='integral gain of eq. (26)'),
            gamma_xi=s.float('gamma_xi', d.gamma_xi, lo=0.0, what='integral gain of eq. (27)'),
            c_x=s.float('c_x', d.c_x, **pos, what='c_x of eqs. (25), (27) in 1/s'),
            c_R=s.float('c_R', d.c_R, **pos, what='c_R of eqs. (26), (27) in 1/s'),
            c_q=s.float('c_q', d.c_q, **pos, what='c_q of eq. (27) in 1/s'),
            hold_on_constraint=s.bool('hold_on_constraint', default('estimators', 'hold_on_constraint', d.hold_on_constraint),
                                      what='anti-windup: pause integration while a constraint binds'),
            clamp=s.bool('clamp', default('estimators', 'clamp', d.clamp), what='project the estimates onto the max_* balls'),
            max_xL=s.float('max_xL', d.max_xL, **pos, what='bound on |Delta-bar_xL| in N'),
            max_RL=s.float('max_RL', d.max_RL, **pos, what='bound on |Delta-bar_RL| in N m'),
            max_xi=s.float('max_xi', d.max_xi, **pos, what='bound on |Delta-bar_xi| in N'))
        s.finish()

        s = sec.sub('split')
        d = SplitParams()
        split = SplitParams(
            mode=s.str('mode', default('split', 'mode', d.mode), choices=('min_norm', 'constrained'),
                       what='force allocation'),
            cone_margin=s.float('cone_margin', d.cone_margin, lo=0.0, what='rad kept inside the CBF cone'),
            facets=s.int('facets', d.facets, lo=4, hi=256, what='faces of the polyhedral cone'),
            tension_min=s.float('tension_min', d.tension_min, lo=0.0, what='T_min in N'),
            moment_weight=s.float('moment_weight', d.moment_weight, **pos, what='moment error weight in 1/m^2'),
            regularization=s.float('regularization', d.regularization, **pos, what='epsilon of the split QP'),
            solver=s.str('solver', d.solver, choices=('active_set', 'osqp'), what='solver of the split QP'))
        s.finish()

        s = sec.sub('cbf')
        d = CbfParams()
        cbf = CbfParams(
            enabled=s.bool('enabled', d.enabled, what='apply the conic CBF filter'),
            barrier=s.str('barrier', default('cbf', 'barrier', d.barrier), choices=('hocbf', 'tilt'),
                          what="'hocbf': the paper's eq. (35); 'tilt': predicted-tilt barrier"),
            alpha=s.float('alpha', d.alpha, **pos, what='HOCBF gain alpha in 1/s'),
            beta=s.float('beta', d.beta, **pos, what='HOCBF gain beta in 1/s'),
            delta=s.float('delta', d.delta, lo=0.0, what='bound on |Delta_xi| in N'),
            bound=s.str('bound', default('cbf', 'bound', d.bound), choices=('paper', 'tight'),
                        what="disturbance bound of the row: 'paper' 2 delta, 'tight' |(I - q q^T) e3| delta"),
            relaxation=s.bool('relaxation', default('cbf', 'relaxation', d.relaxation),
                              what='slack variable on the CBF row'),
            relaxation_weight=s.float('relaxation_weight', d.relaxation_weight, **pos,
                                      what='quadratic cost of the slack'),
            relaxation_linear=s.float('relaxation_linear', d.relaxation_linear, lo=0.0,
                                      what='linear cost of the slack'),
            tilt_horizon=s.float('tilt_horizon', d.tilt_horizon, **pos, what='tau of the tilt barrier in s'),
            tilt_rate=s.float('tilt_rate', d.tilt_rate, **pos, what='gamma of the tilt barrier in 1/s'))
        s.finish()

        s = sec.sub('thrust_limits')
        d = ThrustLimits()
        lim = ThrustLimits(
            enabled=s.bool('enabled', default('thrust_limits', 'enabled', d.enabled),
                           what='per-axis limits on the total thrust inside the QP'),
            xy_max=s.float('xy_max', d.xy_max, **pos, what='|u_x|, |u_y| limit in N'),
            z_min=s.float('z_min', d.z_min, what='lower limit of u_z in N'),
            z_max=s.float('z_max', d.z_max, **pos, what='upper limit of u_z in N'))
        if lim.z_max <= lim.z_min:
            raise s.error('z_max', f'must be > z_min ({lim.z_min}), got {lim.z_max}')
        s.finish()

        s = sec.sub('qd_filter')
        d = QdFilterParams()
        qdf = QdFilterParams(
            bandwidth=s.float('bandwidth', d.bandwidth, **pos, what='bandwidth of the q^d differentiator in rad/s'),
            damping=s.float('damping', d.damping, **pos, what='damping ratio of the q^d differentiator'))
        s.finish()

        s = sec.sub('qp')
        d = QpParams()
        qp = QpParams(
            eps_abs=s.float('eps_abs', d.eps_abs, **pos, hi=1e-3, what='OSQP absolute tolerance'),
            eps_rel=s.float('eps_rel', d.eps_rel, **pos, hi=1e-3, what='OSQP relative tolerance'),
            max_iter=s.int('max_iter', d.max_iter, lo=10, what='OSQP iteration limit'),
            skip_when_feasible=s.bool('skip_when_feasible', d.skip_when_feasible,
                                      what='skip OSQP when the nominal input satisfies every constraint'))
        s.finish()
        sec.finish()
        out = cls(variant, payload, cable, plim, est, split, cbf, lim, qdf, qp)
        return dataclasses.replace(out, **changes) if changes else out

    def with_switches(self, **switches) -> 'ControllerParams':
        """Copy with dotted switches changed, e.g. ``with_switches(**{'cbf.enabled': False})``."""
        out = self
        for key, value in switches.items():
            sub, name = key.split('.')
            out = dataclasses.replace(out, **{sub: dataclasses.replace(getattr(out, sub), **{name: value})})
        return out

    def to_dict(self) -> dict:
        """Plain nested dict in the layout of the config section (for node parameters, logs)."""
        names = {'payload': 'payload_gains', 'cable': 'cable_gains'}
        out: dict[str, Any] = {'variant': self.variant}
        for f in dataclasses.fields(self):
            if f.name == 'variant':
                continue
            out[names.get(f.name, f.name)] = dataclasses.asdict(getattr(self, f.name))
        return out


def cone_half_angle_for_split(theta_c: float, split: SplitParams) -> float:
    """Half-angle [rad] of the allocation's cone: theta_c minus the margin (at least 1e-3)."""
    return max(theta_c - split.cone_margin, 1e-3)
