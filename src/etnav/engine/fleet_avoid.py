"""Onboard collision avoidance in the fleet engine (Numba), compiled only when used.

:func:`etnav.engine.fleet_kernel.advance` takes ``avd``: ``None`` (no avoidance; Numba
compiles these calls away) or the tuple built by
:func:`etnav.fleet.simulate.simulate_fleet` (layout below). With it, the fleet runs tick
by tick (robots interact), and per tick:

1. :func:`snapshot` (serial, before the parallel loop): every robot's centre and
   look-ahead point at the tick, hashed into a spatial grid of cells of ``sense_radius``
   (a counting table of linked lists: linear in the number of robots, whatever its
   extent). Robots that have finished or stopped stay in it: they are still there.
2. On each robot, at the start of every piece of the sample (:func:`filtered`): the
   command it holds goes through the safety filter of :mod:`etnav.engine.cbf` (the rows of
   :func:`~etnav.engine.cbf.unicycle_rows` against the ``KNB`` nearest robots of the
   snapshot within ``sense_radius``, each seen with the sensor stage's noise
   ``P_NOISE`` per axis (stream ``NEIGHBOUR``: a draw per robot, neighbour and tick), and
   the blocked cells nearest to four probes of the map, seen exactly, solved by
   :func:`~etnav.engine.cbf.qp2_rows`); the robot moves on the exact arc
   of the filtered command. Before the filter, the *right-hand rule* turns the
   reference's point velocity right by up to ``detour_angle`` as the gap to the nearest
   robot ahead closes within ``right_hand_range`` (two robots head to head both turn
   right and pass). Robots read only the snapshot and write only their own rows, so the
   result does not depend on the number of threads.
3. After the move (:func:`progress`): a robot whose distance to its waypoint has not
   shrunk by ``progress`` (m) for ``window`` ticks while its filter acted is in a
   *deadlock*, counted. For ``detour`` ticks its reference becomes: backing away at half
   speed from the moving robots of lower index within ``yield_range`` (priority by index,
   deterministic), or, with none, a pursuit at full speed of the point 1 m ahead of its
   projection on its planned segment (previous waypoint to waypoint), turned right by
   ``detour_angle`` (left on every second deadlock of the robot, so a detour that pressed
   it into a wall is not repeated), through the same filter. A deadlock still open when
   the robot's mission ends by the time limit is *unresolved*.

What the supervisor sees is unchanged: the robot reports its pose and the command it
holds (not the filtered one), and the trigger (9) runs on the reported pose; a filter
that bends the path shows up there as a pose that drifts from the prediction.

``avd = (fp, par, ipar, snap, cell, head, nxt, obs_p, obs_d, gmeta, af, ai, G, hq, nbj,
nbd, x0, nbp)``: ``fp`` (N,) footprint radii (m); ``par`` float64 ``[P_*]``; ``ipar`` int64
``[I_*]``; ``snap`` (N, :data:`NSNAP`) scratch; ``cell`` (N, 2) int64, ``head`` (T,) and
``nxt`` (N,) int64 the hash grid (``T`` a power of two); ``obs_p`` (H, W, 2) per map cell
the world point of the nearest blocked cell's centre and ``obs_d`` (H, W) its distance
(m, inf: none); ``gmeta`` ``[ox, oy, cos, sin, resolution, has_map]``; ``af`` (N,
:data:`NAF`), ``ai`` (N, :data:`NAI`) per-robot results and state; ``G`` (N, KNB + 8, 2),
``hq`` (N, KNB + 8), ``nbj`` (N, KNB) int64, ``nbd`` (N, KNB) scratch; ``x0`` (N, 2) the
starts (m); ``nbp`` (N, KNB, 2) scratch, the sensed neighbours' points.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .cbf import qp2_rows
from .fleet_state import INVALID, RLEG, RSTATUS, RTH, RUNNING, RX, RY
from .jit import CACHE
from .rng import NEIGHBOUR, block, normal

#: The entries of ``avd`` with one row per robot (the others are shared by all robots):
#: a block of robots runs on these rows' slices (the single-robot engine's chunks).
ROBOT_ROWS = (0, 3, 4, 6, 10, 11, 12, 13, 14, 15, 16, 17)
#: ``P_NOISE``: standard deviation of each axis of a sensed neighbour's position (m;
#: 0: exact), the sensor stage's ``noise_xy``
(P_MARGIN, P_SENSE, P_GAMMA, P_LOOK, P_WTURN, P_PROG, P_ANGLE, P_RHR, P_YIELD,
 P_NOISE) = range(10)
NPAR = 10
#: ``I_SEED``: the stages' seed (the draws of ``P_NOISE``)
I_KNB, I_WINDOW, I_DETOUR, I_SEED = range(4)
NIPAR = 4
S_CX, S_CY, S_PX, S_PY, S_ON, S_C, S_S = range(7)
NSNAP = 7
#: per robot: time the filter changed the command (s), smallest centre distance to another
#: robot and smallest distance from the centre to a blocked cell's centre at the ticks (m),
#: the best distance to the current waypoint (m)
A_ACT, A_MINSEP, A_MINOBS, A_BEST = range(4)
NAF = 4
#: per robot: deadlocks, infeasible filter QPs, tick of the last progress, detour until
#: tick, leg of ``A_BEST``, ticks the filter acted since the last progress, whether it is
#: in a deadlock that has not yet ended in progress
D_COUNT, D_INFEAS, D_LASTPROG, D_UNTIL, D_LEG, D_ACTED, D_OPEN = range(7)
NAI = 7

_H1 = 73856093
_H2 = 19349663


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _hash(cx, cy, mask):  # pragma: no cover - compiled
    return ((cx * _H1) ^ (cy * _H2)) & mask


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def snapshot(n, rs_f, rs_i, wp, avd):  # pragma: no cover - compiled
    """Fill the snapshot and the hash grid from the robots' state (step 1 above)."""
    par, snap, cell, head, nxt = avd[1], avd[3], avd[4], avd[5], avd[6]
    look = par[P_LOOK]
    cs = par[P_SENSE]
    mask = head.shape[0] - 1
    for t in range(head.shape[0]):
        head[t] = -1
    for j in range(n):
        if rs_i[j, RSTATUS] == INVALID:
            snap[j, S_ON] = 0.0
            nxt[j] = -1
            continue
        leg = rs_i[j, RLEG]
        x = rs_f[j, RX] + wp[j, leg, 0]
        y = rs_f[j, RY] + wp[j, leg, 1]
        th = rs_f[j, RTH]
        px = x + look * math.cos(th)
        py = y + look * math.sin(th)
        snap[j, S_CX] = x
        snap[j, S_CY] = y
        snap[j, S_PX] = px
        snap[j, S_PY] = py
        snap[j, S_ON] = 1.0 if rs_i[j, RSTATUS] == RUNNING else 2.0  # 2: stopped
        snap[j, S_C] = math.cos(th)
        snap[j, S_S] = math.sin(th)
        cx = np.int64(math.floor(px / cs))
        cy = np.int64(math.floor(py / cs))
        cell[j, 0] = cx
        cell[j, 1] = cy
        b = _hash(cx, cy, mask)
        nxt[j] = head[b]
        head[b] = j


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _nearest_obstacle(px, py, gmeta, obs_p, obs_d):  # pragma: no cover - compiled
    """The map cell under ``(px, py)``: its nearest blocked point and distance (inf: none
    or off the map)."""
    if gmeta[5] == 0.0:
        return 0.0, 0.0, np.inf
    dx = px - gmeta[0]
    dy = py - gmeta[1]
    u = gmeta[2] * dx + gmeta[3] * dy
    v = -gmeta[3] * dx + gmeta[2] * dy
    r = math.floor(v / gmeta[4])
    c = math.floor(u / gmeta[4])
    if r < 0 or c < 0 or r >= obs_d.shape[0] or c >= obs_d.shape[1]:
        return 0.0, 0.0, -np.inf  # off the map: as inside an obstacle
    ri = np.int64(r)
    ci = np.int64(c)
    return obs_p[ri, ci, 0], obs_p[ri, ci, 1], obs_d[ri, ci]


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def filtered(i, k, first, x, y, c, s, u1h, u2h, u1max, u2max, gx, gy, bx, by, avd
             ):  # pragma: no cover - compiled
    """The command robot ``i`` applies at world pose ``(x, y)``, heading ``(c, s) = (cos,
    sin)``, holding ``(u1h, u2h)``, at tick ``k`` with its waypoint at ``(gx, gy)``;
    returns ``(u1, u2, active)``. ``first``: the sample's first piece (the pose is the
    snapshot's), where the separations at the tick are recorded."""
    fp, par, ipar, snap, cell, head, nxt = avd[0], avd[1], avd[2], avd[3], avd[4], avd[5], avd[6]
    obs_p, obs_d, gmeta, af, ai, G, hq, nbj, nbd = (avd[7], avd[8], avd[9], avd[10], avd[11],
                                                    avd[12], avd[13], avd[14], avd[15])
    look = par[P_LOOK]
    sense = par[P_SENSE]
    margin = par[P_MARGIN]
    gam = par[P_GAMMA]
    sw = math.sqrt(par[P_WTURN])
    knb = ipar[I_KNB]
    mask = head.shape[0] - 1
    px = x + look * c
    py = y + look * s
    # the KNB nearest robots of the snapshot within the sensing radius
    m = 0
    cx0 = np.int64(math.floor(px / sense))
    cy0 = np.int64(math.floor(py / sense))
    for ox in range(-1, 2):
        for oy in range(-1, 2):
            cx = cx0 + ox
            cy = cy0 + oy
            j = head[_hash(cx, cy, mask)]
            while j >= 0:
                if j != i and cell[j, 0] == cx and cell[j, 1] == cy:
                    ddx = px - snap[j, S_PX]
                    ddy = py - snap[j, S_PY]
                    d2 = ddx * ddx + ddy * ddy
                    if d2 <= sense * sense:
                        if first:
                            dc = math.hypot(x - snap[j, S_CX], y - snap[j, S_CY])
                            if dc < af[i, A_MINSEP]:
                                af[i, A_MINSEP] = dc
                        # insertion into the sorted list of the nearest (ties: lower j)
                        p = m if m < knb else knb
                        while p > 0 and (nbd[i, p - 1] > d2 or (nbd[i, p - 1] == d2
                                                                 and nbj[i, p - 1] > j)):
                            if p < knb:
                                nbd[i, p] = nbd[i, p - 1]
                                nbj[i, p] = nbj[i, p - 1]
                            p -= 1
                        if p < knb:
                            nbd[i, p] = d2
                            nbj[i, p] = j
                            if m < knb:
                                m += 1
                j = nxt[j]
    # the neighbours' sensed look-ahead points: the snapshot's, with the sensor stage's
    # noise per axis drawn per robot, neighbour and tick (the same for every piece of
    # the sample)
    nbp = avd[17]
    sig = par[P_NOISE]
    for q in range(m):
        j = nbj[i, q]
        if sig > 0.0:
            seed = ipar[I_SEED]
            w0, w1, _, _ = block(seed, NEIGHBOUR, i, k, j)
            nbp[i, q, 0] = snap[j, S_PX] + sig * normal(w0, seed, NEIGHBOUR, i, k, 2 * j)
            nbp[i, q, 1] = snap[j, S_PY] + sig * normal(w1, seed, NEIGHBOUR, i, k, 2 * j + 1)
            ddx = px - nbp[i, q, 0]
            ddy = py - nbp[i, q, 1]
            nbd[i, q] = ddx * ddx + ddy * ddy
        else:
            nbp[i, q, 0] = snap[j, S_PX]
            nbp[i, q, 1] = snap[j, S_PY]
    # the reference: the held command, or the detour of a deadlock
    ca = math.cos(par[P_ANGLE])
    sa = math.sin(par[P_ANGLE])
    if k < ai[i, D_UNTIL]:
        # a deadlock: yield to the robots of higher priority (lower index) close by,
        # moving away from them; the robot of the highest priority around detours
        ax = 0.0
        ay = 0.0
        if par[P_YIELD] > 0.0:
            for q in range(m):
                j = nbj[i, q]
                dn = math.sqrt(nbd[i, q])
                if j < i and snap[j, S_ON] == 1.0 and dn > 0.0 and dn - (
                        fp[i] + fp[j] + margin + 2.0 * look) < par[P_YIELD]:
                    ax += (px - nbp[i, q, 0]) / dn
                    ay += (py - nbp[i, q, 1]) / dn
        an = math.hypot(ax, ay)
        dx = gx - x
        dy = gy - y
        # back to the planned segment b -> g: a point 1 m beyond the robot's projection
        # on it (the planner keeps the segment clear of the map)
        sx = gx - bx
        sy = gy - by
        l2 = sx * sx + sy * sy
        if l2 > 0.0:
            tt = ((x - bx) * sx + (y - by) * sy) / l2
            tt = min(max(tt, 0.0) + 1.0 / math.sqrt(l2), 1.0)
            dx = bx + tt * sx - x
            dy = by + tt * sy - y
        dn = math.hypot(dx, dy)
        if an > 0.0:
            vx = 0.5 * u1max * ax / an
            vy = 0.5 * u1max * ay / an
            r1 = c * vx + s * vy
            r2 = (-s * vx + c * vy) / look
        elif dn > 0.0:
            # turned right by the angle; every second deadlock of the robot, left (a
            # detour that pressed it into a wall is not repeated)
            sd = sa if ai[i, D_COUNT] % 2 == 1 else -sa
            vx = u1max * (ca * dx + sd * dy) / dn
            vy = u1max * (-sd * dx + ca * dy) / dn
            r1 = c * vx + s * vy
            r2 = (-s * vx + c * vy) / look
        else:
            r1 = 0.0
            r2 = 0.0
    else:
        r1 = u1h
        r2 = u2h
        rhr = par[P_RHR]
        if rhr > 0.0 and m > 0:
            # the right-hand rule: with robots close ahead, the point's velocity turns
            # right, by up to the angle as the nearest gap ahead closes to 0
            wmax = 0.0
            for q in range(m):
                j = nbj[i, q]
                dx = nbp[i, q, 0] - px
                dy = nbp[i, q, 1] - py
                dn = math.sqrt(nbd[i, q])
                if dn > 0.0:
                    ahead = (dx * c + dy * s) / dn
                    if ahead > 0.0:
                        gap = dn - (fp[i] + fp[j] + margin + 2.0 * look)
                        w = ahead * min(max(1.0 - gap / rhr, 0.0), 1.0)
                        if w > wmax:
                            wmax = w
            if wmax > 0.0:
                cb = math.cos(wmax * par[P_ANGLE])
                sb = math.sin(wmax * par[P_ANGLE])
                vx = r1 * c - look * r2 * s
                vy = r1 * s + look * r2 * c
                wx = cb * vx + sb * vy
                wy = -sb * vx + cb * vy
                r1 = c * wx + s * wy
                r2 = (-s * wx + c * wy) / look
    r1 = min(max(r1, -u1max), u1max)
    r2 = min(max(r2, -u2max), u2max)
    for q in range(m):
        j = nbj[i, q]
        dd = fp[i] + fp[j] + margin + 2.0 * look
        dx = px - nbp[i, q, 0]
        dy = py - nbp[i, q, 1]
        G[i, q, 0] = -2.0 * (dx * c + dy * s)
        G[i, q, 1] = -2.0 * look * (-dx * s + dy * c) / sw
        hq[i, q] = 0.5 * gam * (dx * dx + dy * dy - dd * dd)
    # the nearest blocked cells (their centres, less a cell diagonal: the bound of
    # OccupancyGrid.clearance) seen from
    # the point and from three probes a footprint ahead, left and right of it: near a
    # corner or in a door these are the different walls
    if first:
        _, _, cd = _nearest_obstacle(x, y, gmeta, obs_p, obs_d)
        if cd < af[i, A_MINOBS]:
            af[i, A_MINOBS] = cd
    dd = fp[i] + margin + look + math.sqrt(2.0) * gmeta[4]
    rr = fp[i] + margin
    m0 = m
    for probe in range(4):
        ex = px
        ey = py
        if probe == 1:
            ex += rr * c
            ey += rr * s
        elif probe == 2:
            ex -= rr * s
            ey += rr * c
        elif probe == 3:
            ex += rr * s
            ey -= rr * c
        qx, qy, qd = _nearest_obstacle(ex, ey, gmeta, obs_p, obs_d)
        if not (qd <= sense + rr and qd > -np.inf):
            continue
        dx = px - qx
        dy = py - qy
        if dx * dx + dy * dy > sense * sense:
            continue
        dup = False
        for q in range(m0, m):
            if hq[i, q] == gam * (dx * dx + dy * dy - dd * dd) and G[i, q, 0] == -2.0 * (
                    dx * c + dy * s):
                dup = True
        if dup:
            continue
        G[i, m, 0] = -2.0 * (dx * c + dy * s)
        G[i, m, 1] = -2.0 * look * (-dx * s + dy * c) / sw
        hq[i, m] = gam * (dx * dx + dy * dy - dd * dd)
        m += 1
    if m == 0 and k >= ai[i, D_UNTIL]:
        return r1, r2, False  # nothing near: the held command, as without the filter
    u1, u2, ok = qp2_rows(r1, r2, sw, G, hq, i, m, u1max, u2max)
    if not ok:
        ai[i, D_INFEAS] += 1
    active = (abs(u1 - u1h) > 1e-9 or abs(u2 - u2h) > 1e-9)
    if first and active:
        ai[i, D_ACTED] += 1
    return u1, u2, active


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def filter_piece(i, k, first, x, y, c, s, u1, u2, u1max, u2max, wp, leg, avd
                 ):  # pragma: no cover - compiled
    """:func:`filtered` for robot ``i`` at ``(x, y)`` relative to its waypoint ``leg``
    (the plain and the staged robot tick's call: where the leg began is the waypoint
    before, or the start)."""
    gx = wp[i, leg, 0]
    gy = wp[i, leg, 1]
    bx = wp[i, leg - 1, 0] if leg > 0 else avd[16][i, 0]
    by = wp[i, leg - 1, 1] if leg > 0 else avd[16][i, 1]
    return filtered(i, k, first, x + gx, y + gy, c, s, u1, u2, u1max, u2max, gx, gy, bx, by,
                    avd)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def progress(i, k, x, y, leg, avd):  # pragma: no cover - compiled
    """Step 3 of the module doc for robot ``i``, still running after its move to tick
    ``k`` (``x, y`` relative to its waypoint ``leg``)."""
    par, ipar, ai, af = avd[1], avd[2], avd[11], avd[10]
    d = math.hypot(x, y)
    if leg != ai[i, D_LEG] or d < af[i, A_BEST] - par[P_PROG]:
        af[i, A_BEST] = d
        ai[i, D_LEG] = leg
        ai[i, D_LASTPROG] = k
        ai[i, D_ACTED] = 0
        if k >= ai[i, D_UNTIL]:
            ai[i, D_OPEN] = 0
        return
    if (k - ai[i, D_LASTPROG] >= ipar[I_WINDOW] and ai[i, D_ACTED] > 0
            and k >= ai[i, D_UNTIL]):
        ai[i, D_COUNT] += 1
        ai[i, D_OPEN] = 1
        ai[i, D_UNTIL] = k + ipar[I_DETOUR]
        ai[i, D_LASTPROG] = k
        ai[i, D_ACTED] = 0
