"""Marker descriptions of one step of the flight: the scene a 3D viewer draws (no rclpy).

:func:`flight_markers` turns one plant step given as plain arrays (:class:`FlightStep`) into a
list of :class:`Marker`, plain dataclasses mirroring ``visualization_msgs/Marker``. The same list
feeds the ROS converter (``marker_msgs.to_marker_array``) and the matplotlib renderer of
``cbf_animate``, so the geometry exists once.

Scene (frame ``world``, e3 up, metres; ``(ns, id)`` is unique and stable from step to step):

============== ===== ================ ===============================================================
ns             id    type             what
============== ===== ================ ===============================================================
``payload``    0     CUBE             the box: pose = (x_L, R_L), scale = ``system.payload_size``
``cable``      i     LINE_STRIP       attachment point -> UAV i, coloured by h_i (:func:`barrier_color`)
``cone``       i     TRIANGLE_LIST    the cone q . e3 >= cos(theta_c): apex at the attachment point,
                                      half angle theta_c, slant height l_i (the rim is where UAV i
                                      is when its cable is on the boundary); translucent
``uav``        i     CYLINDER         disc of diameter s (``uav_size``), thickness w (``uav_thickness``)
``separation`` k     LINE_LIST        D of section 4.1 for pair k when ``D < d_show``: UAV to UAV
                                      (kind 0) or cable point p to UAV (kind 1)
``separation_label`` k TEXT_VIEW_FACING ``D<i><j> = ... m`` at the middle of that line
``reference``  0     LINE_STRIP       the reference path x_L^d
``flown``      0     LINE_STRIP       the path flown by x_L (the live stream, ``live_scene``:
                                      id c = chunk c of it)
============== ===== ================ ===============================================================

``i`` is the 1-based UAV index; the pair id is ``k = (a - 1) * N + (b - 1)`` for the pair
``a < b``. An object with nothing to draw (a pair with ``D >= d_show``, a path of fewer than two
points, a UAV whose state is not finite) is sent with ``action = DELETE`` under the same
``(ns, id)``, so a viewer removes what it drew at an earlier step. Points of list markers are in
the marker's frame (its pose applied), as in RViz and Foxglove.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from cbf_transport_common import separation as sep
from cbf_transport_common.geometry import quaternion_to_rotation, rotation_to_quaternion
from cbf_transport_common.system import SystemParams

# visualization_msgs/Marker constants
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
CUBE_LIST, SPHERE_LIST, POINTS, TEXT_VIEW_FACING, MESH_RESOURCE, TRIANGLE_LIST = 6, 7, 8, 9, 10, 11
ADD, DELETE, DELETEALL = 0, 2, 3
FRAME = 'world'

IDENTITY = (0.0, 0.0, 0.0, 1.0)
# colour map of the barrier: red at the cone's boundary (h <= 0), yellow half way, green at
# h >= h_full; every channel is monotone in h (red never rises, green never falls)
H_RED = (0.90, 0.10, 0.10)
H_YELLOW = (0.90, 0.80, 0.10)
H_GREEN = (0.10, 0.80, 0.20)
H_UNKNOWN = (0.55, 0.55, 0.55)


@dataclass
class Marker:
    """One ``visualization_msgs/Marker`` as plain data.

    ``position`` [m] and ``orientation`` (unit quaternion x, y, z, w) are the pose in
    ``frame_id``; ``scale`` (3,) as the Marker type reads it (CUBE: size; CYLINDER: diameter x,
    diameter y, height; LINE_*: x = line width; TEXT: z = text height; TRIANGLE_LIST: 1, 1, 1);
    ``color`` r, g, b, a in [0, 1]; ``points`` (K, 3) in the marker frame; ``colors`` (K, 4) per
    point or empty; ``lifetime`` [s], 0 = until replaced; ``stamp_ns`` plant time [ns].
    """

    ns: str
    id: int
    type: int
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.array(IDENTITY))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    color: np.ndarray = field(default_factory=lambda: np.ones(4))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    text: str = ''
    action: int = ADD
    lifetime: float = 0.0
    frame_id: str = FRAME
    stamp_ns: int = 0

    @property
    def key(self) -> tuple[str, int]:
        return self.ns, self.id

    def world_points(self) -> np.ndarray:
        """``points`` with the pose applied: (K, 3) [m; frame_id]."""
        r = quaternion_to_rotation(self.orientation)
        return np.asarray(self.points, dtype=float) @ r.T + self.position


@dataclass(frozen=True)
class FlightStep:
    """One plant step as plain arrays (world frame, e3 up; N UAVs).

    Attributes:
        stamp_ns: plant time [ns].
        payload_position: x_L (3,) [m].
        payload_orientation: R_L body -> world, a (3, 3) matrix or a quaternion (4,) x, y, z, w.
        cable_directions: q_i (N, 3), unit, payload -> UAV [-].
        uav_positions: x_i (N, 3) [m].
        attachment_points: x_L + R_L rho_i (N, 3) [m], the lower cable ends.
        barrier: h_i = q_i . e3 - cos(theta_c) (N,) [-]; NaN where unknown (drawn grey).
        separations: ``(i, j, D, kind)`` per pair as ``separation.separations`` returns them
            (1-based, the higher UAV first for kind 1); ``None``: computed from the positions.
    """

    stamp_ns: int
    payload_position: np.ndarray
    payload_orientation: np.ndarray
    cable_directions: np.ndarray
    uav_positions: np.ndarray
    attachment_points: np.ndarray
    barrier: np.ndarray
    separations: list[tuple[int, int, float, int]] | None = None

    @property
    def n(self) -> int:
        return int(np.shape(self.uav_positions)[0])


@dataclass(frozen=True)
class MarkerStyle:
    """What the scene shows and how (all lengths in m).

    ``d_show``: a pair's D is drawn when ``D < d_show``; ``h_full``: the barrier value drawn full
    green (default ``1 - cos(theta_c)``, a vertical cable); ``lifetime`` [s] of every marker
    (0: until replaced; a live publisher may set a few periods so a stopped stream clears).
    """

    d_show: float = 0.4
    h_full: float | None = None
    cable_width: float = 0.02
    path_width: float = 0.015
    separation_width: float = 0.015
    text_height: float = 0.1
    cone_segments: int = 24
    cone_alpha: float = 0.12
    payload_color: tuple = (0.45, 0.55, 0.85, 0.85)
    uav_color: tuple = (0.20, 0.20, 0.25, 0.95)
    cone_color: tuple = (0.30, 0.60, 0.95)
    reference_color: tuple = (0.35, 0.35, 0.35, 0.9)
    flown_color: tuple = (0.10, 0.45, 0.90, 0.9)
    separation_color: tuple = (1.00, 0.55, 0.00, 1.0)
    collision_color: tuple = (0.85, 0.00, 0.00, 1.0)
    lifetime: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        for name in ('cable_width', 'path_width', 'separation_width', 'text_height'):
            if not getattr(self, name) > 0.0:
                problems.append(f'{name} must be > 0 m, got {getattr(self, name)!r}')
        if not math.isfinite(self.d_show):
            problems.append(f'd_show must be a finite distance in m, got {self.d_show!r}')
        if self.h_full is not None and not self.h_full > 0.0:
            problems.append(f'h_full must be > 0 (or None for 1 - cos(theta_c)), got {self.h_full!r}')
        if self.cone_segments < 3:
            problems.append(f'cone_segments must be >= 3, got {self.cone_segments!r}')
        if not 0.0 <= self.cone_alpha <= 1.0:
            problems.append(f'cone_alpha must be in [0, 1], got {self.cone_alpha!r}')
        if not self.lifetime >= 0.0:
            problems.append(f'lifetime must be >= 0 s, got {self.lifetime!r}')
        if problems:
            raise ValueError('MarkerStyle: ' + '; '.join(problems))


def barrier_color(h: float, h_full: float) -> tuple[float, float, float]:
    """RGB of a cable with barrier ``h``: red at ``h <= 0`` (on or outside the cone), yellow at
    ``h_full / 2``, green at ``h >= h_full``, linear in between; grey for a non-finite ``h``."""
    if not math.isfinite(h):
        return H_UNKNOWN
    u = min(1.0, max(0.0, h / h_full))
    a, b, v = (H_RED, H_YELLOW, 2.0 * u) if u <= 0.5 else (H_YELLOW, H_GREEN, 2.0 * u - 1.0)
    return tuple(float(x + v * (y - x)) for x, y in zip(a, b))


def as_quaternion(orientation: np.ndarray) -> np.ndarray:
    """A (3, 3) rotation or a quaternion (4,) -> unit quaternion x, y, z, w."""
    o = np.asarray(orientation, dtype=float)
    if o.shape == (3, 3):
        return rotation_to_quaternion(o)
    if o.shape == (4,):
        return o / np.linalg.norm(o)
    raise ValueError(f'payload_orientation must be a (3, 3) rotation or a quaternion (4,), got shape {o.shape}')


def pair_id(a: int, b: int, n: int) -> int:
    """Stable id of the unordered pair of 1-based UAV indices ``a, b`` among ``n``."""
    lo, hi = min(a, b), max(a, b)
    return (lo - 1) * n + (hi - 1)


def _rgba(rgb, a: float) -> np.ndarray:
    return np.array([*rgb[:3], a], dtype=float)


def _deleted(ns: str, i: int, typ: int, stamp_ns: int) -> Marker:
    return Marker(ns, i, typ, action=DELETE, stamp_ns=stamp_ns)


@lru_cache(maxsize=64)
def cone_triangles(half_angle: float, slant: float, segments: int) -> np.ndarray:
    """(3 * segments, 3) triangle-list vertices of a cone with its apex at the origin around +e3:
    (apex, rim_k, rim_k+1) per segment, the rim at distance ``slant`` from the apex. The same
    cone is drawn every frame: the array is cached and read-only."""
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    rim = slant * np.stack([math.sin(half_angle) * np.cos(phi), math.sin(half_angle) * np.sin(phi),
                            np.full_like(phi, math.cos(half_angle))], axis=-1)
    tri = np.zeros((segments, 3, 3))
    tri[:, 1] = rim[:-1]
    tri[:, 2] = rim[1:]
    out = tri.reshape(-1, 3)
    out.flags.writeable = False
    return out


def path_marker(ns: str, points, width: float, color, stamp_ns: int, lifetime: float,
                marker_id: int = 0) -> Marker:
    """A LINE_STRIP through the finite rows of ``points`` (M, 3) [m; world], or its DELETE when
    fewer than two are left."""
    pts = np.asarray(points if points is not None else np.zeros((0, 3)), dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 2:
        return _deleted(ns, marker_id, LINE_STRIP, stamp_ns)
    return Marker(ns, marker_id, LINE_STRIP, scale=np.array([width, width, width]),
                  color=np.array(color, dtype=float), points=pts, stamp_ns=stamp_ns, lifetime=lifetime)


def separation_segment(i: int, j: int, kind: int, uav_positions: np.ndarray,
                       attachment_points: np.ndarray) -> np.ndarray:
    """(2, 3) ends of the line that D of pair ``(i, j)`` measures (1-based; for kind 1 ``i`` is
    the higher UAV): UAV i to UAV j (kind 0), or the point of cable i at UAV j's height to UAV j."""
    x = np.asarray(uav_positions, dtype=float)
    a = np.asarray(attachment_points, dtype=float)
    if kind == sep.CABLE_UAV:
        p = sep.cable_point_at_height(a[i - 1], x[i - 1], float(x[j - 1, 2]))
        return np.stack([p, x[j - 1]])
    return np.stack([x[i - 1], x[j - 1]])


