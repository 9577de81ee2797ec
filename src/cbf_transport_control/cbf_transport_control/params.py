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
from dataclasses import dataclass
from typing import Any

from cbf_transport_common.schema import Schema, keys_of, section, spec
from cbf_transport_common.validation import Section

VARIANTS = ('printed', 'robust')
_POS = dict(lo=0.0, lo_open=True)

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
class PayloadGains(Schema):
    """PD gains of the payload controller, eqs. (12)-(13). Not the paper's (it gives none).

    ``k_x`` [1/s^2] and ``k_v`` [1/s] multiply the payload mass (eq. 12): natural frequency
    sqrt(6) = 2.4 rad/s, damping 1.0 -- fast enough to track the 0.1 Hz sine with a cone-limited
    horizontal force (|F_xy| <= tan(theta_c) F_z ~ 0.2 m_L g), slow enough not to ask the cables for
    more than that in normal flight. ``k_R`` [N m] and ``k_Omega`` [N m s] act on J_L ~ 0.1 kg m^2:
    about 4 rad/s, damping ~1.
    """

    k_x: float = spec(6.0, **_POS, what='position gain in 1/s^2 (x m_L)')
    k_v: float = spec(5.0, **_POS, what='velocity gain in 1/s (x m_L)')
    k_R: float = spec(1.5, **_POS, what='attitude gain in N m')
    k_Omega: float = spec(0.8, **_POS, what='angular-velocity gain in N m s')


@dataclass(frozen=True)
class CableGains(Schema):
    """Gains of the cable-direction controller, eq. (23) (not the paper's): the closed loop of a
    cable is ``e'' = -k_q e - k_omega e'`` (eq. 24): 5.5 rad/s, damping 0.91, well above the
    payload loop (2.4 rad/s) so the cables follow q^d and the time-scale separation holds."""

    k_q: float = spec(30.0, **_POS, what='cable direction gain in 1/s^2')
    k_omega: float = spec(10.0, **_POS, what='cable rate gain in 1/s')


@dataclass(frozen=True)
class PayloadLimits(Schema):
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

    enabled: bool = spec(True, what='bounded-input form of the payload PD')
    approach_accel: float = spec(0.25, **_POS, what='deceleration in m/s^2 the approach to the '
                                 'reference plans with')
    max_approach_speed: float = spec(2.0, **_POS, what='speed in m/s at which a large position '
                                     'error is closed')
    accel_fraction: float = spec(1.0, **_POS, hi=1.0, what='fraction of g tan(theta) the '
                                 'horizontal acceleration may ask for')
    min_fraction: float = spec(0.3, lo=0.0, hi=1.0, what='feedback share kept when the '
                               'reference alone uses the cap')


@dataclass(frozen=True)
class EstimatorParams(Schema):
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

    enabled: bool = spec(True, what='integrate the disturbance estimates (eqs. 25-27)')
    gamma_xL: float = spec(6.0, lo=0.0, what='integral gain of eq. (25)')
    gamma_RL: float = spec(1.0, lo=0.0, what='integral gain of eq. (26)')
    gamma_xi: float = spec(4.0, lo=0.0, what='integral gain of eq. (27)')
    c_x: float = spec(2.0, **_POS, what='c_x of eqs. (25), (27) in 1/s')
    c_R: float = spec(2.0, **_POS, what='c_R of eqs. (26), (27) in 1/s')
    c_q: float = spec(2.0, **_POS, what='c_q of eq. (27) in 1/s')
    hold_on_constraint: bool = spec(True, what='anti-windup: pause integration while a constraint binds')
    clamp: bool = spec(True, what='project the estimates onto the max_* balls')
    max_xL: float = spec(1.5, **_POS, what='bound on |Delta-bar_xL| in N')
    max_RL: float = spec(1.0, **_POS, what='bound on |Delta-bar_RL| in N m')
    max_xi: float = spec(0.75, **_POS, what='bound on |Delta-bar_xi| in N')


