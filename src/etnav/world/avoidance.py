"""Onboard collision avoidance: a control-barrier-function safety filter between the
command a robot holds and its wheels (the reference implementation, per sample for a
batch of robots; the compiled parts are :mod:`etnav.engine.cbf`).

Each robot senses the robots within ``sense_radius`` (m) and the blocked map cells near
it (no message on the network) and applies the command closest to the one it holds,
in the norm ``du1^2 + turn_weight du2^2``, that keeps

- every pair of robots at least ``r_i + r_j + margin`` apart (each robot takes half of
  each pair's constraint: both filter),
- every robot at least ``r + margin`` from the map's blocked cells,
- ``|u1| <= u1max``, ``|u2| <= u2max``,

through the barrier rows of :func:`etnav.engine.cbf.unicycle_rows` on a point
``lookahead`` ahead of the axle (the distances grow by ``2 lookahead`` for robots and by
``lookahead`` for obstacles, so the axle keeps them). This module is the reference
(plain NumPy loops over the robots, for tests and studies of one sample); the fleet
engine runs the same filter compiled, per robot and sample, with the right-hand rule and
the deadlock handling of :mod:`etnav.engine.fleet_avoid`, which this reference does not
have (``docs/world.md``, "Collision avoidance").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import check_real
from ..engine import fleet_avoid as FA
from ..engine.cbf import qp2, unicycle_rows
from ..errors import ValidationError
from .grid import OccupancyGrid

F = NDArray[np.float64]
I64 = NDArray[np.int64]


@dataclass(frozen=True)
class SafetyFilter:
    """The filter's parameters (each validated: a finite number in its range).

    margin : float, default 0.05
        Extra separation beyond the footprints, m (>= 0).
    sense_radius : float, default 2.0
        How far a robot senses other robots and obstacles, m (> 0).
    gamma : float, default 2.0
        Barrier gain, 1/s (> 0): how fast a robot may approach a constraint's boundary.
    lookahead : float, default 0.05
        Distance of the filtered point ahead of the axle, m (> 0).
    turn_weight : float, default 0.05
        Weight of a change of ``u2`` against one of ``u1`` in the filter's cost (> 0):
        small values let the filter turn before it brakes.
    neighbours : int, default 6
        Most robots a robot's filter takes into account (the nearest sensed), 1 to 16.
    deadlock_window : float, default 4.0
        A robot whose distance to its waypoint has not shrunk by ``progress`` for this
        long (s, > 0) while its filter acted is in a deadlock (fleet engine).
    progress : float, default 0.1
        Progress that ends a deadlock window, m (> 0).
    detour_time : float, default 2.0
        How long a robot in a deadlock yields or takes the detour, s (> 0).
    detour_angle : float, default 1.0
        The detour heads for a point 1 m ahead on the robot's planned segment (where the
        leg began to its waypoint), turned right by this angle, left on every second
        deadlock; rad, in (0, pi/2]. Also the largest turn of the right-hand rule.
    right_hand_range : float, default 0.5
        The right-hand rule (fleet engine): a robot with another robot ahead within this
        gap (m, >= 0; 0: off) turns its reference right, by up to ``detour_angle`` as
        the gap closes, so that robots meeting head on pass right of each other before
        they stall.
    yield_range : float, default 0.5
        In a deadlock (fleet engine), a robot yields to the moving robots of lower index
        within this gap (m, >= 0; 0: never): it backs away from them for
        ``detour_time``. The robot of the lowest index around takes the detour instead.
    replan_window : float, default 10.0
        The supervisor replans a robot whose reported distance to its waypoint has not
        shrunk by ``progress`` for this long (s, >= 0; 0: never) around the robots it
        reports, on the map (:mod:`etnav.fleet.replan`; fleet engine with a map).
    """

    margin: float = 0.05
    sense_radius: float = 2.0
    gamma: float = 2.0
    lookahead: float = 0.05
    turn_weight: float = 0.05
    neighbours: int = 6
    deadlock_window: float = 4.0
    progress: float = 0.1
    detour_time: float = 2.0
    detour_angle: float = 1.0
    right_hand_range: float = 0.5
    yield_range: float = 0.5
    replan_window: float = 10.0

    def __post_init__(self) -> None:
        w = "SafetyFilter"
        check_real("margin", self.margin, low=0.0, low_open=False, where=w)
        for f in ("right_hand_range", "yield_range", "replan_window"):
            check_real(f, getattr(self, f), low=0.0, low_open=False, where=w)
        for f in ("sense_radius", "gamma", "lookahead", "turn_weight", "deadlock_window",
                  "progress", "detour_time"):
            check_real(f, getattr(self, f), low=0.0, where=w)
        check_real("detour_angle", self.detour_angle, low=0.0, high=math.pi / 2, where=w)
        nb_ = self.neighbours
        if isinstance(nb_, bool) or not isinstance(nb_, int) or not 1 <= nb_ <= 16:
            raise ValidationError("neighbours", nb_, "an integer in [1, 16]", where=w)

    # The single-robot engine (:func:`etnav.simulate`, a layer below the world's) reaches
    # the filter's arrays and results through these two, not through an import.
    def _arrays(self, footprint: F, grid: OccupancyGrid, h: float, starts: F
                ) -> tuple[Any, ...]:
        """:func:`avoid_arrays` of this filter for ``simulate`` (no neighbours)."""
        return avoid_arrays(self, footprint, grid, h, starts, where="simulate")

    def _collect(self, avd: tuple[Any, ...], completed: NDArray[np.bool_]) -> Avoidance:
        """:func:`collect_avoidance` of this filter's arrays after a run."""
        return collect_avoidance(avd, self, completed)


