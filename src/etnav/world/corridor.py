"""How far law (5) leaves the straight segment between two waypoints.

A robot that reaches a pass-through waypoint switches to the next one with the heading
it arrived with, so it starts the next leg with a heading error ``e0`` equal to the
turn at that waypoint; law (5) then turns it while it already moves, and its path bows
out of the straight segment. :func:`lateral_deviation` measures the largest distance of
the sampled-data closed loop's path from the segment (the exact arcs of the engine,
sampled every 10 ms) against ``e0``; the planner keeps obstacles ``radius + corridor``
from its segments, with ``corridor`` at least that deviation for the turns it plans.
``docs/world.md`` has the table for the default gains.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

F = NDArray[np.float64]

#: The planner's default corridor, m: the largest lateral deviation of the default law
#: and trigger over turns of 0-180 deg on legs of 0.5-8 m (0.185 m, a 90 deg turn on an
#: 8 m leg; ``tests/test_world.py`` recomputes it) with a margin.
DEFAULT_CORRIDOR = 0.2


def _segment_distance(P: F, a: F, b: F) -> F:
    """Distance of points ``(K, 2)`` to the segment ``a -> b``."""
    d = b - a
    t = np.clip(((P - a) @ d) / float(d @ d), 0.0, 1.0)
    return np.asarray(np.hypot(*(P - a - t[:, None] * d).T))


def lateral_deviation(heading_error: ArrayLike, distance: ArrayLike = 2.0, **simulate_kw: Any
                      ) -> F:
    """Largest distance (m) of the closed loop's path from the straight segment between
    the start and the waypoint, per heading error at the start (rad) and leg length (m)
    (broadcast together). ``simulate_kw`` go to :func:`etnav.simulate` (``gains``,
    ``limits``, ``trigger``, ``eps``...); the defaults are the paper's."""
    from ..simulate import initial_pose, simulate

    e, d = np.broadcast_arrays(np.asarray(heading_error, dtype=np.float64),
                               np.asarray(distance, dtype=np.float64))
    shape = e.shape
    e, d = e.ravel(), d.ravel()
    res = simulate(initial_pose(d, e), record=True, throw=False, **simulate_kw)
    out = np.empty(e.size)
    for i in range(e.size):
        _, X = res.trajectory(i).dense(0.01)
        out[i] = _segment_distance(X[:, :2], res.x0[i, :2], np.zeros(2)).max()
    return out.reshape(shape)
