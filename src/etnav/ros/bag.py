"""ROS 2 bags (rosbag2 folder: ``metadata.yaml`` + MCAP storage) of etnav's runs.

Per robot ``R``: ``/R/cmd_vel`` (``geometry_msgs/msg/Twist``, or ``TwistStamped`` on
request, one per downlink message the supervisor emitted, stamped at its emission time),
``/R/odom`` (``nav_msgs/msg/Odometry`` at every tick: true pose and the velocity the
robot holds, zero covariances: the pose is exact), ``/R/goal``
(``geometry_msgs/msg/PoseStamped``, one per waypoint, at the start of its leg); for a
run of :func:`etnav.simulate` or a fleet with stages ``/R/odometry/filtered``
(``Odometry`` at every tick, a fleet's at every tick with a new report: the observer's
estimate, which the law and the trigger used, with its covariance: the EKF's, or with
the other observers the sensor's noise, ``noise_xy^2`` on x and y and ``noise_theta^2``
on yaw); fleet-wide ``/tf`` (``tf2_msgs/msg/TFMessage`` at every tick: ``odom
-> R/base_link`` per robot, the odometry's pose, and ``map -> odom`` (identity) where
there is a map), ``/clock`` (``rosgraph_msgs/msg/Clock``, the simulated time at every
tick) and ``/diagnostics`` (``diagnostic_msgs/msg/DiagnosticArray``, one status per
robot, every simulated second and at the end). All times are simulated time: bag
timestamps and header stamps are equal. Each topic's offered QoS profile is in
``metadata.yaml`` (:mod:`etnav.ros.qos`). See ``docs/ros.md``.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from ..fleet.result import FleetResult, MissionStatus, TickFlag
from ..results import SimulationResult, Status
from . import messages as M
from .qos import offered_qos

__all__ = ["RobotTrack", "check_bag_path", "fleet_tracks", "run_tracks", "write_bag",
           "write_fleet_bag", "write_run_bag"]

F = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RobotTrack:
    """What a bag holds of one robot.

    Attributes
    ----------
    name : str
        Robot name (the topic prefix ``/<name>/``).
    t : (K,) array
        Tick times, s (one ``odom`` each).
    X : (K, 3) array
        True pose ``[x, y, theta]`` (m, m, rad) at those times.
    V : (K, 2) array
        Velocity ``[u1, u2]`` (m/s, rad/s) the robot holds at those times.
    cmd_t : (C,) array
        Emission times of the commands, s (one ``cmd_vel`` each).
    cmd_u : (C, 2) array
        The commands ``[u1, u2]``.
    goal_t : (G,) array
        Start time of each leg, s.
    goals : (G, 2) array
        Waypoints ``[x, y]``, m.
    status : (D,) list of (level, message, values)
        Mission status at the diagnostics times ``diag_t`` (shared by the fleet).
    estimate, estimate_cov : (E,) x 3 and (E, 3, 3) arrays, or None
        With stages: the observer's estimate of the pose at the first ``E`` ticks
        ``t[:E]`` and its covariance (``/<name>/odometry/filtered``); rows of NaN (a
        fleet's ticks without a new report) are left out.
    """

    name: str
    t: F
    X: F
    V: F
    cmd_t: F
    cmd_u: F
    goal_t: F
    goals: F
    status: list[tuple[int, str, dict[str, Any]]] = field(default_factory=list)
    estimate: F | None = None
    estimate_cov: F | None = None


def check_bag_path(option: str, value: str | os.PathLike[str]) -> Path:
    """The bag folder ``value``, checked before a run: it must not exist yet (rosbag2
    writes a new folder) and its parent must be a folder."""
    path = Path(value)
    if path.exists():
        raise ValidationError(option, str(value), "a folder that does not exist yet "
                              "(a rosbag2 writer creates it)")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise ValidationError(option, str(value), f"a path in an existing folder "
                              f"({parent} is not one)")
    return path


def diag_ticks(n_ticks: int, h: float) -> NDArray[np.int64]:
    """Ticks carrying a ``/diagnostics`` message: every ``round(1 / h)`` ticks (each
    simulated second) from 0, and the last tick."""
    step = max(1, round(1.0 / h))
    k = np.arange(0, n_ticks, step, dtype=np.int64)
    if n_ticks and k[-1] != n_ticks - 1:
        k = np.append(k, n_ticks - 1)
    return k


def run_tracks(result: SimulationResult, name: str = "robot",
               runs: Sequence[int] | None = None) -> tuple[list[RobotTrack], F]:
    """Tracks of runs of :func:`etnav.simulate` (needs ``record=True`` and a sampled
    trigger), named ``name`` (one run) or ``name_<i>``; returns ``(tracks, diag_t)``.

    The waypoint is the origin, the one goal, stamped 0. ``odom`` has the
    ``n_ticks + 1`` recorded states (the last at the end time ``T``, velocity zero: the
    run is over); ``cmd_vel`` the ``updates`` commands at the ticks that sent them."""
    if result._record is not None and result._record[0] == "continuous":
        raise ValidationError("trigger", "continuous", "a sampled trigger (periodic, event): "
                              "a bag holds the commands sent at ticks")
    idx = list(range(len(result))) if runs is None else list(runs)
    tracks = []
    diag_all: list[F] = []
    for i in idx:
        tr = result.trajectory(i)
        K = len(tr.U)
        V = np.vstack([tr.U, np.zeros((1, 2))])
        h = float(tr.t[1] - tr.t[0]) if K >= 2 else max(float(tr.t[-1]), 1.0)
        dk = diag_ticks(K + 1, h)
        st = Status(int(result.status[i]))
        status = []
        for k in dk:
            end = k == K
            level = M.OK if (not end or st == Status.CONVERGED) else M.ERROR
            msg = result.messages[i] if end else "running"
            status.append((level, msg, {"t": f"{tr.t[k]:.9g}", "x": f"{tr.X[k, 0]:.9g}",
                                        "y": f"{tr.X[k, 1]:.9g}",
                                        "messages": int(tr.sent[:k].sum())}))
        tracks.append(RobotTrack(
            name=name if len(idx) == 1 and runs is None else f"{name}_{i}",
            t=tr.t.copy(), X=tr.X.copy(), V=V, cmd_t=tr.event_times.copy(),
            cmd_u=tr.U[tr.sent].copy(), goal_t=np.zeros(1), goals=np.zeros((1, 2)),
            status=status, estimate=None if tr.estimate is None else tr.estimate.copy(),
            estimate_cov=None if tr.covariance is None else tr.covariance.copy()))
        diag_all.append(tr.t[dk])
    # one /diagnostics message per time; runs of a batch may have other end times
    diag_t = np.unique(np.concatenate(diag_all)) if diag_all else np.zeros(0)
    return tracks, diag_t


def fleet_tracks(result: FleetResult, names: Sequence[str] | None = None
                 ) -> tuple[list[RobotTrack], F]:
    """Tracks of a fleet run (needs ``record=True``); robot ``i`` is ``names[i]`` or
    ``robot_<i>``; returns ``(tracks, diag_t)``.

    ``odom`` at every tick of the run (a robot past its mission holds still),
    ``cmd_vel`` at the ticks with :attr:`TickFlag.SENT` (commands, keepalives and
    repairs: :attr:`FleetResult.n_messages`), ``goal`` for each leg started."""
    if result.positions is None or result.velocities is None or result.commands is None \
            or result.flags is None:
        raise ValidationError("record", False, "True: run the fleet with record=True")
    n = len(result)
    if names is None:
        names = [f"robot_{i}" for i in range(n)]
    if len(names) != n:
        raise ValidationError("names", f"{len(names)} names", f"{n}, one per robot")
    t = result.times
    dk = diag_ticks(len(t), result.h)
    tracks = []
    for i in range(n):
        sent = (result.flags[i] & TickFlag.SENT) != 0
        started = np.isfinite(result.leg_t0[i])
        leg_end = result.leg_t0[i] + result.leg_T[i]  # NaN for unfinished legs
        wd = (result.flags[i] & TickFlag.WATCHDOG) != 0
        st = MissionStatus(int(result.status[i]))
        status = []
        for k in dk:
            tk = t[k]
            done = int(np.sum(leg_end <= tk + 1e-12))
            over = math.isfinite(result.T[i]) and tk >= result.T[i]
            if over and st == MissionStatus.COMPLETED:
                level, msg = M.OK, "completed"
            elif over:
                level, msg = M.ERROR, st.name.lower()
            elif wd[k]:
                level, msg = M.WARN, "watchdog: stopped"
            else:
                level, msg = M.OK, "running"
            if k == len(t) - 1:
                msg = result.messages[i]
            status.append((level, msg, {
                "legs_done": done, "waypoints": int(result.n_waypoints[i]),
                "x": f"{result.positions[i, k, 0]:.9g}", "y": f"{result.positions[i, k, 1]:.9g}",
                "messages": int(sent[:k + 1].sum())}))
        tracks.append(RobotTrack(
            name=names[i], t=t.copy(), X=result.positions[i].copy(),
            V=result.velocities[i].copy(), cmd_t=t[sent].copy(),
            cmd_u=result.commands[i][sent].copy(), goal_t=result.leg_t0[i][started].copy(),
            goals=result.waypoints[i, : int(result.n_waypoints[i])][started[
                : int(result.n_waypoints[i])]].copy(), status=status,
            estimate=None if result.estimates is None else result.estimates[i].copy(),
            estimate_cov=None if result.estimate_cov is None
            else result.estimate_cov[i].copy()))
    return tracks, t[dk]


def write_bag(path: str | os.PathLike[str], tracks: Sequence[RobotTrack], diag_t: F,
              metadata: dict[str, str] | None = None, world: Any = None,
              plans: Sequence[Any] | None = None, cmd_vel_stamped: bool = False,
              routes: Sequence[Any] | None = None) -> Path:
    """Write ``tracks`` as a rosbag2 folder (version 9, MCAP storage) at ``path``.

    Messages are written in time order (ties: ``/clock``, ``odom`` (the report) robot by
    robot, ``/tf``, ``goal``, ``cmd_vel`` (the decision on it), ``/diagnostics``);
    ``cmd_vel_stamped``: ``cmd_vel`` as ``geometry_msgs/msg/TwistStamped``. The folder
    appears complete or not at all: it is written inside a hidden temporary folder
    beside ``path`` and moved.
    ``metadata`` goes into the bag's ``custom_data``. With a ``world``
    (:class:`etnav.fleet.world.World`) the bag also has ``/map``
    (``nav_msgs/msg/OccupancyGrid``, once at the start) and, where it has
    ``[[obstacles]]``, ``/obstacles`` (``visualization_msgs/msg/MarkerArray``: each
    obstacle's outline, a line strip named after it), and ``plans`` (per track, the
    start and the waypoints, (K, 2)) go to ``/<robot>/plan`` (``nav_msgs/msg/Path``);
    ``routes`` (the same, per track, for any fleet) to ``/waypoints``
    (``visualization_msgs/msg/MarkerArray``, :func:`etnav.ros.messages.waypoint_markers`)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = Path(path)
    if path.exists():
        raise ValidationError("path", str(path), "a folder that does not exist yet")
    # the storage file is named after the folder: write path.name inside a hidden folder
    box = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    if box.exists():
        shutil.rmtree(box)
    tmp = box / path.name
    entries: list[tuple[int, int, int, int, bytes]] = []  # (ns, order, robot, conn, data)
    topics: list[tuple[str, str]] = []

    def conn(topic: str, msgtype: str) -> int:
        topics.append((topic, msgtype))
        return len(topics) - 1

    frames: dict[int, list[tuple[str, str, float, float, float]]] = {}  # /tf per time
    for r, tr in enumerate(tracks):
        c_cmd = conn(f"/{tr.name}/cmd_vel", M.TWIST_STAMPED if cmd_vel_stamped else M.TWIST)
        c_goal = conn(f"/{tr.name}/goal", M.POSE_STAMPED)
        c_odom = conn(f"/{tr.name}/odom", M.ODOMETRY)
        for tc, u in zip(tr.cmd_t, tr.cmd_u, strict=True):
            entries.append((M.nanoseconds(tc), 2, r, c_cmd, M.serialize(
                M.twist_stamped(tc, tr.name, u[0], u[1]) if cmd_vel_stamped else
                M.twist(u[0], u[1]))))
        for tg, g in zip(tr.goal_t, tr.goals, strict=True):
            entries.append((M.nanoseconds(tg), 1, r, c_goal,
                            M.serialize(M.pose_stamped(tg, g[0], g[1]))))
        for tk, x, v in zip(tr.t, tr.X, tr.V, strict=True):
            ns = M.nanoseconds(tk)
            entries.append((ns, 0, r, c_odom,
                            M.serialize(M.odometry(tk, tr.name, x[0], x[1], x[2], v[0],
                                                   v[1]))))
            frames.setdefault(ns, []).append((M.WORLD_FRAME, f"{tr.name}/base_link",
                                             float(x[0]), float(x[1]), float(x[2])))
        if tr.estimate is not None and tr.estimate_cov is not None:
            # the observer's estimate at the ticks, as robot_localization names its output
            c_est = conn(f"/{tr.name}/odometry/filtered", M.ODOMETRY)
            for tk, e, v, P in zip(tr.t, tr.estimate, tr.V, tr.estimate_cov, strict=False):
                if not np.isfinite(e).all():  # (a fleet: a tick without a new report)
                    continue
                entries.append((M.nanoseconds(tk), 0, r, c_est, M.serialize(M.odometry(
                    tk, tr.name, e[0], e[1], e[2], v[0], v[1], pose_cov=P))))
    # per tick one /tf of every robot there (after their odom) and the /clock (first)
    c_tf, c_clock = conn("/tf", M.TF), conn("/clock", M.CLOCK)
    fixed = [] if world is None else [(M.MAP_FRAME, M.WORLD_FRAME, 0.0, 0.0, 0.0)]
    for ns, tfs in frames.items():
        t = ns * 1e-9
        entries.append((ns, 0, len(tracks), c_tf, M.serialize(M.tf_message(t, fixed + tfs))))
        entries.append((ns, -4, 0, c_clock, M.serialize(M.clock(t))))
    t0 = float(diag_t[0]) if len(diag_t) else 0.0
    for r, (tr, pl) in enumerate(zip(tracks, plans or [], strict=False)):
        entries.append((M.nanoseconds(t0), -1, r, conn(f"/{tr.name}/plan", M.PATH),
                        M.serialize(M.path(t0, pl))))
    if routes is not None:  # every robot's start and waypoints, for RViz and Foxglove
        entries.append((M.nanoseconds(t0), -1, len(tracks), conn("/waypoints", M.MARKER_ARRAY),
                        M.serialize(M.waypoint_markers(t0, [
                            (tr.name, rt) for tr, rt in zip(tracks, routes, strict=True)]))))
    if world is not None:
        g = world.grid
        entries.append((M.nanoseconds(t0), -2, 0, conn("/map", M.OCCUPANCY_GRID),
                        M.serialize(M.occupancy_grid(t0, g.state, g.resolution, g.origin))))
        rings = [(o.name, np.asarray(part.exterior.coords)) for o in world.obstacles
                 for part in getattr(o.geometry, "geoms", [o.geometry])]
        if rings:
            entries.append((M.nanoseconds(t0), -3, 0, conn("/obstacles", M.MARKER_ARRAY),
                            M.serialize(M.marker_array(t0, rings))))
    c_diag = conn("/diagnostics", M.DIAGNOSTIC_ARRAY)
    for d, td in enumerate(diag_t):
        sts = []
        for tr in tracks:
            # a run whose diagnostics end earlier reports its last status
            sts.append((tr.status[min(d, len(tr.status) - 1)][0], tr.name,
                        tr.status[min(d, len(tr.status) - 1)][1],
                        tr.status[min(d, len(tr.status) - 1)][2]) if tr.status else
                       (M.OK, tr.name, "", {}))
        entries.append((M.nanoseconds(td), 3, 0, c_diag,
                        M.serialize(M.diagnostic_array(td, sts))))
    entries.sort(key=lambda e: (e[0], e[1], e[2]))
    ts = M.typestore()
    try:
        writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        for k, v in (metadata or {}).items():
            writer.set_custom_data(k, str(v))
        writer.open()
        try:
            conns = [writer.add_connection(topic, mt, typestore=ts,
                                           offered_qos_profiles=[offered_qos(topic)])
                     for topic, mt in topics]
            for ns, _, _, c, data in entries:
                writer.write(conns[c], ns, data)
        finally:
            writer.close()
        os.replace(tmp, path)
    finally:
        shutil.rmtree(box, ignore_errors=True)
    return path


def write_run_bag(path: str | os.PathLike[str], result: SimulationResult,
                  name: str = "robot", cmd_vel_stamped: bool = False) -> Path:
    """:func:`write_bag` of a :func:`etnav.simulate` result (``record=True``)."""
    tracks, diag_t = run_tracks(result, name)
    return write_bag(path, tracks, diag_t, {"etnav_trigger": result.trigger,
                                            "etnav_controller": result.controller},
                     cmd_vel_stamped=cmd_vel_stamped)


def write_fleet_bag(path: str | os.PathLike[str], result: FleetResult,
                    names: Sequence[str] | None = None, scenario: str = "",
                    world: Any = None, cmd_vel_stamped: bool = False) -> Path:
    """:func:`write_bag` of a fleet result (``record=True``); with the scenario's
    ``world``, its map and every robot's planned path (start and waypoints)."""
    tracks, diag_t = fleet_tracks(result, names)
    routes = [np.vstack([result.x0[i, :2], result.waypoints[i, : int(result.n_waypoints[i])]])
              for i in range(len(tracks))]
    return write_bag(path, tracks, diag_t, {"etnav_trigger": result.trigger,
                                            "etnav_scenario": scenario}, world,
                     None if world is None else routes, cmd_vel_stamped, routes)