@dataclass(frozen=True)
class SplitParams(Schema):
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

    mode: str = spec('min_norm', choices=('min_norm', 'constrained'), what='force allocation')
    cone_margin: float = spec(0.02, lo=0.0, what='rad kept inside the CBF cone')
    facets: int = spec(16, lo=4, hi=256, what='faces of the polyhedral cone')
    tension_min: float = spec(2.0, lo=0.0, what='T_min in N')
    moment_weight: float = spec(4.0, **_POS, what='moment error weight in 1/m^2')
    regularization: float = spec(1e-4, **_POS, what='epsilon of the split QP')
    solver: str = spec('active_set', choices=('active_set', 'osqp'), what='solver of the split QP')


@dataclass(frozen=True)
class RobustMargin(Schema):
    """The CBF row's measurement-robust and sampled-data margin (docs/paper/measurement_robust_cbf.md):
    the row is tightened so that it holds for the true state whenever the estimate is within
    ``eps_q`` / ``eps_omega`` of it, and over the whole hold ``sample_period`` (+ ``latency``) of the
    command, not only at the step. Off: the paper's row on the state as given (exact states). The
    default bounds are the lab profile's estimate errors (RMS, config/paper_lab.yaml)."""

    enabled: bool = spec(False, what='tighten the CBF row by the measurement-robust and sampled-data margin')
    eps_q: float = spec(0.002, lo=0.0, hi=0.5, what='bound of |q_i - q_i^| of the state the UAV is given [-]')
    eps_omega: float = spec(0.02, lo=0.0, hi=10.0, what='bound of |omega_i - omega_i^| [rad/s]')
    eps_accel: float = spec(0.0, lo=0.0, hi=100.0, what='bound of the feed-forward acceleration error [m/s^2]')
    sample_period: float = spec(0.0, lo=0.0, hi=1.0, what=(
        'the hold of each command [s] the row is made robust over, e.g. 1 / simulator.control_rate; 0 '
        '(the default): no sampled-data margin, whose worst case as derived takes most of the row and '
        'makes the loop fail (docs/results/measurement_robust_margin.md)'))
    latency: float = spec(0.0, lo=0.0, hi=1.0, what='latency of the state not compensated by the estimator [s]')
    tension_max: float = spec(20.0, lo=0.0, hi=1e4, what='bound of the cable tension on the hold [N]')
    force_rate: float = spec(50.0, lo=0.0, hi=1e6, what="bound of the rate of the cable's relative force on the hold [N/s]")


