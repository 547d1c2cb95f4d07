"""Write the built-in world scenarios of ``src/etnav/fleet/scenarios/`` (TOML).

    python scripts/make_scenarios.py

- ``swap16`` / ``swap64``: 16 (64) robots on a circle of radius 4 m (8 m), each with the
  antipode as its goal: the standard benchmark of multi-robot avoidance (every path
  crosses the centre). Open floor, perfect network.
- ``corridor``: two 10 m x 8 m rooms joined by a 1.6 m door; 8 robots cross from the
  west room to the east one and 8 the other way. Wi-Fi-like network.
- ``clutter``: 20 robots cross a 24 m x 24 m floor with 40 round obstacles (radius
  0.2-0.6 m, positions drawn with seed 7, none within 1 m of a start or a goal).
- ``warehouse20``: ``warehouse20_open``'s robots, network and pick goals on the built-in
  ``warehouse`` map (racks of shelves), each robot then into the packing aisle and to its
  own packing station (two rows of 10, 0.9 m apart, facing the aisle). The waypoints are
  the planner's (:func:`etnav.fleet.world.plan_goals`), written out so that loading the
  scenario does not plan 120 legs on a 640 x 400 grid; each robot's goals are kept above
  it as a comment.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "src" / "etnav" / "fleet" / "scenarios"

HEAD = """# {comment}
name = "{name}"
description = "{description}"
seed = {seed}
eps = 0.1

