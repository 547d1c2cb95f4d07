"""Many simulated robots in one process on the live link (a "robot host"), for load
tests: the same motion, watchdog, keys and messages as :mod:`etnav.ros.robot`, with one
Zenoh session for all of them and one tick loop (the poses advanced together with
NumPy).

A thousand ``etnav robot`` processes do not fit on a small machine; a host runs them
as one client of the router. Each robot still has its own ``cmd_vel`` and ``odom`` keys
and its ready message, so the supervisor cannot tell the difference. Not done here:
the mission-state echo, liveliness tokens and the network model (see
:mod:`etnav.ros.robot` for those).
"""

from __future__ import annotations

import collections
import json
import os
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.unicycle import arc_step
from . import messages as M
from .link import (
    Clock,
    Endpoint,
    control_key,
    decode_attachment,
    encode_attachment,
    session_config,
    topic_key,
)

__all__ = ["HostReport", "run_host"]


@dataclass
class HostReport:
    """What a robot host did. ``commands``: one row per command received: sequence
    number, source timestamp (the supervisor's put, wall ns), arrival (wall ns), robot."""

    robots: int
    ticks: int = 0
    watchdog_stops: int = 0
    ended_by: str = ""
    tick_lateness_ms: list[float] = field(default_factory=list)
    commands: list[tuple[int, int, int, int]] = field(default_factory=list)

    def to_json(self) -> str:
        return json.dumps({"robots": self.robots, "ticks": self.ticks,
                           "watchdog_stops": self.watchdog_stops, "ended_by": self.ended_by,
                           "tick_lateness_ms": self.tick_lateness_ms,
                           "commands": self.commands})


def run_host(names: Sequence[str], x0: np.ndarray, h: float, endpoint: Endpoint, *,
             run: str = "etnav", time_scale: float = 1.0, watchdog: float = 0.5,
             lifetime: float = 600.0, wait: float = 120.0, domain_id: int = 0) -> HostReport:
    """Run the robots ``names`` from the poses ``x0`` (N, 3) with tick ``h`` s until the
    supervisor's end message, ``lifetime`` simulated s, or no start within ``wait`` s."""
    import zenoh

    n = len(names)
    index = {nm: i for i, nm in enumerate(names)}
    rep = HostReport(robots=n)
    inbox: collections.deque[tuple[float, int, float, float]] = collections.deque()
    start: list[float] = []
    ended = threading.Event()

    def on_cmd(sample: Any) -> None:
        # drained by the tick loop (no callback thread fighting it for the interpreter
        # lock); the arrival instant is the drain's, at most ``poll`` s late
        t_ns = time.time_ns()
        i = index.get(str(sample.key_expr).split("/")[1])
        if i is None:
            return
        u1, u2 = M.twist_fields(bytes(sample.payload.to_bytes()))
        inbox.append((t_ns * 1e-9, i, u1, u2))
        if sample.attachment is not None:
            seq, t_src, _ = decode_attachment(sample.attachment)
            rep.commands.append((seq, t_src, t_ns, i))

    def on_start(sample: Any) -> None:
        if not start:
            start.append(float(json.loads(bytes(sample.payload.to_bytes()))["epoch"]))

    M.warm_up()
    session = zenoh.open(session_config("client", endpoint))
    try:
        cmd_key = topic_key("/robot/cmd_vel", M.TWIST, domain_id).replace("/robot/", "/*/", 1)
        cmd_sub = session.declare_subscriber(cmd_key, zenoh.handlers.FifoChannel(1 << 16))
        poll = 5e-4

        def drain() -> None:
            while (smp := cmd_sub.try_recv()) is not None:
                on_cmd(smp)

        subs: list[Any] = [cmd_sub,
                session.declare_subscriber(control_key(run, "start"), on_start),
                session.declare_subscriber(control_key(run, "end"), lambda s: ended.set())]
        pubs = [session.declare_publisher(topic_key(f"/{nm}/odom", M.ODOMETRY, domain_id))
                for nm in names]
        gid = os.urandom(16)
        t0 = time.time()
        while not start and not ended.is_set():
            for nm in names:
                session.put(control_key(run, "ready", nm), b"1")
            if time.time() - t0 > wait:
                rep.ended_by = "no start"
                return rep
            time.sleep(0.5)
        clock = Clock(start[0] if start else time.time(), time_scale)
        X = np.asarray(x0, dtype=np.float64).reshape(n, 3).copy()
        U = np.zeros((n, 2))
        t_cur = np.zeros(n)
        t_cmd = np.zeros(n)
        k = 0
        while not ended.is_set():
            tk = k * h
            if tk > lifetime:
                rep.ended_by = "lifetime"
                break
            t_wall = clock.epoch + tk / time_scale
            drain()
            while (left := t_wall - time.time()) > 0:
                time.sleep(min(poll, left))
                drain()
            rep.tick_lateness_ms.append((time.time() - clock.epoch - tk / time_scale) * 1e3)
            due = []
            while inbox and (inbox[0][0] - clock.epoch) * time_scale <= tk:
                due.append(inbox.popleft())
            # the commands that arrived before this tick, each at its instant: in rounds
            # (each robot's first, then its second...), each round vectorised
            while due:
                first: dict[int, tuple[float, float, float]] = {}
                later = []
                for tw, i, u1, u2 in due:
                    if i in first:
                        later.append((tw, i, u1, u2))
                    else:
                        first[i] = ((tw - clock.epoch) * time_scale, u1, u2)
                idx = np.fromiter(first, np.int64, len(first))
                v = np.array(list(first.values()))
                ta = np.maximum(t_cur[idx], v[:, 0])
                _advance(X, U, t_cur, t_cmd, ta, watchdog, rep, idx)
                U[idx] = v[:, 1:]
                t_cmd[idx] = ta
                due = later
            _advance(X, U, t_cur, t_cmd, tk, watchdog, rep, slice(None))
            for i, nm in enumerate(names):
                raw = M.odometry_bytes(tk, nm, X[i, 0], X[i, 1], X[i, 2], U[i, 0], U[i, 1])
                pubs[i].put(raw, attachment=encode_attachment(k, time.time_ns(), gid))
            rep.ticks += 1
            k += 1
        if not rep.ended_by:
            rep.ended_by = "end"
        for s in subs:
            s.undeclare()
        return rep
    finally:
        session.close()


def _advance(X: np.ndarray, U: np.ndarray, t_cur: np.ndarray, t_cmd: np.ndarray, t: Any,
             watchdog: float, rep: HostReport, sel: Any) -> None:
    """Move the robots ``sel`` from ``t_cur`` to ``t`` (s, one or one per robot) under
    their held ``U`` (exact arcs),
    stopping each at ``t_cmd + watchdog`` (then ``U`` = 0, the stop counted)."""
    t_stop = t_cmd[sel] + watchdog
    moving = np.any(U[sel] != 0.0, axis=-1)
    dt = np.clip(np.minimum(t, t_stop) - t_cur[sel], 0.0, None)
    dt = np.where(moving, np.where(t > t_stop, dt, t - t_cur[sel]), 0.0)
    X[sel] = arc_step(X[sel], U[sel], dt)
    stop = moving & (t > t_stop)
    if np.any(stop):
        rep.watchdog_stops += int(stop.sum())
        Us = U[sel]
        Us[stop] = 0.0
        U[sel] = Us
    t_cur[sel] = t
