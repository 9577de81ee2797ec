"""The live reference: paths sent during a run, checked, scheduled and spliced into the
allocator's reference. Plain logic (no rclpy); the allocator node only converts the messages.

A request (``states.PathRequest``, the message ``cbf_transport_msgs/PathSegments``) carries
polynomial segments in x, y, z [m; world] and yaw [rad], coefficients in increasing powers of
the seconds since each segment's start -- what a trajectory planner produces and what a vehicle
link carries (a Crazyflie takes such pieces over its radio; mav_planning_msgs has the same
layout) -- a switch time, a transition length and an id. :meth:`ReferenceSwitcher.submit`
decides on it and returns the answer (``states.PathAnswer``, message ``PathStatus``):

1. **The message** (:func:`path_from_request`): frame ``world`` (or empty), 1 to
   ``MAX_SEGMENTS`` segments of ``MIN_SEGMENT`` s or more and ``MAX_PATH_DURATION`` s in all,
   1 to ``MAX_COEFFS`` finite coefficients per axis; x, v, a, jerk, yaw, yaw rate and yaw
   acceleration continuous at every join (to ``CONTINUITY_TOL`` relative), and at rest at the
   end (to ``REST_TOL``): after its end the reference holds the last point.
2. **When** (deterministic in lockstep): the switch is at ``t_s = start_time``, which must be
   later than the allocator's last step (``now``); every step stamped ``>= t_s`` then follows
   the new reference, whenever the request arrived before that step. ``start_time = 0``: as soon
   as possible, ``t_s = now`` (the next step is the first on the transition).
3. **The path itself** is checked against the limits (``path_feasibility.check``, on its own
   clock, so the reason names path time and segment). With ``trajectory.feasibility: refuse``
   (default) a path beyond them is rejected, with ``time_scale`` it is flown slower just enough
   (same normalised coefficients on stretched segments), with ``warn`` flown as sent, with a note.
4. **The transition** (``polynomial_paths.splice``): from the current reference at ``t_s`` to
   the path's start, over ``d`` seconds (the request's ``transition``, or the shortest of
   ``TRANSITIONS`` that passes the check); the path's time 0 is ``t_s + d``. With ``relative``
   the path's positions are offsets from where the reference comes to rest if it slows down
   evenly over the transition: ``x(t_s) + v(t_s) d / 2`` (at rest at the switch: ``x(t_s)``).
5. **Accepted**: the reference becomes the splice. The current reference is used only before
   ``t_s``, so a path accepted earlier whose switch is at or after ``t_s`` is superseded (the
   answer says so). **Rejected**: the reference is unchanged.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import polynomial as P

from cbf_transport_common.states import PathAnswer, PathRequest, stamp_to_seconds

from .path_feasibility import FEASIBILITY_MODES, MAX_SCALE, FeasibilityLimits, check, required_scale
from .polynomial_paths import PolynomialPath, splice
from .reference import reference_into, samples_of

MAX_SEGMENTS = 1000
MAX_COEFFS = 16               # degree 15
MIN_SEGMENT = 1e-3            # [s]
MAX_PATH_DURATION = 600.0     # [s]: the check samples every 10 ms
MAX_TRANSITION = 60.0         # [s]
CONTINUITY_TOL = 1e-6         # relative to max(1, |value|), per derivative
REST_TOL = 1e-6               # [m/s, m/s^2, m/s^3, rad/s, rad/s^2] at the end of the path
TRANSITIONS = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)   # [s] tried in turn when transition = 0
_NAMES = (('position', 'm'), ('velocity', 'm/s'), ('acceleration', 'm/s^2'), ('jerk', 'm/s^3'))
_YAW_NAMES = (('yaw', 'rad'), ('yaw rate', 'rad/s'), ('yaw acceleration', 'rad/s^2'))


class PathRejected(ValueError):
    """A request that cannot be flown; the text is the answer's reason (what and how to fix)."""


