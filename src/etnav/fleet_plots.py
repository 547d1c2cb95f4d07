"""Plots of fleet runs and robustness sweeps, and the fleet animation.

Plot functions take results and return a Matplotlib figure (Agg backend); nothing is
computed here beyond selecting what to draw. :func:`animate` writes a GIF with
Matplotlib's Pillow writer, and an MP4 too where ffmpeg exists.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure

from .errors import ValidationError
from .fleet import FleetResult

__all__ = ["animate", "plot_channel", "plot_paths", "plot_robustness"]


def _need_positions(result: FleetResult) -> np.ndarray:
    if result.positions is None:
        raise ValidationError("record", False, "True: run with record=True to plot paths")
    return result.positions


def plot_paths(result: FleetResult, *, max_robots: int = 200) -> Figure:
    """Paths of (up to ``max_robots``) robots with their waypoints; crosses mark the
    ticks where the watchdog held a robot stopped."""
    pos = _need_positions(result)
    fig, ax = plt.subplots(figsize=(7, 6))
    n = min(len(result), max_robots)
    cmap = plt.get_cmap("tab20")
    for i in range(n):
        col = cmap(i % 20)
        ax.plot(pos[i, :, 0], pos[i, :, 1], lw=0.8, color=col)
        m = int(result.n_waypoints[i])
        ax.plot(result.waypoints[i, :m, 0], result.waypoints[i, :m, 1], "o", ms=3, mfc="none",
                color=col)
        if result.flags is not None:
            st = (result.flags[i] & 1).astype(bool)
            ax.plot(pos[i, st, 0], pos[i, st, 1], "x", ms=3, color="k")
    ax.plot(result.x0[:n, 0], result.x0[:n, 1], "k^", ms=4, label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{result.trigger}: {int(result.completed.sum())}/{len(result)} missions "
                 "completed (x: watchdog stop)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def plot_channel(result: FleetResult, baseline: FleetResult | None = None) -> Figure:
    """Downlink commands per tick over time (and the baseline's), and messages per robot."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for res, style in ((result, "-"), (baseline, "--")):
        if res is None:
            continue
        t = np.arange(res.channel.shape[0]) * res.h
        a1.plot(t, res.channel[:, 1], style, lw=0.8, label=f"{res.trigger} sent")
        if res.capacity is not None:
            a1.plot(t, res.channel[:, 2], ":", lw=0.8, label=f"{res.trigger} queued")
        a2.hist(res.n_messages, bins=30, histtype="step", label=res.trigger)
    if result.capacity is not None:
        a1.axhline(result.capacity, color="r", lw=0.8, label="capacity")
    a1.set_xlabel("t (s)")
    a1.set_ylabel("commands per tick")
    a1.legend(fontsize=8)
    a2.set_xlabel("messages per robot")
    a2.set_ylabel("robots")
    a2.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_robustness(df: Any) -> Figure:
    """Completion time and messages against the loss rate, one line per delay, periodic
    (dashed) and event-triggered (solid) side by side. ``df`` is the DataFrame of
    :func:`etnav.robustness.robustness_sweep`."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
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
    axes[1].set_ylabel("messages per robot per second")
    axes[2].set_ylabel("missions completed (fraction)")
    for a in axes:
        a.set_xlabel("loss rate (bursty, both links)")
    axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def animate(result: FleetResult, path: str | Path, *, fps: int = 10,
            max_frames: int = 150, mp4: bool = True) -> list[Path]:
    """Write the fleet's motion as a GIF at ``path`` (Pillow writer) and, where ffmpeg
    exists and ``mp4``, an MP4 beside it. Returns the files written."""
    pos = _need_positions(result)
    path = Path(path)
    k = pos.shape[1]
    step = max(1, int(np.ceil(k / max_frames)))
    frames = list(range(0, k, step))
    fig, ax = plt.subplots(figsize=(6, 5))
    n = len(result)
    for i in range(min(n, 200)):
        m = int(result.n_waypoints[i])
        ax.plot(result.waypoints[i, :m, 0], result.waypoints[i, :m, 1], ".", ms=2, color="0.7")
    lo = np.nanmin(pos[:, :, :2], axis=(0, 1)) - 1.0
    hi = np.nanmax(pos[:, :, :2], axis=(0, 1)) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    sc = ax.scatter(pos[:, 0, 0], pos[:, 0, 1], s=8 if n > 100 else 20)
    title = ax.set_title("")

    def update(f: int) -> Any:
        sc.set_offsets(pos[:, f, :2])
        cols = np.where((result.flags[:, f] & 1).astype(bool), "red",
                        np.where((result.flags[:, f] & 4).astype(bool), "green", "tab:blue")) \
            if result.flags is not None else "tab:blue"
        sc.set_color(cols)  # type: ignore[arg-type]
        title.set_text(f"t = {f * result.h:5.1f} s   (red: watchdog stop, green: done)")
        return sc, title

    anim = animation.FuncAnimation(fig, update, frames=frames, blit=False)
    written = []
    anim.save(str(path), writer=animation.PillowWriter(fps=fps))
    written.append(path)
    if mp4 and shutil.which("ffmpeg"):
        p2 = path.with_suffix(".mp4")
        anim.save(str(p2), writer=animation.FFMpegWriter(fps=fps))
        written.append(p2)
    plt.close(fig)
    return written
