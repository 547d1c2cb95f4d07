"""The outcome of a fleet run: :class:`FleetResult` (per robot and per leg, with its
summary and tables), :class:`MissionStatus`, :class:`MessageKind` and :class:`TickFlag`
(the names of the engine's message kinds and record flag bits), the robots' status
messages, and :func:`collect_result`, which reads them off the fleet engine's state arrays
(:mod:`etnav.engine.fleet_state`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

from ..engine import fleet_state as S
from ..errors import ValidationError
from ..results import input_columns
from ..triggers.base import SampledTrigger
from .missions import Mission
from .network import Network

__all__ = ["FleetResult", "MessageKind", "MissionStatus", "TickFlag", "collect_result"]

F = NDArray[np.float64]
I64 = NDArray[np.int64]


class MissionStatus(IntEnum):
    """Outcome of one robot's mission."""

    COMPLETED = S.COMPLETED
    TIME_LIMIT = S.TIME_LIMIT
    INVALID_INPUT = S.INVALID


class MessageKind(IntEnum):
    """Kind of a downlink message the supervisor emits (counted in
    :attr:`FleetResult.updates`, :attr:`~FleetResult.keepalives` and
    :attr:`~FleetResult.repairs`); the engine's ``MSG_*`` constants."""

    COMMAND = S.MSG_COMMAND
    KEEPALIVE = S.MSG_KEEPALIVE
    REPAIR = S.MSG_REPAIR


class TickFlag(IntFlag):
    """Bits of :attr:`FleetResult.flags` (one int8 per robot and tick, with
    ``record=True``); the engine's ``FLAG_*`` constants. Test a bit with
    ``result.flags & TickFlag.WATCHDOG``."""

    WATCHDOG = S.FLAG_WATCHDOG  #: the watchdog holds the robot stopped
    SENT = S.FLAG_SENT  #: the supervisor emitted a downlink message for the robot
    RETIRED = S.FLAG_RETIRED  #: the robot's mission is over