def flight_markers(step: FlightStep, system: SystemParams, *, reference_path=None,
                   flown_path=None, style: MarkerStyle | None = None,
                   paths: bool = True) -> list[Marker]:
    """The scene of one step (see the module docstring for namespaces, ids and types).

    Args:
        step: the state of the step.
        system: payload size, UAV size and thickness, cone half angle, cable lengths.
        reference_path: points (M, 3) of x_L^d [m; world] to draw, or None.
        flown_path: points (M, 3) of x_L flown so far [m; world], or None.
        style: what to show and how (:class:`MarkerStyle`).
        paths: False leaves the ``reference`` and ``flown`` markers out (a live stream sends
            them on its own schedule, ``live_scene.LiveScene``).
    """
    style = style or MarkerStyle()
    n = step.n
    x = np.asarray(step.uav_positions, dtype=float).reshape(n, 3)
    a = np.asarray(step.attachment_points, dtype=float).reshape(n, 3)
    h = np.asarray(step.barrier, dtype=float).reshape(n)
    if system.n != n:
        raise ValueError(f'the step has {n} UAVs but the system parameters have {system.n}; '
                         f'give the config the run was made with')
    th = float(system.cone_half_angle)
    h_full = style.h_full if style.h_full is not None else 1.0 - math.cos(th)
    ns_t, life = int(step.stamp_ns), float(style.lifetime)
    out: list[Marker] = []

    xl = np.asarray(step.payload_position, dtype=float).reshape(3)
    quat = as_quaternion(step.payload_orientation)
    if np.all(np.isfinite(xl)) and np.all(np.isfinite(quat)):
        out.append(Marker('payload', 0, CUBE, position=xl.copy(), orientation=quat,
                          scale=np.asarray(system.payload_size, dtype=float).copy(),
                          color=np.array(style.payload_color, dtype=float), stamp_ns=ns_t,
                          lifetime=life))
    else:
        out.append(_deleted('payload', 0, CUBE, ns_t))

    s, w = float(system.uav_size), float(system.uav_thickness)
    for k in range(n):
        i = k + 1
        ok = bool(np.all(np.isfinite(x[k])) and np.all(np.isfinite(a[k])))
        if not ok:
            out += [_deleted('cable', i, LINE_STRIP, ns_t), _deleted('cone', i, TRIANGLE_LIST, ns_t),
                    _deleted('uav', i, CYLINDER, ns_t)]
            continue
        out.append(Marker('cable', i, LINE_STRIP, scale=np.full(3, style.cable_width),
                          color=_rgba(barrier_color(float(h[k]), h_full), 1.0),
                          points=np.stack([a[k], x[k]]), stamp_ns=ns_t, lifetime=life))
        out.append(Marker('cone', i, TRIANGLE_LIST, position=a[k].copy(),
                          color=_rgba(style.cone_color, style.cone_alpha),
                          points=cone_triangles(th, float(system.cable_length[k]), int(style.cone_segments)),
                          stamp_ns=ns_t, lifetime=life))
        out.append(Marker('uav', i, CYLINDER, position=x[k].copy(), scale=np.array([s, s, w]),
                          color=np.array(style.uav_color, dtype=float), stamp_ns=ns_t, lifetime=life))

    pairs = step.separations
    if pairs is None:
        finite = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(a), axis=1)
        pairs = sep.separations(x, a, s, w) if np.all(finite) else []
    shown: dict[int, tuple[int, int, float, int]] = {}
    for i, j, d, kind in pairs:
        if math.isfinite(d) and d < style.d_show:
            shown[pair_id(i, j, n)] = (int(i), int(j), float(d), int(kind))
    for lo in range(1, n + 1):
        for hi in range(lo + 1, n + 1):
            pid = pair_id(lo, hi, n)
            if pid not in shown:
                out += [_deleted('separation', pid, LINE_LIST, ns_t),
                        _deleted('separation_label', pid, TEXT_VIEW_FACING, ns_t)]
                continue
            i, j, d, kind = shown[pid]
            seg = separation_segment(i, j, kind, x, a)
            col = np.array(style.collision_color if d <= 0.0 else style.separation_color, dtype=float)
            out.append(Marker('separation', pid, LINE_LIST, scale=np.full(3, style.separation_width),
                              color=col, points=seg, stamp_ns=ns_t, lifetime=life))
            out.append(Marker('separation_label', pid, TEXT_VIEW_FACING,
                              position=seg.mean(axis=0) + np.array([0.0, 0.0, 2.5 * style.text_height]),
                              scale=np.array([style.text_height] * 3), color=col,
                              text=f'D{min(i, j)}{max(i, j)} = {d:.2f} m', stamp_ns=ns_t,
                              lifetime=life))

    if paths:
        out.append(path_marker('reference', reference_path, style.path_width, style.reference_color,
                               ns_t, life))
        out.append(path_marker('flown', flown_path, style.path_width, style.flown_color, ns_t, life))
    return out
