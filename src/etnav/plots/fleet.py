"""Plots of fleet runs and robustness sweeps, and the fleet animation.

Plot functions take results and return a Matplotlib figure (Agg backend); nothing is
computed here beyond selecting what to draw. :func:`animate` writes a GIF (Pillow) and
an MP4 (the ffmpeg of imageio-ffmpeg) with the frames of :mod:`etnav.plots.animate`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ..engine.fleet_state import C_QUEUED, C_SENT
from ..errors import ValidationError
from ..fleet.result import TickFlag
from ..fleet.simulate import FleetResult
from .style import PALETTE

__all__ = ["TRIGGER_STYLES", "animate", "plot_channel", "plot_paths", "plot_robustness"]

#: Line style of each trigger in :func:`plot_robustness`.
TRIGGER_STYLES = {"periodic": "--", "event": "-"}


def _need_positions(result: FleetResult) -> np.ndarray:
    if result.positions is None:
        raise ValidationError("record", False, "True: run with record=True to plot paths")
    return result.positions


def _fleet_figsize(lo: np.ndarray, hi: np.ndarray, width: float = 8.0) -> tuple[float, float]:
    """A figure size that fits the fleet's extent (axes ``width - 2.6`` in wide, beside
    a legend; a 160 x 25 m floor is wide and flat)."""
    w, h = max(hi[0] - lo[0], 1e-9), max(hi[1] - lo[1], 1e-9)
    return width, float(np.clip((width - 2.6) * h / w + 1.3, 3.0, 9.0))


def plot_paths(result: FleetResult, *, max_robots: int | None = None,
               world: Any = None) -> Figure:
    """Paths of the robots with their waypoints; small light crosses mark the ticks
    where the watchdog held a robot stopped (the legend counts them).

    Every robot is drawn unless ``max_robots`` is given; then the first ``max_robots``
    are, and the title says how many of how many. With the scenario's ``world``
    (:class:`etnav.fleet.world.World`) the map is drawn under the paths (occupied cells
    black, unknown grey) and each robot's end as a disc of its footprint; with
    :attr:`FleetResult.contacts`, red filled X marks show where colliding pairs first met.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Circle

    pos = _need_positions(result)
    n_all = len(result)
    n = n_all if max_robots is None else min(n_all, int(max_robots))
    lo = np.nanmin(pos[:n, :, :2], axis=(0, 1))
    hi = np.nanmax(pos[:n, :, :2], axis=(0, 1))
    if world is not None:
        g = world.grid
        (x0, y0), (x1, y1) = g.to_world([0.0, 0.0]), g.to_world(g.shape)
        lo, hi = np.minimum(lo, [x0, y0]), np.maximum(hi, [x1, y1])
    fig, ax = plt.subplots(figsize=_fleet_figsize(lo, hi), layout="constrained")
    if world is not None:
        img = np.where(g.state == 100, 2, np.where(g.state < 0, 1, 0))
        ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest",
                  cmap=ListedColormap(["white", "0.8", "0.15"]), vmin=0, vmax=2, zorder=0)
        for i in range(n):
            f = pos[i, np.isfinite(pos[i, :, 0])]
            if len(f):
                ax.add_patch(Circle((f[-1, 0], f[-1, 1]), float(world.footprint[i]),
                                    fill=False, lw=0.6, color="0.3", zorder=3))
        ax.plot([], [], "o", ms=6, mfc="none", color="0.3", label="footprint at the end")
    cmap = plt.get_cmap("tab20")
    lw, ms = (0.8, 3.0) if n <= 100 else (0.4, 1.5)
    for i in range(n):
        col = cmap(i % 20)
        ax.plot(pos[i, :, 0], pos[i, :, 1], lw=lw, color=col)
        m = int(result.n_waypoints[i])
        ax.plot(result.waypoints[i, :m, 0], result.waypoints[i, :m, 1], "o", ms=ms,
                mfc="none", color=col)
    stopped = 0
    if result.flags is not None:  # small and light: the paths stay readable under them
        st = (result.flags[:n] & TickFlag.WATCHDOG).astype(bool)
        stopped = int(np.count_nonzero(st))
        ax.plot(pos[:n, :, 0][st], pos[:n, :, 1][st], "x", ms=0.6 * ms, color="0.45",
                alpha=0.5, mew=0.5, zorder=1)
    ct = result.contacts
    if ct is not None and len(ct.pairs):
        i, j = ct.pairs[:, 0], ct.pairs[:, 1]
        keep = (i < n) & (j < n)
        mid = 0.5 * (pos[i[keep], ct.first_tick[keep], :2] + pos[j[keep], ct.first_tick[keep], :2])
        # a filled X: the small thin crosses are the watchdog stops
        ax.plot(mid[:, 0], mid[:, 1], "X", ms=ms + 3, color="tab:red", mew=0.0, zorder=4,
                alpha=0.8, label=f"collision ({len(ct.pairs)} pairs)")
    ax.plot(result.x0[:n, 0], result.x0[:n, 1], "k^", ms=ms + 1, label="start")
    ax.plot([], [], "o", ms=3, mfc="none", color="0.4", label="waypoint")
    if result.flags is not None:
        ax.plot([], [], "x", ms=3, color="0.45", mew=0.8,
                label=f"watchdog stop (ticks: {stopped})")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    drawn = "all drawn" if n == n_all else f"{n} of {n_all} drawn"
    ax.set_title(f"{result.trigger}: {int(result.completed.sum())}/{n_all} missions "
                 f"completed ({drawn})", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    return fig


def plot_channel(result: FleetResult, baseline: FleetResult | None = None) -> Figure:
    """Downlink commands per tick over time (and the baseline's), and messages per robot."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for res, style in ((result, "-"), (baseline, "--")):
        if res is None:
            continue
        t = np.arange(res.channel.shape[0]) * res.h
        a1.plot(t, res.channel[:, C_SENT], style, lw=0.8, label=f"{res.trigger} sent")
        if res.capacity is not None:
            a1.plot(t, res.channel[:, C_QUEUED], ":", lw=0.8, label=f"{res.trigger} queued")
        a2.hist(res.n_messages, bins=30, histtype="step", label=res.trigger)
    if result.capacity is not None:
        a1.axhline(result.capacity, color="r", lw=0.8, label="capacity")
    a1.set_xlabel("t (s)")
    a1.set_ylabel(f"commands per tick ({1.0 / result.h:g} ticks/s)")
    a1.set_title("downlink load", fontsize=10)
    a1.legend(fontsize=8)
    a2.set_xlabel("messages per robot (whole mission)")
    a2.set_ylabel("robots")
    a2.set_title("messages per robot", fontsize=10)
    for a in (a1, a2):  # counts of commands and of robots: whole numbers only
        a.yaxis.set_major_locator(MaxNLocator(integer=True))
    a2.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_robustness(df: Any) -> Figure:
    """Completion time and messages against the loss rate, one line per delay, periodic
    (dashed) and event-triggered (solid) side by side. ``df`` is the DataFrame of
    :func:`etnav.study.robustness.robustness_sweep`. The completed fraction is drawn on a
    fixed ``[0, 1]`` axis, so "all completed" reads as full and not as noise."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.9))
    delays = sorted(df["delay"].unique())
    colour = {d: PALETTE[j % len(PALETTE)] for j, d in enumerate(delays)}
    for trig, style in TRIGGER_STYLES.items():
        sub = df[df["trigger"] == trig]
        for d in delays:
            s = sub[sub["delay"] == d].sort_values("loss")
            kw = {"ls": style, "marker": "o", "ms": 3, "color": colour[d], "lw": 1.4}
            axes[0].plot(s["loss"], s["time_s"], **kw)
            axes[1].plot(s["loss"], s["messages_per_robot_s"], **kw)
            axes[2].plot(s["loss"], s["completed"] / s["robots"], **kw)
    axes[0].set_ylabel("fleet completion time (s)")
    axes[1].set_ylabel("messages per robot per second (1/s)")
    axes[2].set_ylabel("missions completed (fraction)")
    axes[2].set_ylim(0.0, 1.05)
    for a in axes:
        a.set_xlabel("loss rate (bursty, both links)")
        a.grid(alpha=0.3)
    axes[0].set_ylim(bottom=0.0)
    axes[1].set_ylim(bottom=0.0)
    # two keys, each drawn as the lines are: colour = delay, line style = trigger (long
    # handles, so that a dashed line shows its dashes)
    by_delay = [Line2D([], [], color=colour[d], lw=1.4, marker="o", ms=3,
                       label=f"{d * 1000:.0f} ms") for d in delays]
    by_trigger = [Line2D([], [], color="0.2", lw=1.4, ls=style, label=trig)
                  for trig, style in TRIGGER_STYLES.items() if (df["trigger"] == trig).any()]
    fig.legend(handles=[*by_delay, *by_trigger], loc="lower center", fontsize=8,
               ncol=len(by_delay) + len(by_trigger), handlelength=4.0, frameon=False,
               title="colour: network delay, each way; line style: trigger", title_fontsize=8)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


def animate(result: FleetResult, path: str | Path, *, fps: float = 10.0,
            max_frames: int = 150, mp4: bool = True, speed: float | None = None,
            width_px: int = 640, world: Any = None) -> list[Path]:
    """Write the fleet's motion as a GIF at ``path`` and, with ``mp4``, an MP4 beside it
    (imageio-ffmpeg's bundled ffmpeg), from the same frames. Returns the files written.

    The frames are those of :mod:`etnav.plots.animate`: axes in metres, the simulated
    time and the messages sent in the title, each robot as a dot with an arrow along its
    heading (blue moving, red held by the watchdog, green done) and its last few seconds
    as a trail; with the scenario's ``world``, the map under them and each robot's
    footprint as a disc. The animation plays ``speed`` times faster than real time; by default
    (``None``) as fast as fits ``max_frames`` frames, and never slower than real time.
    Each file is written under a temporary name in the same folder and renamed into
    place, so an interrupted run leaves no truncated animation behind.
    """
    from .animate import motion_of_fleet, write_video

    _need_positions(result)
    path = Path(path)
    motion = motion_of_fleet(result, title=f"{result.trigger}, {len(result)} robots",
                             world=world)
    if speed is None:
        speed = max(1.0, motion.duration * float(fps) / max(1, int(max_frames) - 1))
    return write_video(motion, gif=path, mp4=path.with_suffix(".mp4") if mp4 else None,
                       fps=fps, speed=speed, width_px=width_px)
