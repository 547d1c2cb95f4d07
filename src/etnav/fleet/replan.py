"""The supervisor's replanning of robots that make no progress (fleet engine, with
onboard avoidance and a map).

Every :data:`CHECK_PERIOD` (s) of simulated time, between two calls of the compiled
engine, the supervisor looks at its newest report of each robot (its view, not the
robot's true state). A robot whose reported distance to its waypoint has not shrunk by
``SafetyFilter.progress`` (m) below its best of the leg for ``replan_window`` (s) is
*stuck*. The supervisor replans it when a robot that will not move blocks its way: one
whose mission is over (done, or at its time limit) within the two footprints of the
straight segment from the stuck robot's reported position to its waypoint, or on the
waypoint itself. Robots stuck among robots that still move are left to the onboard rules
(:mod:`etnav.engine.fleet_avoid`): drawn in as obstacles they made jams worse
(``docs/world.md``, "Replanning by the supervisor").

The new route: :func:`etnav.world.plan_path` from the robot's reported position to its
waypoint, on a window of the map :data:`WINDOW_PAD` (m) beyond the two, with the robots
that will not move drawn in as discs of their footprints (the cells within the robot's
own footprint of its start stay free). A pass-through waypoint such a robot covers is
skipped (the path goes to the next, up to :data:`SKIP` of them; a stop is not skipped),
and so are the points of the robot's earlier detours still ahead. The path's points
become pass-through waypoints inserted in place of the skipped ones.

One replan is one message on the downlink: lost with the downlink's loss probability
(independent and bursty, as the stationary rate; a seeded draw of ``(seed, robot,
tick)``), it is sent again at the next check; delivered, it takes effect at the tick it
was sent (its delay is not modelled), and the robot drops the commands it holds for the
replaced leg. A robot is looked at again ``replan_window`` after each attempt. Where no
path exists the attempt counts as failed and sends nothing.

The robot's and the supervisor's leg state are in the frame of the leg's waypoint
(:mod:`etnav.engine.fleet_state`): a new waypoint for the current leg moves its frame,
so :func:`_insert` shifts the robot's pose, its reports still in flight and the
supervisor's view by the same vector, and forces a fresh command (the next report is
the first of a leg). The legs after the current one have not started and have no books.
Replanning needs a map and runs without sensor, actuator and observer stages (the
observer's estimate keeps its own leg frames).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..engine import fleet_avoid as FA
from ..engine import fleet_state as S
from ..errors import ValidationError
from ..model.unicycle import wrap_angle
from ..world.avoidance import SafetyFilter
from ..world.grid import OCCUPIED, OccupancyGrid
from ..world.planner import plan_path
from .network import Link

F = NDArray[np.float64]

#: How often the supervisor looks for stuck robots, s of simulated time.
CHECK_PERIOD = 1.0
#: How far beyond the robot and its waypoint the replanning window reaches, m.
WINDOW_PAD = 4.0
#: Most pass-through waypoints one replan skips.
SKIP = 4
_STREAM = 0x5245504C  # "REPL": the replans' own stream of draws


def _loss(link: Link) -> float:
    keep = 1.0 - link.loss
    if link.burst is not None:
        keep *= 1.0 - link.burst.loss_rate
    return 1.0 - keep


class Replanner:
    """The supervisor's replanning state for one fleet run (module doc).

    Parameters
    ----------
    p : SafetyFilter
        ``replan_window`` (s, > 0) and ``progress`` (m).
    grid : OccupancyGrid
        The map (obstacles drawn in).
    footprint : (N,) array
        Footprint radii, m.
    h : float
        Sample period, s.
    seed : int
        The run's seed (the loss draws of the replan messages).
    downlink : Link
        The downlink the replans travel on.
    pass_radius, corridor : float
        Radius of the inserted pass-through waypoints and the planner's corridor, m.
    """

    def __init__(self, p: SafetyFilter, grid: OccupancyGrid, footprint: F, h: float,
                 seed: int, downlink: Link, pass_radius: float, corridor: float) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise ValidationError("grid", grid, "a map (etnav.world.OccupancyGrid) for "
                                  "replanning (replan_window > 0)", where="simulate_fleet")
        n = footprint.shape[0]
        self.grid, self.fp, self.seed = grid, footprint, int(seed)
        self.p_loss = _loss(downlink)
        self.pass_radius, self.corridor = float(pass_radius), float(corridor)
        self.every = max(1, round(CHECK_PERIOD / h))
        self.window = max(1, math.ceil(p.replan_window / h - 1e-9))
        self.progress = p.progress
        self.best = np.full(n, np.inf)
        self.leg = np.full(n, -1, np.int64)
        self.since = np.zeros(n, np.int64)  # the tick of the last progress
        self.next_try = np.zeros(n, np.int64)
        #: per robot: replan messages sent (lost ones too), attempts that found no path
        self.sent = np.zeros(n, np.int64)
        self.failed = np.zeros(n, np.int64)

    def next_check(self, k: int) -> int:
        """The first check tick after tick ``k``."""
        return (k // self.every + 1) * self.every

    def check(self, k: int, a: dict[str, Any]) -> None:
        """Look at the supervisor's view at tick ``k`` (before the tick runs) and replan
        the stuck robots; ``a`` holds the engine's arrays by name (``wp``, ``rad``,
        ``pthru``, ``nwp``, ``leg_f``, ``leg_i``, ``sch_rec`` (or None), ``rs_f``,
        ``rs_i``, ``sp_f``, ``sp_i``, ``rep_f``, ``rep_i``, ``inbox_i``, ``queue_i``,
        ``af``, ``ai``, ``x0``); grown arrays are put back into it."""
        sp_f, sp_i, rs_i, wp = a["sp_f"], a["sp_i"], a["rs_i"], a["wp"]
        n = sp_f.shape[0]
        rows = np.arange(n)
        leg = sp_i[:, S.SLEG]
        seen = (sp_i[:, S.SHAS] == 1) & (sp_i[:, S.SDONE] == 0) & (leg >= 0)
        dist = np.where(seen, np.hypot(sp_f[:, S.SX], sp_f[:, S.SY]), np.inf)
        new = seen & (leg != self.leg)
        better = seen & ~new & (dist < self.best - self.progress)
        reset = new | better
        self.leg[new] = leg[new]
        self.best[reset] = dist[reset]
        self.since[reset] = k
        still = k - self.since >= self.window
        stuck = np.flatnonzero(seen & still & (rs_i[:, S.RSTATUS] == S.RUNNING)
                               & (k >= self.next_try))
        if not stuck.size:
            return
        has = (sp_i[:, S.SHAS] == 1) & (leg >= 0)
        pos = np.where(has[:, None], sp_f[:, [S.SX, S.SY]] + wp[rows, np.maximum(leg, 0)],
                       a["x0"][:, :2])
        # what will not move out of the way: robots whose missions are over (done, or at
        # their time limit); robots stuck among each other are left to the onboard rules
        static = (sp_i[:, S.SDONE] == 1) | (rs_i[:, S.RSTATUS] != S.RUNNING)
        for i in stuck:
            self.next_try[i] = k + self.window
            L = int(leg[i])
            got = self._route(int(i), L, pos, static, a)
            if got is None:
                self.failed[i] += 1
                continue
            pts, drop = got
            if not len(pts) and not drop:
                continue  # the straight segment is free: the robots around are moving
            self.sent[i] += 1
            rng = np.random.default_rng([self.seed, _STREAM, int(i), int(k)])
            if rng.random() < self.p_loss:
                self.next_try[i] = k + self.every  # sent again at the next check
                continue
            if rs_i[i, S.RLEG] != L:
                continue  # the robot has left that leg since its report: it drops it
            _insert(a, int(i), L, pts, drop, self.pass_radius)
            af, ai = a["af"], a["ai"]
            af[i, FA.A_BEST] = np.inf  # the onboard deadlock watch starts again
            ai[i, FA.D_LEG] = -1
            ai[i, FA.D_UNTIL] = k
            self.best[i] = np.inf  # a new waypoint: progress counts from its distance

    def _route(self, i: int, L: int, pos: F, static: NDArray[np.bool_], a: dict[str, Any]
               ) -> tuple[F, int] | None:
        """The new route of robot ``i`` from its leg ``L``: the detour's points and how
        many waypoints it replaces; ``(empty, 0)`` where no robot that will not move
        (``static``) blocks the way; None where no path exists. A pass-through waypoint
        that such a robot covers is replaced, with the path to the next one (up to
        :data:`SKIP` of them); a stop is not. The points of earlier detours still ahead
        are replaced as well."""
        nw = int(a["nwp"][i])
        r = float(self.fp[i])
        others = np.flatnonzero(static)
        others = others[others != i]
        reach = r + self.fp[others]
        start = pos[i]
        ins = a["ins"]
        skipped = 0
        for j in range(L, nw):
            if ins[i, j]:
                continue  # an earlier detour's point: the new path replaces it
            if skipped > SKIP:
                return None
            goal = a["wp"][i, j]
            covered = bool((np.hypot(*(pos[others] - goal).T) < reach).any())
            if covered:
                if a["pthru"][i, j] == 0:
                    return None
                skipped += 1
                continue
            if j == L and not (_segment_distance(pos[others], start, goal) < reach).any():
                return np.zeros((0, 2)), 0  # nothing in the way will stay there
            pts = self._plan(i, pos, others, goal)
            return None if pts is None else (pts, j - L)
        return None

    def _plan(self, i: int, pos: F, others: NDArray[np.int64], goal: F) -> F | None:
        """The detour's intermediate points (K, 2) from robot ``i``'s reported position
        to ``goal`` around the robots ``others``; None where no path exists."""
        g, r = self.grid, float(self.fp[i])
        start = pos[i]
        rc = g.to_cell(np.stack([start, goal]))
        pad = WINDOW_PAD / g.resolution
        r0 = max(0, math.floor(rc[:, 0].min() - pad))
        r1 = min(g.shape[0], math.ceil(rc[:, 0].max() + pad) + 1)
        c0 = max(0, math.floor(rc[:, 1].min() - pad))
        c1 = min(g.shape[1], math.ceil(rc[:, 1].max() + pad) + 1)
        if r1 <= r0 or c1 <= c0:
            return None
        ox, oy = g.to_world(np.array([float(r0), float(c0)]))
        sub = OccupancyGrid(state=g.state[r0:r1, c0:c1], resolution=g.resolution,
                            origin=(float(ox), float(oy), g.origin[2]))
        # the window's extent: its corner cells' centres (the map frame is affine and
        # each rounding step monotone, so these are the extremes over all centres)
        nr, nc = r1 - r0, c1 - c0
        corners = sub.to_world(np.array([[0.5, 0.5], [0.5, nc - 0.5], [nr - 0.5, 0.5],
                                         [nr - 0.5, nc - 0.5]]))
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        near = others[np.all((pos[others] >= lo - 1.0) & (pos[others] <= hi + 1.0), axis=1)]
        state = sub.state.copy()
        at = np.floor(sub.to_cell(pos[near])).astype(np.int64) if len(near) else None
        for q, j in enumerate(near):  # each disc on the cells around it only
            assert at is not None
            w = math.ceil(self.fp[j] / g.resolution) + 1
            a0, a1 = max(0, at[q, 0] - w), min(state.shape[0], at[q, 0] + w + 1)
            b0, b1 = max(0, at[q, 1] - w), min(state.shape[1], at[q, 1] + w + 1)
            if a1 <= a0 or b1 <= b0:
                continue
            rr, cc = np.mgrid[a0:a1, b0:b1]
            cx = sub.to_world(np.stack([rr + 0.5, cc + 0.5], axis=-1))  # as centres()
            disc = np.hypot(cx[..., 0] - pos[j, 0], cx[..., 1] - pos[j, 1]) <= self.fp[j]
            # never on the robot itself
            free = np.hypot(cx[..., 0] - start[0], cx[..., 1] - start[1]) > r + 1.5 * g.resolution
            state[a0:a1, b0:b1][disc & free] = OCCUPIED
        sub = OccupancyGrid(state=state, resolution=g.resolution, origin=sub.origin)
        try:
            plan = plan_path(sub, start, goal, radius=r, corridor=self.corridor)
        except ValidationError:
            return None
        pts = plan.waypoints[:-1]
        keep = np.hypot(pts[:, 0] - start[0], pts[:, 1] - start[1]) > 2.0 * self.pass_radius
        return pts[np.cumsum(keep) > 0]  # drop leading points the robot already holds


def _segment_distance(p: F, a: F, b: F) -> F:
    """Distance (m) of each point of ``p`` (K, 2) to the segment ``a -> b``."""
    ab = b - a
    l2 = float(ab @ ab)
    t = np.clip(((p - a) @ ab) / l2, 0.0, 1.0) if l2 > 0 else np.zeros(len(p))
    return np.hypot(*(p - (a + t[:, None] * ab)).T)


def _insert(a: dict[str, Any], i: int, L: int, pts: F, drop: int, pass_radius: float
            ) -> None:
    """Robot ``i``'s mission from its leg ``L`` becomes the waypoints ``pts`` (m, 2),
    then its waypoints from ``L + drop`` on; the per-leg arrays grow where the mission
    no longer fits (module doc)."""
    m = pts.shape[0]
    nw = int(a["nwp"][i])
    nn = nw + m - drop
    if nn > a["wp"].shape[1]:
        grow = nn - a["wp"].shape[1]
        for key in ("wp", "rad", "pthru", "ins"):  # padding repeats the last waypoint
            a[key] = np.ascontiguousarray(np.concatenate(
                [a[key], np.repeat(a[key][:, -1:], grow, axis=1)], axis=1))
        for key, fill in (("leg_f", np.nan), ("leg_i", 0), ("sch_rec", np.nan)):
            if a.get(key) is not None:
                pad = np.full((a[key].shape[0], grow, a[key].shape[2]), fill, a[key].dtype)
                a[key] = np.ascontiguousarray(np.concatenate([a[key], pad], axis=1))
    wp, rad, pt = a["wp"], a["rad"], a["pthru"]
    d = wp[i, L] - (pts[0] if m else wp[i, L + drop])  # the current leg's frame moves
    for arr, new in ((wp, pts), (rad, np.full(m, pass_radius)), (pt, np.ones(m, pt.dtype)),
                     (a["ins"], np.ones(m, np.bool_))):
        rest = arr[i, L + drop:nw].copy()
        arr[i, L:L + m] = new
        arr[i, L + m:nn] = rest
        arr[i, nn:] = arr[i, nn - 1]
    a["nwp"][i] = nn
    # the books: leg L keeps the current leg's (its start in the new frame); the legs
    # after it have not started: none has any
    for key, fill in (("leg_f", np.nan), ("leg_i", 0), ("sch_rec", np.nan)):
        arr = a.get(key)
        if arr is not None:
            arr[i, L + 1:] = fill
    a["leg_f"][i, L, S.LX0] += d[0]
    a["leg_f"][i, L, S.LY0] += d[1]
    rs_f, sp_f, sp_i = a["rs_f"], a["sp_f"], a["sp_i"]
    rs_f[i, S.RX] += d[0]
    rs_f[i, S.RY] += d[1]
    rs_f[i, S.RE] = wrap_angle(rs_f[i, S.RTH] - math.atan2(-rs_f[i, S.RY], -rs_f[i, S.RX]))
    rep_f, rep_i = a["rep_f"], a["rep_i"]
    fly = (rep_i[i, :, S.PUSED] == 1) & (rep_i[i, :, S.PLEG] == L)
    rep_f[i, fly, S.PX] += d[0]
    rep_f[i, fly, S.PY] += d[1]
    rep_f[i, fly, S.PE] = wrap_angle(rep_f[i, fly, S.PTH] - np.arctan2(-rep_f[i, fly, S.PY],
                                                                  -rep_f[i, fly, S.PX]))
    if sp_i[i, S.SLEG] == L:
        sp_f[i, S.SX] += d[0]
        sp_f[i, S.SY] += d[1]
        sp_f[i, S.SE] = wrap_angle(sp_f[i, S.STH] - math.atan2(-sp_f[i, S.SY], -sp_f[i, S.SX]))
    # the next report forces a command (first of a leg): until then the supervisor's
    # keepalives carry leg L + 1's tag (and books), which the robot does not take; the
    # commands on their way for the old leg L are dropped as well
    if sp_i[i, S.SLEGEVAL] == L:
        sp_i[i, S.SLEGEVAL] = L + 1
    inbox = a["inbox_i"]
    inbox[i, inbox[i, :, S.ILEG] == L, S.ILEG] = -1
    q = a["queue_i"]
    q[(q[:, S.M_ROBOT] == i) & (q[:, S.M_LEG] == L), S.M_LEG] = -1
