"""Write the built-in world scenarios of ``src/etnav/fleet/scenarios/`` (TOML).

    python scripts/make_scenarios.py

- ``swap16`` / ``swap64``: 16 (64) robots on a circle of radius 4 m (8 m), each with the
  antipode as its goal: the standard benchmark of multi-robot avoidance (every path
  crosses the centre). Open floor, perfect network.
- ``corridor``: two 10 m x 8 m rooms joined by a 1.6 m door; 8 robots cross from the
  west room to the east one and 8 the other way. Wi-Fi-like network.
- ``clutter``: 20 robots cross a 24 m x 24 m floor with 40 round obstacles (radius
  0.2-0.6 m, positions drawn with seed 7, none within 1 m of a start or a goal).
"""

from __future__ import annotations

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
    text += f"\n[map]\nbounds = [{-b:g}, {-b:g}, {b:g}, {b:g}]\nradius = 0.25\n"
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
    text += "\n[map]\nbounds = [0.0, 0.0, 20.0, 8.0]\nradius = 0.25\n"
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
    text += "\n[map]\nbounds = [0.0, 0.0, 24.0, 24.0]\nradius = 0.25\n"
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


def main() -> None:
    for name, text in (("swap16", swap(16, 4.0)), ("swap64", swap(64, 8.0)),
                       ("corridor", corridor()), ("clutter", clutter())):
        (OUT / f"{name}.toml").write_text(text)
        print(OUT / f"{name}.toml")


if __name__ == "__main__":
    main()
