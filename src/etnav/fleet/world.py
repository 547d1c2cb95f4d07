"""A scenario's world: its ``[map]`` table and ``[[obstacles]]``, every robot's
footprint, the checks of starts and waypoints against it, and the planned missions of
robots that give ``goals`` instead of ``waypoints``.

``[map]`` keys (all optional; a world exists when ``[map]`` or ``[[obstacles]]`` does):

- ``file``: a ``map_server`` YAML file (relative to the scenario) or a built-in map;
  without one, a free grid over ``bounds = [xmin, ymin, xmax, ymax]`` (m; default: the
  starts, waypoints, goals and obstacles with 2 m around them) at ``resolution``
  (m, default 0.05);
- ``radius``: every robot's footprint radius (m, default 0.25), unless a robot gives its
  own ``footprint``;
- ``corridor``: room the planner keeps beside its segments (m, default
  :data:`FLEET_CORRIDOR`: law (5)'s lateral deviation plus ``pass_radius``);
- ``pass_radius``: radius of the planned pass-through waypoints (m, default 0.1).

The obstacles are drawn into the map (:func:`etnav.world.rasterize`). A robot's
``goals`` are planned leg by leg from its start (:func:`etnav.world.plan_path`); its
goals but the last are pass-through, the last a stop. Explicit ``waypoints`` are checked
as they are: each on the map, ``footprint`` clear of the obstacles, reachable from the
one before. Starts must not overlap (footprints). Every failure is a
:class:`~etnav.errors.ConfigError` naming the robot, the point and the obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, ValidationError
from ..world import (
    DEFAULT_CORRIDOR,
    Obstacle,
    OccupancyGrid,
    empty_grid,
    load_map,
    obstacles,
    plan_path,
    rasterize,
)
from .missions import Mission

MAP_KEYS = {"file", "bounds", "resolution", "radius", "corridor", "pass_radius"}

#: Planned pass-through waypoints' radius, m: the robot switches legs within it, so its
#: path may leave the planned segment by that much more than law (5)'s deviation.
PASS_RADIUS = 0.1
#: The fleet planner's corridor, m: law (5)'s lateral deviation after a turn
#: (:data:`etnav.world.DEFAULT_CORRIDOR`) plus :data:`PASS_RADIUS`.
FLEET_CORRIDOR = DEFAULT_CORRIDOR + PASS_RADIUS


@dataclass(frozen=True, eq=False)
class World:
    """The map with the obstacles drawn in, the obstacles, each robot's footprint
    radius (m) and the planner's corridor and pass radius (m)."""

    grid: OccupancyGrid
    obstacles: tuple[Obstacle, ...]
    footprint: np.ndarray
    corridor: float
    pass_radius: float
    radius: float = 0.25  # the footprint of robots that give none (a [grid]'s)


def _num(where: str, t: dict[str, Any], key: str, default: float, low: float,
         open_low: bool = True) -> float:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
            or v < low or (open_low and v == low):
        raise ConfigError(f"map.{key}", v, f"a finite number {'>' if open_low else '>='} "
                          f"{low:g} (m)", where=where)
    return float(v)


def _extent(robots: list[dict[str, Any]], obs: list[Obstacle]) -> tuple[float, ...]:
    pts = []
    for r in robots:
        for key in ("pose", "waypoints", "goals"):
            v = r.get(key)
            if key == "pose" and isinstance(v, list) and len(v) == 3:
                pts.append(v[:2])
            elif isinstance(v, list):
                pts += [p for p in v if isinstance(p, list) and len(p) == 2]
    for o in obs:
        x0, y0, x1, y1 = o.bounds
        pts += [[x0, y0], [x1, y1]]
    a = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    lo, hi = a.min(axis=0) - 2.0, a.max(axis=0) + 2.0
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def parse_world(data: dict[str, Any], robots: list[dict[str, Any]], where: str
                ) -> World | None:
    """The world of a parsed scenario document, or None without ``[map]`` and
    ``[[obstacles]]`` (``robots``: its ``[[robots]]`` tables)."""
    if "map" not in data and "obstacles" not in data:
        return None
    t = data.get("map", {})
    if not isinstance(t, dict):
        raise ConfigError("map", t, "a table [map]", where=where)
    bad = sorted(set(t) - MAP_KEYS)
    if bad:
        raise ConfigError(f"map.{bad[0]}", t[bad[0]], "one of " + ", ".join(sorted(MAP_KEYS)),
                          where=where)
    obs = obstacles(data.get("obstacles", []), where=where)
    if "file" in t:
        f = t["file"]
        if not isinstance(f, str) or not f:
            raise ConfigError("map.file", f, "a map_server YAML file or a built-in map",
                              where=where)
        p = Path(f)
        rel = p if p.is_absolute() or not p.suffix else Path(where).parent / p
        grid = load_map(rel)
        for key in ("bounds", "resolution"):
            if key in t:
                raise ConfigError(f"map.{key}", t[key], "no bounds or resolution with a "
                                  "map file (the file has them)", where=where)
    else:
        res = _num(where, t, "resolution", 0.05, 0.0)
        b = t.get("bounds")
        if b is None:
            bounds = _extent(robots, obs)
        elif (isinstance(b, list) and len(b) == 4 and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in b) and b[2] > b[0] and b[3] > b[1]):
            bounds = tuple(float(v) for v in b)
        else:
            raise ConfigError("map.bounds", b, "[xmin, ymin, xmax, ymax] (m), max above min",
                              where=where)
        if (bounds[2] - bounds[0]) * (bounds[3] - bounds[1]) / res**2 > 4e7:
            raise ConfigError("map.resolution", res, "a cell size that keeps the grid under "
                              "40 million cells", where=where)
        grid = empty_grid(bounds, res)  # type: ignore[arg-type]
    grid = rasterize(grid, obs)
    radius = _num(where, t, "radius", 0.25, 0.0)
    fp = []
    for i, r in enumerate(robots):
        v = r.get("footprint", radius) if isinstance(r, dict) else radius
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                or v <= 0:
            raise ConfigError(f"robots[{i}].footprint", v, "a finite number > 0 (m)",
                              where=where)
        fp.append(float(v))
    return World(grid=grid, obstacles=tuple(obs), footprint=np.asarray(fp),
                 corridor=_num(where, t, "corridor", FLEET_CORRIDOR, 0.0, open_low=False),
                 pass_radius=_num(where, t, "pass_radius", PASS_RADIUS, 0.0), radius=radius)


