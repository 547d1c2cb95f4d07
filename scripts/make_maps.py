"""Write the built-in maps of ``src/etnav/world/maps/`` (map_server YAML + PGM).

    python scripts/make_maps.py

``warehouse``: a 28 m x 20 m hall (origin (-2, -5), 5 cm cells) with 0.2 m walls, five
racks of shelves in two blocks each (0.8 m x 5 m, a 1.5 m cross-aisle between the
blocks, 1.7 m aisles between racks) and a door of 1.2 m in the west wall.
"""

from __future__ import annotations

from pathlib import Path

from etnav.world import empty_grid, obstacles, rasterize, save_map
from etnav.world.grid import OCCUPIED, OccupancyGrid

OUT = Path(__file__).resolve().parents[1] / "src" / "etnav" / "world" / "maps"

WAREHOUSE = [
    # walls (the west wall has a 1.2 m door at y 2.4-3.6)
    {"name": "south wall", "kind": "box", "min": [-2.0, -5.0], "max": [26.0, -4.8]},
    {"name": "north wall", "kind": "box", "min": [-2.0, 14.8], "max": [26.0, 15.0]},
    {"name": "east wall", "kind": "box", "min": [25.8, -5.0], "max": [26.0, 15.0]},
    {"name": "west wall (south)", "kind": "box", "min": [-2.0, -5.0], "max": [-1.8, 2.4]},
    {"name": "west wall (north)", "kind": "box", "min": [-2.0, 3.6], "max": [-1.8, 15.0]},
    *({"name": f"rack {k + 1} {part}", "kind": "box", "min": [6.6 + 2.5 * k, y0],
       "max": [7.4 + 2.5 * k, y0 + 5.0]}
      for k in range(5) for part, y0 in (("south", 1.0), ("north", 7.5))),
]


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    grid = rasterize(empty_grid((-2.0, -5.0, 26.0, 15.0), 0.05), obstacles(WAREHOUSE))
    state = grid.state.copy()
    state[0, :] = state[-1, :] = OCCUPIED  # the rim: nothing leaves the hall but the door
    g = OccupancyGrid(state=state, resolution=grid.resolution, origin=grid.origin)
    print(save_map(g, OUT / "warehouse.yaml"), int((g.state == OCCUPIED).sum()), "cells")


if __name__ == "__main__":
    main()
