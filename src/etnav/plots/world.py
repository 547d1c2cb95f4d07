"""The map and a planned path: occupied and unknown cells, the obstacles' outlines, the
cell path, the waypoints and the robot's footprint at the start and the goal."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle

from ..world.grid import OCCUPIED, UNKNOWN, OccupancyGrid
from ..world.obstacles import Obstacle
from ..world.planner import Plan

__all__ = ["plot_plan"]


def plot_plan(grid: OccupancyGrid, plan: Plan, obstacles: Sequence[Obstacle] = (),
              title: str | None = None) -> Any:
    """The map (free white, unknown grey, occupied black; axes in m), the search's cell
    path, the waypoints numbered in order and the footprint (radius) at both ends."""
    img = np.zeros(grid.shape)
    img[grid.state == UNKNOWN] = 1
    img[grid.state == OCCUPIED] = 2
    (x0, y0), (x1, y1) = grid.to_world([0.0, 0.0]), grid.to_world(grid.shape)
    w, h = grid.size_m
    fig, ax = plt.subplots(figsize=(min(12.0, max(5.0, 0.6 * w + 2)),
                                    min(10.0, max(4.0, 0.6 * h + 1.5))), layout="constrained")
    ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest",
              cmap=ListedColormap(["white", "0.75", "black"]), vmin=0, vmax=2)
    for o in obstacles:
        xs, ys = o.geometry.exterior.xy
        ax.plot(xs, ys, color="tab:red", lw=1.0)
    ax.plot(plan.path[:, 0], plan.path[:, 1], color="0.55", lw=1.0, ls=":",
            label="grid path")
    pts = np.vstack([plan.start, plan.waypoints])
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="tab:blue", ms=4, lw=1.6,
            label=f"waypoints ({len(plan.waypoints)})")
    for k, (x, y) in enumerate(plan.waypoints, start=1):
        ax.annotate(str(k), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8,
                    color="tab:blue")
    for (x, y), name in ((plan.start, "start"), (plan.waypoints[-1], "goal")):
        ax.add_patch(Circle((x, y), plan.radius, fill=False, color="tab:green", lw=1.2))
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(0, -18), fontsize=8,
                    color="tab:green", ha="center")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    ax.set_title(title or f"plan: {plan.length:.2f} m, clearance >= {plan.clearance:.2f} m "
                 f"(radius {plan.radius:g} m, corridor {plan.corridor:g} m)", fontsize=10)
    return fig