@dataclass(frozen=True)
class CbfParams(Schema):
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
    robust: the measurement-robust and sampled-data margin (:class:`RobustMargin`).
    """

    enabled: bool = spec(True, what='apply the conic CBF filter')
    barrier: str = spec('tilt', choices=('hocbf', 'tilt'),
                        what="'hocbf': the paper's eq. (35); 'tilt': predicted-tilt barrier")
    alpha: float = spec(6.0, **_POS, what='HOCBF gain alpha in 1/s')
    beta: float = spec(6.0, **_POS, what='HOCBF gain beta in 1/s')
    delta: float = spec(0.5, lo=0.0, what='bound on |Delta_xi| in N')
    bound: str = spec('tight', choices=('paper', 'tight'), what="disturbance bound of the row: "
                      "'paper' 2 delta, 'tight' |(I - q q^T) e3| delta")
    relaxation: bool = spec(True, what='slack variable on the CBF row')
    relaxation_weight: float = spec(1e4, **_POS, what='quadratic cost of the slack')
    relaxation_linear: float = spec(1e2, lo=0.0, what='linear cost of the slack')
    tilt_horizon: float = spec(0.15, **_POS, what='tau of the tilt barrier in s')
    tilt_rate: float = spec(6.0, **_POS, what='gamma of the tilt barrier in 1/s')
    robust: RobustMargin = section(RobustMargin)


@dataclass(frozen=True)
class ThrustLimits(Schema):
    """Per-axis limits on the TOTAL thrust u_i [N; world] of each UAV (a fully-actuated hexarotor:
    lateral thrust a fraction of the vertical one). Hover needs about 15.7 N vertical per UAV
    (its weight plus a third of the payload's). Not from the paper."""

    enabled: bool = spec(True, what='per-axis limits on the total thrust inside the QP')
    xy_max: float = spec(20.0, **_POS, what='|u_x|, |u_y| limit in N')
    z_min: float = spec(0.0, what='lower limit of u_z in N')
    z_max: float = spec(45.0, **_POS, what='upper limit of u_z in N')

    def check(self, sec: Section) -> None:
        if self.z_max <= self.z_min:
            raise sec.error('z_max', f'must be > z_min ({self.z_min}), got {self.z_max}; raise '
                                     'z_max or lower z_min')


@dataclass(frozen=True)
class QdFilterParams(Schema):
    """Filtered differentiator of q_i^d (``uav_controller.QdDifferentiator``): the third-order
    low-pass ``w^3 / ((s + w)(s^2 + 2 zeta w s + w^2))`` discretised exactly (first-order hold of the
    input over the stamp interval), whose states give (q^d)' and (q^d)''. ``bandwidth`` w = 60 rad/s and
    ``damping`` zeta = 1 (a triple pole): lag (2 zeta + 1) / w = 50 ms, well below the cable
    loop's 5.5 rad/s; the 200 Hz sampling (1257 rad/s) is 20 times faster. Not from the paper
    (it leaves open how (q^d)' and (q^d)'' are obtained)."""

    bandwidth: float = spec(60.0, **_POS, what='bandwidth of the q^d differentiator in rad/s')
    damping: float = spec(1.0, **_POS, what='damping ratio of the q^d differentiator')


@dataclass(frozen=True)
class QpParams(Schema):
    """OSQP settings of the per-UAV QP and of the constrained split. Tolerances are tight (the
    default 1e-3 returns a bound of 0.5 as 0.50018); polishing is off (it prints on every solve
    and is not needed at these tolerances). ``skip_when_feasible``: when the nominal input
    satisfies every constraint it *is* the QP's unique minimiser, so OSQP is not called (exact)."""

    eps_abs: float = spec(1e-9, **_POS, hi=1e-3, what='OSQP absolute tolerance')
    eps_rel: float = spec(1e-9, **_POS, hi=1e-3, what='OSQP relative tolerance')
    max_iter: int = spec(4000, lo=10, what='OSQP iteration limit')
    skip_when_feasible: bool = spec(True, what='skip OSQP when the nominal input satisfies every '
                                    'constraint')


@dataclass(frozen=True)
class ControllerParams(Schema):
    """Everything the allocator and the UAV controllers need besides ``SystemParams``."""

    variant: str = spec('robust', choices=VARIANTS, presets=PRESETS,
                        what="'printed' reproduces the paper; 'robust' closes its failure modes")
    payload: PayloadGains = section(PayloadGains, key='payload_gains')
    cable: CableGains = section(CableGains, key='cable_gains')
    payload_limits: PayloadLimits = section(PayloadLimits)
    estimators: EstimatorParams = section(EstimatorParams)
    split: SplitParams = section(SplitParams)
    cbf: CbfParams = section(CbfParams)
    thrust_limits: ThrustLimits = section(ThrustLimits)
    qd_filter: QdFilterParams = section(QdFilterParams)
    qp: QpParams = section(QpParams)

    @classmethod
    def preset(cls, variant: str = 'robust', **changes) -> 'ControllerParams':
        """Defaults with the switches of ``variant``; ``changes`` as in :func:`dataclasses.replace`."""
        out = cls.from_section(Section({'variant': variant}, '<preset>', 'controller'))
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
        out: dict[str, Any] = {'variant': self.variant}
        for name, key in keys_of(type(self)).items():
            if name != 'variant':
                out[key] = dataclasses.asdict(getattr(self, name))
        return out


def cone_half_angle_for_split(theta_c: float, split: SplitParams) -> float:
    """Half-angle [rad] of the allocation's cone: theta_c minus the margin (at least 1e-3)."""
    return max(theta_c - split.cone_margin, 1e-3)