def _coefficients(req: PathRequest) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """Checked durations (M,) and per segment the four coefficient arrays (in seconds)."""
    if req.frame_id not in ('', 'world'):
        raise PathRejected(f"header.frame_id is {req.frame_id!r}: paths are in the 'world' frame "
                           "(e3 up); send them in 'world' (or leave frame_id empty)")
    M = len(req.segments)
    if not 1 <= M <= MAX_SEGMENTS:
        raise PathRejected(f'the path has {M} segments: send 1 to {MAX_SEGMENTS}')
    durations = np.array([s.duration for s in req.segments], dtype=float)
    coeffs = []
    for m, s in enumerate(req.segments, 1):
        if not (math.isfinite(s.duration) and s.duration >= MIN_SEGMENT):
            raise PathRejected(f'segment {m}: duration {s.duration!r} s: each segment needs a finite '
                               f'duration of at least {MIN_SEGMENT:g} s')
        axes = []
        for name, c in zip(('x', 'y', 'z', 'yaw'), (s.x, s.y, s.z, s.yaw)):
            c = np.asarray(c, dtype=float).ravel()
            if not 1 <= len(c) <= MAX_COEFFS:
                raise PathRejected(f'segment {m}: {name} has {len(c)} coefficients: give 1 to '
                                   f'{MAX_COEFFS} (increasing powers of the seconds since the segment start)')
            if not np.all(np.isfinite(c)):
                raise PathRejected(f'segment {m}: {name} has a coefficient that is not a finite number: {list(c)}')
            axes.append(c)
        coeffs.append(axes)
    total = float(durations.sum())
    if total > MAX_PATH_DURATION:
        raise PathRejected(f'the path lasts {total:g} s, more than {MAX_PATH_DURATION:g} s: send it in parts '
                           '(each a new request, with a later start_time)')
    return durations, coeffs


def _derivative(c: np.ndarray, n: int, s: float) -> float:
    return float(P.polyval(s, P.polyder(c, n))) if n < len(c) else 0.0


def _check_joins(durations: np.ndarray, coeffs: list[list[np.ndarray]]) -> None:
    t = 0.0
    for m in range(len(durations) - 1):
        t += durations[m]
        h = durations[m]
        for axis in range(4):
            names = _YAW_NAMES if axis == 3 else _NAMES
            label = 'yaw' if axis == 3 else 'xyz'[axis]
            for n, (what, unit) in enumerate(names):
                a = _derivative(coeffs[m][axis], n, h)
                b = _derivative(coeffs[m + 1][axis], n, 0.0)
                if abs(a - b) > CONTINUITY_TOL * max(1.0, abs(a), abs(b)):
                    what = what if axis == 3 else f'{label} {what}'
                    hint = (' (send the yaw unwrapped: continuous as a number, not modulo 2 pi)'
                            if axis == 3 and n == 0 else '')
                    raise PathRejected(
                        f'the {what} jumps from {a:.6g} to {b:.6g} {unit} at the join of segments {m + 1} and '
                        f'{m + 2} (path time {t:g} s): the path must be continuous in position, velocity, '
                        f'acceleration and jerk, and in yaw, yaw rate and yaw acceleration{hint}')
    h = durations[-1]
    for axis in range(4):
        names = _YAW_NAMES if axis == 3 else _NAMES
        for n in range(1, len(names)):
            v = _derivative(coeffs[-1][axis], n, h)
            if abs(v) > REST_TOL:
                what, unit = names[n]
                what = what if axis == 3 else f'{"xyz"[axis]} {what}'
                raise PathRejected(f'the path does not end at rest: its {what} at the end (path time '
                                   f'{durations.sum():g} s) is {v:.6g} {unit}; end it at rest (velocity, '
                                   'acceleration, jerk and yaw rates zero): after its end the reference '
                                   'holds its last point')


def path_from_request(req: PathRequest, t0: float = 0.0, offset=(0.0, 0.0, 0.0),
                      scale: float = 1.0) -> PolynomialPath:
    """The request's path as a :class:`PolynomialPath` whose time 0 is plant time ``t0`` [s],
    its positions shifted by ``offset`` [m], flown ``scale`` times slower; raises
    :class:`PathRejected` naming what is wrong with the message (module docstring, 1.)."""
    durations, coeffs = _coefficients(req)
    _check_joins(durations, coeffs)
    return _build(durations, coeffs, t0, offset, scale)


