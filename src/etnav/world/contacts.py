"""Robot-robot separations and obstacle clearances of a recorded fleet run, at the
ticks: the answer to "do they collide?".

A robot's footprint is a disc of its radius. Two robots *collide* at a tick when their
discs overlap (``gap = |p_i - p_j| - r_i - r_j < 0``); a robot touches an obstacle when
its disc reaches a blocked cell (clearance below its radius, from the grid's distance
field: :meth:`etnav.world.OccupancyGrid.clearance_at`, a lower bound). Between ticks
robots move up to ``u1max h`` (0.1 m at 0.5 m/s and 5 Hz), so the figures are those at
the ticks, not the continuous minima. Robots that have finished stay where they stopped
and count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .grid import OccupancyGrid

F = NDArray[np.float64]
I64 = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Contacts:
    """Per robot (length N): ``min_gap`` (m, smallest ``|p_i - p_j| - r_i - r_j`` over
    the ticks and the other robots; negative: overlap), ``collisions`` (how many other
    robots it overlapped at some tick), ``min_clearance`` (m, smallest distance from its
    disc to a blocked cell, negative: overlap; NaN without a map); ``pairs``: colliding
    pairs ``(i, j)``, ``i < j``, and ``first_tick`` of each."""

    min_gap: F
    collisions: I64
    min_clearance: F
    pairs: NDArray[np.int64]
    first_tick: I64
    footprint: F

    @property
    def obstacle_contacts(self) -> int:
        """Robots whose disc reached a blocked cell at some tick."""
        return int(np.sum(self.min_clearance < 0.0))


def contacts(positions: Any, footprint: Any, grid: OccupancyGrid | None = None) -> Contacts:
    """Separations of ``positions`` (N, ticks, >= 2) (m, world frame; NaN rows skipped)
    for discs of ``footprint`` (scalar or (N,), m), and clearances on ``grid``."""
    from scipy.spatial import cKDTree

    P = np.asarray(positions, dtype=np.float64)[..., :2]
    n, ticks = P.shape[:2]
    r = np.broadcast_to(np.asarray(footprint, dtype=np.float64), (n,)).copy()
    gap = np.full(n, np.inf)
    seen: dict[tuple[int, int], int] = {}
    # equal discs: the nearest centre is the smallest gap; else look at the nearest 8
    k = 2 if n and np.all(r == r[0]) else min(n, 8)
    reach = 2.0 * float(r.max()) if n else 0.0
    for t in range(ticks):
        ok = np.flatnonzero(np.isfinite(P[:, t]).all(axis=1))
        if ok.size < 2:
            continue
        pts = P[ok, t]
        tree = cKDTree(pts)
        d, j = tree.query(pts, k=min(k, ok.size))
        g = d[:, 1:] - r[ok][:, None] - r[ok][j[:, 1:]]
        np.minimum.at(gap, ok, g.min(axis=1))
        pr = tree.query_pairs(reach, output_type="ndarray")
        if len(pr):
            ia, ib = ok[pr[:, 0]], ok[pr[:, 1]]
            hit = np.hypot(*(P[ia, t] - P[ib, t]).T) < r[ia] + r[ib]
            for a, b in zip(ia[hit].tolist(), ib[hit].tolist(), strict=True):
                seen.setdefault((min(a, b), max(a, b)), t)
    pairs = np.array(sorted(seen), dtype=np.int64).reshape(-1, 2)
    coll = np.bincount(pairs.ravel(), minlength=n).astype(np.int64)
    clear = np.full(n, np.nan)
    if grid is not None and ticks:
        c = grid.clearance_at(P)  # -inf off the map
        with np.errstate(invalid="ignore"):
            clear = np.nanmin(np.where(np.isfinite(P).all(axis=-1), c, np.nan), axis=1) - r
    return Contacts(min_gap=np.where(np.isfinite(gap), gap, np.nan), collisions=coll,
                    min_clearance=clear, pairs=pairs,
                    first_tick=np.array([seen[(int(a), int(b))] for a, b in pairs.tolist()],
                                        dtype=np.int64), footprint=r)
