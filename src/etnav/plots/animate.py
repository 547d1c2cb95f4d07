"""MP4 videos and GIF animations of a single run or a fleet run: frames drawn by
Matplotlib (once each, blitting the moving artists on a saved background), encoded by
the ffmpeg that the ``imageio-ffmpeg`` wheel ships (so ``pip install etnav`` is enough)
and by Pillow.

A frame shows the axes in metres, the simulated time, every robot as a dot with an
arrow along its heading, its last :data:`TRAIL_S` seconds as a trail, the waypoints, and
an orange ring around a robot in the frame after each message sent to it (a flash: the
ring marks the messages of the last frame interval, at most :data:`FLASH_S` seconds),
with the running count of messages. A fleet with a world also shows its map under the
robots (occupied cells dark, unknown grey) and each robot as a disc of its footprint
radius. Frame ``i`` shows the simulated time
``i speed / fps``: the video plays ``speed`` times faster than real time and has
``floor(duration fps / speed) + 1`` frames (:func:`frame_times`). Between recorded
ticks, positions are interpolated linearly and headings along the shorter turn
(a drawing aid: the samples themselves are exact).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from .._validate import check_real
from ..errors import ValidationError

__all__ = ["TRAIL_S", "Motion", "frame_times", "motion_of_fleet", "motion_of_run",
           "write_gif", "write_mp4", "write_video"]

#: Seconds of past path drawn behind each robot.
TRAIL_S = 3.0
#: Longest flash of a message, s of simulated time: the ring marks the messages of the
#: last frame interval, or of the last FLASH_S seconds in a video faster than real time
#: (else every robot would ring in every frame).
FLASH_S = 0.5
#: Colours of a robot moving, held by the watchdog, done (:attr:`Motion.state`).
_STATE_COLORS = ("tab:blue", "tab:red", "tab:green")
#: Frame width in pixels (the height follows the scene; both multiples of 16, as H.264
#: macro blocks want, so ffmpeg does not rescale).
WIDTH_PX = 960


@dataclass(frozen=True)
class Motion:
    """What a video shows.

    Attributes
    ----------
    t : (K,) array
        Sample times, s, increasing.
    poses : (N, K, 3) array
        ``x`` (m), ``y`` (m), ``theta`` (rad) of each robot at each sample.
    waypoints : tuple of (M_i, 2) arrays
        Each robot's waypoints, m.
    sends : tuple of 1-D arrays
        Each robot's message send times, s.
    title : str
        Shown above the time stamp.
    radius : float
        Radius of the target circle drawn around the last waypoint, m (0: none).
    state : (N, K) int8 array or None
        Per robot and sample: 0 moving, 1 held stopped by the watchdog, 2 mission done
        (drawn blue, red, green); ``None``: all moving.
    grid : OccupancyGrid or None
        The map drawn under the robots (:class:`etnav.world.OccupancyGrid`).
    footprint : (N,) array or None
        Each robot's footprint radius, m, drawn as a disc around it.
    """

    t: np.ndarray
    poses: np.ndarray
    waypoints: tuple[np.ndarray, ...]
    sends: tuple[np.ndarray, ...]
    title: str = ""
    radius: float = 0.0
    state: np.ndarray | None = None
    grid: Any = None
    footprint: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Simulated time shown, s (last sample time minus the first)."""
        return float(self.t[-1] - self.t[0])


def motion_of_run(traj: Any, *, goal: tuple[float, float] = (0.0, 0.0), eps: float = 0.0,
                  title: str = "") -> Motion:
    """A :class:`Motion` of one run's :class:`~etnav.results.Trajectory` (dense exact arcs
    every 0.02 s, the messages at the ticks where one was sent)."""
    t, X = traj.dense(0.02)
    keep = np.concatenate([[True], np.diff(t) > 1e-12])  # tick times repeat arc starts
    return Motion(t=t[keep], poses=X[keep][None], waypoints=(np.array([goal], float),),
                  sends=(np.asarray(traj.event_times, float),), title=title, radius=eps)


def motion_of_fleet(result: Any, *, title: str = "", world: Any = None) -> Motion:
    """A :class:`Motion` of a fleet run recorded with ``record=True``; with the
    scenario's ``world`` (:class:`etnav.fleet.world.World`), its map and footprints."""
    from ..fleet.result import TickFlag

    if result.positions is None or result.flags is None:
        raise ValidationError("record", False, "True: run the fleet with record=True "
                              "to write a video")
    t = result.times
    sent = (result.flags & TickFlag.SENT).astype(bool)
    wps = tuple(result.waypoints[i, :int(result.n_waypoints[i])] for i in range(len(result)))
    state = np.where((result.flags & TickFlag.RETIRED).astype(bool), 2,
                     np.where((result.flags & TickFlag.WATCHDOG).astype(bool), 1, 0))
    return Motion(t=t, poses=result.positions, waypoints=wps,
                  sends=tuple(t[s] for s in sent), title=title, state=state.astype(np.int8),
                  grid=None if world is None else world.grid,
                  footprint=None if world is None else np.asarray(world.footprint, float))