[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
rate_hz = 5.0
"""

WIFI = """
[network]
watchdog = 0.5

[network.downlink]
delay = 0.02
jitter = 0.02
loss = 0.02

[network.uplink]
delay = 0.02
jitter = 0.02
loss = 0.02
"""


# the world scenarios run with onboard collision avoidance (the filter's defaults);
# ``etnav fleet ... --no-avoid`` or ``Scenario.run(avoidance=False)`` turns it off
AVOID = "\n[avoidance]\nenabled = true\n"


def _robot(pose: list[float], goals: list[list[float]]) -> str:
    p = ", ".join(f"{v:.4f}" for v in pose)
    g = ", ".join(f"[{x:.4f}, {y:.4f}]" for x, y in goals)
    return f"\n[[robots]]\npose = [{p}]\ngoals = [{g}]\n"


def swap(n: int, radius: float) -> str:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    text = HEAD.format(
        comment=f"{n} robots on a circle of radius {radius:g} m swap to the antipodes (every "
        "path crosses the centre): the standard benchmark of multi-robot avoidance. Open "
        "floor, perfect network; scripts/make_scenarios.py writes this file.",
        name=f"swap{n}", description=f"{n} robots swap across a circle of radius {radius:g} m",
        seed=n)
    b = radius + 2.0
    text += f"\n[map]\nbounds = [{-b:g}, {-b:g}, {b:g}, {b:g}]\nradius = 0.25\n" + AVOID
    for ai in a:
        x, y = radius * math.cos(ai), radius * math.sin(ai)
        text += _robot([x, y, ai + math.pi], [[-x, -y]])
    return text


def corridor() -> str:
    text = HEAD.format(
        comment="Two 10 m x 8 m rooms joined by a 1.6 m door at x = 10 m: 8 robots cross "
        "west to east and 8 east to west, through the door. Wi-Fi-like network; "
        "scripts/make_scenarios.py writes this file.",
        name="corridor", description="16 robots cross a door in opposite directions",
        seed=16) + WIFI
    text += "\n[map]\nbounds = [0.0, 0.0, 20.0, 8.0]\nradius = 0.25\n" + AVOID
    for nm, lo, hi in (("door wall south", 0.0, 3.2), ("door wall north", 4.8, 8.0)):
        text += (f'\n[[obstacles]]\nname = "{nm}"\nkind = "box"\nmin = [9.8, {lo:g}]\n'
                 f"max = [10.2, {hi:g}]\n")
    ys = np.linspace(1.0, 7.0, 4)
    for k, (x0, x1, th) in enumerate(((2.0, 17.0, 0.0), (18.0, 3.0, math.pi))):
        for j, y in enumerate(ys):
            for dx in (0.0, 1.2):
                xs = x0 + (dx if k == 0 else -dx)
                text += _robot([xs, float(y), th], [[x1 + (dx if k == 0 else -dx),
                                                     float(ys[::-1][j])]])
    return text


def clutter() -> str:
    rng = np.random.default_rng(7)
    text = HEAD.format(
        comment="20 robots cross a 24 m x 24 m floor between 40 round obstacles (radius "
        "0.2-0.6 m, seed 7, none within 1 m of a start or a goal). Wi-Fi-like network; "
        "scripts/make_scenarios.py writes this file.",
        name="clutter", description="20 robots cross a floor of 40 round obstacles",
        seed=7) + WIFI
    text += "\n[map]\nbounds = [0.0, 0.0, 24.0, 24.0]\nradius = 0.25\n" + AVOID
    starts = [[1.0, 2.0 + 2.0 * k] for k in range(10)] + [[2.0 + 2.0 * k, 1.0]
                                                          for k in range(10)]
    goals = [[23.0, 22.0 - 2.0 * k] for k in range(10)] + [[22.0 - 2.0 * k, 23.0]
                                                           for k in range(10)]
    keep = np.array(starts + goals)
    placed = 0
    while placed < 40:
        c = rng.uniform(2.0, 22.0, 2)
        r = float(rng.uniform(0.2, 0.6))
        if np.min(np.hypot(*(keep - c).T)) < 1.0 + r:
            continue
        text += (f'\n[[obstacles]]\nkind = "circle"\ncenter = [{c[0]:.3f}, {c[1]:.3f}]\n'
                 f"radius = {r:.3f}\n")
        keep = np.vstack([keep, c])
        placed += 1
    for s, g in zip(starts, goals, strict=True):
        th = math.atan2(g[1] - s[1], g[0] - s[0])
        text += _robot([s[0], s[1], th], [g])
    return text


def warehouse20() -> str:
    import re
    import tomllib

    from etnav.fleet.world import parse_world, plan_goals

    src = (OUT / "warehouse20_open.toml").read_text()
    head = src[: src.index("[[robots]]")]
    head = head[head.index("[limits]"):]
    robots = tomllib.loads(src)["robots"]
    stations = [(round(20.8 + 0.9 * k, 1), y) for y in (-0.7, -4.1) for k in range(10)]
    text = (
        "# A 20-robot warehouse on the built-in map \"warehouse\" (racks of shelves): robots\n"
        "# leave two docking rows, drive up an aisle to a pick location, then into the\n"
        "# packing aisle (y = -2.4 m) from its west end to their own packing station, and\n"
        "# stop there (radius eps): 20 stations in two rows facing the aisle, 0.9 m apart.\n"
        "# Each robot's waypoints are the planner's path through its goals (the comment\n"
        "# above it; scripts/make_scenarios.py writes this file). Wi-Fi-like network:\n"
        "# 20 ms +- 20 ms, 2 % loss plus 5 % bursty loss both ways, a shared downlink of\n"
        "# 25 commands per tick, 0.5 s watchdog. Onboard collision avoidance on.\n"
        'name = "warehouse20"\n'
        'description = "20 robots pick and drop among racks of shelves, Wi-Fi-like network"\n'
        "seed = 2024\neps = 0.1\n\n" + head + '[map]\nfile = "warehouse"\nradius = 0.25\n' + AVOID)
    world = parse_world({"map": {"file": "warehouse"}}, [], str(OUT / "warehouse20.toml"))
    assert world is not None
    world = dataclasses.replace(world, footprint=np.full(len(robots), world.radius))
    for i, (r, st) in enumerate(zip(robots, stations, strict=True)):
        goals = [list(map(float, g)) for g in r["waypoints"][:3]]
        goals += [[20.0, -2.4], [st[0], -2.4], [st[0], st[1]]]
        m = plan_goals(world, i, (r["pose"][0], r["pose"][1]), goals, 0.1, "warehouse20")
        fmt = ", ".join
        text += (f"\n# goals = [{fmt(f'[{x:g}, {y:g}]' for x, y in goals)}]\n[[robots]]\n"
                 f"pose = [{fmt(f'{v:g}' for v in r['pose'])}]\n"
                 f"waypoints = [{fmt(f'[{x:.4f}, {y:.4f}]' for x, y in m.waypoints)}]\n"
                 f"radius = [{fmt(f'{v:g}' for v in m.radius)}]\n"
                 f"pass_through = [{fmt(str(bool(v)).lower() for v in m.pass_through)}]\n")
    return re.sub(r"\n{3,}", "\n\n", text)


def main() -> None:
    for name, text in (("swap16", swap(16, 4.0)), ("swap64", swap(64, 8.0)),
                       ("corridor", corridor()), ("clutter", clutter()),
                       ("warehouse20", warehouse20())):
        (OUT / f"{name}.toml").write_text(text)
        print(OUT / f"{name}.toml")


if __name__ == "__main__":
    main()
