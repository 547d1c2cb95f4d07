"""The fleet front door: :func:`simulate_fleet` N robots with their missions, a central
supervisor and a lossy network, as one batch in the compiled engine.

With a perfect network (:meth:`Network.perfect`, the default) and one waypoint per
robot the run equals :func:`etnav.simulate` of every robot bit for bit (``T``, ``s``,
metrics, ``updates``, final state), ``stop="crossing"`` at the last waypoint. The rules
(timing, supervisor, watchdog, keepalives, capacity) are in ``docs/fleet.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_real, per_run, states
from ..engine import fleet_kernel as K
from ..errors import ValidationError
from ..laws.base import Law, law_rules, resolve_law
from ..laws.gains import Gains, Limits, resolve
from ..registry import get_trigger
from ..simulate import default_t_max
from ..triggers.base import (
    EventTriggered,
    SampledTrigger,
    Trigger,
    params_matrix,
    rule_of,
    state_matrix,
)
from .missions import Mission, pack_missions
from .network import Network

__all__ = ["FleetResult", "MissionStatus", "simulate_fleet"]

F = NDArray[np.float64]
I64 = NDArray[np.int64]


class MissionStatus(IntEnum):
    """Outcome of one robot's mission."""

    COMPLETED = K.COMPLETED
    TIME_LIMIT = K.TIME_LIMIT
    INVALID_INPUT = K.INVALID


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
    n_messages : ``updates + keepalives + repairs`` (downlink commands emitted).
    legs_done : waypoints reached.
    watchdog_stops, watchdog_time : times the watchdog stopped the robot; time stopped, s.
    delivered, ignored : commands the robot applied / ignored (stale or other leg).
    lost_down, lost_up, dropped : commands lost on the link, state reports lost,
        commands dropped by the channel capacity.
    max_u1, max_u2 : largest ``|u1|``, ``|u2|`` the robot ever applied.
    leg_T, leg_s, leg_m_s, leg_m_d, leg_m_h, leg_updates, leg_keepalives : per leg.
    channel : (ticks, 4) int64: commands offered, sent, queued after the tick, dropped.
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

    def __len__(self) -> int:
        return len(self.T)

    @property
    def n_messages(self) -> I64:
        """Downlink commands per robot: ``updates + keepalives + repairs``."""
        return self.updates + self.keepalives + self.repairs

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
        """A DataFrame with one row per robot (``per="robot"``) or per leg (``"leg"``)."""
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
        sent = self.channel[:, 1]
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
            "channel_max_queued": int(self.channel[:, 2].max()) if sent.size else 0,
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
        if baseline is not None:
            pm = int(baseline.n_messages.sum())
            out["periodic_messages"] = pm
            out["saved_vs_periodic"] = num(1.0 - msgs / pm) if pm > 0 else None
        return out


class _Messages(Sequence[str]):
    """The robots' status messages, each formatted when it is read (formatting all of
    them up front was ~7 % of a 1,000-robot run)."""

    def __init__(self, status: NDArray[np.int8], legs: I64, nwp: I64, tmax: F, rs_f: F,
                 rs_i: I64, sent: I64, dropped: I64, X: F, bad: NDArray[np.bool_]) -> None:
        self._a = (status, legs, nwp, tmax, rs_i[:, K.RWDCOUNT].copy(),
                   rs_f[:, K.RWDTIME].copy(), rs_i[:, K.RNLOSTDN].copy(), sent, dropped, X, bad)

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
                               f"x0[{j}] = {X[j].tolist()} is not finite" if bad[j] else "")

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Sequence):
            return list(self) == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return repr(list(self))


def _status_message(st: int, i: int, legs: int, m: int, tmax: float, wd: int, wdt: float,
                    lost: int, sent: int, dropped: int, bad: str) -> str:
    if st == MissionStatus.INVALID_INPUT:
        return f"invalid input: {bad}"
    link = (f"watchdog stopped it {wd} times ({wdt:.3g} s); {lost} of {sent} commands lost, "
            f"{dropped} dropped by the channel")
    if st == MissionStatus.COMPLETED:
        return f"completed: reached all {m} waypoints; {link}"
    return (f"time limit t_max = {tmax:.6g} s reached after {legs} of {m} waypoints "
            f"(raise t_max, or check the network); {link}")


