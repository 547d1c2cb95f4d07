"""Write the built-in maps of ``src/etnav/world/maps/`` (map_server YAML + PGM).

    python scripts/make_maps.py

``warehouse``: a 32 m x 20 m hall (origin (-2, -5), 5 cm cells) with 0.2 m walls, five
racks of shelves in two blocks each (0.8 m x 5.2 m, a 1.6 m cross-aisle between the
blocks at y 6.2-7.8, centred at x = 2, 6, 10, 14 and 20 m, from y = 1 to 13 m) and a
door of 1.2 m in the west wall. The racks leave ``warehouse20``'s aisles (x = 3, 7, 11,
15, 19 m) and pick locations (x = 5, 9, 13, 17 m) free, 0.6 m from the shelves; the
floor east of the racks (x > 20.4 m, y < 1 m) holds ``warehouse20``'s packing stations.
"""

from __future__ import annotations

from pathlib import Path

from etnav.world import empty_grid, obstacles, rasterize, save_map
from etnav.world.grid import OCCUPIED, OccupancyGrid

OUT = Path(__file__).resolve().parents[1] / "src" / "etnav" / "world" / "maps"

WAREHOUSE = [
    # walls (the west wall has a 1.2 m door at y 2.4-3.6)
    {"name": "south wall", "kind": "box", "min": [-2.0, -5.0], "max": [30.0, -4.8]},
    {"name": "north wall", "kind": "box", "min": [-2.0, 14.8], "max": [30.0, 15.0]},
    {"name": "east wall", "kind": "box", "min": [29.8, -5.0], "max": [30.0, 15.0]},
    {"name": "west wall (south)", "kind": "box", "min": [-2.0, -5.0], "max": [-1.8, 2.4]},
    {"name": "west wall (north)", "kind": "box", "min": [-2.0, 3.6], "max": [-1.8, 15.0]},
    *({"name": f"rack {k + 1} {part}", "kind": "box", "min": [x - 0.4, y0],
       "max": [x + 0.4, y0 + 5.2]}
      for k, x in enumerate((2.0, 6.0, 10.0, 14.0, 20.0))
      for part, y0 in (("south", 1.0), ("north", 7.8))),
]


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    grid = rasterize(empty_grid((-2.0, -5.0, 30.0, 15.0), 0.05), obstacles(WAREHOUSE))
    state = grid.state.copy()
    state[0, :] = state[-1, :] = OCCUPIED  # the rim: nothing leaves the hall but the door
    g = OccupancyGrid(state=state, resolution=grid.resolution, origin=grid.origin)
    print(save_map(g, OUT / "warehouse.yaml"), int((g.state == OCCUPIED).sum()), "cells")


if __name__ == "__main__":
    main()