def nearest_blocked(grid: OccupancyGrid, border: bool = False) -> tuple[F, F]:
    """Per cell, the world point of the nearest blocked cell's centre and its distance
    (m; inf: none). ``border``: the cells just outside the map count as blocked (a robot
    stays on its map)."""
    from scipy.ndimage import distance_transform_edt

    blocked = grid.blocked()
    if border:
        blocked = np.pad(blocked, 1, constant_values=True)
    if not blocked.any():
        return np.full((*grid.shape, 2), np.nan), np.full(grid.shape, np.inf)
    d, idx = distance_transform_edt(~blocked, return_indices=True)
    rc = np.stack([idx[0], idx[1]], axis=-1) + 0.5
    if border:
        d, rc = d[1:-1, 1:-1], rc[1:-1, 1:-1] - 1.0
    return grid.to_world(rc), d * grid.resolution


def filter_commands(poses: Any, u_ref: Any, radius: Any, u1max: float, u2max: float,
                    params: SafetyFilter | None = None, grid: OccupancyGrid | None = None,
                    ) -> tuple[F, NDArray[np.bool_], NDArray[np.bool_]]:
    """Filter the commands ``u_ref`` (N, 2) of robots at ``poses`` (N, 3) with footprint
    ``radius`` (scalar or (N,), m). Returns the applied commands (N, 2), whether the
    filter changed each robot's command (``active``) and whether its QP was feasible."""
    from scipy.spatial import cKDTree

    p = params or SafetyFilter()
    X = np.asarray(poses, dtype=np.float64)
    U = np.asarray(u_ref, dtype=np.float64)
    n = X.shape[0]
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
    l = p.lookahead
    pts = X[:, :2] + l * np.c_[np.cos(X[:, 2]), np.sin(X[:, 2])]
    tree = cKDTree(pts)
    near = tree.query_ball_point(pts, p.sense_radius)
    obs_pts, obs_d = (None, None) if grid is None else nearest_blocked(grid)
    out = np.empty((n, 2))
    active = np.zeros(n, dtype=np.bool_)
    ok = np.ones(n, dtype=np.bool_)
    for i in range(n):
        nb_ = [j for j in near[i] if j != i]
        others = [pts[j] for j in nb_]
        D = [r[i] + r[j] + p.margin + 2.0 * l for j in nb_]
        share = [0.5] * len(nb_)
        if grid is not None and obs_pts is not None and obs_d is not None:
            rc = np.floor(grid.to_cell(pts[i])).astype(np.int64)
            if bool(grid.inside(pts[i])) and obs_d[rc[0], rc[1]] <= p.sense_radius:
                others.append(obs_pts[rc[0], rc[1]])
                D.append(r[i] + p.margin + l + 0.5 * math.sqrt(2.0) * grid.resolution)
                share.append(1.0)
        m = len(others)
        A = np.zeros((max(m, 1), 2))
        b = np.zeros(max(m, 1))
        if m:
            unicycle_rows(X[i, 0], X[i, 1], X[i, 2], l, np.asarray(others, dtype=np.float64),
                          np.asarray(D, dtype=np.float64), np.asarray(share, dtype=np.float64),
                          p.gamma, A, b, 0)
        r1 = min(max(U[i, 0], -u1max), u1max)
        r2 = min(max(U[i, 1], -u2max), u2max)
        u1, u2, feas = qp2(r1, r2, p.turn_weight, A, b, m, u1max, u2max)
        out[i] = (u1, u2)
        ok[i] = feas
        active[i] = abs(u1 - r1) > 1e-9 or abs(u2 - r2) > 1e-9
    return out, active, ok


@dataclass(frozen=True, eq=False)
class Avoidance:
    """Per robot (length N), what the safety filter did (:attr:`FleetResult.avoidance`).

    ``active_s``: time its filter changed the held command (s); ``min_separation``:
    smallest distance from its centre to another robot's centre sensed at the ticks while
    it moved (m; inf: none sensed); ``min_obstacle``: smallest distance from its centre to
    a blocked cell's centre at those ticks (m; inf without a map); ``deadlocks``: how
    often it was found in a deadlock (and took the right-hand detour);
    ``unresolved``: whether its last deadlock never ended in progress (its mission did not
    complete after it); ``infeasible``: filter QPs with no safe command (it then applied
    the least unsafe one); ``replans``: the supervisor's replan messages to it (lost
    ones included: :mod:`etnav.fleet.replan`), ``replans_failed``: replans that found no
    path (no message)."""

    active_s: F
    min_separation: F
    min_obstacle: F
    deadlocks: I64
    unresolved: NDArray[np.bool_]
    infeasible: I64
    params: SafetyFilter
    replans: I64
    replans_failed: I64


