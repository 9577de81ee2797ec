"""Rules across the sections of a scenario: values every section accepts on its own but that
together make the run impossible (the team cannot hover within the thrust limits, the plant
would refuse the controller's commands, a step the plant cannot integrate, ...).

Each rule is a function ``rule(o, where)`` of the params objects ``o`` (section -> object, as
``config.config_from_data`` reads them; every section but ``trajectory``, whose path check
assumes these hold) raising :class:`ConfigError` that names the file, the key, the values and
the fix. :data:`RULES` lists them in the order they run; :data:`WARNINGS` are functions
returning a warning or None.
"""

from __future__ import annotations

import math

import numpy as np

from cbf_transport_common.validation import ConfigError
from cbf_transport_sim import step_limits as sl

#: Share of a real-time preflight run left out of its pace (the start-up: first solves, caches).
PREFLIGHT_SKIP = 0.25
#: A real-time preflight measures its pace over at least this many control steps (after the
#: start-up share :data:`PREFLIGHT_SKIP` it leaves out); fewer give no pace, or one step's noise.
PREFLIGHT_MIN_STEPS = 4


def _err(where: str, key: str, msg: str) -> ConfigError:
    return ConfigError(f'{where}: {key}: {msg}')


def _hover(o) -> tuple[np.ndarray, np.ndarray]:
    """Hover tensions T (N,) [N] and vertical thrusts u_z = m_i g + T_i (N,) [N]."""
    s = o['system']
    t = s.hover_tensions()
    return t, np.asarray(s.uav_mass, dtype=float) * s.gravity + t


def link_faults_need_realtime(o, where):
    f = o['faults']
    if o['simulator'].mode == 'lockstep' and (f.link_delay > 0 or f.link_drop > 0):
        raise ConfigError(f'{where}: faults.link_delay / faults.link_drop emulate a real-time link; '
                          'with simulator.mode: lockstep they would only stall the steps: set '
                          'simulator.mode: realtime (or --realtime), or remove them')


def visualizer_needs_viz_rate(o, where):
    if o['launch'].visualizer and o['run'].viz_rate <= 0:
        raise ConfigError(f'{where}: launch.visualizer needs run.viz_rate > 0 (the plant sends the '
                          'visualiser nothing with 0): set run.viz_rate, e.g. 30, or drop the visualiser')


def hover_within_thrust_limits(o, where):
    """With thrust limits, every UAV's hover thrust lies inside them, ``cbf.delta`` (the reserve
    for its disturbance, as ``path_feasibility`` keeps it) away from each end."""
    c = o['controller']
    lim, d = c.thrust_limits, c.cbf.delta
    if not lim.enabled:
        return
    t, uz = _hover(o)
    i = int(np.argmax(uz))
    if uz[i] > lim.z_max - d:
        raise _err(where, 'controller.thrust_limits.z_max', (
            f'{lim.z_max:g} N: the team cannot even hover: UAV {i + 1} needs u_z = {uz[i]:.4g} N (its '
            f'weight plus a cable tension of {t[i]:.4g} N) plus the reserve controller.cbf.delta = '
            f'{d:g} N; raise z_max above {uz[i] + d:.4g} N'))
    i = int(np.argmin(uz))
    if uz[i] < lim.z_min + d:
        raise _err(where, 'controller.thrust_limits.z_min', (
            f'{lim.z_min:g} N: the team cannot hover: UAV {i + 1} needs only u_z = {uz[i]:.4g} N, '
            f'less than z_min plus the reserve controller.cbf.delta = {d:g} N; lower z_min below '
            f'{uz[i] - d:.4g} N'))


def plant_accepts_the_commands(o, where):
    """``simulator.max_thrust`` is above the hover thrust, and above every thrust the thrust
    limits let the controller command (else the plant refuses those commands as implausible)."""
    p, lim = o['simulator'], o['controller'].thrust_limits
    _, uz = _hover(o)
    if np.max(uz) >= p.max_thrust:
        raise _err(where, 'simulator.max_thrust', (
            f'{p.max_thrust:g} N: the plant would refuse the hover thrust of UAV '
            f'{int(np.argmax(uz)) + 1} ({np.max(uz):.4g} N) as implausible; raise max_thrust well '
            'above it (e.g. 100)'))
    if lim.enabled:
        top = math.sqrt(2.0 * lim.xy_max ** 2 + max(lim.z_max ** 2, lim.z_min ** 2))
        if top > p.max_thrust:
            raise _err(where, 'simulator.max_thrust', (
                f'{p.max_thrust:g} N: the thrust limits let a UAV command up to |u| = {top:.4g} N '
                '(controller.thrust_limits: sqrt(2 xy_max^2 + z_max^2)) and the plant would refuse '
                f'such commands as implausible; raise max_thrust to at least {top:.4g} N or lower '
                'the thrust limits'))