@dataclass(frozen=True, eq=False)
class FleetResult:
    """Outcome of :func:`simulate_fleet`; per-robot arrays have length N, per-leg arrays
    shape (N, M) (M the longest mission; entries past a robot's mission are NaN).

    Attributes
    ----------
    status : (N,) int8
        :class:`MissionStatus`; ``messages[i]`` says why in words.
    T : mission end time, s (last waypoint reached, or the time limit).
    s : path length, m. ``m_s = s / (T u1max)``; ``m_d = s / L`` with ``L`` the polyline
        start -> waypoints.
    updates : commands sent by the trigger (initial and first-of-leg included).
    keepalives : re-sends of the held command for the watchdog.
    repairs : re-sends after a report showed the robot without the last command.
    n_messages : ``updates + keepalives + repairs`` (downlink commands emitted), plus
        the supervisor's replans (``avoidance.replans``).
    legs_done : waypoints reached.
    watchdog_stops, watchdog_time : times the watchdog stopped the robot; time stopped, s.
    delivered, ignored : commands the robot applied / ignored (stale or other leg).
    lost_down, lost_up, dropped : commands lost on the link, state reports lost,
        commands dropped by the channel capacity.
    max_u1, max_u2 : largest ``|u1|``, ``|u2|`` the robot ever held (the commands; with
        an actuator stage the applied velocities are :attr:`u_applied_max`).
    leg_T, leg_s, leg_m_s, leg_m_d, leg_m_h, leg_updates, leg_keepalives : per leg.
    channel : (ticks, 4) int64: commands offered, sent, queued after the tick, dropped.
    positions : (N, ticks, 3) poses at every tick, with ``record=True`` (else None).
    flags : (N, ticks) int8 :class:`TickFlag` bits at every tick, with ``record=True``
        (else None).
    velocities : (N, ticks, 2) ``[u1, u2]`` (m/s, rad/s) the robot holds at every tick
        (what its state report carries), with ``record=True`` (else None).
    commands : (N, ticks, 2) ``[u1, u2]`` of the downlink message the supervisor emits
        at each tick (NaN where it emits none: ``flags & TickFlag.SENT`` is 0), with
        ``record=True`` (else None).
    travelled : (N, ticks) arc length (m) the robot drove over the sample ending at
        each tick (``|u1| dt`` of the applied input summed, 0 at tick 0 and once it has
        stopped), with ``record=True`` (else None): the step of the contacts' bound
        between ticks (:func:`etnav.world.contacts.contacts`).
    estimates : (N, ticks, 3) the supervisor's estimate of each robot's pose (world
        frame, what the law and the trigger used) at the ticks it evaluated the robot
        (NaN at the others), with stages and ``record=True`` (else None).
    estimate_cov : (N, ticks, 3, 3) its covariance: the EKF's (after its last
        correction), else the sensor's noise on the diagonal, with ``estimates``.
    """

    trigger: str
    h: float
    status: NDArray[np.int8]
    messages: Sequence[str]
    x0: F
    final: F
    T: F
    s: F
    m_s: F
    m_d: F
    updates: I64
    keepalives: I64
    repairs: I64
    min_iet: F
    mean_iet: F
    legs_done: I64
    n_waypoints: I64
    watchdog_stops: I64
    watchdog_time: F
    delivered: I64
    ignored: I64
    lost_down: I64
    lost_up: I64
    dropped: I64
    max_u1: F
    max_u2: F
    leg_t0: F
    leg_T: F
    leg_s: F
    leg_m_s: F
    leg_m_d: F
    leg_m_h: F
    leg_updates: I64
    leg_keepalives: I64
    leg_repairs: I64
    waypoints: F
    channel: I64
    capacity: int | None
    sim_time: float
    wall_time: float
    u1max: F
    positions: F | None = field(default=None, repr=False)
    flags: NDArray[np.int8] | None = field(default=None, repr=False)
    velocities: F | None = field(default=None, repr=False)
    commands: F | None = field(default=None, repr=False)
    travelled: F | None = field(default=None, repr=False)
    estimates: F | None = field(default=None, repr=False)
    estimate_cov: F | None = field(default=None, repr=False)
    #: (N, 2) largest applied ``|u1|``, ``|u2|`` (m/s, rad/s: slip and disturbance
    #: included; ``max_u1``, ``max_u2`` are the commands') with an actuator stage, else None.
    u_applied_max: F | None = field(default=None, repr=False)
    #: Separations and clearances at the ticks (:class:`etnav.world.Contacts`): set by
    #: :meth:`etnav.fleet.scenario.Scenario.run` for a recorded run (footprints of its
    #: world, 0.25 m without one), else None.
    contacts: Any = field(default=None, repr=False)
    #: What the onboard safety filter did per robot (:class:`etnav.world.avoidance.Avoidance`)
    #: with avoidance on, else None.
    avoidance: Any = field(default=None, repr=False)
    #: The inputs of each robot's run as table columns (:func:`etnav.results.run_inputs`:
    #: ``controller``, ``trigger``, ``law_<name>``, ``trigger_<name>``, limits, ``eps``,
    #: ``seed``, and the network's settings as ``network_<name>``), for :meth:`to_pandas`.
    inputs: dict[str, Any] | None = field(default=None, repr=False)
    #: With a gain schedule, ``{"k1", "k2", "eta", "alpha", "gamma"}: (N, M)`` the
    #: parameters each leg ran with, and ``"d_start"`` (m), ``"e_start"`` (rad) the
    #: observed distance and ``|e|`` they were looked up at (NaN: leg not started);
    #: else None (fixed gains).
    leg_gains: dict[str, F] | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.T)

    @property
    def n_messages(self) -> I64:
        """Downlink messages per robot: ``updates + keepalives + repairs``, and the
        supervisor's replans with avoidance on (:attr:`avoidance`)."""
        n = self.updates + self.keepalives + self.repairs
        return n if self.avoidance is None else n + self.avoidance.replans

    @property
    def completed(self) -> NDArray[np.bool_]:
        """Mask of robots that reached their last waypoint."""
        return self.status == MissionStatus.COMPLETED

    @property
    def times(self) -> F:
        """Tick times of :attr:`positions`, s."""
        n = 0 if self.positions is None else self.positions.shape[1]
        return np.arange(n, dtype=np.float64) * self.h

    def to_pandas(self, per: str = "robot") -> Any:
        """A DataFrame with one row per robot (``per="robot"``: its outcome, then its
        inputs, :attr:`inputs`) or per leg (``"leg"``). Poses in the world frame."""
        import pandas as pd

        if per == "robot":
            return pd.DataFrame({
                "robot": np.arange(len(self)),
                "status": [MissionStatus(int(s)).name.lower() for s in self.status],
                "message": list(self.messages),
                "x0": self.x0[:, 0], "y0": self.x0[:, 1], "theta0": self.x0[:, 2],
                "waypoints": self.n_waypoints, "legs_done": self.legs_done,
                "T": self.T, "s": self.s, "m_s": self.m_s, "m_d": self.m_d,
                "updates": self.updates, "keepalives": self.keepalives,
                "repairs": self.repairs, "messages": self.n_messages,
                "min_iet": self.min_iet, "mean_iet": self.mean_iet,
                "watchdog_stops": self.watchdog_stops, "watchdog_time": self.watchdog_time,
                "delivered": self.delivered, "ignored": self.ignored,
                "lost_down": self.lost_down, "lost_up": self.lost_up, "dropped": self.dropped,
                "max_u1": self.max_u1, "max_u2": self.max_u2,
                "x": self.final[:, 0], "y": self.final[:, 1], "theta": self.final[:, 2],
                **({} if self.contacts is None else {
                    "min_gap": self.contacts.min_gap, "collisions": self.contacts.collisions,
                    "min_clearance": self.contacts.min_clearance}),
                **({} if self.avoidance is None else {
                    "filter_active_s": self.avoidance.active_s,
                    "min_separation": self.avoidance.min_separation,
                    "deadlocks": self.avoidance.deadlocks,
                    "deadlock_unresolved": self.avoidance.unresolved,
                    "filter_infeasible": self.avoidance.infeasible,
                    "replans": self.avoidance.replans,
                    "replans_failed": self.avoidance.replans_failed}),
                **input_columns(self.inputs),
            })
        if per == "leg":
            rows = [(i, j) for i in range(len(self)) for j in range(int(self.n_waypoints[i]))]
            ii = np.array([r[0] for r in rows], dtype=np.int64)
            jj = np.array([r[1] for r in rows], dtype=np.int64)
            return pd.DataFrame({
                "robot": ii, "leg": jj,
                "wx": self.waypoints[ii, jj, 0], "wy": self.waypoints[ii, jj, 1],
                "reached": jj < self.legs_done[ii],
                "t0": self.leg_t0[ii, jj], "T": self.leg_T[ii, jj], "s": self.leg_s[ii, jj],
                "m_s": self.leg_m_s[ii, jj], "m_d": self.leg_m_d[ii, jj],
                "m_h": self.leg_m_h[ii, jj],
                "updates": self.leg_updates[ii, jj], "keepalives": self.leg_keepalives[ii, jj],
                "repairs": self.leg_repairs[ii, jj],
                **({} if self.leg_gains is None else
                   {k: v[ii, jj] for k, v in self.leg_gains.items()}),
            })
        raise ValidationError("per", per, "'robot' or 'leg'")

    def summary(self, baseline: FleetResult | None = None) -> dict[str, Any]:
        """A JSON-ready dict: missions completed, time, messages, channel load, watchdog
        stops and, given the periodic run of the same scenario as ``baseline``, the
        fraction of messages saved against it."""

        def num(v: Any) -> Any:
            v = float(v)
            return v if math.isfinite(v) else None

        ok = self.completed
        valid = self.status != MissionStatus.INVALID_INPUT
        robot_time = float(np.nansum(self.T[valid]))
        msgs = int(self.n_messages.sum())
        sent = self.channel[:, S.C_SENT]
        out: dict[str, Any] = {
            "robots": len(self),
            "completed": int(ok.sum()),
            "time_limit": int((self.status == MissionStatus.TIME_LIMIT).sum()),
            "invalid": int((~valid).sum()),
            "trigger": self.trigger,
            "time_s": num(np.nanmax(self.T[valid])) if valid.any() else None,
            "mean_mission_s": num(np.mean(self.T[ok])) if ok.any() else None,
            "messages": msgs,
            "updates": int(self.updates.sum()),
            "keepalives": int(self.keepalives.sum()),
            "repairs": int(self.repairs.sum()),
            "messages_per_robot_s": num(msgs / robot_time) if robot_time > 0 else None,
            "channel_mean_per_tick": num(sent.mean()) if sent.size else 0.0,
            "channel_max_per_tick": int(sent.max()) if sent.size else 0,
            "channel_capacity": self.capacity,
            "channel_max_queued": int(self.channel[:, S.C_QUEUED].max()) if sent.size else 0,
            "dropped": int(self.dropped.sum()),
            "lost_commands": int(self.lost_down.sum()),
            "lost_reports": int(self.lost_up.sum()),
            "watchdog_stops": int(self.watchdog_stops.sum()),
            "watchdog_stopped_s": num(self.watchdog_time.sum()),
            "sim_time_s": num(self.sim_time),
            "wall_time_s": num(self.wall_time),
            "realtime_factor": num(self.sim_time / self.wall_time) if self.wall_time > 0
            else None,
            "saved_vs_periodic": None,
            "periodic_messages": None,
        }
        if self.contacts is not None:  # at the ticks (etnav.world.contacts)
            ct = self.contacts
            out["contacts"] = {
                "min_gap_m": num(np.nanmin(ct.min_gap)) if np.isfinite(ct.min_gap).any()
                else None,
                "collisions": len(ct.pairs),
                "robots_in_collision": int((ct.collisions > 0).sum()),
                "obstacle_contacts": ct.obstacle_contacts,
                "min_clearance_m": num(np.nanmin(ct.min_clearance))
                if np.isfinite(ct.min_clearance).any() else None,
            }
            if ct.min_gap_between is not None:  # the certified bound between ticks
                lo = ct.min_gap_between[np.isfinite(ct.min_gap_between)]
                out["contacts"]["min_gap_between_m"] = num(lo.min()) if lo.size else None
                out["contacts"]["unverified_between"] = len(ct.unverified)
                cb = ct.min_clearance_between
                out["contacts"]["min_clearance_between_m"] = (
                    num(np.nanmin(cb)) if cb is not None and np.isfinite(cb).any() else None)
        if self.avoidance is not None:  # the onboard safety filter (etnav.fleet.avoid)
            av = self.avoidance
            sep = av.min_separation[np.isfinite(av.min_separation)]
            out["avoidance"] = {
                "margin_m": av.params.margin, "sense_radius_m": av.params.sense_radius,
                "active_share": num(av.active_s.sum() / robot_time) if robot_time > 0
                else None,
                "deadlocks": int(av.deadlocks.sum()),
                "unresolved": int(av.unresolved.sum()),
                "infeasible": int(av.infeasible.sum()),
                "min_separation_m": num(sep.min()) if sep.size else None,
                "replans": int(av.replans.sum()),
                "replans_failed": int(av.replans_failed.sum()),
            }
        if self.leg_gains is not None:  # which gains ran (a fixed set: the inputs)
            g = self.leg_gains
            started = ~np.isnan(g["k1"])
            inp = self.inputs or {}
            out["gains"] = {
                "kind": "scheduled",
                "schedule": (inp.get("schedule") or ["custom"])[0],
                "alpha_gamma_scheduled": bool((inp.get("schedule_trigger") or [False])[0]),
                "legs": int(started.sum()),
                "mean": {k: num(np.mean(g[k][started])) if started.any() else None
                         for k in ("k1", "k2", "eta", "alpha", "gamma")},
            }
        if baseline is not None:
            pm = int(baseline.n_messages.sum())
            out["periodic_messages"] = pm
            out["saved_vs_periodic"] = num(1.0 - msgs / pm) if pm > 0 else None
        return out