def avoid_arrays(p: SafetyFilter, fp: F, grid: OccupancyGrid | None, h: float, x0: F,
                 noise_xy: float = 0.0, seed: int = 0, where: str = "simulate_fleet"
                 ) -> tuple[Any, ...]:
    """The ``avd`` tuple of :mod:`etnav.engine.fleet_avoid` (its layout is there);
    ``noise_xy`` (m) and ``seed``: the sensor stage's, for the sensed neighbours."""
    if not isinstance(p, SafetyFilter):
        raise ValidationError("avoidance", p, "an etnav.world.SafetyFilter or None",
                              where=where)
    if grid is not None and not isinstance(grid, OccupancyGrid):
        raise ValidationError("grid", grid, "an etnav.world.OccupancyGrid or None",
                              where=where)
    n = fp.shape[0]
    par = np.zeros(FA.NPAR)
    par[FA.P_MARGIN] = p.margin
    par[FA.P_SENSE] = p.sense_radius
    par[FA.P_GAMMA] = p.gamma
    par[FA.P_LOOK] = p.lookahead
    par[FA.P_WTURN] = p.turn_weight
    par[FA.P_PROG] = p.progress
    par[FA.P_ANGLE] = p.detour_angle
    par[FA.P_RHR] = p.right_hand_range
    par[FA.P_YIELD] = p.yield_range
    par[FA.P_NOISE] = noise_xy
    ipar = np.zeros(FA.NIPAR, np.int64)
    ipar[FA.I_KNB] = p.neighbours
    ipar[FA.I_WINDOW] = max(1, math.ceil(p.deadlock_window / h - 1e-9))
    ipar[FA.I_DETOUR] = max(1, math.ceil(p.detour_time / h - 1e-9))
    ipar[FA.I_SEED] = seed
    table = 16
    while table < 2 * n:
        table *= 2
    if grid is None:
        obs_p, obs_d = np.zeros((1, 1, 2)), np.full((1, 1), np.inf)
        gmeta = np.zeros(6)
    else:
        # a pure function of the map, kept with its other distance fields: the runs of a
        # study or a benchmark on one map compute it once (1.6 s for 15 million cells)
        key = ("avoid", "nearest_blocked")
        if key not in grid._dist:
            p_, d_ = nearest_blocked(grid, border=True)
            grid._dist[key] = (np.ascontiguousarray(np.nan_to_num(p_)),
                               np.ascontiguousarray(d_))
        obs_p, obs_d = grid._dist[key]
        yaw = float(grid.origin[2])
        gmeta = np.array([grid.origin[0], grid.origin[1], math.cos(yaw), math.sin(yaw),
                          grid.resolution, 1.0])
    af = np.zeros((n, FA.NAF))
    af[:, FA.A_MINSEP] = np.inf
    af[:, FA.A_MINOBS] = np.inf
    af[:, FA.A_BEST] = np.inf
    ai = np.zeros((n, FA.NAI), np.int64)
    ai[:, FA.D_LEG] = -1
    k = p.neighbours
    return (fp, par, ipar, np.zeros((n, FA.NSNAP)), np.zeros((n, 2), np.int64),
            np.full(table, -1, np.int64), np.full(n, -1, np.int64), obs_p,
            np.ascontiguousarray(obs_d), gmeta, af, ai, np.zeros((n, k + 8, 2)),
            np.zeros((n, k + 8)), np.zeros((n, k), np.int64), np.zeros((n, k)),
            np.ascontiguousarray(x0[:, :2], dtype=np.float64), np.zeros((n, k, 2)))


def collect_avoidance(avd: tuple[Any, ...], p: SafetyFilter, completed: NDArray[np.bool_],
                      replans: I64 | None = None, replans_failed: I64 | None = None
                      ) -> Avoidance:
    """The :class:`Avoidance` record of a finished run's ``avd`` arrays (and the
    supervisor's replan counts, :mod:`etnav.fleet.replan`: zeros without)."""
    af, ai = avd[10], avd[11]
    dl = ai[:, FA.D_COUNT].copy()
    zero = np.zeros(dl.shape[0], np.int64)
    return Avoidance(active_s=af[:, FA.A_ACT].copy(), min_separation=af[:, FA.A_MINSEP].copy(),
                     min_obstacle=af[:, FA.A_MINOBS].copy(), deadlocks=dl,
                     unresolved=(ai[:, FA.D_OPEN] == 1) & ~completed,
                     infeasible=ai[:, FA.D_INFEAS].copy(), params=p,
                     replans=zero if replans is None else replans.copy(),
                     replans_failed=zero.copy() if replans_failed is None
                     else replans_failed.copy())
