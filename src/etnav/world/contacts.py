"""Robot-robot separations and obstacle clearances of a recorded fleet run, at the
ticks: the answer to "do they collide?".

A robot's footprint is a disc of its radius. Two robots *collide* at a tick when their
discs overlap (``gap = |p_i - p_j| - r_i - r_j < 0``); a robot touches an obstacle when
its disc reaches a blocked cell (clearance below its radius, from the grid's distance
field: :meth:`etnav.world.OccupancyGrid.clearance_at`, a lower bound). Robots that have
finished stay where they stopped and count.

Between ticks. The figures above are those at the ticks. Given ``step``, the most a
robot moves from one tick to the next (at most ``u1max h``: 0.1 m at 0.5 m/s and 5 Hz;
a recorded fleet run gives the arc length each robot drove over each interval,
:attr:`etnav.fleet.FleetResult.travelled`, far less where the filter slows robots that
are close), the distance ``|d|`` of two robots changes by at most ``s_i + s_j`` over the
interval, so
over it ``|d(t)| >= max(|d_k| - (s_i + s_j) tau, |d_k+1| - (s_i + s_j) (1 - tau))``,
``tau`` in [0, 1], whose least value gives the certified lower bound on the continuous
gap ``(g_k + g_k+1 - s_i - s_j) / 2``. A pair at least ``r_i + r_j + s_i + s_j`` apart
at both ticks cannot touch in between; a pair whose bound is negative but whose discs
never overlap at a tick *may* have touched between ticks (``unverified``): no contact is
missed, it is either counted at a tick or listed there.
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
    #: Per robot, the certified lower bound on its continuous gap between ticks (m; NaN
    #: where no robot came within ``r_i + r_j + s_i + s_j``: it cannot have touched one;
    #: all NaN without ``step``).
    min_gap_between: F | None = None
    #: Pairs ``(i, j)`` whose bound is negative that never overlap at a tick.
    unverified: NDArray[np.int64] | None = None
    #: Per robot, the certified lower bound on its obstacle clearance between ticks
    #: (m, ``(c_k + c_k+1 - s_i) / 2`` as for the gaps; None without a map or ``step``).
    min_clearance_between: F | None = None

    @property
    def obstacle_contacts(self) -> int:
        """Robots whose disc reached a blocked cell at some tick."""
        return int(np.sum(self.min_clearance < 0.0))


def contacts(positions: Any, footprint: Any, grid: OccupancyGrid | None = None,
             step: Any = None) -> Contacts:
    """Separations of ``positions`` (N, ticks, >= 2) (m, world frame; NaN rows skipped)
    for discs of ``footprint`` (scalar or (N,), m), and clearances on ``grid``; with
    ``step`` (m: the most a robot moves between two ticks; a scalar, (N,), or
    (N, ticks - 1) per interval, e.g. :attr:`etnav.fleet.FleetResult.travelled` from its
    second tick) also the certified bound between ticks (module docstring)."""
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
    between, unverified = (None, None) if step is None else _between(P, r, step, seen)
    coll = np.bincount(pairs.ravel(), minlength=n).astype(np.int64)
    clear = np.full(n, np.nan)
    clear_between = None
    if grid is not None and ticks:
        c = grid.clearance_at(P)  # -inf off the map
        c = np.where(np.isfinite(P).all(axis=-1), c - r[:, None], np.nan)
        with np.errstate(invalid="ignore"):
            clear = np.nanmin(c, axis=1)
            if step is not None and ticks > 1:  # a robot's clearance moves by <= s_i
                clear_between = np.nanmin(0.5 * (c[:, :-1] + c[:, 1:]
                                                 - _steps(step, n, ticks)), axis=1)
    return Contacts(min_gap=np.where(np.isfinite(gap), gap, np.nan), collisions=coll,
                    min_clearance=clear, pairs=pairs,
                    first_tick=np.array([seen[(int(a), int(b))] for a, b in pairs.tolist()],
                                        dtype=np.int64), footprint=r,
                    min_gap_between=between, unverified=unverified,
                    min_clearance_between=clear_between)


def _between(P: F, r: F, step: Any, seen: dict[tuple[int, int], int]) -> tuple[F, Any]:
    """The per-robot bound between ticks and the unverified pairs (module docstring)."""
    from scipy.spatial import cKDTree

    n, ticks = P.shape[:2]
    S = _steps(step, n, ticks)
    low = np.full(n, np.inf)
    maybe: set[tuple[int, int]] = set()
    fin: NDArray[np.bool_] = np.asarray(np.isfinite(P).all(axis=-1))
    for t in range(ticks - 1):
        ok = np.flatnonzero(fin[:, t] & fin[:, t + 1])
        if ok.size < 2:
            continue
        s = S[:, t]
        reach = 2.0 * float(r.max() + s[ok].max())
        a, b = P[ok, t], P[ok, t + 1]
        pr = np.unique(np.vstack([cKDTree(x).query_pairs(reach, output_type="ndarray")
                                  for x in (a, b)]), axis=0)
        if not len(pr):
            continue
        i, j = ok[pr[:, 0]], ok[pr[:, 1]]
        rr, ss = r[i] + r[j], s[i] + s[j]
        near = (np.hypot(*(a[pr[:, 0]] - a[pr[:, 1]]).T) < rr + ss) | \
               (np.hypot(*(b[pr[:, 0]] - b[pr[:, 1]]).T) < rr + ss)
        i, j, rr, ss = i[near], j[near], rr[near], ss[near]
        g0 = np.hypot(*(P[i, t] - P[j, t]).T) - rr
        g1 = np.hypot(*(P[i, t + 1] - P[j, t + 1]).T) - rr
        bound = 0.5 * (g0 + g1 - ss)
        np.minimum.at(low, i, bound)
        np.minimum.at(low, j, bound)
        for a_, b_ in zip(i[bound < 0].tolist(), j[bound < 0].tolist(), strict=True):
            key = (min(a_, b_), max(a_, b_))
            if key not in seen:
                maybe.add(key)
    return (np.where(np.isfinite(low), low, np.nan),
            np.array(sorted(maybe), dtype=np.int64).reshape(-1, 2))


def _steps(step: Any, n: int, ticks: int) -> F:
    """``step`` as ``(n, ticks - 1)``: the most each robot moves over each interval (a
    scalar, one per robot, or one per robot and interval), checked."""
    from ..errors import ValidationError

    s = np.asarray(step, dtype=np.float64)
    iv = max(ticks - 1, 0)
    if s.ndim > 2 or (s.ndim == 2 and s.shape != (n, iv)):
        raise ValidationError("step", f"an array of shape {s.shape}", f"a number, one per "
                              f"robot ({n},) or one per robot and interval ({n}, {iv})",
                              where="contacts")
    S = s if s.ndim == 2 else np.broadcast_to(np.broadcast_to(s, (n,))[:, None], (n, iv))
    if not np.all(np.isfinite(S) & (S >= 0.0)):
        raise ValidationError("step", step, "finite numbers >= 0 (m): one, one per robot, "
                              "or one per robot and interval", where="contacts")
    return S
