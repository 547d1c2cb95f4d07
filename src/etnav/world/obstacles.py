"""Geometric obstacles (Shapely): circles, boxes and polygons from a scenario's
``[[obstacles]]`` tables, and their rasterisation onto an occupancy grid.

An entry is one of::

    {kind = "circle",  center = [x, y], radius = r}
    {kind = "box",     min = [x0, y0], max = [x1, y1]}
    {kind = "polygon", points = [[x, y], [x, y], [x, y], ...]}

(m; an optional ``name`` names it in errors). A grid cell is occupied when its square
meets an obstacle (``shapely.intersects_xy`` on the cell centres of the obstacle grown by
half a cell diagonal: a cell touched at a corner counts).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .grid import FREE, OCCUPIED, OccupancyGrid

KINDS = ("circle", "box", "polygon")


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: its ``name`` (for messages) and its Shapely ``geometry``."""

    name: str
    geometry: Any  # shapely.Geometry (Polygon)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return tuple(self.geometry.bounds)  # type: ignore[return-value]

    def distance(self, x: float, y: float) -> float:
        """Distance (m) from a point to the obstacle (0 inside)."""
        import shapely

        return float(shapely.distance(self.geometry, shapely.Point(x, y)))


def _point(v: Any, field: str, where: str) -> tuple[float, float]:
    if not (isinstance(v, list | tuple) and len(v) == 2 and all(
            isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c)
            for c in v)):
        raise ConfigError(field, v, "[x, y], two finite numbers (m)", where=where)
    return float(v[0]), float(v[1])


def obstacle(entry: dict[str, Any], index: int = 0, where: str = "obstacles") -> Obstacle:
    """One ``[[obstacles]]`` table as an :class:`Obstacle`; a bad entry is a
    :class:`~etnav.errors.ConfigError` naming the entry and its field."""
    import shapely

    if not isinstance(entry, dict):
        raise ConfigError(f"obstacles[{index}]", entry, "a table with kind = "
                          + ", ".join(map(repr, KINDS)), where=where)
    name = entry.get("name", f"obstacles[{index}]")
    w = f"{where}: {name}"
    kind = entry.get("kind")
    allowed = {"circle": {"center", "radius"}, "box": {"min", "max"},
               "polygon": {"points"}}
    if kind not in KINDS:
        raise ConfigError("kind", kind, "one of " + ", ".join(map(repr, KINDS)), where=w)
    extra = sorted(set(entry) - allowed[kind] - {"kind", "name"})
    if extra:
        raise ConfigError(extra[0], entry[extra[0]], f"a key of a {kind}: "
                          + ", ".join(sorted(allowed[kind] | {"name"})), where=w)
    for key in sorted(allowed[kind]):
        if key not in entry:
            raise ConfigError(key, "missing", f"present in a {kind}", where=w)
    if kind == "circle":
        cx, cy = _point(entry["center"], "center", w)
        r = entry["radius"]
        if isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r) \
                or r <= 0:
            raise ConfigError("radius", r, "a finite number > 0 (m)", where=w)
        geom = shapely.Point(cx, cy).buffer(float(r), quad_segs=32)
    elif kind == "box":
        x0, y0 = _point(entry["min"], "min", w)
        x1, y1 = _point(entry["max"], "max", w)
        if not (x1 > x0 and y1 > y0):
            raise ConfigError("max", entry["max"], f"above min = {entry['min']} in x and y",
                              where=w)
        geom = shapely.box(x0, y0, x1, y1)
    else:
        pts = entry["points"]
        if not isinstance(pts, list) or len(pts) < 3:
            raise ConfigError("points", pts, "at least 3 [x, y] points", where=w)
        geom = shapely.Polygon([_point(p, f"points[{j}]", w) for j, p in enumerate(pts)])
        if not geom.is_valid or geom.area <= 0:
            raise ConfigError("points", pts, "a simple polygon of positive area "
                              f"({shapely.is_valid_reason(geom)})", where=w)
    return Obstacle(name=str(name), geometry=geom)


def obstacles(entries: Sequence[dict[str, Any]], where: str = "obstacles") -> list[Obstacle]:
    """Every ``[[obstacles]]`` table of a scenario (see :func:`obstacle`)."""
    if not isinstance(entries, list | tuple):
        raise ConfigError("obstacles", entries, "an array of tables [[obstacles]]",
                          where=where)
    return [obstacle(e, i, where) for i, e in enumerate(entries)]


def rasterize(grid: OccupancyGrid, obs: Sequence[Obstacle]) -> OccupancyGrid:
    """``grid`` with every cell that meets an obstacle marked occupied."""
    import shapely

    if not obs:
        return grid
    xy = grid.centres()
    half_diag = 0.5 * math.sqrt(2.0) * grid.resolution
    union = shapely.union_all([o.geometry for o in obs]).buffer(half_diag)
    hit = shapely.intersects_xy(union, xy[..., 0], xy[..., 1])
    state = np.where(hit, OCCUPIED, grid.state).astype(np.int8)
    return OccupancyGrid(state=state, resolution=grid.resolution, origin=grid.origin,
                         source=grid.source)


def empty_grid(bounds: tuple[float, float, float, float], resolution: float) -> OccupancyGrid:
    """A free grid covering ``(xmin, ymin, xmax, ymax)`` (m) at ``resolution`` (m)."""
    x0, y0, x1, y1 = bounds
    cols = max(1, math.ceil((x1 - x0) / resolution - 1e-9))
    rows = max(1, math.ceil((y1 - y0) / resolution - 1e-9))
    return OccupancyGrid(state=np.full((rows, cols), FREE, np.int8), resolution=resolution,
                         origin=(x0, y0, 0.0))


def find_obstacle(obs: Sequence[Obstacle], x: float, y: float, within: float) -> str | None:
    """The name of the first obstacle within ``within`` m of ``(x, y)``, or None."""
    for o in obs:
        if o.distance(x, y) <= within:
            return o.name
    return None
