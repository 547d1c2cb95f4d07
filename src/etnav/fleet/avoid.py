"""The fleet's onboard collision avoidance, Python side: the arrays of
:mod:`etnav.engine.fleet_avoid` from a :class:`~etnav.world.SafetyFilter`, the robots'
footprints and the map, and the per-robot results they leave (:class:`Avoidance`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_real, per_run
from ..engine import fleet_avoid as FA
from ..errors import ValidationError
from ..world.avoidance import SafetyFilter, nearest_blocked
from ..world.grid import OccupancyGrid

if TYPE_CHECKING:
    from .replan import Replanner

F = NDArray[np.float64]
I64 = NDArray[np.int64]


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


def footprints(footprint: ArrayLike, n: int) -> F:
    """Validated footprint radii (N,), m (> 0)."""
    fp = check_real("footprint", footprint, low=0.0, allow_array=True,
                    where="simulate_fleet")
    return np.ascontiguousarray(per_run("footprint", fp, n, what="robots"), dtype=np.float64)


def avoid_arrays(p: SafetyFilter, fp: F, grid: OccupancyGrid | None, h: float, x0: F,
                 noise_xy: float = 0.0, seed: int = 0) -> tuple[Any, ...]:
    """The ``avd`` tuple of :mod:`etnav.engine.fleet_avoid` (its layout is there);
    ``noise_xy`` (m) and ``seed``: the sensor stage's, for the sensed neighbours."""
    if not isinstance(p, SafetyFilter):
        raise ValidationError("avoidance", p, "an etnav.world.SafetyFilter or None",
                              where="simulate_fleet")
    if grid is not None and not isinstance(grid, OccupancyGrid):
        raise ValidationError("grid", grid, "an etnav.world.OccupancyGrid or None",
                              where="simulate_fleet")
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
                      rp: Replanner | None = None) -> Avoidance:
    """The :class:`Avoidance` record of a finished run's ``avd`` arrays (and its
    replanner's counts)."""
    af, ai = avd[10], avd[11]
    dl = ai[:, FA.D_COUNT].copy()
    zero = np.zeros(dl.shape[0], np.int64)
    return Avoidance(active_s=af[:, FA.A_ACT].copy(), min_separation=af[:, FA.A_MINSEP].copy(),
                     min_obstacle=af[:, FA.A_MINOBS].copy(), deadlocks=dl,
                     unresolved=(ai[:, FA.D_OPEN] == 1) & ~completed,
                     infeasible=ai[:, FA.D_INFEAS].copy(), params=p,
                     replans=zero if rp is None else rp.sent.copy(),
                     replans_failed=zero.copy() if rp is None else rp.failed.copy())


def parse_avoidance(table: Any, where: str) -> SafetyFilter | None:
    """A scenario's ``[avoidance]`` table: ``enabled`` (default true) and the fields of
    :class:`~etnav.world.SafetyFilter`; None when ``enabled = false``."""
    from ..config import from_table
    from ..errors import ConfigError

    if not isinstance(table, dict):
        raise ConfigError("avoidance", table, "a table [avoidance]", where=where)
    on = table.get("enabled", True)
    if not isinstance(on, bool):
        raise ConfigError("avoidance.enabled", on, "true or false", where=where)
    p = from_table(SafetyFilter, {k: v for k, v in table.items() if k != "enabled"},
                   where=f"{where} [avoidance]")
    return p if on else None
