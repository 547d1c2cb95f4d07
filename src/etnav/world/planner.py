"""The global planner: a collision-free path on the inflated grid, turned into the
paper's waypoints.

1. The search: scikit-image's minimum-cost-path search (``skimage.graph.MCP_Geometric``,
   Dijkstra on the 8-connected grid, diagonal steps weighted by their length) over the
   cells whose clearance is at least ``radius + corridor`` plus one cell (the slack that
   lets straight segments through them keep ``radius + corridor``); where that cuts the
   start off from the goal (a narrow door), without the slack, then with ``radius``
   alone, and :attr:`Plan.corridor` says the corridor was not kept. A try whose start
   and goal lie in different 8-connected regions of those cells (``scipy.ndimage.label``)
   is skipped without a search.
2. The waypoints: line-of-sight pruning of the cell path. From each kept point the next
   one is the farthest path point whose straight segment keeps the same clearance at
   every point (checked every half cell against the grid's distance field, a lower
   bound: :meth:`OccupancyGrid.clearance_at`). The corridor is room for how far law (5)
   bows out of a segment after a turn (:mod:`etnav.world.corridor`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from .corridor import DEFAULT_CORRIDOR
from .grid import OccupancyGrid
from .obstacles import Obstacle, find_obstacle

F = NDArray[np.float64]
#: The search's moves: the 8 neighbours of a cell (``scipy.ndimage.label``'s structure).
_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned path.

    Attributes
    ----------
    waypoints : (K, 2) array
        The waypoints (m), the goal last, the start not included.
    path : (M, 2) array
        The search's cell path (m), from the start to the goal.
    length : float
        Length of the polyline start -> waypoints, m.
    clearance : float
        Lower bound on the polyline's distance to any blocked cell, m.
    radius, corridor : float
        The footprint radius and the corridor kept (m); ``corridor`` is 0 where only
        ``radius`` could be kept.
    """

    start: tuple[float, float]
    waypoints: F
    path: F
    length: float
    clearance: float
    radius: float
    corridor: float

    def to_dict(self) -> dict[str, Any]:
        return {"start": list(self.start), "waypoints": self.waypoints.tolist(),
                "length_m": self.length, "clearance_m": self.clearance,
                "radius_m": self.radius, "corridor_m": self.corridor,
                "path_cells": len(self.path)}


def _xy(field: str, v: Any) -> tuple[float, float]:
    a = np.asarray(v, dtype=np.float64) if not isinstance(v, str) else np.array([np.nan])
    if a.shape != (2,) or not np.isfinite(a).all():
        raise ValidationError(field, v, "[x, y], two finite numbers (m)")
    return float(a[0]), float(a[1])


