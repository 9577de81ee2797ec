"""The live 3D scene: team states in, marker frames out (no rclpy; ``visualizer_node`` wraps it).

:meth:`LiveScene.frame` turns one ``states.TeamState`` into the markers to send for it. What
moves goes out every frame (``markers.flight_markers`` without its paths: box, cables, cones,
UAVs, separations); what does not is sent rarely, so a frame stays small:

* ``reference`` id 0: the planned path (sampled once, ``scene.planned_path``), sent with the
  first frame and then every ``refresh_period`` s of plant time;
* ``flown`` id c: the path flown by x_L in chunks of ``chunk_points`` points (each chunk starts
  at the last point of the one before, so the line is continuous). The open chunk goes out every
  frame; closed chunks only with the refresh, so a viewer that starts late or seeks in a
  recording has the whole path again within ``refresh_period``.

A team state older than the last one (the plant started a new run) clears the path flown: its
chunks are deleted in that frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cbf_transport_common import cone
from cbf_transport_common.schema import Schema, spec
from cbf_transport_common.separation import team_separations
from cbf_transport_common.states import TeamState
from cbf_transport_common.system import SystemParams

from . import markers as mk


@dataclass(frozen=True)
class VisualizerParams(Schema):
    """The ``visualizer`` section (the visualiser node's own settings).

    Attributes:
        refresh_period: plant seconds between two sends of the static parts [s].
        chunk_points: points per chunk of the path flown.
        d_show: a pair's separation D is drawn when below this [m].
        foxglove_port: serve the scene to Foxglove over a WebSocket on 127.0.0.1 at this port
            (``foxglove_live``); 0 = off.
    """

    refresh_period: float = spec(1.0, lo=0.0, lo_open=True, hi=3600.0, what=(
        'plant seconds between two sends of the reference path and the older parts of the path flown'))
    chunk_points: int = spec(64, lo=2, hi=100_000, what='points per marker of the path flown')
    d_show: float = spec(mk.MarkerStyle.d_show, lo=0.0, hi=1000.0, what=(
        'show the separation D of pairs closer than this, in m'))
    foxglove_port: int = spec(0, lo=0, hi=65535, what=(
        'Foxglove WebSocket server on 127.0.0.1 at this port; 0 = off'))

PATH_DT = 0.05            # [s] spacing of the planned path's samples
OPEN_HORIZON = 60.0       # [s] the planned path drawn for a run without an end (duration 0)


def sample_path(trajectory, duration: float, dt: float = PATH_DT) -> np.ndarray:
    """x_L^d (M, 3) [m; world] of a trajectory (``trajectories.trajectory_from_section``) every
    ``dt`` s from 0 to ``duration`` (0 = :data:`OPEN_HORIZON`), both ends included."""
    duration = duration if duration > 0 else OPEN_HORIZON
    ts = np.linspace(0.0, duration, max(2, int(math.ceil(duration / dt - 1e-9)) + 1))
    return np.array([trajectory.at(float(t)).x for t in ts], dtype=float)


def team_step(team: TeamState, system: SystemParams) -> mk.FlightStep:
    """A team state as the marker core's step, with the project's one definition of h_i
    (``cone.barrier``) and D (``separation.team_separations``): a released UAV (it left the
    team) is not drawn and has no pairs."""
    cables = team.cables
    x = np.array([c.uav_position for c in cables], dtype=float)
    q = np.array([c.direction for c in cables], dtype=float)
    status = [c.status for c in cables]
    anchors = x - np.array([c.length for c in cables], dtype=float)[:, None] * q
    index = [c.uav_index for c in cables]
    pairs = [(index[a - 1], index[b - 1], d, kind)
             for a, b, d, kind in team_separations(x, anchors, status, system.uav_size, system.uav_thickness)]
    gone = cone.released_mask(status)
    x[gone] = anchors[gone] = np.nan
    p = team.payload
    orientation = p.orientation if p.orientation is not None else p.rotation
    return mk.FlightStep(int(team.stamp_ns), np.asarray(p.position, dtype=float), orientation, q, x,
                         anchors, cone.barrier(q, system.cone_half_angle), pairs)


class LiveScene:
    """Marker frames of a live run (see the module docstring).

    Args:
        system: the run's physical parameters.
        reference_path: x_L^d (M, 3) [m; world] to draw (empty: none).
        style: ``markers.MarkerStyle``.
        refresh_period: plant seconds between two sends of the static parts.
        chunk_points: points per chunk of the path flown (>= 2).
    """

    def __init__(self, system: SystemParams, reference_path: np.ndarray,
                 style: mk.MarkerStyle | None = None, *, refresh_period: float = 1.0,
                 chunk_points: int = 64):
        if not refresh_period > 0:
            raise ValueError(f'refresh_period must be > 0 s, got {refresh_period!r}')
        if chunk_points < 2:
            raise ValueError(f'chunk_points must be >= 2, got {chunk_points!r}')
        self.system, self.style = system, style or mk.MarkerStyle()
        self.reference = np.asarray(reference_path, dtype=float).reshape(-1, 3)
        self.refresh_ns = int(round(refresh_period * 1e9))
        self.chunk_points = int(chunk_points)
        self.last_step: mk.FlightStep | None = None
        self._reset()

    def _reset(self) -> None:
        self.closed: list[np.ndarray] = []        # finished chunks of the path flown
        self.open: list[np.ndarray] = []          # points of the chunk being flown
        self._last_ns: int | None = None
        self._refreshed_ns: int | None = None

    def _path(self, points, marker_id: int, ns_t: int) -> mk.Marker:
        st = self.style
        return mk.path_marker('flown', points, st.path_width, st.flown_color, ns_t, st.lifetime,
                              marker_id)

    def _advance(self, ns_t: int, xl: np.ndarray) -> tuple[list[mk.Marker], bool]:
        """Move the path flown on to plant time ``ns_t`` with the payload at ``xl``: the DELETEs
        of a new run's reset, and whether a chunk closed."""
        out: list[mk.Marker] = []
        if self._last_ns is not None and ns_t < self._last_ns:
            old = len(self.closed) + 1
            self._reset()
            out += [mk.Marker('flown', c, mk.LINE_STRIP, action=mk.DELETE, stamp_ns=ns_t)
                    for c in range(old)]
        self._last_ns = ns_t
        closing = False
        if np.all(np.isfinite(xl)):
            self.open.append(np.array(xl, dtype=float))
            if len(self.open) >= self.chunk_points:
                self.closed.append(np.array(self.open))
                self.open = [self.open[-1]]
                closing = True
        return out, closing

    def track(self, team: TeamState) -> None:
        """Keep the path flown up to date without building a frame (nobody is watching)."""
        self._advance(int(team.stamp_ns), np.asarray(team.payload.position, dtype=float))

    def frame(self, team: TeamState) -> list[mk.Marker]:
        """The markers to send for ``team``."""
        return self.frame_step(team_step(team, self.system))

    def frame_step(self, step: mk.FlightStep) -> list[mk.Marker]:
        """The markers to send for a step given as the marker core's ``FlightStep``."""
        ns_t = int(step.stamp_ns)
        self.last_step = step
        out, closing = self._advance(ns_t, np.asarray(step.payload_position, dtype=float))
        out += mk.flight_markers(step, self.system, style=self.style, paths=False)
        refresh = self._refreshed_ns is None or ns_t - self._refreshed_ns >= self.refresh_ns
        if refresh:
            self._refreshed_ns = ns_t
            st = self.style
            out.append(mk.path_marker('reference', self.reference, st.path_width, st.reference_color,
                                      ns_t, st.lifetime))
            out += [self._path(c, k, ns_t) for k, c in enumerate(self.closed)]
        elif closing:                   # the chunk just closed, with its last point
            out.append(self._path(self.closed[-1], len(self.closed) - 1, ns_t))
        if len(self.open) >= 2:
            out.append(self._path(np.array(self.open), len(self.closed), ns_t))
        return out

    def flown(self) -> np.ndarray:
        """Every point of the path flown so far (P, 3) [m; world]."""
        parts = [c[:-1] for c in self.closed] + [np.array(self.open).reshape(-1, 3)]
        return np.concatenate(parts) if parts else np.zeros((0, 3))