def frame_times(duration: float, fps: float, speed: float = 1.0) -> np.ndarray:
    """Simulated times of the frames: ``i speed / fps`` for ``i = 0 .. floor(duration
    fps / speed)`` (``speed`` times faster than real time)."""
    n = math.floor(duration * fps / speed + 1e-9) + 1
    return np.arange(n) * (speed / fps)


def _at(m: Motion, tau: float) -> np.ndarray:
    """Poses (N, 3) at time ``tau`` (linear in position, shorter turn in heading)."""
    k = int(np.clip(np.searchsorted(m.t, tau, side="right") - 1, 0, len(m.t) - 1))
    if k == len(m.t) - 1:
        return m.poses[:, k]
    a, b = m.poses[:, k], m.poses[:, k + 1]
    w = (tau - m.t[k]) / (m.t[k + 1] - m.t[k])
    dth = (b[:, 2] - a[:, 2] + np.pi) % (2 * np.pi) - np.pi
    xy = a[:, :2] + w * (b[:, :2] - a[:, :2])
    return np.column_stack([xy, a[:, 2] + w * dth])


def _scene(m: Motion, width_px: int = 0) -> tuple[Figure, Any, dict[str, Any]]:
    """The figure (fixed size and layout, ``width_px`` wide, a multiple of 16; 0:
    :data:`WIDTH_PX`; a narrower frame is the same picture at a lower dpi) and the
    artists each frame updates."""
    scale = (width_px or WIDTH_PX) / WIDTH_PX  # laid out at WIDTH_PX, drawn at dpi 100 scale
    pts = [m.poses[:, :, :2].reshape(-1, 2), *m.waypoints]
    if m.grid is not None:  # the whole map in view
        g = m.grid
        pts.append(np.array([g.to_world([0.0, 0.0]), g.to_world(g.shape)]))
    allp = np.concatenate([p for p in pts if len(p)])
    lo, hi = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
    pad = 0.08 * max(float(np.max(hi - lo)), 1.0)
    lo, hi = lo - pad, hi + pad
    aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.3, 1.6))
    axes_w = WIDTH_PX * (1 - 0.08) - 230  # px at WIDTH_PX, beside the legend
    # the drawn height a multiple of 16 (125 px at WIDTH_PX: title and x label)
    h_px = 16 * math.ceil(scale * (axes_w * aspect + 125) / 16) / scale
    dpi = 100 * scale
    fig = Figure(figsize=(WIDTH_PX / 100, h_px / 100), dpi=dpi)
    FigureCanvasAgg(fig)
    axes_h = h_px - 125
    ax = fig.add_axes((0.08, 65 / h_px, axes_w / WIDTH_PX, axes_h / h_px))
    # equal scales: widen the range that is short for the axes' shape (limits fixed, so
    # the frames do not jump)
    c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = np.maximum(half, half[::-1] * np.array([axes_w / axes_h, axes_h / axes_w]))
    ax.set_xlim(c[0] - half[0], c[0] + half[0])
    ax.set_ylim(c[1] - half[1], c[1] + half[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    if m.grid is not None:
        g = m.grid
        (x0, y0), (x1, y1) = g.to_world([0.0, 0.0]), g.to_world(g.shape)
        img = np.where(g.state == 100, 2, np.where(g.state < 0, 1, 0))
        ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest",
                  cmap=ListedColormap(["white", "0.8", "0.15"]), vmin=0, vmax=2, zorder=0)
        ax.set_xlim(c[0] - half[0], c[0] + half[0])  # imshow resets the limits
        ax.set_ylim(c[1] - half[1], c[1] + half[1])
    for w in m.waypoints:
        ax.plot(w[:, 0], w[:, 1], "o", ms=6, mfc="none", color="0.45")
    if m.radius > 0:
        for w in m.waypoints:
            ax.add_patch(Circle(tuple(w[-1]), m.radius, fill=False, ls="--", color="0.45"))
    n = m.poses.shape[0]
    trails = LineCollection([], lw=1.0, colors="tab:blue", alpha=0.5)
    ax.add_collection(trails)
    ring = ax.scatter([], [], s=260 if n < 50 else 90, facecolors="none",
                      edgecolors="tab:orange", linewidths=2.0, zorder=4)
    dots = ax.scatter(m.poses[:, 0, 0], m.poses[:, 0, 1], s=28 if n < 50 else 10,
                      color="tab:blue", zorder=5)
    arrow_len = 0.05 * float(np.max(hi - lo))
    quiv = ax.quiver(m.poses[:, 0, 0], m.poses[:, 0, 1], np.cos(m.poses[:, 0, 2]),
                     np.sin(m.poses[:, 0, 2]), angles="xy", scale_units="xy",
                     scale=1.0 / arrow_len, width=0.004, color="tab:blue", zorder=5)
    ax.plot([], [], "o", ms=6, mfc="none", color="0.45", label="waypoint")
    ax.plot([], [], "-", color="tab:blue", alpha=0.5, label=f"trail (last {TRAIL_S:g} s)")
    ax.plot([], [], marker=r"$\rightarrow$", ls="none", ms=12, color="tab:blue",
            label="robot, heading")
    ax.scatter([], [], s=120, facecolors="none", edgecolors="tab:orange", linewidths=2.0,
               label="message sent")
    if m.state is not None:
        for col, lab in ((_STATE_COLORS[1], "watchdog stop"), (_STATE_COLORS[2], "mission done")):
            ax.plot([], [], marker=r"$\rightarrow$", ls="none", ms=12, color=col, label=lab)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, borderaxespad=0)
    title = ax.set_title("", fontsize=11)
    art = {"trails": trails, "ring": ring, "dots": dots, "quiv": quiv, "title": title}
    if m.footprint is not None:
        d = 2.0 * np.broadcast_to(m.footprint, (n,))
        discs = EllipseCollection(d, d, np.zeros(n), units="xy", offsets=m.poses[:, 0, :2],
                                  offset_transform=ax.transData, facecolors="tab:blue",
                                  alpha=0.25, zorder=4)
        ax.add_collection(discs)
        art["discs"] = discs
        ax.scatter([], [], s=120, color="tab:blue", alpha=0.25, label="footprint")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9, borderaxespad=0)
    for a in art.values():  # drawn on a saved background each frame (blitting)
        a.set_animated(True)
    return fig, ax, art