def _build(durations: np.ndarray, coeffs: list[list[np.ndarray]], t0: float = 0.0, offset=(0.0, 0.0, 0.0),
           scale: float = 1.0) -> PolynomialPath:
    K = max(4, max(len(c) for axes in coeffs for c in axes))
    C = np.zeros((len(durations), K, 4))
    for m, (h, axes) in enumerate(zip(durations, coeffs)):
        for axis, c in enumerate(axes):
            C[m, :len(c), axis] = c * h ** np.arange(len(c))       # to normalised time tau = s / h
    C[:, 0, :3] += np.asarray(offset, dtype=float)
    times = t0 + scale * np.concatenate([[0.0], np.cumsum(durations)])
    return PolynomialPath(times, C)


def _on_path(v, durations: np.ndarray) -> str:
    """A violation of the path on its own clock, said in path time with its segment."""
    ends = np.cumsum(durations)
    m = int(min(np.searchsorted(ends, v.t, side='right'), len(ends) - 1))
    where = f'at path time {v.t:.2f} s (segment {m + 1}, {ends[m] - durations[m]:.4g} to {ends[m]:.4g} s)'
    return str(v).replace(f'at t = {v.t:.2f} s', where, 1)


class ReferenceSwitcher:
    """The allocator's reference: ``at(t)`` follows the initial trajectory and every live path
    accepted by :meth:`submit` (module docstring).

    Parameters:
        initial: the trajectory of the config file (any object with ``at(t)``).
        limits: the feasibility limits (``FeasibilityLimits.from_params``).
        mode: what to do with a live path beyond them (``path_feasibility.FEASIBILITY_MODES``).
        transitions: the transition lengths [s] tried in turn when a request leaves it to us.
    """

    def __init__(self, initial, limits: FeasibilityLimits, mode: str = 'refuse', transitions=TRANSITIONS):
        if mode not in FEASIBILITY_MODES:
            raise ValueError(f'mode must be one of {FEASIBILITY_MODES}, got {mode!r}')
        self.reference = initial
        self.initial = initial
        self.limits = limits
        self.mode = mode
        self.transitions = tuple(float(d) for d in transitions)
        self.scheduled: list[tuple[int, float]] = []    # (id, t_switch) of accepted paths
        self.answers: list[PathAnswer] = []

    @property
    def horizon(self) -> float:
        return float(getattr(self.reference, 'horizon', 0.0))

    def at(self, t: float):
        return self.reference.at(t)

    def at_into(self, t: float, out) -> None:
        """``reference.reference_into`` of the current reference."""
        reference_into(self.reference, t, out)

    def samples(self, ts):
        """``reference.samples_of`` of the current reference."""
        return samples_of(self.reference, ts)

    def submit(self, req: PathRequest, now_ns: int | None) -> PathAnswer:
        """Decide on ``req`` at the allocator's last step ``now_ns`` (None: before the first);
        on acceptance the reference switches as the answer says; on rejection it is unchanged."""
        stamp = -1 if now_ns is None else int(now_ns)
        try:
            answer = self._accept(req, now_ns)
        except PathRejected as exc:
            answer = PathAnswer(max(stamp, 0), int(req.id), False, str(exc))
        self.answers.append(answer)
        return answer

    def _accept(self, req: PathRequest, now_ns: int | None) -> PathAnswer:
        durations, coeffs = _coefficients(req)                # checks the message
        _check_joins(durations, coeffs)
        path0 = _build(durations, coeffs)                     # on its own clock: path time from 0
        if not (math.isfinite(req.transition) and 0.0 <= req.transition <= MAX_TRANSITION):
            raise PathRejected(f'transition {req.transition!r} s: give 0 (the shortest feasible) or a '
                               f'length of up to {MAX_TRANSITION:g} s')
        now = None if now_ns is None else int(now_ns)
        if req.start_ns == 0:
            switch_ns = 0 if now is None else now
        elif req.start_ns < 0 or (now is not None and req.start_ns <= now):
            raise PathRejected(f'start_time t = {stamp_to_seconds(req.start_ns):.3f} s is not later than '
                               f'the allocator\'s last step (t = {stamp_to_seconds(now):.3f} s): send a later '
                               'start_time, or 0 for as soon as possible')
        else:
            switch_ns = int(req.start_ns)
        notes = []
        scale = 1.0
        report = check(path0, self.limits, 0.0, path0.horizon)
        if not report.ok:
            what = _on_path(report.first, durations)
            k = required_scale(path0, self.limits, 0.0, path0.horizon)
            if self.mode == 'refuse' or not math.isfinite(k):
                fix = (f'it would need to be flown {k:.3g} times slower (longer segment durations)'
                       if math.isfinite(k) else f'slowing it (up to {MAX_SCALE:g} times) does not help')
                raise PathRejected(f'the path is too aggressive for the team: {what}; {fix}; the current path '
                                   'is kept')
            if self.mode == 'time_scale':
                scale = k
                while not check(_build(durations, coeffs, scale=scale), self.limits, 0.0, path0.horizon * scale).ok:
                    scale = math.ceil(scale * 1010.0) / 1000.0
                notes.append(f'the path was too aggressive ({what}); it is flown {scale:.3g} times slower')
            else:
                notes.append(f'the path is beyond the limits ({what}); flown as sent (feasibility: warn)')
        t_s = stamp_to_seconds(switch_ns)
        here = self.reference.at(t_s)
        candidates = (req.transition,) if req.transition > 0.0 else self.transitions
        chosen = None
        for d in candidates:
            offset = here.x + 0.5 * d * here.v if req.relative else np.zeros(3)
            new = _build(durations, coeffs, t_s + d, offset, scale)
            spliced = splice(self.reference, new, t_s, d)
            rep = check(spliced, self.limits, t_s, t_s + d)
            if rep.ok:
                chosen = (d, new, spliced)
                break
        if chosen is None:
            text = (f'the transition of {req.transition:g} s' if req.transition > 0.0 else
                    f'no transition of {max(self.transitions):g} s or less')
            if self.mode != 'warn':
                longer = ('a longer transition (or 0: the shortest feasible)' if req.transition > 0.0 else
                          f'a transition longer than {max(self.transitions):g} s')
                raise PathRejected(
                    f'{text} from the current reference at t = {t_s:.3f} s to the path\'s start is feasible: '
                    f'{rep.first}; start the path nearer to where the reference is at the switch (or send it '
                    f'relative), or give {longer}; the current path is kept')
            notes.append(f'{text} is feasible ({rep.first}); flown anyway (feasibility: warn)')
            chosen = (d, new, spliced)
        d, new, spliced = chosen
        gone = [i for i, ts in self.scheduled if ts >= t_s]
        if gone:
            notes.append(f'supersedes path {", ".join(map(str, gone))} (its switch had not begun)')
        self.scheduled = [(i, ts) for i, ts in self.scheduled if ts < t_s] + [(int(req.id), t_s)]
        self.reference = spliced
        notes.insert(0, f'transition {d:g} s' + (' (the shortest feasible)' if req.transition == 0.0 else ''))
        start_ns = switch_ns + int(round(d * 1e9))
        end_ns = start_ns + int(round(float(durations.sum()) * scale * 1e9))
        return PathAnswer(0 if now is None else now, int(req.id), True, '; '.join(notes), switch_ns, float(d),
                          start_ns, end_ns, float(scale))


def request_from_path(path: PolynomialPath, id: int = 1, start_ns: int = 0, transition: float = 0.0,
                      relative: bool = False) -> PathRequest:
    """A request carrying ``path`` (a :class:`PolynomialPath`; its knot times are taken relative
    to its first): the coefficients converted from normalised time to seconds."""
    from cbf_transport_common.states import PathSegment
    h = np.diff(path.times)
    segs = []
    for m, hm in enumerate(h):
        c = path.poly.coeffs[m] / (hm ** np.arange(path.poly.coeffs.shape[1]))[:, None]
        segs.append(PathSegment(float(hm), c[:, 0].copy(), c[:, 1].copy(), c[:, 2].copy(), c[:, 3].copy()))
    return PathRequest(int(id), int(start_ns), float(transition), bool(relative), segs)


def as_switcher(trajectory, limits: FeasibilityLimits) -> ReferenceSwitcher:
    """``trajectory`` itself if it is a switcher, else a switcher around it (the live paths are
    handled with the trajectory's ``feasibility_mode``, as set by its config section)."""
    if isinstance(trajectory, ReferenceSwitcher):
        return trajectory
    return ReferenceSwitcher(trajectory, limits, getattr(trajectory, 'feasibility_mode', 'refuse'))
