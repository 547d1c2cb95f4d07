"""One simulated robot on the live link (``etnav robot``): its exact unicycle motion
under the held command, the watchdog, and its report every tick.

The robot subscribes to ``/<name>/cmd_vel`` (``geometry_msgs/msg/Twist``) and publishes
``/<name>/odom`` (``nav_msgs/msg/Odometry``: true pose, held velocity, stamped with the
tick's simulated time) on ``rmw_zenoh``'s keys (:mod:`etnav.ros.link`). A command
takes effect when it arrives (its arrival's simulated time); between events the pose
follows the exact arc (:func:`etnav.model.unicycle.arc_step`). The watchdog stops the
robot ``watchdog`` simulated seconds after the last command arrived. The robot ends by
itself: on the supervisor's end message, or past its lifetime.

The robot also keeps its mission's state for the supervisor: the last
``/<name>/mission`` message (``diagnostic_msgs/msg/DiagnosticStatus``: current leg,
state, end time) is echoed on ``/<name>/mission_state`` with the run's clock epoch,
every simulated second and at once when it changes, with or without a supervisor
running. A restarted supervisor resumes every mission from these reports
(:func:`etnav.ros.supervisor.run_supervisor`).
"""

from __future__ import annotations

import collections
import json
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.unicycle import arc_step
from . import messages as M
from .graph import declare_node
from .link import (
    Clock,
    Endpoint,
    control_key,
    decode_attachment,
    encode_attachment,
    session_config,
    topic_key,
)
from .netem import DelayLine, LinkModel
from .security import Security

__all__ = ["RobotReport", "run_robot"]


@dataclass
class RobotReport:
    """What a robot process did (printed as JSON by ``etnav robot --json``)."""

    name: str
    ticks: int = 0
    commands: int = 0
    watchdog_stops: int = 0
    ended_by: str = ""
    final: list[float] = field(default_factory=list)
    #: wall-clock latency of each command, ms: arrival minus the attachment's timestamp
    latency_ms: list[float] = field(default_factory=list)
    #: commands ignored as older than the held one; reports the network model lost
    stale: int = 0
    lost_reports: int = 0