def _fail(where: str, name: str, exc: ValidationError) -> ConfigError:
    return ConfigError(f"{name}", exc.value, exc.allowed, where=where)


def plan_goals(world: World, i: int, start: tuple[float, float], goals: Any, eps: float,
               where: str) -> Mission:
    """Robot ``i``'s mission through its ``goals``, planned leg by leg."""
    if not (isinstance(goals, list) and goals and all(
            isinstance(g, list) and len(g) == 2 for g in goals)):
        raise ConfigError(f"robots[{i}].goals", goals, "a non-empty list of [x, y] (m)",
                          where=where)
    wps, rad, thru = [], [], []
    here = start
    for j, g in enumerate(goals):
        try:
            p = plan_path(world.grid, here, g, radius=float(world.footprint[i]),
                          corridor=world.corridor, obstacles=world.obstacles)
        except ValidationError as exc:
            field = "start" if exc.field == "start" else f"goals[{j}]"
            raise _fail(where, f"robots[{i}].{field}", exc) from None
        last = j == len(goals) - 1
        for k, w in enumerate(p.waypoints):
            wps.append([float(w[0]), float(w[1])])
            end = k == len(p.waypoints) - 1
            rad.append(eps if last and end else world.pass_radius)
            thru.append(not (last and end))
        here = (float(g[0]), float(g[1]))
    return Mission(np.asarray(wps), np.asarray(rad), np.asarray(thru))


def check_world(world: World, x0: np.ndarray, missions: list[Mission | None], where: str
                ) -> None:
    """Starts clear of the obstacles and of each other; every given waypoint (``None``
    for a planned mission) on the map, clear, and in the same connected part of the
    free space as the point before it (see module doc)."""
    from scipy.ndimage import label

    from ..world.planner import check_point

    fp = world.footprint
    d = np.hypot(*(x0[:, None, :2] - x0[None, :, :2]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    clash = np.argwhere(d < fp[:, None] + fp[None, :])
    if clash.size:
        i, j = sorted(clash[0])
        raise ConfigError(f"robots[{j}].pose", x0[j].tolist(), f"a start at least "
                          f"{fp[i] + fp[j]:g} m from robots[{i}] (their footprints; "
                          f"{d[i, j]:.3g} m apart)", where=where)
    g = world.grid
    clear = g.clearance()  # as the planner's search
    parts: dict[float, np.ndarray] = {}
    for i, m in enumerate(missions):
        r = float(fp[i])
        pts = [x0[i, :2]] + ([] if m is None else list(np.asarray(m.waypoints)))
        if r not in parts:
            parts[r] = label(clear >= r, structure=np.ones((3, 3)))[0]
        lab = parts[r]
        prev = None
        for j, w in enumerate(pts):
            field = f"robots[{i}]." + ("pose" if j == 0 else f"waypoints[{j - 1}]")
            p = (float(w[0]), float(w[1]))
            try:
                check_point(g, field, p, r, world.obstacles, True)
            except ValidationError as exc:
                raise _fail(where, field, exc) from None
            rc = g.cell(p)
            here = lab[rc] if clear[rc] >= r else -1
            if prev is not None and here != prev[0]:
                raise ConfigError(field, list(p), f"a waypoint reachable from {prev[1]} with "
                                  f"footprint radius {r:g} m on the map", where=where)
            prev = (here, list(p))