class _Messages(Sequence[str]):
    """The robots' status messages, each formatted when it is read (formatting all of
    them up front was ~7 % of a 1,000-robot run)."""

    def __init__(self, status: NDArray[np.int8], legs: I64, nwp: I64, tmax: F, rs_f: F,
                 rs_i: I64, sent: I64, dropped: I64, X: F, bad: NDArray[np.bool_],
                 stale: str = "") -> None:
        self._a = (status, legs, nwp, tmax, rs_i[:, S.RWDCOUNT].copy(),
                   rs_f[:, S.RWDTIME].copy(), rs_i[:, S.RNLOSTDN].copy(), sent, dropped, X, bad)
        self._stale = stale

    def __len__(self) -> int:
        return len(self._a[0])

    @overload
    def __getitem__(self, i: int) -> str: ...
    @overload
    def __getitem__(self, i: slice) -> list[str]: ...
    def __getitem__(self, i: int | slice) -> str | list[str]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        j = i + n if i < 0 else i
        if not 0 <= j < n:
            raise IndexError(f"robot {i} out of range for {n} robots")
        st, legs, nwp, tmax, wd, wdt, lost, sent, dropped, X, bad = self._a
        return _status_message(int(st[j]), j, int(legs[j]), int(nwp[j]), float(tmax[j]),
                               int(wd[j]), float(wdt[j]), int(lost[j]), int(sent[j]),
                               int(dropped[j]),
                               f"x0[{j}] = {X[j].tolist()} is not finite" if bad[j] else "",
                               self._stale)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Sequence):
            return list(self) == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(list(self))