def run_robot(name: str, x0: np.ndarray, h: float, endpoint: Endpoint, *, run: str = "etnav",
              time_scale: float = 1.0, watchdog: float = 0.5, lifetime: float = 600.0,
              wait: float = 60.0, domain_id: int = 0,
              security: Security | None = None, model: LinkModel | None = None,
              discard_stale: bool = True) -> RobotReport:
    """Run robot ``name`` from pose ``x0`` (m, m, rad) with tick ``h`` s until the
    supervisor ends the run or ``lifetime`` simulated seconds pass (or no start comes
    within ``wait`` wall-clock seconds). With ``security`` it logs in as ``name``. With
    ``model`` (:class:`etnav.ros.netem.LinkModel` of this robot) each report is lost or
    delayed as the fleet's uplink model draws it. With ``discard_stale`` a command older
    (sequence number, same publisher) than the one held is ignored, as in the fleet."""
    import zenoh

    rep = RobotReport(name=name)
    # arrival (wall s), u1, u2, sequence number, publisher GID
    inbox: collections.deque[tuple[float, float, float, int, bytes]] = collections.deque()
    start: list[float] = []
    ended = threading.Event()

    def on_cmd(sample: Any) -> None:
        # the arrival instant is taken here, in Zenoh's thread, before anything else
        t_ns = time.time_ns()
        t_wall = t_ns * 1e-9
        u1, u2 = M.twist_fields(bytes(sample.payload.to_bytes()))
        seq, gid = -1, b""
        if sample.attachment is not None:
            seq, t_src, gid = decode_attachment(sample.attachment)
            rep.latency_ms.append((t_ns - t_src) * 1e-6)
        inbox.append((t_wall, u1, u2, seq, gid))

    def on_start(sample: Any) -> None:
        if not start:
            start.append(float(json.loads(bytes(sample.payload.to_bytes()))["epoch"]))

    def on_end(sample: Any) -> None:
        ended.set()

    # replaced whole (never updated in place): the tick loop reads it from another thread
    mission: list[dict[str, str]] = [{"leg": "0", "state": "running", "t_end": "nan"}]
    mission_new = threading.Event()

    def on_mission(sample: Any) -> None:
        _, vals = M.mission_values(bytes(sample.payload.to_bytes()))
        new = dict(mission[0])
        new.update((k, vals[k]) for k in ("leg", "state", "t_end") if k in vals)
        mission[0] = new
        mission_new.set()

    M.warm_up()
    session = zenoh.open(session_config("client", endpoint, security, name))
    try:
        subs = [session.declare_subscriber(topic_key(f"/{name}/cmd_vel", M.TWIST, domain_id),
                                           on_cmd),
                session.declare_subscriber(control_key(run, "start"), on_start),
                session.declare_subscriber(control_key(run, "end"), on_end),
                session.declare_subscriber(topic_key(f"/{name}/mission", M.MISSION, domain_id),
                                           on_mission)]
        odom_pub = session.declare_publisher(topic_key(f"/{name}/odom", M.ODOMETRY, domain_id))
        state_pub = session.declare_publisher(topic_key(f"/{name}/mission_state", M.MISSION,
                                                        domain_id))
        # rmw_zenoh's liveliness tokens: ROS 2 graph tools see the node and its topics
        tokens = declare_node(session, name, [(f"/{name}/odom", M.ODOMETRY),
                                              (f"/{name}/mission_state", M.MISSION)],
                              [(f"/{name}/cmd_vel", M.TWIST), (f"/{name}/mission", M.MISSION)],
                              domain_id)
        gid = os.urandom(16)
        ready = control_key(run, "ready", name)
        t0 = time.time()
        while not start and not ended.is_set():
            session.put(ready, b"1")
            if time.time() - t0 > wait:
                rep.ended_by = "no start"
                return rep
            time.sleep(0.1)
        clock = Clock(start[0] if start else time.time(), time_scale)
        X = np.asarray(x0, dtype=np.float64).copy()
        U = np.zeros(2)
        t_cur = 0.0
        t_cmd = 0.0  # arrival of the last command (simulated time)
        held = (-1, b"")  # sequence number and publisher of the held command
        dline = DelayLine() if model is not None else None
        k = 0
        every = max(1, round(1.0 / h))
        while not ended.is_set():
            tk = k * h
            if tk > lifetime:
                rep.ended_by = "lifetime"
                break
            clock.sleep_until(tk)
            # commands that arrived before this tick, in order, each at its instant
            while inbox and (inbox[0][0] - clock.epoch) * time_scale <= tk:
                tw, u1, u2, seq, pub = inbox.popleft()
                if discard_stale and pub == held[1] and seq < held[0]:
                    rep.stale += 1
                    continue
                held = (seq, pub)
                ta = max(t_cur, (tw - clock.epoch) * time_scale)
                X, U = _move(X, U, t_cur, ta, t_cmd, watchdog, rep)
                t_cur = ta
                U = np.array([u1, u2])
                t_cmd = ta
                rep.commands += 1
            X, U = _move(X, U, t_cur, tk, t_cmd, watchdog, rep)
            t_cur = tk
            raw = M.odometry_bytes(tk, name, X[0], X[1], X[2], U[0], U[1])
            d = model.report(k) if model is not None else 0.0
            if d is None:
                rep.lost_reports += 1
            elif d == 0.0 or dline is None:
                odom_pub.put(raw, attachment=encode_attachment(k, time.time_ns(), gid))
            else:
                def put(raw: bytes = raw, k: int = k) -> None:
                    odom_pub.put(raw, attachment=encode_attachment(k, time.time_ns(), gid))
                dline.submit(clock.epoch + (tk + d) / time_scale, put)
            if k % every == 0 or mission_new.is_set():
                mission_new.clear()
                state_pub.put(M.serialize(M.mission_status(
                    name, {**mission[0], "epoch": clock.epoch})))
            rep.ticks += 1
            k += 1
        if dline is not None:
            dline.close(flush=False)
        if not rep.ended_by:
            rep.ended_by = "end"
        rep.final = [float(v) for v in X]
        for s in subs:
            s.undeclare()
        for tok in tokens:
            tok.undeclare()
        return rep
    finally:
        session.close()


def _move(X: np.ndarray, U: np.ndarray, t_from: float, t_to: float, t_cmd: float,
          watchdog: float, rep: RobotReport) -> tuple[np.ndarray, np.ndarray]:
    """Pose at ``t_to`` from the pose ``X`` at ``t_from`` under the held ``U``; the
    watchdog stops the robot at ``t_cmd + watchdog`` (then ``U`` becomes zero and the
    stop is counted). Returns ``(X, U)``."""
    t_stop = t_cmd + watchdog
    if t_to <= t_stop or not np.any(U != 0.0):
        return arc_step(X, U, t_to - t_from), U
    if t_from < t_stop:
        X = arc_step(X, U, t_stop - t_from)
    rep.watchdog_stops += 1
    return X, np.zeros(2)
