"""Plots of fleet runs and robustness sweeps, and the fleet animation.

Plot functions take results and return a Matplotlib figure (Agg backend); nothing is
computed here beyond selecting what to draw. :func:`animate` writes a GIF with
Matplotlib's Pillow writer, and an MP4 too where ffmpeg exists.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..engine.fleet_state import C_QUEUED, C_SENT
from ..errors import ValidationError
from ..fleet.result import TickFlag
from ..fleet.simulate import FleetResult

__all__ = ["animate", "plot_channel", "plot_paths", "plot_robustness"]


def _need_positions(result: FleetResult) -> np.ndarray:
    if result.positions is None:
        raise ValidationError("record", False, "True: run with record=True to plot paths")
    return result.positions


def _fleet_figsize(lo: np.ndarray, hi: np.ndarray, width: float = 8.0) -> tuple[float, float]:
    """A figure size that fits the fleet's extent (axes ``width - 2.6`` in wide, beside
    a legend; a 160 x 25 m floor is wide and flat)."""
    w, h = max(hi[0] - lo[0], 1e-9), max(hi[1] - lo[1], 1e-9)
    return width, float(np.clip((width - 2.6) * h / w + 1.3, 3.0, 9.0))


def plot_paths(result: FleetResult, *, max_robots: int | None = None) -> Figure:
    """Paths of the robots with their waypoints; crosses mark the ticks where the
    watchdog held a robot stopped.

    Every robot is drawn unless ``max_robots`` is given; then the first ``max_robots``
    are, and the title says how many of how many.
    """
    pos = _need_positions(result)
    n_all = len(result)
    n = n_all if max_robots is None else min(n_all, int(max_robots))
    lo = np.nanmin(pos[:n, :, :2], axis=(0, 1))
    hi = np.nanmax(pos[:n, :, :2], axis=(0, 1))
    fig, ax = plt.subplots(figsize=_fleet_figsize(lo, hi), layout="constrained")
    cmap = plt.get_cmap("tab20")
    lw, ms = (0.8, 3.0) if n <= 100 else (0.4, 1.5)
    for i in range(n):
        col = cmap(i % 20)
        ax.plot(pos[i, :, 0], pos[i, :, 1], lw=lw, color=col)
        m = int(result.n_waypoints[i])
        ax.plot(result.waypoints[i, :m, 0], result.waypoints[i, :m, 1], "o", ms=ms,
                mfc="none", color=col)
        if result.flags is not None:
            st = (result.flags[i] & TickFlag.WATCHDOG).astype(bool)
            ax.plot(pos[i, st, 0], pos[i, st, 1], "x", ms=ms, color="k", lw=0.5)
    ax.plot(result.x0[:n, 0], result.x0[:n, 1], "k^", ms=ms + 1, label="start")
    ax.plot([], [], "o", ms=3, mfc="none", color="0.4", label="waypoint")
    if result.flags is not None:
        ax.plot([], [], "x", ms=3, color="k", label="watchdog stop (per tick)")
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
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.3))
    delays = sorted(df["delay"].unique())
    cmap = plt.get_cmap("viridis")
    for trig, style in (("periodic", "--"), ("event", "-")):
        sub = df[df["trigger"] == trig]
        for j, d in enumerate(delays):
            s = sub[sub["delay"] == d].sort_values("loss")
            col = cmap(j / max(1, len(delays) - 1))
            lab = f"{trig}, {d * 1000:.0f} ms"
            axes[0].plot(s["loss"], s["time_s"], style, marker="o", ms=3, color=col, label=lab)
            axes[1].plot(s["loss"], s["messages_per_robot_s"], style, marker="o", ms=3,
                         color=col, label=lab)
            axes[2].plot(s["loss"], s["completed"] / s["robots"], style, marker="o", ms=3,
                         color=col, label=lab)
    axes[0].set_ylabel("fleet completion time (s)")
    axes[1].set_ylabel("messages per robot per second (1/s)")
    axes[2].set_ylabel("missions completed (fraction)")
    axes[2].set_ylim(0.0, 1.05)
    for a in axes:
        a.set_xlabel("loss rate (bursty, both links)")
    axes[0].set_ylim(bottom=0.0)
    axes[1].set_ylim(bottom=0.0)
    axes[1].legend(fontsize=7, ncol=2, title="trigger, delay each way", title_fontsize=7)
    fig.tight_layout()
    return fig


#: Seconds of past path drawn behind each robot in :func:`animate`.
TRAIL_S = 3.0


def animate(result: FleetResult, path: str | Path, *, fps: int = 10,
            max_frames: int = 150, mp4: bool = True) -> list[Path]:
    """Write the fleet's motion as a GIF at ``path`` (Pillow writer) and, where ffmpeg
    exists and ``mp4``, an MP4 beside it. Returns the files written.

    Axes in metres, the simulated time in the title, each robot's last
    :data:`TRAIL_S` seconds as a trail. Each file is written under a temporary name in
    the same folder and renamed into place, so an interrupted run leaves no truncated
    animation behind (and an older one untouched).
    """
    pos = _need_positions(result)
    path = Path(path)
    k = pos.shape[1]
    step = max(1, int(np.ceil(k / max_frames)))
    frames = list(range(0, k, step))
    lo = np.nanmin(pos[:, :, :2], axis=(0, 1)) - 1.0
    hi = np.nanmax(pos[:, :, :2], axis=(0, 1)) + 1.0
    fig, ax = plt.subplots(figsize=_fleet_figsize(lo, hi, 7.0), layout="constrained")
    n = len(result)
    for i in range(n):
        m = int(result.n_waypoints[i])
        ax.plot(result.waypoints[i, :m, 0], result.waypoints[i, :m, 1], ".", ms=2, color="0.7")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    trail_ticks = max(1, round(TRAIL_S / result.h))
    trails = LineCollection([], lw=0.6, colors="tab:blue", alpha=0.45)
    ax.add_collection(trails)
    sc = ax.scatter(pos[:, 0, 0], pos[:, 0, 1], s=8 if n > 100 else 20, zorder=3)
    for col, lab in (("tab:blue", "moving"), ("red", "watchdog stop"), ("green", "done")):
        ax.scatter([], [], s=12, color=col, label=lab)
    ax.plot([], [], ".", ms=4, color="0.7", label="waypoint")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0)
    def stamp(f: int) -> str:
        return (f"{result.trigger}, {n} robots:  t = {f * result.h:5.1f} s  "
                f"(trails: last {TRAIL_S:g} s)")

    title = ax.set_title(stamp(frames[-1]), fontsize=9)  # the layout leaves room for it
    fig.canvas.draw()  # lay out once, then keep it: frames must not jump
    fig.set_layout_engine("none")

    def update(f: int) -> Any:
        sc.set_offsets(pos[:, f, :2])
        if result.flags is None:
            cols: Any = "tab:blue"
        else:
            fl = result.flags[:, f]
            cols = np.where((fl & TickFlag.WATCHDOG).astype(bool), "red",
                            np.where((fl & TickFlag.RETIRED).astype(bool), "green", "tab:blue"))
        sc.set_color(cols)
        trails.set_segments(list(pos[:, max(0, f - trail_ticks):f + 1, :2]))
        title.set_text(stamp(f))
        return sc, trails, title

    anim = animation.FuncAnimation(fig, update, frames=frames, blit=False)
    written = []
    try:
        _save_atomic(anim, path, animation.PillowWriter(fps=fps))
        written.append(path)
        if mp4 and shutil.which("ffmpeg"):
            p2 = path.with_suffix(".mp4")
            _save_atomic(anim, p2, animation.FFMpegWriter(fps=fps))
            written.append(p2)
    finally:
        plt.close(fig)
    return written


def _save_atomic(anim: animation.FuncAnimation, path: Path, writer: Any) -> None:
    """``anim.save`` to a temporary name beside ``path`` (same suffix: the writers pick
    the format from it), then ``os.replace``; the temporary file is removed on failure."""
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    try:
        anim.save(str(tmp), writer=writer)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
