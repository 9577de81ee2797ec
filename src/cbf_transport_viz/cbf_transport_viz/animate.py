"""``cbf_animate``: a 3D animation of one recorded run, or of two side by side (no rclpy).

``cbf_animate BAG [BAG2] --out FILE.gif|FILE.mp4|FILE.png [--labels A B] [--config FILE]
[--start S] [--end E | --length L] [--fps 10] [--speed 1] [--width 640] [--view follow|full]
[--d-show 0.4]``

Every frame is drawn from ``markers.flight_markers`` (the scene a 3D viewer gets as a
MarkerArray) by :class:`SceneRenderer`: the box, each cable coloured by its barrier h_i (red at the
cone's boundary, green with the cable vertical), the cones, the UAV discs, the reference path
(grey) and the path flown (blue), and D with its line for pairs closer than ``--d-show``. Frame
k shows plant time ``start + k * speed / fps`` [s] (the last step at or before it; a run that
ended earlier shows its last step); ``--end`` defaults to the end of the longer run, so the
video has ``floor((end - start) * fps / speed)`` frames (at least one). ``.png`` writes the
single frame at ``--start``. GIFs are written with Pillow; MP4 needs ffmpeg on the PATH.
Progress (frame k of K, ETA) goes to stderr.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from cbf_transport_analysis.run_arrays import Flight
from cbf_transport_common.geometry import quaternion_to_rotation
from cbf_transport_common.system import SystemParams
from cbf_transport_common.validation import ConfigError
from cbf_transport_recording import bag as bagmod

from . import bag_scene as scene
from . import markers as mk

FORMATS = ('.gif', '.mp4', '.png')
LW_PER_M = 100.0          # line width [pt] per metre of a LINE marker's scale.x
FONT_PER_M = 70.0         # font size [pt] per metre of a TEXT marker's scale.z
PATH_POINTS = 400         # the paths are drawn with at most this many points
DPI = 100
# drawing order (mplot3d's depth sort is unreliable for touching objects): paths under the box,
# the translucent cones over it, cables and UAVs on top, labels last
ZORDER = {'reference': 1, 'flown': 1, 'payload': 2, 'cone': 3, 'cable': 4, 'separation': 5,
          'uav': 6, 'separation_label': 10}


class AnimateError(ValueError):
    """A bad option or output of cbf_animate; the message names it and the fix."""


# --------------------------------------------------------------------------------------------
# markers -> matplotlib


def _rgba(m: mk.Marker):
    return tuple(float(np.clip(c, 0.0, 1.0)) for c in m.color)


def _darker(c, f=0.6):
    return (c[0] * f, c[1] * f, c[2] * f, min(1.0, c[3] + 0.1))


def _box_faces(m: mk.Marker) -> list[np.ndarray]:
    sx, sy, sz = 0.5 * np.asarray(m.scale, dtype=float)
    c = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
    w = c @ quaternion_to_rotation(m.orientation).T + m.position
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [w[list(f)] for f in idx]


def _cylinder_faces(m: mk.Marker, segments: int = 20) -> list[np.ndarray]:
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    rx, ry, hz = 0.5 * m.scale[0], 0.5 * m.scale[1], 0.5 * m.scale[2]
    ring = np.stack([rx * np.cos(phi), ry * np.sin(phi), np.zeros_like(phi)], axis=-1)
    r = quaternion_to_rotation(m.orientation)
    bottom = (ring - [0, 0, hz]) @ r.T + m.position
    top = (ring + [0, 0, hz]) @ r.T + m.position
    sides = [np.stack([bottom[k], bottom[k + 1], top[k + 1], top[k]]) for k in range(segments)]
    return sides + [bottom[:-1], top[:-1]]


class SceneRenderer:
    """Draws a marker list on an mplot3d axes; each :meth:`draw` removes the previous frame."""

    def __init__(self, ax):
        self.ax = ax
        self.artists: list = []

    def clear(self) -> None:
        for a in self.artists:
            a.remove()
        self.artists = []

    def draw(self, markers: list[mk.Marker]) -> None:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: PLC0415

        self.clear()
        ax = self.ax
        for m in markers:
            if m.action != mk.ADD:
                continue
            color = _rgba(m)
            z = ZORDER.get(m.ns, 5)
            if m.type in (mk.CUBE, mk.CYLINDER, mk.TRIANGLE_LIST):
                if m.type == mk.CUBE:
                    faces, edge, lw = _box_faces(m), _darker(color), 0.6
                elif m.type == mk.CYLINDER:
                    faces, edge, lw = _cylinder_faces(m), 'none', 0.0
                else:
                    faces, edge, lw = list(m.world_points().reshape(-1, 3, 3)), 'none', 0.0
                col = Poly3DCollection(faces, facecolors=[color], edgecolors=edge, linewidths=lw,
                                       zorder=z)
                ax.add_collection3d(col, axlim_clip=True)
                self.artists.append(col)
            elif m.type in (mk.LINE_STRIP, mk.LINE_LIST):
                p = m.world_points()
                segs = [p] if m.type == mk.LINE_STRIP else [p[k:k + 2] for k in range(0, len(p) - 1, 2)]
                for s in segs:
                    self.artists += ax.plot(s[:, 0], s[:, 1], s[:, 2], color=color,
                                            lw=max(0.8, LW_PER_M * m.scale[0]), axlim_clip=True,
                                            solid_capstyle='round', zorder=z)
            elif m.type == mk.TEXT_VIEW_FACING:
                self.artists.append(ax.text(*m.position, m.text, color=color[:3], ha='center',
                                            fontsize=max(6.0, FONT_PER_M * m.scale[2]),
                                            axlim_clip=True, zorder=z))


# --------------------------------------------------------------------------------------------
# frames


def _decimate(points: np.ndarray, most: int = PATH_POINTS) -> np.ndarray:
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) <= most:
        return points
    idx = np.unique(np.r_[np.linspace(0, len(points) - 1, most).astype(int), len(points) - 1])
    return points[idx]


def frame_markers(f: Flight, k: int, system: SystemParams, style: mk.MarkerStyle,
                  reference: np.ndarray | None = None):
    """The scene of row ``k`` of a run, with its reference path (default
    ``scene.reference_of``) and the path flown up to k."""
    ref = scene.reference_of(f, system) if reference is None else reference
    return mk.flight_markers(scene.step_of(f, k), system, reference_path=_decimate(ref),
                             flown_path=_decimate(f.x[:k + 1]), style=style)


def frame_times(start: float, end: float, fps: float, speed: float) -> np.ndarray:
    """Plant times [s] of the frames: ``start + k * speed / fps`` for ``k < K``,
    ``K = max(1, floor((end - start) * fps / speed))``."""
    count = max(1, int(math.floor((end - start) * fps / speed + 1e-9)))
    return start + np.arange(count) * (speed / fps)


class Animation:
    """The figure of one or two runs; :meth:`render` draws the frame at a plant time."""

    def __init__(self, flights: list[Flight], systems: list[SystemParams], *, width: int,
                 view: str = 'follow', style: mk.MarkerStyle | None = None, half_width: float = 1.25):
        import matplotlib  # noqa: PLC0415
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt  # noqa: PLC0415

        self.flights, self.systems, self.view = flights, systems, view
        self.style = style or mk.MarkerStyle()
        self.half_width = half_width
        n = len(flights)
        w = width - width % 2
        h = int(round(w * (0.56 if n == 2 else 0.8)))
        h -= h % 2
        self.fig = plt.figure(figsize=(w / DPI, h / DPI), dpi=DPI)
        self.fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.86, wspace=0.0)
        self.axes = [self.fig.add_subplot(1, n, i + 1, projection='3d') for i in range(n)]
        self.renderers = [SceneRenderer(ax) for ax in self.axes]
        for ax in self.axes:
            ax.computed_zorder = False
            ax.view_init(elev=18, azim=-60)
            ax.tick_params(labelsize=6, pad=0)
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.pane.set_facecolor((1, 1, 1, 0))
                axis.pane.set_edgecolor((0.8, 0.8, 0.8, 1))
                axis._axinfo['grid']['color'] = (0.88, 0.88, 0.88, 1)
        self.suptitle = self.fig.suptitle('', fontsize=10)
        self.references = [_decimate(scene.reference_of(f, s)) for f, s in zip(flights, systems)]
        if view == 'full':
            pts = np.concatenate([np.concatenate([f.x, f.uav_position.reshape(-1, 3), ref])
                                  for f, ref in zip(flights, self.references)])
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            self._full = (pts.min(axis=0) - 0.3, pts.max(axis=0) + 0.3)

    def _limits(self, ax, f: Flight, k: int) -> None:
        if self.view == 'full':
            lo, hi = self._full
        else:
            c = f.x[k]
            w = self.half_width
            lo, hi = c + np.array([-w, -w, -0.4]), c + np.array([w, w, 1.5])
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo), zoom=1.2)

    def render(self, t: float) -> None:
        for ax, rend, f, system, ref in zip(self.axes, self.renderers, self.flights, self.systems,
                                            self.references):
            k = scene.index_at(f, t)
            rend.draw(frame_markers(f, k, system, self.style, ref))
            self._limits(ax, f, k)
            d, pair = scene.min_separation(f, k)
            h = f.h[k]
            hmin = float(np.nanmin(h)) if np.any(np.isfinite(h)) else float('nan')
            dtxt = f'min D {d:.2f} m ({pair[0]}-{pair[1]})' if pair else 'min D -'
            ax.set_title(f'{f.label}\n{dtxt}, min h {hmin:+.4f}', fontsize=8, pad=0)
        self.suptitle.set_text(f't = {t:5.2f} s')

    def close(self) -> None:
        import matplotlib.pyplot as plt  # noqa: PLC0415
        plt.close(self.fig)


# --------------------------------------------------------------------------------------------
# writers


def gif_palette(first_frame, style: mk.MarkerStyle, h_levels: int = 24) -> list[tuple]:
    """RGB colours of the GIF palette: the barrier colour map and every style colour (pure and
    half blended with white, for antialiased edges), then the first frame's main colours."""
    cols: list[tuple] = []

    def add(rgb, a=1.0):
        for f in (1.0, 0.5):
            c = tuple(int(round(255 * (f * a * x + (1 - f * a)))) for x in rgb[:3])
            if c not in cols:
                cols.append(c)

    for u in np.linspace(0.0, 1.0, h_levels):
        add(mk.barrier_color(float(u), 1.0))
    add(mk.H_UNKNOWN)
    for rgba in (style.payload_color, style.uav_color, style.reference_color, style.flown_color,
                 style.separation_color, style.collision_color):
        add(rgba)
    add(style.cone_color, style.cone_alpha)
    main = first_frame.quantize(colors=256 - len(cols), method=2).getpalette()  # 2: FASTOCTREE
    for k in range(0, len(main) // 3 * 3, 3):
        c = tuple(main[k:k + 3])
        if c not in cols and len(cols) < 256:
            cols.append(c)
    return cols


class _GifWriter:
    """Frames -> GIF with Pillow and one palette for every frame (:func:`gif_palette`: the colour
    map is always in it, so a cable turning red stays red)."""

    def __init__(self, path: Path, fps: float, style: mk.MarkerStyle):
        self.path, self.fps, self.style, self.frames, self.palette = path, fps, style, [], None

    def add(self, fig) -> None:
        from PIL import Image  # noqa: PLC0415
        fig.canvas.draw()
        img = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        if self.palette is None:
            cols = gif_palette(img, self.style)
            self.palette = Image.new('P', (1, 1))
            self.palette.putpalette([v for c in cols for v in c] + [0, 0, 0] * (256 - len(cols)))
        self.frames.append(img.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def finish(self) -> None:
        self.frames[0].save(self.path, save_all=True, append_images=self.frames[1:],
                            duration=int(round(1000.0 / self.fps)), loop=0, optimize=False)


class _Mp4Writer:
    def __init__(self, path: Path, fps: float, fig):
        from matplotlib.animation import FFMpegWriter  # noqa: PLC0415
        self.w = FFMpegWriter(fps=fps, codec='libx264', extra_args=['-pix_fmt', 'yuv420p'])
        self.w.setup(fig, str(path), dpi=DPI)

    def add(self, fig) -> None:
        self.w.grab_frame()

    def finish(self) -> None:
        self.w.finish()


def check_output(out: Path) -> str:
    """The output format of ``out``; raises AnimateError for an unknown suffix, a missing
    folder or MP4 without ffmpeg."""
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise AnimateError(f'--out {out}: unknown format {suffix or "(none)"!r}; use a file name '
                           f'ending in {", ".join(FORMATS)}')
    if not out.parent.is_dir():
        raise AnimateError(f'--out {out}: the folder {out.parent} does not exist; create it first')
    if suffix == '.mp4' and shutil.which('ffmpeg') is None:
        raise AnimateError(f'--out {out}: writing MP4 needs ffmpeg, which is not on the PATH; '
                           f'install it (apt-get install ffmpeg) or write a .gif')
    return suffix


def animate(flights: list[Flight], systems: list[SystemParams], out: Path, *,
            start: float = 0.0, end: float | None = None, fps: float = 10.0, speed: float = 1.0,
            width: int = 640, view: str = 'follow', style: mk.MarkerStyle | None = None,
            progress: bool = True) -> int:
    """Write the animation (or, for ``.png``, the frame at ``start``); returns the frame count."""
    out = Path(out)
    suffix = check_output(out)
    if not (fps > 0 and math.isfinite(fps)):
        raise AnimateError(f'--fps {fps}: must be a positive number of frames per second, e.g. 10')
    if not (speed > 0 and math.isfinite(speed)):
        raise AnimateError(f'--speed {speed}: must be > 0 plant seconds per video second, e.g. 1')
    if not 200 <= width <= 4000:
        raise AnimateError(f'--width {width}: must be 200..4000 pixels, e.g. 640')
    if view not in ('follow', 'full'):
        raise AnimateError(f'--view {view!r}: use follow or full')
    last = max(float(f.t[-1]) for f in flights)
    if not 0.0 <= start <= last:
        raise AnimateError(f'--start {start}: must be within the run, 0..{last:.2f} s')
    end = last if end is None else float(end)
    if suffix != '.png' and not end > start:
        raise AnimateError(f'--end {end} (or --start + --length) must be after --start {start}')
    times = np.array([start]) if suffix == '.png' else frame_times(start, end, fps, speed)
    anim = Animation(flights, systems, width=width, view=view, style=style)
    try:
        if suffix == '.png':
            anim.render(float(times[0]))
            anim.fig.savefig(out, dpi=DPI)
            return 1
        writer = _GifWriter(out, fps, anim.style) if suffix == '.gif' else _Mp4Writer(out, fps, anim.fig)
        t0 = time.monotonic()
        every = max(1, len(times) // 20)
        for k, t in enumerate(times):
            anim.render(float(t))
            writer.add(anim.fig)
            if progress and ((k + 1) % every == 0 or k + 1 == len(times)):
                el = time.monotonic() - t0
                eta = el / (k + 1) * (len(times) - k - 1)
                print(f'[animate] frame {k + 1} of {len(times)}, {el:.0f} s, ETA {eta:.0f} s',
                      file=sys.stderr, flush=True)
        writer.finish()
        return len(times)
    finally:
        anim.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='cbf_animate', description=__doc__.split('\n\n')[0])
    ap.add_argument('bags', nargs='+', type=Path, help='one bag, or two to show side by side')
    ap.add_argument('--out', type=Path, required=True, help='FILE.gif, FILE.mp4 or FILE.png')
    ap.add_argument('--labels', nargs='+', help='titles of the runs (default: with/without CBF)')
    ap.add_argument('--config', type=Path, help='scenario file of the runs (default: the '
                                                'scenario stored in each bag)')
    ap.add_argument('--start', type=float, default=0.0, help='plant time of the first frame [s]')
    ap.add_argument('--end', type=float, help='plant time of the end [s] (default: end of the run)')
    ap.add_argument('--length', type=float, help='plant seconds to show (instead of --end)')
    ap.add_argument('--fps', type=float, default=10.0, help='frames per second of video')
    ap.add_argument('--speed', type=float, default=1.0, help='plant seconds per video second')
    ap.add_argument('--width', type=int, default=640, help='width of the video [px]')
    ap.add_argument('--view', default='follow', choices=('follow', 'full'),
                    help='follow the payload, or show the whole flight')
    ap.add_argument('--d-show', type=float, default=mk.MarkerStyle.d_show,
                    help='show D of pairs closer than this [m]')
    a = ap.parse_args(argv)
    try:
        if len(a.bags) > 2:
            raise AnimateError(f'{len(a.bags)} bags given; give one, or two to compare')
        if a.labels and len(a.labels) != len(a.bags):
            raise AnimateError(f'--labels: {len(a.labels)} labels for {len(a.bags)} bags')
        if a.end is not None and a.length is not None:
            raise AnimateError('give --end or --length, not both')
        if a.length is not None and not a.length > 0:
            raise AnimateError(f'--length {a.length}: must be > 0 plant seconds')
        check_output(a.out)
        style = mk.MarkerStyle(d_show=a.d_show)
        flights, systems = [], []
        for i, b in enumerate(a.bags):
            f, system, source = scene.load_view(b, a.config, a.labels[i] if a.labels else None)
            print(f'[animate] {b}: {f.steps} steps, {f.n} UAVs; system from {source}',
                  file=sys.stderr)
            flights.append(f)
            systems.append(system)
        end = a.start + a.length if a.length is not None else a.end
        count = animate(flights, systems, a.out, start=a.start, end=end, fps=a.fps, speed=a.speed,
                        width=a.width, view=a.view, style=style)
    except (bagmod.BagError, ConfigError) as err:
        print(f'cbf_animate: error: {err}', file=sys.stderr)
        return 1
    except (AnimateError, ValueError) as err:
        print(f'cbf_animate: error: {err}', file=sys.stderr)
        return 2
    print(f'[animate] wrote {a.out} ({count} frame{"s" if count != 1 else ""}, '
          f'{a.out.stat().st_size / 1e6:.2f} MB)', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