def _draw(m: Motion, art: dict[str, Any], tau: float, flash_s: float) -> None:
    p = _at(m, tau)
    art["dots"].set_offsets(p[:, :2])
    if "discs" in art:
        art["discs"].set_offsets(p[:, :2])
    art["quiv"].set_offsets(p[:, :2])
    art["quiv"].set_UVC(np.cos(p[:, 2]), np.sin(p[:, 2]))
    if m.state is not None:  # the state of the last sample at or before tau
        k = int(np.clip(np.searchsorted(m.t, tau, side="right") - 1, 0, len(m.t) - 1))
        cols = np.asarray(_STATE_COLORS)[m.state[:, k]]
        art["dots"].set_color(cols)
        art["quiv"].set_color(cols)
    segs = []
    for i in range(m.poses.shape[0]):
        sel = (m.t > tau - TRAIL_S) & (m.t <= tau)
        segs.append(np.vstack([m.poses[i, sel, :2], p[i:i + 1, :2]]))
    art["trails"].set_segments(segs)
    flash = [i for i, s in enumerate(m.sends) if np.any((s > tau - flash_s) & (s <= tau))]
    art["ring"].set_offsets(p[flash, :2] if flash else np.zeros((0, 2)))
    count = sum(int(np.count_nonzero(s <= tau)) for s in m.sends)
    head = f"{m.title}\n" if m.title else ""
    art["title"].set_text(f"{head}t = {tau:6.2f} s    messages sent: {count}")


def _checked(path: str | Path, suffix: str, fps: float, speed: float,
             where: str) -> tuple[Path, float, float]:
    fps = float(check_real("fps", fps, low=0.0, where=where))
    speed = float(check_real("speed", speed, low=0.0, where=where))
    for name, v in (("fps", fps), ("speed", speed)):
        if not math.isfinite(v):
            raise ValidationError(name, v, "a finite number > 0", where=where)
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise ValidationError("path", str(path), f"a file name ending in {suffix}")
    if not p.parent.is_dir():
        raise ValidationError("path", str(path), f"a file in an existing folder ({p.parent} "
                              "does not exist)")
    return p, fps, speed