def simulate_fleet(
    x0: ArrayLike,
    missions: Mission | Sequence[Mission],
    *,
    gains: Gains | None = None,
    limits: Limits | None = None,
    trigger: Trigger | str | None = None,
    network: Network | None = None,
    eps: ArrayLike = 0.1,
    t_max: ArrayLike | None = None,
    seed: int = 0,
    record: bool = False,
    progress: Callable[[float, int], None] | None = None,
    chunk_ticks: int = 50,
    controller: Law | str | None = None,
) -> FleetResult:
    """Simulate N robots, each with its mission, guided by one supervisor over a network.

    Parameters
    ----------
    x0 : (N, 3) array
        Initial poses ``[x, y, theta]`` (m, m, rad), world frame.
    missions : Mission or sequence of N Missions
        One mission per robot (a single one is shared by all).
    gains, limits : Gains, Limits, optional
        Gains of the paper's law (5) (short for ``controller=Efimov(gains=gains)``) and
        velocity bounds; fields may be (N,) arrays.
    trigger : SampledTrigger or str, optional
        :class:`~etnav.Periodic`, :class:`~etnav.EventTriggered` (default), your own, or
        a registered name; ``rate_hz`` is the supervisor's tick rate and must be one
        scalar for the fleet.
    network : Network, optional
        Network settings; default a perfect network.
    eps : float or (N,) array, default 0.1
        Radius of waypoints whose mission gives none, m (> 0).
    t_max : float or (N,) array, optional
        Time limit per robot, s. Default :func:`etnav.default_t_max` of the mission length.
    seed : int, default 0
        Seed of the network's random numbers (same seed, same bits).
    record : bool
        Keep every robot's pose at every tick (:attr:`FleetResult.positions`).
    progress : callable, optional
        Called as ``progress(sim_time_s, active_robots)`` after each chunk of ticks.
    chunk_ticks : int, default 50
        Ticks per compiled call (random numbers are drawn per chunk; results do not
        depend on it).
    controller : Law or str, optional
        The control law (:mod:`etnav.laws`), as in :func:`etnav.simulate`.

    Returns
    -------
    FleetResult
    """
    _, limits = resolve(None, limits)
    law = resolve_law(controller, gains, "simulate_fleet")
    trigger = EventTriggered() if trigger is None else trigger
    if isinstance(trigger, str):
        trigger = get_trigger(trigger)
    network = Network() if network is None else network
    if not isinstance(trigger, SampledTrigger):
        raise ValidationError("trigger", trigger,
                              "a sampled trigger (Periodic, EventTriggered, ...): the supervisor "
                              "works at a tick rate")
    if np.ndim(trigger.rate_hz) != 0:
        raise ValidationError("trigger.rate_hz", trigger.rate_hz,
                              "one scalar rate for the whole fleet")
    if not isinstance(network, Network):
        raise ValidationError("network", network, "an etnav.network.Network")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValidationError("seed", seed, "an integer >= 0")
    if isinstance(chunk_ticks, bool) or not isinstance(chunk_ticks, int) or chunk_ticks < 1:
        raise ValidationError("chunk_ticks", chunk_ticks, "an integer >= 1")
    X, _ = states(x0, what="robot", min_rows=1)
    n = X.shape[0]
    if isinstance(missions, Mission):
        missions = [missions] * n
    missions = list(missions)
    if len(missions) != n:
        raise ValidationError("missions", f"{len(missions)} missions", f"{n}, one per robot")
    for j, m in enumerate(missions):
        if not isinstance(m, Mission):
            raise ValidationError(f"missions[{j}]", m, "an etnav.missions.Mission")
    eps_a = per_run("eps", check_real("eps", eps, low=0.0, allow_array=True), n,
                    what="robots")
    h = 1.0 / float(trigger.rate_hz)

    bad: NDArray[np.bool_] = np.asarray(~np.isfinite(X).all(axis=1))
    Xrun = np.where(bad[:, None], 0.0, X)
    u1max = per_run("u1max", limits.u1max, n, what="robots")
    u2max = per_run("u2max", limits.u2max, n, what="robots")
    vw = trigger.v_weight()
    if vw is not None:  # the trigger's gamma sets the law's V weight (0.1.1's API)
        law = law.with_v_weight(vw)
    if trigger.needs_W and not law.has_W:
        raise ValidationError("trigger", trigger.name, f"a trigger that does not need W: the "
                              f"law {law.name!r} has no Lyapunov function")
    for name, v in zip(law.param_names, law.params(), strict=False):
        per_run(name, v, n, what="robots")  # the length check in the robots' words
    lawp = params_matrix(law, n)
    tparams = params_matrix(trigger, n)
    tstate = state_matrix(trigger, n)
    wp, rad, pthru, nwp = pack_missions(missions, Xrun, eps_a)
    mmax = wp.shape[1]
    # mission length: start -> waypoints (padding repeats the last waypoint: adds 0)
    lengths = np.hypot(*(wp[:, 0] - Xrun[:, :2]).T) + np.sum(
        np.hypot(*np.moveaxis(np.diff(wp, axis=1), 2, 0)), axis=1)
    if t_max is None:
        tmax = default_t_max(lengths, u1max)
    else:
        tmax = per_run("t_max", check_real("t_max", t_max, low=0.0, allow_array=True), n,
                       what="robots")
    kmax = np.ceil(tmax / h - 1e-9).astype(np.int64)

    dn, up = network.downlink, network.uplink
    netf = np.array(up._packed() + dn._packed() + [network.watchdog])
    qlim = network.queue_limit or 8 * n
    neti = np.array([network.keepalive_period(h), network.capacity or 0,
                     0 if network.policy == "queue" else 1,
                     int(network.predict), int(network.discard_stale), qlim,
                     int(network.repair)], dtype=np.int64)
    outages = np.array([list(o) for o in network.outages], dtype=np.float64).reshape(-1, 3)
    B = 2 * (math.ceil(dn.max_delay / h) + 2) + 8
    R = math.ceil(up.max_delay / h) + 3

    rs_f = np.zeros((n, K.NRF))
    rs_i = np.zeros((n, K.NRI), np.int64)
    sp_f = np.zeros((n, K.NSF))
    sp_i = np.zeros((n, K.NSI), np.int64)
    inbox_f = np.zeros((n, B, 3))
    inbox_i = np.zeros((n, B, 2), np.int64)
    inbox_n = np.zeros(n, np.int64)
    rep_f = np.zeros((n, R, K.NPF))
    rep_i = np.zeros((n, R, K.NPI), np.int64)
    out_f = np.zeros((n, K.NMF))
    out_i = np.full((n, K.NMI), -1, np.int64)
    qn = qlim if network.capacity else 1
    queue_f = np.zeros((qn, K.NMF))
    queue_i = np.zeros((qn, K.NMI), np.int64)
    qstate = np.zeros(4, np.int64)
    leg_f = np.full((n, mmax, K.NLF), np.nan)
    leg_i = np.zeros((n, mmax, K.NLI), np.int64)
    ktot = int(kmax.max()) + 2
    chan = np.zeros((ktot, 4), np.int64)
    if record:
        rec_X = np.full((n, ktot, 3), np.nan)
        rec_flag = np.zeros((n, ktot), np.int8)
    else:
        rec_X = np.zeros((1, 1, 3))
        rec_flag = np.zeros((1, 1), np.int8)
    K.init_fleet(np.ascontiguousarray(Xrun), wp, rad, nwp, ~bad, rs_f, rs_i, sp_f, sp_i, leg_f)

    # built-in rules by number (cached kernel), a user's rule as a compiled argument
    decide, kind = rule_of(trigger)
    law_u, law_w, law_id = law_rules(law)
    kernel = K.advance if decide is None and law_u is None else K.advance_uncached
    rng = np.random.default_rng(np.random.SeedSequence(int(seed)))
    # The bit generator's raw 64-bit words, as two 32-bit draws each: half the time of
    # float32 draws (which were a third of a lossy run's Python time). The kernel uses
    # the top 24 bits (2^-24 resolution, far below any probability or jitter that
    # matters). Only the draws of the network's features are made (none: a perfect one).
    bitgen = rng.bit_generator
    dmap = K.draw_map(up, dn)
    nd = int(dmap.max()) + 1
    nd += nd % 2  # whole 64-bit words per tick: the numbers do not depend on chunk_ticks
    no_draws = np.zeros((1, 1, max(nd, 1)), np.uint32)
    t_wall = time.perf_counter()
    k = 0
    active = n
    while k < ktot and active > 0:
        k_end = min(k + chunk_ticks, ktot)
        if nd:
            words = bitgen.random_raw((k_end - k) * n * nd // 2)
            draws = words.view(np.uint32).reshape(k_end - k, n, nd)
        else:
            draws = no_draws
        sent = np.zeros((n, k_end - k), np.int8)
        active = kernel(
            law_u, law_w, law_id, lawp, decide, kind, k, k_end, h, draws, dmap, u1max, u2max,
            tparams, tstate, kmax, wp, rad, pthru, nwp, netf, neti, outages, rs_f, rs_i, inbox_f,
            inbox_i, inbox_n, sp_f, sp_i, rep_f, rep_i, out_f, out_i, queue_f, queue_i, qstate,
            leg_f, leg_i, chan, sent, record, rec_X, rec_flag,
        )
        k = k_end
        if progress is not None:
            progress(k * h, int(active))
    wall = time.perf_counter() - t_wall
    nt = int(np.max(rs_i[:, K.RNTICKS])) + 1 if n else 0
    return _result(trigger, h, X, bad, missions, rs_f, rs_i, sp_f, sp_i, leg_f, leg_i, wp, nwp,
                   lengths, u1max, tmax, chan[: max(int(qstate[3]), 1)], network, wall, record,
                   rec_X, rec_flag, nt)


def _result(trigger: SampledTrigger, h: float, X: F, bad: NDArray[np.bool_],
            missions: list[Mission], rs_f: F, rs_i: I64, sp_f: F, sp_i: I64, leg_f: F,
            leg_i: I64, wp: F, nwp: I64, lengths: F, u1max: F, tmax: F, chan: I64,
            network: Network, wall: float, record: bool, rec_X: F, rec_flag: Any,
            nt: int) -> FleetResult:
    n = X.shape[0]
    status = rs_i[:, K.RSTATUS].astype(np.int8)
    T = rs_f[:, K.RT].copy()
    leg_T1 = leg_f[:, :, K.LT1]
    leg_T0 = leg_f[:, :, K.LT0]
    legs_done = np.sum(np.isfinite(leg_T1) & (np.arange(wp.shape[1])[None, :] < nwp[:, None]),
                       axis=1)
    cur = rs_i[:, K.RLEG]
    # the running leg of an unfinished mission: close its books at T
    leg_s = leg_f[:, :, K.LS].copy()
    leg_ih = leg_f[:, :, K.LIH].copy()
    for i in np.flatnonzero(status == MissionStatus.TIME_LIMIT):
        leg_s[i, cur[i]] = rs_f[i, K.RS]
        leg_ih[i, cur[i]] = rs_f[i, K.RIH]
    s = np.nansum(np.where(np.arange(wp.shape[1])[None, :] < nwp[:, None], leg_s, np.nan), axis=1)
    final = np.stack([rs_f[:, K.RX] + wp[np.arange(n), cur, 0],
                      rs_f[:, K.RY] + wp[np.arange(n), cur, 1], rs_f[:, K.RTH]], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        leg_T = leg_T1 - leg_T0
        leg_m_s = leg_s / (leg_T * u1max[:, None])
        leg_m_d = leg_s / np.hypot(leg_f[:, :, K.LX1] - leg_f[:, :, K.LX0],
                                   leg_f[:, :, K.LY1] - leg_f[:, :, K.LY0])
        leg_m_h = leg_ih / leg_f[:, :, K.LEINIT]
        m_s = s / (T * u1max)
        m_d = s / lengths
        updates = sp_i[:, K.SNUP].copy()
        mean_iet = np.where(updates > 1, (sp_f[:, K.STLAST] - sp_f[:, K.STFIRST]) / (updates - 1),
                            np.nan)
    min_iet = np.where(updates > 1, sp_f[:, K.SMIET], np.nan)
    keep = np.arange(wp.shape[1])[None, :] < nwp[:, None]
    for a in (leg_T, leg_m_s, leg_m_d, leg_m_h, leg_s):
        a[~keep] = np.nan
    sent = updates + sp_i[:, K.SNKA] + sp_i[:, K.SNREP]
    msgs = _Messages(status, legs_done, nwp, tmax, rs_f, rs_i, sent,
                     sp_i[:, K.SNDROP].copy(), X, bad)
    for a in (T, s, m_s, m_d, mean_iet, min_iet):
        a[bad] = np.nan
    final[bad] = np.nan
    sim_time = float(np.nanmax(np.where(bad, np.nan, T))) if (~bad).any() else 0.0
    return FleetResult(
        trigger=trigger.name, h=h, status=status, messages=msgs, x0=X, final=final, T=T, s=s,
        m_s=m_s, m_d=m_d, updates=updates, keepalives=sp_i[:, K.SNKA].copy(),
        repairs=sp_i[:, K.SNREP].copy(), min_iet=min_iet,
        mean_iet=mean_iet, legs_done=legs_done, n_waypoints=nwp.copy(),
        watchdog_stops=rs_i[:, K.RWDCOUNT].copy(), watchdog_time=rs_f[:, K.RWDTIME].copy(),
        delivered=rs_i[:, K.RNDELIV].copy(), ignored=rs_i[:, K.RNIGN].copy(),
        lost_down=rs_i[:, K.RNLOSTDN].copy(), lost_up=rs_i[:, K.RNLOSTUP].copy(),
        dropped=sp_i[:, K.SNDROP].copy(), max_u1=rs_f[:, K.RU1MAX].copy(),
        max_u2=rs_f[:, K.RU2MAX].copy(), leg_t0=np.where(keep, leg_T0, np.nan), leg_T=leg_T,
        leg_s=leg_s, leg_m_s=leg_m_s, leg_m_d=leg_m_d, leg_m_h=leg_m_h,
        leg_updates=leg_i[:, :, K.LUPD].copy(), leg_keepalives=leg_i[:, :, K.LKA].copy(),
        leg_repairs=leg_i[:, :, K.LREP].copy(),
        waypoints=wp, channel=chan.copy(), capacity=network.capacity, sim_time=sim_time,
        wall_time=wall, u1max=u1max,
        positions=rec_X[:, :nt].copy() if record else None,
        flags=rec_flag[:, :nt].copy() if record else None,
    )