def tension_floor_below_the_hover_share(o, where):
    """``split.tension_min`` below the smallest cable tension at rest (the minimum-norm share of
    the payload's weight, what ``path_feasibility`` checks every path against)."""
    s, sp = o['system'], o['controller'].split
    t, _ = _hover(o)
    i = int(np.argmin(t))
    if sp.tension_min >= t[i]:
        shares = ', '.join(f'{x:.3g}' for x in t)
        raise _err(where, 'controller.split.tension_min', (
            f'{sp.tension_min:g} N: at rest the cables share the payload\'s weight m_L g = '
            f'{s.payload_mass * s.gravity:.4g} N as [{shares}] N, so cable {i + 1} cannot keep a '
            f'vertical pull of tension_min even hovering; lower it below {t[i]:.3g} N'))


def cone_margin_inside_the_cone(o, where):
    th, m = o['system'].cone_half_angle, o['controller'].split.cone_margin
    if m >= th:
        raise _err(where, 'controller.split.cone_margin', (
            f'{m:g} rad is not smaller than system.cone_half_angle = {th:g} rad: the allocation\'s '
            'cone (theta_c - cone_margin) would be empty; use a margin of a few percent of '
            f'theta_c, e.g. {0.1 * th:.3g}'))


def kills_happen_during_the_run(o, where):
    d = o['run'].duration
    for node, t in o['faults'].kill:
        if t >= d:
            raise _err(where, 'faults.kill', (
                f'{node}:{t:g} comes at or after the end of the run (run.duration = {d:g} s), so it '
                'would never happen; give a plant time before the end, or a longer run'))


def command_timeout_longer_than_a_period(o, where):
    p = o['simulator']
    period = p.control_period_ns * 1e-9
    if p.mode == 'realtime' and p.command_timeout <= period:
        raise _err(where, 'simulator.command_timeout', (
            f'{p.command_timeout:g} s is not longer than one control period ({period:g} s at '
            f'{p.control_rate:g} Hz): every UAV would be stopped at its first late command; give '
            f'several periods, e.g. {max(0.5, 20 * period):g} s'))


def fastest_motions(o) -> list[tuple[float, str]]:
    """``(frequency [rad/s], what)`` of the fastest motions of the run (``step_limits``)."""
    s, c = o['system'], o['controller']
    w = sl.cable_frequencies(s)
    i = int(np.argmax(w))
    out = [(float(w[i]), f'UAV {i + 1} swinging on its taut cable'),
           (sl.pendulum_frequency(s), 'the pendulum sqrt(g / l)'),
           (sl.loop_frequency(c.cable.k_q, c.cable.k_omega), 'the cable loop (k_q, k_omega)'),
           (sl.loop_frequency(c.payload.k_x, c.payload.k_v), 'the payload loop (k_x, k_v)')]
    for k, j in enumerate(np.linalg.eigvalsh(np.asarray(s.payload_inertia, dtype=float))):
        out.append((sl.loop_frequency(c.payload.k_R / j, c.payload.k_Omega / j),
                    f'the attitude loop about principal axis {k + 1} (k_R, k_Omega over J = {j:.3g})'))
    return sorted(out, reverse=True)


def rk4_step_resolves_the_motion(o, where):
    """The RK4 step ``h`` keeps :data:`~cbf_transport_sim.step_limits.RK4_TOLERANCE` of error
    per period of the fastest motion."""
    p = o['simulator']
    h = p.step_seconds
    w, what = fastest_motions(o)[0]
    err = sl.rk4_error_per_period(w * h)
    if err > sl.RK4_TOLERANCE:
        h_max = sl.max_rk4_step(w)
        need = math.ceil(p.control_period_ns * 1e-9 / h_max)
        raise _err(where, 'simulator.substeps', (
            f'{p.substeps} at {p.control_rate:g} Hz gives an RK4 step of {h * 1e3:.4g} ms, too large for '
            f'the fastest motion of this system, {what} at {w:.3g} rad/s: {100 * err:.2g} % error per '
            f'period, more than {100 * sl.RK4_TOLERANCE:g} % (steps up to {h_max * 1e3:.3g} ms); use '
            f'substeps >= {need}'))


