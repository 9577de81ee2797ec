"""Can the team fly a path? Checks of any candidate path against what the cables and the thrust
limits can give, and the time scaling that makes a too-aggressive path feasible.

What the path asks for, at every sample time (the reference's own feedforward; no errors):
the total cable force on the payload ``F = m_L (a + g e3)`` [world] and moment
``M = J_L Omega' + Omega x J_L Omega`` [body] (``Omega = [0, 0, psi']``), split by the
minimum-norm split (eq. 17, the default controller's allocation) into the cable forces mu_i
[world]; UAV i then needs the thrust ``u_i = mu_i + m_i (a_i + g e3)`` with ``a_i`` the
acceleration of its place ``x_L + R (rho_i + l_i R^T q_i)`` in the formation (``q_i = mu_i / |mu_i|``).

The limits (:class:`FeasibilityLimits`, derived from the system and controller parameters):

1. **horizontal acceleration** ``|a_xy| <= s tan(theta_a) cos(pi/K) min(g, g + a_z)``. Every cable
   is held in the cone of half-angle theta_c around e3, a convex cone, so the total cable force is
   in it too: ``|F_xy| <= tan(theta_c) F_z``. The payload controller caps the horizontal demand
   at ``a_cap = accel_fraction g tan(theta_a) cos(pi/K)`` (``theta_a = theta_c - cone_margin``, the
   allocation's inner cone, ``params.cone_half_angle_for_split``; ``PayloadLimits``), and keeps
   at least ``min_fraction a_cap`` of it for the feedback that rejects the disturbances. The
   path may therefore use the share ``s = accel_fraction (1 - min_fraction)`` of the cap (0.7
   with the defaults: 1.20 m/s^2 of the 1.72), and less when it accelerates downwards (the cone
   then gives less: ``g + a_z``).
2. **cable tilt**, per cable: ``|mu_i,xy| <= tan(theta_a) mu_i,z``: the feedforward alone keeps
   every cable force of the split inside the allocation's cone (this catches what the total
   misses: the moments, e.g. of a fast yaw, and an uneven split). The reserve for the feedback
   and the disturbances is the one of limit 1 (the controller's own rule); the paper path uses
   8.3 of these 10.1 degrees and 0.99 of the 1.20 m/s^2 of limit 1 (:func:`peak_usage`).
3. **cable tension**, per cable: ``e3 . mu_i >= tension_min`` (``split.tension_min``): no slack
   cable (e.g. accelerating downwards faster than the cables allow).
4. **thrust**, per UAV, when ``thrust_limits.enabled``: ``|u_x|, |u_y| <= xy_max - delta``,
   ``z_min + delta <= u_z <= z_max - delta`` (``delta`` = ``cbf.delta``, the bound on the UAV's
   disturbance): the vertical acceleration and what total thrust the team can give.

Time scaling. Flying a path k times slower scales a, Omega' and Omega^2 -- every dynamic term
above -- by ``lambda = 1/k^2``; the forces are affine in lambda, so every limit but the small
formation term of the thrust is convex in lambda, and all hold at lambda = 0 (at rest) if the
team can hover: the feasible lambdas are an interval [0, lambda*] and bisection finds the
smallest k = 1/sqrt(lambda*) (:func:`required_scale`; the result is checked again). :func:`make_feasible` refuses or
time-scales (``reference.TimeScaled``) a path; :func:`check` is the one function to call on any
candidate path (a live reference, a splice).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.system import SystemParams

from .allocation import polygon_tangent, wrench_matrix
from .params import ControllerParams, cone_half_angle_for_split
from .reference import TimeScaled, samples_of

FEASIBILITY_MODES = ('refuse', 'time_scale', 'warn')
SAMPLE_PERIOD = 0.01          # [s] between the checked samples
MAX_SCALE = 100.0             # slower than this is not a path any more


class InfeasiblePath(ValueError):
    """A path breaks a limit; ``report`` is the :class:`FeasibilityReport`."""

    def __init__(self, message: str, report: 'FeasibilityReport'):
        super().__init__(message)
        self.report = report


@dataclass(frozen=True)
class FeasibilityLimits:
    """The limits of the module docstring, with what they are computed from."""

    gravity: float
    payload_mass: float
    inertia: np.ndarray          # J_L (3, 3) [kg m^2; body]
    rho: np.ndarray              # (N, 3) [m; body]
    uav_mass: np.ndarray         # (N,) [kg]
    cable_length: np.ndarray     # (N,) [m]
    share: float                 # s = accel_fraction (1 - min_fraction)
    tan_total: float             # tan(theta_a) cos(pi/K): the controller's cap per g
    theta_a: float               # [rad]
    tension_min: float           # [N]
    thrust: bool                 # check the thrust limits
    xy_max: float                # [N], margin taken off
    z_min: float
    z_max: float

    @classmethod
    def from_params(cls, system: SystemParams, controller: ControllerParams) -> 'FeasibilityLimits':
        sp = controller.split
        lim = controller.payload_limits
        th_a = cone_half_angle_for_split(system.cone_half_angle, sp)
        tl = controller.thrust_limits
        d = controller.cbf.delta
        return cls(float(system.gravity), float(system.payload_mass),
                   np.array(system.payload_inertia, dtype=float),
                   np.array(system.attachment_points, dtype=float),
                   np.array(system.uav_mass, dtype=float), np.array(system.cable_length, dtype=float),
                   lim.accel_fraction * (1.0 - lim.min_fraction),
                   polygon_tangent(th_a, sp.facets), th_a,
                   sp.tension_min, bool(tl.enabled), tl.xy_max - d, tl.z_min + d, tl.z_max - d)

    @property
    def horizontal_accel(self) -> float:
        """The horizontal acceleration a path may use when level [m/s^2]."""
        return self.share * self.tan_total * self.gravity


@dataclass
class Violation:
    """One broken limit at one time."""

    t: float          # [s]
    what: str         # e.g. 'horizontal acceleration |a_xy|'
    value: float
    limit: float
    unit: str
    relation: str     # '<=' or '>=': what the limit requires
    why: str = ''     # where the limit comes from

    def __str__(self) -> str:
        word = 'exceeds' if self.relation == '<=' else 'is below'
        why = f' ({self.why})' if self.why else ''
        return (f'at t = {self.t:.2f} s the {self.what} = {self.value:.4g} {self.unit} {word} '
                f'its limit {self.limit:.4g} {self.unit}{why}')


@dataclass
class FeasibilityReport:
    """Result of :func:`check`: ``ok``, the first violation (None when ok), the checked window
    [t0, t1] [s] and the number of samples."""

    ok: bool
    first: Violation | None
    t0: float
    t1: float
    samples: int


def sample_times(traj, t0: float = 0.0, t1: float | None = None, dt: float = SAMPLE_PERIOD) -> np.ndarray:
    """Sample times covering [t0, t1] (default t1: the path's ``horizon``, at least t0 + dt)."""
    if t1 is None:
        t1 = max(float(getattr(traj, 'horizon', 0.0)), t0 + dt)
    n = max(int(math.ceil((t1 - t0) / dt)), 1)
    return np.linspace(t0, t1, n + 1)


class _Samples:
    """The reference sampled once: accelerations, yaw and its rates (what the limits use)."""

    def __init__(self, traj, ts: np.ndarray):
        self.t = ts
        self.a, self.yaw, self.rate, self.acc = samples_of(traj, ts)


def _evaluate(s: _Samples, L: FeasibilityLimits, lam: float):
    """Per-sample margins (K, C) of every limit (>= 0: holds) with their descriptions, for the
    path slowed to ``lambda = 1/k^2`` of its accelerations."""
    K = len(s.t)
    g = L.gravity
    a = s.a * lam
    Wz2 = s.rate * s.rate * lam                     # Omega_z^2
    Wdz = s.acc * lam                               # Omega_z'
    c, sn = np.cos(s.yaw), np.sin(s.yaw)
    F = L.payload_mass * (a + np.array([0.0, 0.0, g]))
    Fb = np.stack([c * F[:, 0] + sn * F[:, 1], -sn * F[:, 0] + c * F[:, 1], F[:, 2]], axis=1)   # R^T F
    J = L.inertia
    # M = J Omega' + Omega x J Omega with Omega = [0, 0, wz]: J[:, 2] wz' + wz^2 e3 x J[:, 2]
    M = Wdz[:, None] * J[:, 2] + Wz2[:, None] * np.array([-J[1, 2], J[0, 2], 0.0])
    P = wrench_matrix(L.rho)
    Pinv = P.T @ np.linalg.inv(P @ P.T)
    nu = (np.hstack([Fb, M]) @ Pinv.T).reshape(K, -1, 3)          # body
    mu = np.stack([c[:, None] * nu[..., 0] - sn[:, None] * nu[..., 1],
                   sn[:, None] * nu[..., 0] + c[:, None] * nu[..., 1], nu[..., 2]], axis=2)
    cols, names = [], []
    # 1. horizontal acceleration
    ah = np.hypot(a[:, 0], a[:, 1])
    cap = L.share * L.tan_total * np.minimum(g, g + a[:, 2])
    cols.append((ah, cap, '<='))
    names.append(('horizontal acceleration |a_xy|', 'm/s^2',
                  f'{100 * L.share:.0f} % of what the cones give, controller.payload_limits'))
    n = L.rho.shape[0]
    mh = np.hypot(mu[..., 0], mu[..., 1])
    for i in range(n):
        tilt = np.degrees(np.arctan2(mh[:, i], mu[:, i, 2]))
        cols.append((tilt, np.full(K, math.degrees(L.theta_a)), '<='))
        names.append((f'tilt of cable {i + 1} from the vertical', 'deg',
                      'system.cone_half_angle less controller.split.cone_margin'))
    for i in range(n):
        cols.append((mu[:, i, 2], np.full(K, L.tension_min), '>='))
        names.append((f'vertical pull of cable {i + 1}', 'N', 'controller.split.tension_min: no slack cable'))
    if L.thrust:
        q_b = nu / np.maximum(np.linalg.norm(nu, axis=2, keepdims=True), 1e-12)
        r = L.rho[None] + L.cable_length[None, :, None] * q_b          # UAV places [body]
        # Omega' x r + Omega x (Omega x r), Omega = wz e3 (body), rotated to the world
        rot_b = np.stack([-Wdz[:, None] * r[..., 1] - Wz2[:, None] * r[..., 0],
                          Wdz[:, None] * r[..., 0] - Wz2[:, None] * r[..., 1], np.zeros_like(r[..., 0])], axis=2)
        rot_w = np.stack([c[:, None] * rot_b[..., 0] - sn[:, None] * rot_b[..., 1],
                          sn[:, None] * rot_b[..., 0] + c[:, None] * rot_b[..., 1], rot_b[..., 2]], axis=2)
        u = mu + L.uav_mass[None, :, None] * (a[:, None, :] + rot_w + np.array([0.0, 0.0, g]))
        thrust_why = 'controller.thrust_limits less controller.cbf.delta'
        for i in range(n):
            for ax, name in ((0, 'x'), (1, 'y')):
                cols.append((np.abs(u[:, i, ax]), np.full(K, L.xy_max), '<='))
                names.append((f'thrust |u_{name}| of UAV {i + 1}', 'N', thrust_why))
            cols.append((u[:, i, 2], np.full(K, L.z_max), '<='))
            names.append((f'vertical thrust u_z of UAV {i + 1}', 'N', thrust_why))
            cols.append((u[:, i, 2], np.full(K, L.z_min), '>='))
            names.append((f'vertical thrust u_z of UAV {i + 1}', 'N', thrust_why))
    return cols, names


def _first_violation(s: _Samples, L: FeasibilityLimits, lam: float, tol: float = 1e-9) -> Violation | None:
    cols, names = _evaluate(s, L, lam)
    bad_at = []
    for (val, lim, rel), (what, unit, why) in zip(cols, names):
        excess = (val - lim) if rel == '<=' else (lim - val)
        scale = np.maximum(np.abs(lim), 1e-9)
        idx = np.flatnonzero(excess > tol * scale)
        if idx.size:
            k = int(idx[0])
            bad_at.append((k, -excess[k] / scale[k], Violation(float(s.t[k]), what, float(val[k]),
                                                               float(lim[k]), unit, rel, why)))
    if not bad_at:
        return None
    bad_at.sort(key=lambda b: (b[0], b[1]))      # earliest, then the largest relative excess
    return bad_at[0][2]


def check(traj, limits: FeasibilityLimits, t0: float = 0.0, t1: float | None = None,
          dt: float = SAMPLE_PERIOD) -> FeasibilityReport:
    """Check ``traj`` (any object with ``at(t)``) on [t0, t1] (default: up to its ``horizon``)
    sampled every ``dt`` s; the report names the first broken limit, if any."""
    ts = sample_times(traj, t0, t1, dt)
    first = _first_violation(_Samples(traj, ts), limits, 1.0)
    return FeasibilityReport(first is None, first, float(ts[0]), float(ts[-1]), len(ts))


def peak_usage(traj, limits: FeasibilityLimits, t0: float = 0.0, t1: float | None = None,
               dt: float = SAMPLE_PERIOD) -> dict[str, Violation]:
    """How close the path comes to each kind of limit: for every kind (``horizontal
    acceleration``, ``cable tilt``, ``cable vertical pull``, ``thrust``) the sample where
    ``value / limit`` (upper limits) or ``limit / value`` (lower limits) is largest, as a
    :class:`Violation` record (a ratio < 1 is inside the limit)."""
    s = _Samples(traj, sample_times(traj, t0, t1, dt))
    cols, names = _evaluate(s, limits, 1.0)
    out: dict[str, tuple[float, Violation]] = {}
    for (val, lim, rel), (what, unit, why) in zip(cols, names):
        kind = ('horizontal acceleration' if what.startswith('horizontal') else 'cable tilt' if 'tilt' in what
                else 'cable vertical pull' if 'pull' in what else 'thrust')
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = val / lim if rel == '<=' else np.where(val > 0.0, lim / val, np.inf)
        k = int(np.argmax(ratio))
        if kind not in out or ratio[k] > out[kind][0]:
            out[kind] = (float(ratio[k]), Violation(float(s.t[k]), what, float(val[k]), float(lim[k]), unit, rel, why))
    return {k: v for k, (_, v) in out.items()}


def required_scale(traj, limits: FeasibilityLimits, t0: float = 0.0, t1: float | None = None,
                   dt: float = SAMPLE_PERIOD) -> float:
    """The smallest factor k >= 1 such that ``TimeScaled(traj, k)`` passes every limit (1 when
    the path is feasible as it is); ``inf`` when even hovering breaks a limit (no k helps) or k
    would exceed ``MAX_SCALE``."""
    s = _Samples(traj, sample_times(traj, t0, t1, dt))
    if _first_violation(s, limits, 1.0) is None:
        return 1.0
    lo, hi = 1.0 / MAX_SCALE ** 2, 1.0           # lambda: feasible at lo (checked), not at hi
    if _first_violation(s, limits, lo) is not None:
        return math.inf
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if _first_violation(s, limits, mid) is None:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-6 * lo:
            break
    k = 1.0 / math.sqrt(lo)
    return math.ceil(k * 1000.0) / 1000.0       # rounded up: three decimals, still feasible


def make_feasible(traj, limits: FeasibilityLimits, mode: str = 'refuse', dt: float = SAMPLE_PERIOD):
    """Return ``(path, note)``: the path itself and None when it is feasible; with ``mode:
    time_scale`` a ``TimeScaled`` copy slowed just enough and a note saying by how much; with
    ``warn`` the path itself and a note saying what it breaks; with
    ``refuse`` (or when no slowing helps) raise :class:`InfeasiblePath` naming the first broken
    limit and the scale that would fix it."""
    if mode not in FEASIBILITY_MODES:
        raise ValueError(f'mode must be one of {FEASIBILITY_MODES}, got {mode!r}')
    report = check(traj, limits, dt=dt)
    if report.ok:
        return traj, None
    k = required_scale(traj, limits, dt=dt)
    if not math.isfinite(k):
        raise InfeasiblePath(f'{report.first}; slowing the path cannot help (the team cannot hold '
                             f'this even at rest or {MAX_SCALE:g} times slower): change the path or '
                             'the limits', report)
    if mode == 'refuse':
        raise InfeasiblePath(f'{report.first}; the path would need to be flown {k:.3g} times slower', report)
    if mode == 'warn':
        return traj, (f'the path is beyond the limits ({report.first}); flown as given '
                      f'(feasibility: warn; {k:.3g} times slower would be feasible)')
    scaled = TimeScaled(traj, k)
    while not check(scaled, limits, dt=dt).ok:     # samples fall elsewhere on the slower clock
        k = math.ceil(k * 1010.0) / 1000.0
        scaled = TimeScaled(traj, k)
    note = (f'the path was too aggressive ({report.first}); it is flown {k:.3g} times slower '
            f'(every time and period x {k:.3g}, accelerations / {k * k:.3g})')
    return scaled, note


def feasible_splice(current, new, t_switch: float, limits: FeasibilityLimits,
                    durations=(1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)):
    """The splice (``polynomial_paths.splice``) with the shortest transition from ``durations``
    [s] whose transition passes :func:`check`; raises :class:`InfeasiblePath` if none does."""
    from .polynomial_paths import splice
    report = None
    for d in durations:
        out = splice(current, new, t_switch, d)
        report = check(out, limits, t_switch, t_switch + d)
        if report.ok:
            return out
    raise InfeasiblePath(f'no transition of {max(durations):g} s or less is feasible: {report.first}', report)
