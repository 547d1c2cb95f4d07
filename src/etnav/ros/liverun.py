"""What a live supervisor saw (:class:`LiveRun`) and its summary, with the keys of
:meth:`etnav.FleetResult.summary` that a live run has."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .bag import RobotTrack
from .stats import Quantiles

__all__ = ["LiveRun"]


@dataclass
class LiveRun:
    """What the supervisor saw: per robot outcome and the bag's tracks."""

    names: list[str]
    h: float
    status: list[str]
    T: np.ndarray
    updates: np.ndarray
    keepalives: np.ndarray
    stops: np.ndarray
    missed_reports: np.ndarray
    legs_done: np.ndarray
    tracks: list[RobotTrack]
    diag_t: np.ndarray
    wall_time: float
    tick_lateness_ms: Quantiles
    report_latency_ms: Quantiles
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """The keys of :meth:`etnav.FleetResult.summary` that a live run has (the
        channel's are None: loopback has no capacity model), plus ``live`` (jitter)."""
        def num(v: Any) -> Any:
            v = float(v)
            return v if math.isfinite(v) else None

        ok = np.array([s == "completed" for s in self.status])
        msgs = int(self.updates.sum() + self.keepalives.sum()) + int(self.extra.get("repairs", 0))
        robot_time = float(np.nansum(self.T))
        sim_time = float(np.nanmax(self.T)) if np.isfinite(self.T).any() else math.nan


        return {
            "robots": len(self.names), "completed": int(ok.sum()),
            "time_limit": int(sum(s == "time_limit" for s in self.status)), "invalid": 0,
            "trigger": self.extra.get("trigger"),
            "time_s": num(sim_time), "mean_mission_s": num(np.mean(self.T[ok])) if ok.any()
            else None,
            "messages": msgs, "updates": int(self.updates.sum()),
            "keepalives": int(self.keepalives.sum()), "repairs": int(self.extra.get("repairs", 0)),
            "messages_per_robot_s": num(msgs / robot_time) if robot_time > 0 else None,
            "channel_mean_per_tick": None, "channel_max_per_tick": None,
            "channel_capacity": None, "channel_max_queued": None, "dropped": 0,
            "lost_commands": self.extra.get("lost_commands"), "lost_reports": None,
            "watchdog_stops": self.extra.get("watchdog_stops"),
            "watchdog_stopped_s": None,
            "sim_time_s": num(sim_time), "wall_time_s": num(self.wall_time),
            "realtime_factor": num(sim_time / self.wall_time) if self.wall_time > 0 else None,
            "saved_vs_periodic": None, "periodic_messages": None,
            "live": {"time_scale": self.extra.get("time_scale"),
                     "interrupted": bool(self.extra.get("interrupted", False)),
                     "stop_commands": int(self.stops.sum()),
                     "network_model": bool(self.extra.get("emulated")),
                     "reports_received": self.extra.get("reports"),
                     # ignored: naming another robot than their key's, or no Odometry
                     "refused_reports": self.extra.get("refused_reports"),
                     "lost_robots": [nm for nm, s in zip(self.names, self.status, strict=True)
                                     if s == "lost"],
                     # reports not there half a tick after their tick (late, not lost:
                     # loopback TCP loses nothing; the robot gets no decision that tick)
                     "late_reports": int(self.missed_reports.sum()),
                     "tick_lateness_ms": self.tick_lateness_ms.summary(),
                     "report_latency_ms": self.report_latency_ms.summary(),
                     "command_latency_ms": self.extra.get("command_latency_ms"),
                     # a restarted supervisor: the tick it resumed at (simulated s)
                     # and each robot's leg then
                     "resumed_at": self.extra.get("resumed_at"),
                     "resumed_legs": self.extra.get("resumed_legs")},
        }