def stale_cause(network: Network, h: float) -> str:
    """Why a robot may be stuck on this network, with the remedy, or "" (a delay of a
    sample or more without the supervisor's prediction: the loop acts on stale states)."""
    lag = network.downlink.delay + network.uplink.delay
    if network.predict or lag < h:
        return ""
    return (f"likely cause: the network delay (downlink {network.downlink.delay:.3g} s + "
            f"uplink {network.uplink.delay:.3g} s = {lag / h:.3g} samples) makes the "
            "supervisor act on stale states; remedy: the predictor, Network(predict=True) "
            "or predict = true in the scenario's [network] table")


def _status_message(st: int, i: int, legs: int, m: int, tmax: float, wd: int, wdt: float,
                    lost: int, sent: int, dropped: int, bad: str, stale: str = "") -> str:
    if st == MissionStatus.INVALID_INPUT:
        return f"invalid input: {bad}"
    link = (f"watchdog stopped it {wd} times ({wdt:.3g} s); {lost} of {sent} commands lost, "
            f"{dropped} dropped by the channel")
    if st == MissionStatus.COMPLETED:
        return f"completed: reached all {m} waypoints; {link}"
    if stale:
        return (f"time limit t_max = {tmax:.6g} s reached after {legs} of {m} waypoints; "
                f"{stale}; {link}")
    return (f"time limit t_max = {tmax:.6g} s reached after {legs} of {m} waypoints "
            f"(raise t_max, or check the network); {link}")