def control_rate_holds_the_loops(o, where):
    """Every feedback loop, sampled once per control period with the input held, is stable."""
    s, c, p = o['system'], o['controller'], o['simulator']
    loops = [(c.cable.k_q, c.cable.k_omega, 'the cable loop (k_q, k_omega of eq. 24)'),
             (c.payload.k_x, c.payload.k_v, 'the payload position loop (k_x, k_v)')]
    for j in np.linalg.eigvalsh(np.asarray(s.payload_inertia, dtype=float)):
        loops.append((c.payload.k_R / j, c.payload.k_Omega / j,
                      f'the attitude loop (k_R, k_Omega over J = {j:.3g} kg m^2)'))
    period = p.control_period_ns * 1e-9
    unstable = [(1.0 / sl.max_sampling_period(k_p, k_d), sl.sampled_radius(k_p, k_d, period), what)
                for k_p, k_d, what in loops if sl.sampled_radius(k_p, k_d, period) >= 1.0]
    if unstable:
        need, r, what = max(unstable)
        raise _err(where, 'simulator.control_rate', (
            f'{p.control_rate:g} Hz: {what} sampled every {period * 1e3:.4g} ms is unstable '
            f'(spectral radius {r:.4g} of the sampled loop, >= 1); it needs more than {need:.3g} Hz: '
            'raise control_rate (a divisor of 1e9, e.g. 10, 20, 50 Hz), or lower those gains'))


def preflight_measures_enough_steps(o, where):
    SKIP = PREFLIGHT_SKIP
    p, lau = o['simulator'], o['launch']
    steps = lau.preflight_duration * p.control_rate * (1.0 - SKIP)
    if p.mode == 'realtime' and lau.preflight == 'auto' and steps < PREFLIGHT_MIN_STEPS:
        need = PREFLIGHT_MIN_STEPS / (p.control_rate * (1.0 - SKIP))
        raise _err(where, 'launch.preflight_duration', (
            f'{lau.preflight_duration:g} s at {p.control_rate:g} Hz measures the pace over '
            f'{steps:.3g} steps, fewer than {PREFLIGHT_MIN_STEPS}: there is no pace to measure; '
            f'raise preflight_duration to at least {need:.3g} s, or set launch.preflight: off'))


def sensors_the_plant_can_give(o, where):
    """With motion capture on: frames at most one per integration substep (the plant captures at
    substep boundaries), a delay shorter than ``simulator.command_timeout`` (a state older than
    that is no state to control on), and an estimator whose horizon spans the delay and a lost
    frame (else every estimate would be stale)."""
    sen, p = o['sensors'], o['simulator']
    if not sen.enabled:
        return
    sub_rate = p.control_rate * p.substeps
    if sen.rate > sub_rate * (1 + 1e-12):
        raise _err(where, 'sensors.rate', f'{sen.rate:g} Hz is above the plant\'s substep rate {sub_rate:g} Hz '
                   f'(control_rate x substeps; frames are captured at substep boundaries): lower sensors.rate or '
                   'raise simulator.substeps')
    delay = sen.latency + sen.jitter
    if delay >= p.command_timeout:
        raise _err(where, 'sensors.latency', f'latency + jitter = {delay:g} s is not below simulator.command_timeout '
                   f'= {p.command_timeout:g} s: the controllers would act on states older than a command may be; '
                   'lower the latency or raise command_timeout')
    est = o.get('estimator')
    need = delay + 2.0 / sen.rate
    if est is not None and est.max_horizon < need:
        raise _err(where, 'estimator.max_horizon', f'{est.max_horizon:g} s does not span the delay and one lost '
                   f'frame ({need:.3g} s = latency + jitter + 2 / sensors.rate): every estimate would be stale; '
                   f'raise max_horizon to at least {need:.3g} s')


RULES = (sensors_the_plant_can_give, link_faults_need_realtime, visualizer_needs_viz_rate, cone_margin_inside_the_cone,
         hover_within_thrust_limits, tension_floor_below_the_hover_share, plant_accepts_the_commands,
         kills_happen_during_the_run, command_timeout_longer_than_a_period,
         control_rate_holds_the_loops, rk4_step_resolves_the_motion, preflight_measures_enough_steps)


def cone_condition(o, where):
    holds, lhs, rhs = o['system'].cone_condition()
    if not holds:
        return (f'{where}: system.cone_half_angle: eq. (28) does not hold: l tan(theta_c) = {lhs:.4f} m '
                f'>= (B - s)/2 = {rhs:.4f} m, so keeping every cable in the cone no longer guarantees '
                'D > 0 between neighbouring UAVs; reduce cone_half_angle or cable_length')
    return None


def metrics_window_inside_the_run(o, where):
    r = o['run']
    if r.window_start >= r.duration:
        return (f'{where}: run.window_start = {r.window_start:g} s is not before the end of the run '
                f'(run.duration = {r.duration:g} s): the tracking errors (RMS, max) have no samples; '
                'set window_start below the duration to get them')
    return None


WARNINGS = (cone_condition, metrics_window_inside_the_run)