def _frames(motion: Motion, fps: float, speed: float, width_px: int) -> Any:
    """``(width, height)``, then the RGB frames (``(h, w, 3)`` uint8) one by one."""
    fig, ax, art = _scene(motion, width_px)
    canvas = fig.canvas
    yield tuple(int(v) for v in canvas.get_width_height())
    canvas.draw()  # the still parts once: axes, grid, waypoints, legend
    background = canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]
    for tau in motion.t[0] + frame_times(motion.duration, fps, speed):
        _draw(motion, art, float(tau), min(speed / fps, FLASH_S))
        canvas.restore_region(background)  # type: ignore[attr-defined]
        for a in art.values():
            ax.draw_artist(a)
        yield np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[:, :, :3])  # type: ignore[attr-defined]


def _temp(p: Path) -> Path:
    return p.with_name(f".{p.stem}.tmp-{os.getpid()}{p.suffix}")


def write_video(motion: Motion, *, mp4: str | Path | None = None, gif: str | Path | None = None,
                fps: float = 10.0, speed: float = 1.0, width_px: int = 0) -> list[Path]:
    """Write ``motion`` as an H.264 MP4 and/or a GIF, from the same frames (each drawn
    once), atomically (temporary names in the same folder, renamed when complete), and
    return the paths written.

    Parameters
    ----------
    motion
        What to show (:func:`motion_of_run`, :func:`motion_of_fleet`).
    mp4, gif
        The files to write (``.mp4``: through imageio-ffmpeg's bundled ffmpeg; ``.gif``:
        Pillow, one palette for all frames).
    fps
        Frames per second of video, > 0.
    speed
        Simulated seconds per second of video, > 0: the video has
        ``floor(duration fps / speed) + 1`` frames.
    width_px
        Frame width, a multiple of 16 (0: :data:`WIDTH_PX`).

    Raises
    ------
    ValidationError
        ``fps`` or ``speed`` not a positive finite number, or a path without its suffix
        or outside an existing folder.
    """
    import imageio_ffmpeg
    from PIL import Image

    targets = []
    for path, suffix in ((mp4, ".mp4"), (gif, ".gif")):
        if path is not None:
            p, fps, speed = _checked(path, suffix, fps, speed, "write_video")
            targets.append(p)
    if not targets:
        return []
    frames = _frames(motion, fps, speed, width_px)
    w, h = next(frames)
    tmps = {p.suffix.lower(): _temp(p) for p in targets}
    try:
        gen = None
        if ".mp4" in tmps:
            gen = imageio_ffmpeg.write_frames(str(tmps[".mp4"]), (w, h), fps=fps,
                                              codec="libx264", pix_fmt_out="yuv420p",
                                              macro_block_size=16, quality=7,
                                              ffmpeg_log_level="error")
            gen.send(None)
        images: list[Any] = []
        try:
            for rgb in frames:
                if gen is not None:
                    gen.send(rgb.tobytes())
                if ".gif" in tmps:  # each frame its own palette: a colour seen late stays
                    images.append(Image.fromarray(rgb).quantize(
                        colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE))
        finally:
            if gen is not None:
                gen.close()
        if images:
            images[0].save(tmps[".gif"], format="GIF", save_all=True,
                           append_images=images[1:], duration=round(1000 / fps), loop=0)
        for p in targets:
            os.replace(tmps[p.suffix.lower()], p)
    except BaseException:
        for t in tmps.values():
            t.unlink(missing_ok=True)
        raise
    return targets


def write_gif(motion: Motion, path: str | Path, *, fps: float = 10.0, speed: float = 1.0,
              width_px: int = 640) -> Path:
    """Write ``motion`` as a GIF at ``path`` (:func:`write_video`) and return the path."""
    return write_video(motion, gif=path, fps=fps, speed=speed, width_px=width_px)[0]


def write_mp4(motion: Motion, path: str | Path, *, fps: float = 10.0,
              speed: float = 1.0) -> Path:
    """Write ``motion`` as an H.264 MP4 at ``path`` (atomically: a temporary name in the
    same folder, renamed when complete) and return the path.

    Parameters
    ----------
    motion
        What to show (:func:`motion_of_run`, :func:`motion_of_fleet`).
    path
        The file to write (``.mp4``).
    fps
        Frames per second of video, > 0.
    speed
        Simulated seconds per second of video, > 0 (1: real time); the video has
        ``floor(duration fps / speed) + 1`` frames.

    Raises
    ------
    ValidationError
        ``fps`` or ``speed`` not a positive number, or ``path`` not a ``.mp4`` name in
        a writable folder.
    """
    return write_video(motion, mp4=path, fps=fps, speed=speed)[0]