def collect_result(trigger: SampledTrigger, h: float, X: F, bad: NDArray[np.bool_],
            missions: list[Mission], rs_f: F, rs_i: I64, sp_f: F, sp_i: I64, leg_f: F,
            leg_i: I64, wp: F, nwp: I64, lengths: F, u1max: F, tmax: F, chan: I64,
            network: Network, wall: float, record: bool, rec_X: F, rec_flag: Any,
            nt: int) -> FleetResult:
    n = X.shape[0]
    status = rs_i[:, S.RSTATUS].astype(np.int8)
    T = rs_f[:, S.RT].copy()
    leg_T1 = leg_f[:, :, S.LT1]
    leg_T0 = leg_f[:, :, S.LT0]
    legs_done = np.sum(np.isfinite(leg_T1) & (np.arange(wp.shape[1])[None, :] < nwp[:, None]),
                       axis=1)
    cur = rs_i[:, S.RLEG]
    # the running leg of an unfinished mission: close its books at T
    leg_s = leg_f[:, :, S.LS].copy()
    leg_ih = leg_f[:, :, S.LIH].copy()
    for i in np.flatnonzero(status == MissionStatus.TIME_LIMIT):
        leg_s[i, cur[i]] = rs_f[i, S.RS]
        leg_ih[i, cur[i]] = rs_f[i, S.RIH]
    s = np.nansum(np.where(np.arange(wp.shape[1])[None, :] < nwp[:, None], leg_s, np.nan), axis=1)
    final = np.stack([rs_f[:, S.RX] + wp[np.arange(n), cur, 0],
                      rs_f[:, S.RY] + wp[np.arange(n), cur, 1], rs_f[:, S.RTH]], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        leg_T = leg_T1 - leg_T0
        leg_m_s = leg_s / (leg_T * u1max[:, None])
        leg_m_d = leg_s / np.hypot(leg_f[:, :, S.LX1] - leg_f[:, :, S.LX0],
                                   leg_f[:, :, S.LY1] - leg_f[:, :, S.LY0])
        leg_m_h = leg_ih / leg_f[:, :, S.LEINIT]
        m_s = s / (T * u1max)
        m_d = s / lengths
        updates = sp_i[:, S.SNUP].copy()
        mean_iet = np.where(updates > 1, (sp_f[:, S.STLAST] - sp_f[:, S.STFIRST]) / (updates - 1),
                            np.nan)
    min_iet = np.where(updates > 1, sp_f[:, S.SMIET], np.nan)
    keep = np.arange(wp.shape[1])[None, :] < nwp[:, None]
    for a in (leg_T, leg_m_s, leg_m_d, leg_m_h, leg_s):
        a[~keep] = np.nan
    sent = updates + sp_i[:, S.SNKA] + sp_i[:, S.SNREP]
    msgs = _Messages(status, legs_done, nwp, tmax, rs_f, rs_i, sent,
                     sp_i[:, S.SNDROP].copy(), X, bad, stale_cause(network, h))
    for a in (T, s, m_s, m_d, mean_iet, min_iet):
        a[bad] = np.nan
    final[bad] = np.nan
    sim_time = float(np.nanmax(np.where(bad, np.nan, T))) if (~bad).any() else 0.0
    return FleetResult(
        trigger=trigger.name, h=h, status=status, messages=msgs, x0=X, final=final, T=T, s=s,
        m_s=m_s, m_d=m_d, updates=updates, keepalives=sp_i[:, S.SNKA].copy(),
        repairs=sp_i[:, S.SNREP].copy(), min_iet=min_iet,
        mean_iet=mean_iet, legs_done=legs_done, n_waypoints=nwp.copy(),
        watchdog_stops=rs_i[:, S.RWDCOUNT].copy(), watchdog_time=rs_f[:, S.RWDTIME].copy(),
        delivered=rs_i[:, S.RNDELIV].copy(), ignored=rs_i[:, S.RNIGN].copy(),
        lost_down=rs_i[:, S.RNLOSTDN].copy(), lost_up=rs_i[:, S.RNLOSTUP].copy(),
        dropped=sp_i[:, S.SNDROP].copy(), max_u1=rs_f[:, S.RU1MAX].copy(),
        max_u2=rs_f[:, S.RU2MAX].copy(), leg_t0=np.where(keep, leg_T0, np.nan), leg_T=leg_T,
        leg_s=leg_s, leg_m_s=leg_m_s, leg_m_d=leg_m_d, leg_m_h=leg_m_h,
        leg_updates=leg_i[:, :, S.LUPD].copy(), leg_keepalives=leg_i[:, :, S.LKA].copy(),
        leg_repairs=leg_i[:, :, S.LREP].copy(),
        waypoints=wp, channel=chan.copy(), capacity=network.capacity, sim_time=sim_time,
        wall_time=wall, u1max=u1max,
        positions=rec_X[:, :nt, :3].copy() if record else None,
        flags=rec_flag[:, :nt].copy() if record else None,
        velocities=rec_X[:, :nt, 3:5].copy() if record else None,
        commands=rec_X[:, :nt, 5:7].copy() if record else None,
        travelled=np.where(np.isnan(rec_X[:, :nt, 7]), 0.0, rec_X[:, :nt, 7])
        if record else None,
        estimates=rec_X[:, :nt, 8:11].copy() if record and rec_X.shape[2] >= 20 else None,
        estimate_cov=rec_X[:, :nt, 11:20].reshape(len(rec_X), nt, 3, 3).copy()
        if record and rec_X.shape[2] >= 20 else None,
    )