def _positive(field: str, v: float, zero_ok: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
            or v < 0 or (v == 0 and not zero_ok):
        raise ValidationError(field, v, f"a finite number {'>=' if zero_ok else '>'} 0 (m)")
    return float(v)


def segment_clearance(grid: OccupancyGrid, a: Any, b: Any, unknown_blocks: bool = True
                      ) -> float:
    """Lower bound (m) on the distance of the segment ``a -> b`` to any blocked cell,
    checked every half cell; ``-inf`` where it leaves the map."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    n = max(2, math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * grid.resolution)) + 1)
    t = np.linspace(0.0, 1.0, n)
    # grid.clearance_at, written out: the planner's line-of-sight pruning calls this
    # thousands of times per plan
    co, so = math.cos(grid.origin[2]), math.sin(grid.origin[2])
    px = (a[0] + t * (b[0] - a[0])) - grid.origin[0]  # in clearance_at's order
    py = (a[1] + t * (b[1] - a[1])) - grid.origin[1]
    r = np.floor((-so * px + co * py) / grid.resolution)
    c = np.floor((co * px + so * py) / grid.resolution)
    h, w = grid.shape
    if r.min() < 0 or c.min() < 0 or r.max() >= h or c.max() >= w:
        return -math.inf
    return float(grid.clearance(unknown_blocks)[r.astype(np.intp), c.astype(np.intp)].min())


def farthest_in_sight(grid: OccupancyGrid, path: F, i: int, need: float,
                      unknown_blocks: bool = True, batch: int = 64) -> int:
    """The largest ``j > i + 1`` whose segment ``path[i] -> path[j]`` keeps
    :func:`segment_clearance` ``>= need`` (m), else ``i + 1``: the same samples and the
    same arithmetic as that function, for ``batch`` candidates at a time (from the far
    end) in one array pass instead of a call per candidate."""
    a = path[i]
    res = grid.resolution
    co, so = math.cos(grid.origin[2]), math.sin(grid.origin[2])
    h, w = grid.shape
    clear = grid.clearance(unknown_blocks)
    for top in range(len(path) - 1, i + 1, -batch):
        js = np.arange(top, max(i + 1, top - batch), -1)
        b = path[js]
        # sample counts as segment_clearance's (math.hypot, not np.hypot: the same bits)
        n = np.array([max(2, math.ceil(math.hypot(bx - a[0], by - a[1]) / (0.5 * res)) + 1)
                      for bx, by in b], dtype=np.intp)
        seg = np.repeat(np.arange(len(js)), n)
        start = np.cumsum(n) - n
        k = np.arange(int(n.sum())) - start[seg]
        t = k * (1.0 / (n - 1))[seg]  # np.linspace(0, 1, n): k * step, the end exact
        t[start + n - 1] = 1.0
        dx, dy = b[:, 0] - a[0], b[:, 1] - a[1]
        px = (a[0] + t * dx[seg]) - grid.origin[0]
        py = (a[1] + t * dy[seg]) - grid.origin[1]
        r = np.floor((-so * px + co * py) / res)
        c = np.floor((co * px + so * py) / res)
        off = (r < 0) | (c < 0) | (r >= h) | (c >= w)
        v = clear[np.clip(r, 0, h - 1).astype(np.intp), np.clip(c, 0, w - 1).astype(np.intp)]
        lo = np.minimum.reduceat(np.where(off, -np.inf, v), start)
        ok = np.flatnonzero(lo >= need)
        if len(ok):
            return int(js[ok[0]])
    return i + 1


def check_point(grid: OccupancyGrid, field: str, p: tuple[float, float], radius: float,
                 obs: Sequence[Obstacle], unknown_blocks: bool) -> None:
    """A :class:`ValidationError` for ``field`` when the point ``p`` is off the map or
    closer than ``radius`` (m) to a blocked cell (naming the obstacle of ``obs`` there)."""
    if not bool(grid.inside(np.asarray(p))):
        (x0, y0), (x1, y1) = grid.to_world([0.0, 0.0]), grid.to_world(grid.shape)
        raise ValidationError(field, list(p), f"a point on the map (x in [{min(x0, x1):g}, "
                              f"{max(x0, x1):g}], y in [{min(y0, y1):g}, {max(y0, y1):g}] m)")
    c = float(grid.clearance_at(np.asarray(p), unknown_blocks))
    if c < radius:
        near = find_obstacle(obs, p[0], p[1], radius + grid.resolution)
        what = f"obstacle {near}" if near else "an occupied or unknown map cell"
        raise ValidationError(field, list(p), f"a position at least radius = {radius:g} m "
                              f"from the obstacles ({what} is within {max(c, 0.0):.3g} m)")


def plan_path(grid: OccupancyGrid, start: Any, goal: Any, *, radius: float = 0.25,
              corridor: float = DEFAULT_CORRIDOR, obstacles: Sequence[Obstacle] = (),
              unknown_blocks: bool = True) -> Plan:
    """Plan from ``start`` to ``goal`` (``[x, y]``, m) on ``grid`` for a robot of
    footprint ``radius`` (m), keeping ``radius + corridor`` from blocked cells where the
    map allows (see module doc). ``obstacles`` only name the obstacle in errors.

    Raises
    ------
    ValidationError
        A start or goal off the map, closer than ``radius`` to a blocked cell (naming
        the obstacle where one is given), or a goal not reachable from the start.
    """
    from scipy.ndimage import label
    from skimage.graph import MCP_Geometric

    radius = _positive("radius", radius)
    corridor = _positive("corridor", corridor, zero_ok=True)
    s, g = _xy("start", start), _xy("goal", goal)
    for field, p in (("start", s), ("goal", g)):
        check_point(grid, field, p, radius, obstacles, unknown_blocks)
    clear = grid.clearance(unknown_blocks)
    rc_s, rc_g = grid.cell(s), grid.cell(g)
    cells = None
    for keep, slack in (((corridor, grid.resolution), (corridor, 0.0), (0.0, 0.0))
                        if corridor > 0 else ((0.0, grid.resolution), (0.0, 0.0))):
        # a cell more than the clearance needs first: the path's segments then keep it
        need = radius + keep
        free = clear >= need + slack
        free[rc_s] = free[rc_g] = True  # checked above against radius
        # the search only where the goal is reachable: scipy's labelling of the free
        # cells (8-connected, as the search's moves) costs a fraction of a search
        # that fails, which explores all it can reach
        lab, _ = label(free, structure=_EIGHT)
        if lab[rc_s] != lab[rc_g]:
            continue
        costs = np.where(free, 1.0, np.inf)
        mcp = MCP_Geometric(costs, sampling=(grid.resolution, grid.resolution))
        cum, _ = mcp.find_costs([rc_s], [rc_g])
        if np.isfinite(cum[rc_g]):
            cells = np.asarray(mcp.traceback(rc_g), dtype=np.float64)
            break
    if cells is None:
        raise ValidationError("goal", list(g), f"a position reachable from start = {list(s)} "
                              f"with clearance radius = {radius:g} m on the map")
    path = grid.to_world(cells + 0.5)
    path[0], path[-1] = s, g
    kept = [0]
    i = 0
    while i < len(path) - 1:  # the farthest path point in sight, to the goal
        i = farthest_in_sight(grid, path, i, need, unknown_blocks)
        kept.append(i)
    pts = path[kept]
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    clearance = min(segment_clearance(grid, a, b, unknown_blocks)
                    for a, b in itertools.pairwise(pts)) if len(pts) > 1 else \
        float(grid.clearance_at(np.asarray(s), unknown_blocks))
    return Plan(start=s, waypoints=pts[1:], path=path, length=length, clearance=clearance,
                radius=radius, corridor=keep)
