"""Reference trajectories of the payload, and the ``trajectory`` section of a config file.

Every trajectory has ``at(t) -> Reference`` (``reference.py``) with analytic derivatives (tests
compare each one with finite differences) and ``horizon`` [s] (after it the motion repeats or
holds). The desired attitude is a pure yaw ``R^d = rot_z(psi)``.

=============== ===================================== ==========================================
``type``        class                                  what
=============== ===================================== ==========================================
``paper_sine``  :class:`PaperSine` (here)              the path of section 5.1
``hover``       :class:`Hover` (here)                  constant position and yaw
``line``        :class:`Line` (here)                   constant velocity, constant yaw
``figure8``     ``curves.Figure8``                     closed figure eight, smooth start
``circle``      ``curves.Circle``                      closed circle, smooth start
``waypoints``   ``polynomial_paths.PolynomialPath``    minimum snap through waypoints, rest to rest
``file``        ``path_file.path_from_file``           minimum snap through the rows of a CSV
=============== ===================================== ==========================================

* :class:`PaperSine` -- ``x^d(s) = [s, 2.5 sin(0.2 pi s), 0]``. ``start='paper'``: ``s = t``
  exactly as printed, yaw ``atan2(y', x')`` along the path: at ``t = 0`` the reference already
  moves at 1.86 m/s and is yawed 57.5 degrees while the payload rests at the origin with zero
  yaw. ``start='smooth'``: the same geometric path, entered through the C^3 time warp
  ``reference.smooth_start_warp`` (after the blend the paper's reference delayed by half the
  blend time), and with the yaw blended from ``initial_yaw`` (0, the payload's) to the path's
  yaw by the quintic smoothstep. Everything stays analytic.

Every path is checked when it is read (``path_feasibility.py``): a path the cables or the thrust
limits cannot give is refused, naming the first time and the limit, or, with ``feasibility:
time_scale``, flown slower just enough (the note is the returned object's ``feasibility_note``).
The same ``feasibility`` applies to the paths sent during a run (``live_reference.py``).
Times before 0 are treated as 0 (the reference holds its initial value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common.geometry import rot_z_rows
from cbf_transport_common.schema import Schema, spec
from cbf_transport_common.validation import ConfigError, Section

from .path_feasibility import FEASIBILITY_MODES, FeasibilityLimits
from .reference import (  # noqa: F401 (Reference: re-exported)
    Reference,
    blend_yaw,
    smooth_start_warp,
    tangent_yaw,
    yaw_reference,
)

_yaw_reference = yaw_reference
_POS = dict(lo=0.0, lo_open=True)


class PaperSine:
    """The path of section 5.1: ``x^d = [speed s, amplitude sin(2 pi frequency s), 0]``.

    Parameters:
        start: ``'paper'`` (``s = t``, as printed) or ``'smooth'`` (time warp and yaw blend over
            ``blend_time``; see the module docstring).
        blend_time: T_b [s] of the smooth start (> 0).
        initial_yaw: the yaw the smooth start blends from [rad] (the payload's initial yaw, 0).
        amplitude, frequency, speed: 2.5 m, 0.1 Hz (0.2 pi rad/s), 1.0 m/s as printed.
    """

    def __init__(self, start: str = 'paper', blend_time: float = 4.0, initial_yaw: float = 0.0,
                 amplitude: float = 2.5, frequency: float = 0.1, speed: float = 1.0):
        if start not in ('paper', 'smooth'):
            raise ValueError(f"start must be 'paper' or 'smooth', got {start!r}")
        if start == 'smooth' and not blend_time > 0.0:
            raise ValueError(f'blend_time must be > 0, got {blend_time}')
        self.start = start
        self.blend_time = float(blend_time)
        self.initial_yaw = float(initial_yaw)
        self.amplitude = float(amplitude)
        self.w = 2.0 * math.pi * float(frequency)
        self.speed = float(speed)
        self.horizon = (self.blend_time if start == 'smooth' else 0.0) + 1.0 / float(frequency)

    def _path(self, s: float):
        """Path point and its first three derivatives with respect to the path parameter s
        (tuples of floats)."""
        A, w, c = self.amplitude, self.w, self.speed
        sn, cs = math.sin(w * s), math.cos(w * s)
        return ((c * s, A * sn, 0.0), (c, A * w * cs, 0.0), (0.0, -A * w * w * sn, 0.0),
                (0.0, -A * w ** 3 * cs, 0.0))

    @staticmethod
    def _path_yaw(d1, d2, d3) -> tuple[float, float, float]:
        """psi(s) = atan2(p'_y, p'_x) and its first two derivatives with respect to s."""
        return tangent_yaw(d1, d2, d3)

    def warp(self, t: float) -> tuple[float, float, float, float]:
        """``sigma(t)`` and its first three derivatives (identity for the paper start)."""
        if self.start == 'paper':
            t = max(t, 0.0)
            return t, 1.0, 0.0, 0.0
        return smooth_start_warp(t, self.blend_time)

    def motion(self, t: float):
        """``(x, v, a, j, yaw, yaw_rate, yaw_acc)`` at ``t``: four 3-tuples and three floats."""
        s, s1, s2, s3 = self.warp(t)
        p, d1, d2, d3 = self._path(s)
        ss, sss, s12 = s1 * s1, s1 ** 3, 3.0 * s1 * s2
        v = (d1[0] * s1, d1[1] * s1, d1[2] * s1)
        a = (d2[0] * ss + d1[0] * s2, d2[1] * ss + d1[1] * s2, d2[2] * ss + d1[2] * s2)
        j = (d3[0] * sss + d2[0] * s12 + d1[0] * s3, d3[1] * sss + d2[1] * s12 + d1[1] * s3,
             d3[2] * sss + d2[2] * s12 + d1[2] * s3)
        py, py1, py2 = tangent_yaw(d1, d2, d3)
        if self.start == 'paper':
            return p, v, a, j, py, py1, py2
        yaw, rate, acc = blend_yaw(t, self.blend_time, self.initial_yaw, (py, py1, py2), s1, s2)
        return p, v, a, j, yaw, rate, acc

    def at(self, t: float) -> Reference:
        return _yaw_reference(t, *self.motion(t))

    def at_into(self, t: float, out) -> None:
        """``reference.pack_reference(self.at(t), out)`` without building the Reference."""
        p, v, a, _, yaw, rate, acc = self.motion(t)
        out[:] = (*p, *v, *a, *rot_z_rows(yaw), 0.0, 0.0, rate, 0.0, 0.0, acc)


class Hover:
    """Hold ``position`` [m; world] with yaw ``yaw`` [rad]."""

    def __init__(self, position=(0.0, 0.0, 0.0), yaw: float = 0.0):
        self.position = np.array(position, dtype=float)
        self.yaw = float(yaw)
        self.horizon = 0.0

    def at(self, t: float) -> Reference:
        z = np.zeros(3)
        return _yaw_reference(t, self.position.copy(), z, z.copy(), z.copy(), self.yaw, 0.0, 0.0)


class Line:
    """Straight line ``x^d = start + velocity t`` (t >= 0) with constant yaw ``yaw`` [rad]."""

    def __init__(self, start=(0.0, 0.0, 0.0), velocity=(0.5, 0.0, 0.0), yaw: float = 0.0):
        self.start = np.array(start, dtype=float)
        self.velocity = np.array(velocity, dtype=float)
        self.yaw = float(yaw)
        self.horizon = 0.0

    def at(self, t: float) -> Reference:
        z = np.zeros(3)
        return _yaw_reference(t, self.start + self.velocity * max(t, 0.0), self.velocity.copy(),
                              z, z.copy(), self.yaw, 0.0, 0.0)


TRAJECTORY_TYPES = ('paper_sine', 'hover', 'line', 'figure8', 'circle', 'waypoints', 'file')


def trajectory_from_section(sec: Section, system=None, controller=None):
    """Build and check a trajectory from the ``trajectory`` mapping of a config file.

    Keys: ``type`` (one of ``TRAJECTORY_TYPES``, default paper_sine), the keys of that type (the
    fields of its schema below: :class:`PaperSineKeys`, :class:`HoverKeys`, :class:`LineKeys`,
    :class:`Figure8Keys`, :class:`CircleKeys`, :class:`WaypointKeys`, :class:`FileKeys`; every
    one has a ``what`` text, the ROS parameter descriptions show them), and ``feasibility``
    (``refuse``, default, ``time_scale``, or ``warn`` -- fly it anyway, for studies of what
    happens beyond the limits): what to do with a path that the team cannot fly
    (``path_feasibility.py``, with the limits of ``system`` and ``controller``; the defaults of
    section 5.1 when not given). Unknown keys are rejected (a key of another type, or of another
    branch of this one -- ``yaw`` with ``yaw_mode: along`` -- is unknown).
    """
    from .path_feasibility import InfeasiblePath, make_feasible
    kind = sec.str('type', 'paper_sine', choices=TRAJECTORY_TYPES, what='the reference trajectory')
    keys = _TYPES[kind].from_section(sec)
    traj, fix = keys.build(sec)
    mode = keys.feasibility
    if system is None:
        from cbf_transport_common.system import SystemParams
        system = SystemParams()
    if controller is None:
        from .params import ControllerParams
        controller = ControllerParams.preset('robust')
    try:
        out, note = make_feasible(traj, FeasibilityLimits.from_params(system, controller), mode)
    except InfeasiblePath as exc:
        first = exc.report.first
        where = f'{sec.where}: {sec.path or "trajectory"}'
        if hasattr(traj, 'where'):
            src = getattr(traj, 'source', None)
            where = (f'{src}: ' if src else f'{where}: ') + traj.where(first.t)
        hint = '' if mode == 'time_scale' else (
            f' or set {sec.key("feasibility")}: time_scale to fly it slower automatically')
        raise ConfigError(f'{where}: the path is too aggressive for the team: {exc}; {fix}{hint}') from None
    out.feasibility_note = None if note is None else f'{sec.where}: {sec.path}: {note}'
    out.feasibility_mode = mode          # also what the allocator does with live paths (live_reference.py)
    return out


@dataclass(frozen=True)
class PathKeys(Schema):
    """The key every ``type`` has."""

    feasibility: str = spec('refuse', choices=FEASIBILITY_MODES, what=(
        "a path the team cannot fly: 'refuse' it, 'time_scale' it (fly it slower), or 'warn' and "
        "fly it anyway (studies beyond the limits)"))


@dataclass(frozen=True)
class PaperSineKeys(PathKeys):
    """``type: paper_sine``: ``x^d = [k t, A sin(2 pi f k t), 0]`` (:class:`PaperSine`)."""

    start: str = spec('paper', choices=('paper', 'smooth'), what=(
        "'paper': as printed, from rest into a moving reference; 'smooth': speed and yaw blended in"))
    blend_time: float = spec(4.0, **_POS, what='duration of the smooth start in s')
    initial_yaw: float = spec(0.0, what='yaw the smooth start blends from, in rad')
    amplitude: float = spec(2.5, lo=0.0, what='lateral amplitude A of the sine in m (paper: 2.5)')
    frequency: float = spec(0.1, **_POS, what='frequency of the sine in Hz at speed 1 (paper: 0.1)')
    speed: float = spec(1.0, **_POS, what='time scale k: the same path flown k times faster (paper: 1)')

    def build(self, sec: Section):
        return (PaperSine(start=self.start, blend_time=self.blend_time, initial_yaw=self.initial_yaw,
                          amplitude=self.amplitude, frequency=self.frequency * self.speed,
                          speed=self.speed),
                f'slow it: a smaller {sec.key("speed")} or {sec.key("amplitude")}')


@dataclass(frozen=True)
class HoverKeys(PathKeys):
    """``type: hover`` (:class:`Hover`)."""

    position: np.ndarray = spec([0.0, 0.0, 0.0], shape=(3,), what='hover point in m, world frame')
    yaw: float = spec(0.0, what='yaw in rad')

    def build(self, sec: Section):
        return Hover(self.position, self.yaw), 'check the system and controller limits'


@dataclass(frozen=True)
class LineKeys(PathKeys):
    """``type: line`` (:class:`Line`)."""

    position: np.ndarray = spec([0.0, 0.0, 0.0], shape=(3,), what='start point of the line in m, world frame')
    velocity: np.ndarray = spec([0.5, 0.0, 0.0], shape=(3,), what='constant velocity in m/s, world frame')
    yaw: float = spec(0.0, what='yaw in rad')

    def build(self, sec: Section):
        return Line(self.position, self.velocity, self.yaw), 'check the system and controller limits'


@dataclass(frozen=True)
class CurveKeys(PathKeys):
    """The keys the closed curves share (``curves.py``)."""

    origin: np.ndarray = spec([0.0, 0.0, 0.0], shape=(3,), what=(
        "start point of the curve in m, world frame (the payload's initial position)"))
    height: float = spec(0.0, what='height of the curve above origin in m, climbed during the blend')
    yaw_mode: str = spec('along', choices=('along', 'fixed'), what=(
        "'along': the yaw follows the curve's tangent; 'fixed': the constant yaw"))
    yaw: float = spec(0.0, when={'yaw_mode': 'fixed'}, what='the fixed yaw in rad')
    initial_yaw: float = spec(0.0, what="yaw the start blends from, in rad (the payload's initial yaw)")
    blend_time: float = spec(4.0, **_POS, what=(
        'seconds of the smooth start from rest (speed, climb and yaw blended in)'))

    def curve(self) -> dict:
        return dict(origin=self.origin, height=self.height, yaw_mode=self.yaw_mode, yaw=self.yaw,
                    initial_yaw=self.initial_yaw, blend_time=self.blend_time)


@dataclass(frozen=True)
class Figure8Keys(CurveKeys):
    """``type: figure8`` (``curves.Figure8``)."""

    size: np.ndarray = spec([4.0, 2.0], shape=(2,), **_POS, what='extent [L_x, L_y] of the figure eight in m')
    period: float = spec(20.0, **_POS, what='seconds per lap')

    def build(self, sec: Section):
        from .curves import Figure8
        return Figure8(self.size, self.period, **self.curve()), (
            f'slow it: a longer {sec.key("period")} (or a smaller {sec.key("size")})')


@dataclass(frozen=True)
class CircleKeys(CurveKeys):
    """``type: circle`` (``curves.Circle``)."""

    radius: float = spec(1.5, **_POS, what='radius of the circle in m')
    period: float = spec(20.0, **_POS, what='seconds per lap')
    direction: str = spec('ccw', choices=('ccw', 'cw'), what='ccw: counter-clockwise seen from above')

    def build(self, sec: Section):
        from .curves import Circle
        return Circle(self.radius, self.period, self.direction, **self.curve()), (
            f'slow it: a longer {sec.key("period")} (or a smaller {sec.key("radius")})')


@dataclass(frozen=True)
class FitKeys(PathKeys):
    """The key of the fitted paths (waypoints, file)."""

    max_deviation: float = spec(1.0, **_POS, what=(
        'largest distance in m the fitted path may swing out from the straight line between two '
        'of its points'))

    def check_deviation(self, sec: Section, path, points, fix: str) -> None:
        """Refuse a fit that swings out further than ``max_deviation`` from the straight lines
        between its points (uneven times make a minimum-snap fit overshoot)."""
        from .polynomial_paths import polyline_deviation
        dev, t = polyline_deviation(path, points)
        if dev > self.max_deviation:
            src = getattr(path, 'source', '') or f'{sec.where}: {sec.path}'
            key = sec.key('max_deviation')
            raise ConfigError(f'{src}: {path.where(t)}: the fitted path swings {dev:.2f} m away from the '
                              f'straight line between them (at t = {t:.2f} s), more than '
                              f'{key} = {self.max_deviation:g} m; {fix}, or raise {key}')


@dataclass(frozen=True)
class WaypointKeys(FitKeys):
    """``type: waypoints``: minimum snap through the waypoints, rest to rest
    (``polynomial_paths.PolynomialPath``)."""

    waypoints: np.ndarray = spec(np.zeros((0, 3)), shape=(None, 3), what=(
        'N >= 2 positions [x, y, z] in m, world frame, e.g. [[0, 0, 0], [2, 0, 0]]'))
    yaw_mode: str = spec('fixed', choices=('fixed', 'waypoints'), what=(
        "'fixed': one yaw for the whole path; 'waypoints': a yaw per waypoint (yaws)"))
    yaw: float = spec(0.0, when={'yaw_mode': 'fixed'}, what='yaw of the whole path in rad')
    yaws: np.ndarray = spec(np.zeros(0), shape=(None,), when={'yaw_mode': 'waypoints'},
                            what='one yaw per waypoint in rad')
    timing: str = spec('speed', choices=('speed', 'times'), what=(
        "'speed': times from a cruise speed; 'times': a plant time per waypoint"))
    speed: float = spec(0.5, **_POS, when={'timing': 'speed'}, what='cruise speed between waypoints in m/s')
    yaw_rate: float = spec(0.5, **_POS, when={'timing': 'speed'}, what=(
        'yaw rate in rad/s that sets the time of a segment that mostly turns'))
    ramp_time: float = spec(2.0, lo=0.0, when={'timing': 'speed'}, what=(
        'extra seconds for the first and the last segment to start and to stop'))
    times: np.ndarray = spec(np.zeros(0), shape=(None,), lo=0.0, when={'timing': 'times'},
                             what='plant time in s at each waypoint, strictly increasing')

    def yaw_per_point(self) -> np.ndarray:
        return np.full(len(self.waypoints), self.yaw) if self.yaw_mode == 'fixed' else self.yaws

    def check(self, sec: Section) -> None:
        wps, n = self.waypoints, len(self.waypoints)
        if n < 2:
            raise sec.error('waypoints', f'needs at least 2 waypoints (a start and an end), got {n}; '
                                         'e.g. [[0, 0, 0], [2, 0, 0]]')
        if self.yaw_mode == 'waypoints' and len(self.yaws) != n:
            raise sec.error('yaws', f'needs one yaw per waypoint ({n}), got {len(self.yaws)}')
        yaws = self.yaw_per_point()
        for k in range(n - 1):
            if np.array_equal(wps[k], wps[k + 1]) and yaws[k] == yaws[k + 1]:
                raise sec.error('waypoints', f'waypoints {k + 1} and {k + 2} are the same point with the '
                                             'same yaw; remove one of them')
        if self.timing == 'times':
            times = self.times
            if len(times) != n:
                raise sec.error('times', f'needs one time per waypoint ({n}), got {len(times)}')
            for k in range(n - 1):
                if not times[k + 1] > times[k]:
                    raise sec.error('times', f'times[{k + 1}] = {times[k + 1]:g} s is not after times[{k}] = '
                                             f'{times[k]:g} s; the times must increase strictly')

    def build(self, sec: Section):
        from .polynomial_paths import PolynomialPath, waypoint_times
        yaws = self.yaw_per_point()
        if self.timing == 'speed':
            times = waypoint_times(self.waypoints, yaws, self.speed, self.yaw_rate, self.ramp_time)
            fix = f'lower {sec.key("speed")} (or raise {sec.key("ramp_time")})'
            spread = 'add a waypoint at the corner'
        else:
            times = self.times
            fix = f'spread {sec.key("times")} further apart'
            spread = f'space {sec.key("times")} in proportion to the distances'
        path = PolynomialPath.through(times, self.waypoints, yaws)
        self.check_deviation(sec, path, self.waypoints, spread)
        return path, fix


def _file_has_no_yaw(values: dict) -> bool:
    from .path_file import read_path_rows
    return bool(values.get('file')) and not read_path_rows(values['file'])[2]


@dataclass(frozen=True)
class FileKeys(FitKeys):
    """``type: file``: minimum snap through the rows of a CSV (``path_file.py``)."""

    file: str = spec('', file=True, what=(
        "CSV of t, x, y, z[, yaw] rows (a relative name: from the config file's folder)"))
    yaw: float = spec(0.0, when=_file_has_no_yaw, what='yaw of the whole path in rad (the file has no yaw column)')

    def check(self, sec: Section) -> None:
        if not self.file:
            raise sec.error('file', 'is missing; give the CSV of t, x, y, z[, yaw] rows, e.g. paths/square.csv')

    def build(self, sec: Section):
        from .path_file import path_from_rows, read_path_rows
        data, rows, has_yaw = read_path_rows(self.file)
        path = path_from_rows(data, rows, has_yaw, 0.0 if has_yaw else self.yaw, self.file)
        self.check_deviation(sec, path, data[:, 1:4], 'space the times in proportion to the distances between the rows')
        return path, 'space those rows further apart in time'


_TYPES = {'paper_sine': PaperSineKeys, 'hover': HoverKeys, 'line': LineKeys, 'figure8': Figure8Keys,
          'circle': CircleKeys, 'waypoints': WaypointKeys, 'file': FileKeys}
