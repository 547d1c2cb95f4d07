"""The world the paper assumes: maps, obstacles and the global planner that hands out
the waypoints.

- :mod:`etnav.world.grid`: occupancy grids in the ROS ``map_server`` format
  (:func:`load_map`, :func:`save_map`, :class:`OccupancyGrid` and its distance field);
- :mod:`etnav.world.obstacles`: circles, boxes and polygons (Shapely) and their
  rasterisation;
- :mod:`etnav.world.planner`: :func:`plan_path`, a grid search (scikit-image) pruned
  to line-of-sight waypoints with room for law (5)'s lateral deviation
  (:mod:`etnav.world.corridor`);
- :mod:`etnav.world.avoidance`: :class:`SafetyFilter`, the onboard collision avoidance's
  settings, and :func:`filter_commands`, its NumPy reference;
- :mod:`etnav.world.contacts`: :func:`contacts`, do recorded robots collide.
"""

from .avoidance import SafetyFilter, filter_commands
from .contacts import Contacts, contacts
from .corridor import DEFAULT_CORRIDOR, lateral_deviation
from .grid import OccupancyGrid, load_map, save_map
from .obstacles import Obstacle, empty_grid, obstacles, rasterize
from .planner import Plan, plan_path, segment_clearance

__all__ = ["DEFAULT_CORRIDOR", "Contacts", "Obstacle", "OccupancyGrid", "Plan",
           "SafetyFilter", "contacts", "empty_grid", "filter_commands", "lateral_deviation",
           "load_map", "obstacles", "plan_path", "rasterize", "save_map",
           "segment_clearance"]
