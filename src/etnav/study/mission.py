"""Single-robot waypoint missions on :func:`etnav.simulate`, with fixed or scheduled gains.

A mission is a start pose and M waypoints visited in order. Each leg is one
:func:`~etnav.simulate` run from the previous leg's end pose, in the frame of the next
waypoint (the pose shifted so that the waypoint is the origin; the law (5) needs no
rotation), and ends where its arc enters the ``eps`` circle (``stop="crossing"``) or at
the first tick inside it (``"tick"``). The robot starts the next leg from that pose,
heading as it arrived. With a :class:`~etnav.laws.schedule.GainSchedule` each leg's
gains (and the event trigger's ``alpha``, ``gamma``) are looked up at the leg's start:
its distance to the waypoint and its heading error.

:func:`run_missions` runs N missions leg by leg: leg ``j`` of every mission still
running in one batch call of :func:`~etnav.simulate`. A mission whose leg does not
converge stops there (its later legs are not run). This is the single-robot engine; the
fleet's missions (:class:`etnav.Mission`, pass-through waypoints, a shared channel) are
:func:`etnav.simulate_fleet`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from .._validate import check_choice, check_real
from ..engine import fleet_schedule as _fs
from ..errors import ValidationError
from ..laws.gains import Gains
from ..laws.schedule import GainSchedule, resolve_schedule
from ..model.limits import Limits
from ..simulate import Status, simulate
from ..triggers.base import Trigger
from ..triggers.event import EventTriggered

__all__ = ["NOT_RUN", "MissionResult", "leg_start", "random_missions", "resolve_schedule",
           "run_missions"]

F = NDArray[np.float64]

#: ``status`` of a leg that was not run (an earlier leg of the mission did not converge).
NOT_RUN = -1

_LEG_FIELDS = ("k1", "k2", "eta", "alpha", "gamma")


@dataclass(frozen=True, eq=False)
class MissionResult:
    """Per-leg and per-mission results of :func:`run_missions` (N missions, M legs).

    Attributes
    ----------
    status : (N, M) int array
        :class:`~etnav.Status` of each leg, or :data:`NOT_RUN`.
    T, s : (N, M) arrays
        Time (s) and path length (m) of each leg; NaN where not run or invalid.
    updates : (N, M) int array
        Messages (control updates) of each leg; 0 where not run.
    start, final : (N, M, 3) arrays
        World pose ``[x, y, theta]`` at the start and the end of each leg; NaN where
        not run.
    leg_gains : dict
        ``{"k1", "k2", "eta", "alpha", "gamma"}: (N, M)`` arrays, the parameters each leg
        ran with (NaN where not run, and ``alpha``, ``gamma`` for a trigger without them).
    """

    status: NDArray[np.int64]
    T: F
    s: F
    updates: NDArray[np.int64]
    start: F
    final: F
    leg_gains: dict[str, F]

    @property
    def completed(self) -> NDArray[np.bool_]:
        """(N,) whether every leg converged."""
        return np.asarray((self.status == int(Status.CONVERGED)).all(axis=1))

    @property
    def mission_time(self) -> F:
        """(N,) total time, s (NaN for a mission not completed)."""
        return np.where(self.completed, self.T.sum(axis=1), np.nan)

    @property
    def path_length(self) -> F:
        """(N,) total path length, m (NaN for a mission not completed)."""
        return np.where(self.completed, self.s.sum(axis=1), np.nan)

    @property
    def messages(self) -> F:
        """(N,) total messages sent (NaN for a mission not completed)."""
        return np.where(self.completed, self.updates.sum(axis=1).astype(np.float64), np.nan)

    def to_pandas(self) -> pd.DataFrame:
        """One row per leg: ``mission``, ``leg``, ``status``, ``T``, ``s``, ``updates``,
        the start pose ``x0, y0, theta0`` and the leg's gains."""
        n, m = self.status.shape
        names = {int(v): v.name.lower() for v in Status} | {NOT_RUN: "not_run"}
        cols: dict[str, Any] = {
            "mission": np.repeat(np.arange(n), m), "leg": np.tile(np.arange(m), n),
            "status": [names[int(v)] for v in self.status.ravel()],
            "T": self.T.ravel(), "s": self.s.ravel(), "updates": self.updates.ravel(),
            "x0": self.start[..., 0].ravel(), "y0": self.start[..., 1].ravel(),
            "theta0": self.start[..., 2].ravel(),
        }
        cols.update({k: v.ravel() for k, v in self.leg_gains.items()})
        return pd.DataFrame(cols)


def _take(obj: Any, idx: NDArray[np.int64]) -> Any:
    """A parameter object with its per-run (1-D array) fields restricted to rows ``idx``."""
    ch = {f.name: np.asarray(getattr(obj, f.name))[idx] for f in dataclasses.fields(obj)
          if np.ndim(getattr(obj, f.name)) == 1}
    return dataclasses.replace(obj, **ch) if ch else obj


def _n_rows(obj: Any, n: int, name: str) -> None:
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if np.ndim(v) == 1 and np.shape(v)[0] != n:
            raise ValidationError(f"{name}.{f.name}.shape", np.shape(v),
                                  f"a scalar or ({n},) for {n} missions")


def run_missions(
    x0: ArrayLike,
    waypoints: ArrayLike,
    *,
    schedule: GainSchedule | str | Path | None = None,
    gains: Gains | None = None,
    limits: Limits | None = None,
    trigger: Trigger | None = None,
    schedule_trigger: bool = True,
    eps: float = 0.1,
    stop: Literal["crossing", "tick"] = "crossing",
    t_max: float | None = None,
) -> MissionResult:
    """Run N single-robot waypoint missions, leg by leg, with fixed or scheduled gains.

    Parameters
    ----------
    x0 : (3,) or (N, 3) array
        Start poses ``[x, y, theta]`` in the world frame, m, m, rad.
    waypoints : (M, 2) or (N, M, 2) array
        Waypoints ``[x, y]``, m, visited in order (M >= 1); (M, 2) with a (3,) ``x0``.
    schedule : GainSchedule, str or path, optional
        Gains per leg from a table (see :func:`resolve_schedule`), looked up at each
        leg's start distance and heading error. Excludes ``gains``.
    gains : Gains, optional
        Fixed gains for every leg (fields scalar or (N,), one per mission). Default
        :class:`~etnav.Gains` when there is no schedule.
    limits : Limits, optional
        Velocity bounds (fields scalar or (N,)). Default :class:`~etnav.Limits`.
    trigger : Trigger, optional
        Default :class:`~etnav.EventTriggered`. With a schedule that tunes ``alpha``,
        ``gamma`` and an event trigger, the table's pair replaces the trigger's (its
        ``rate_hz`` and ``tie`` stay); any other trigger is used as it is.
    schedule_trigger : bool, default True
        Take ``alpha``, ``gamma`` from the schedule (False: the schedule sets the law's
        gains only).
    eps : float, default 0.1
        Radius of every waypoint's circle, m (> 0).
    stop, t_max
        As for :func:`~etnav.simulate`, per leg.

    Returns
    -------
    MissionResult

    Notes
    -----
    Leg ``j`` of the missions still running is one call
    ``simulate(pose - [wx, wy, 0], gains=..., limits=..., trigger=..., eps=eps,
    stop=stop, t_max=t_max, throw=False)``; the missions are independent, so a batch
    gives the same bits as one mission at a time.
    """
    X = np.array(x0, dtype=np.float64)
    W = np.array(waypoints, dtype=np.float64)
    single = X.ndim == 1
    if X.ndim not in (1, 2) or X.shape[-1] != 3:
        raise ValidationError("x0.shape", X.shape, "(3,) or (N, 3): [x, y, theta]")
    X = np.atleast_2d(X)
    n = X.shape[0]
    if W.ndim == 2 and single:
        W = W[None]
    if W.ndim != 3 or W.shape[0] != n or W.shape[2] != 2 or W.shape[1] < 1:
        want = "(M, 2) with M >= 1" if single else f"({n}, M, 2) with M >= 1"
        raise ValidationError("waypoints.shape", W.shape, want)
    for name, a in (("x0", X), ("waypoints", W)):
        if not np.isfinite(a).all():
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
            raise ValidationError(f"{name}[{', '.join(map(str, idx))}]", float(a[idx]),
                                  "a finite number")
    m = W.shape[1]
    sched = resolve_schedule(schedule)
    if sched is not None and gains is not None:
        raise ValidationError("gains", gains, "None when a schedule is given")
    gains = Gains() if gains is None and sched is None else gains
    if gains is not None and not isinstance(gains, Gains):
        raise ValidationError("gains", gains, "an etnav.Gains or None")
    limits = Limits() if limits is None else limits
    if not isinstance(limits, Limits):
        raise ValidationError("limits", limits, "an etnav.Limits or None")
    trigger = EventTriggered() if trigger is None else trigger
    if not isinstance(trigger, Trigger):
        raise ValidationError("trigger", trigger, "an etnav trigger (EventTriggered, ...)")
    if not isinstance(schedule_trigger, bool):
        raise ValidationError("schedule_trigger", schedule_trigger, "True or False")
    for obj, name in ((gains, "gains"), (limits, "limits"), (trigger, "trigger")):
        if obj is not None:
            _n_rows(obj, n, name)
    eps = float(check_real("eps", eps, low=0.0))
    stop = check_choice("stop", stop, ("crossing", "tick"))  # type: ignore[assignment]
    tune_trig = (sched is not None and schedule_trigger and sched.tunes_trigger
                 and isinstance(trigger, EventTriggered))

    status = np.full((n, m), NOT_RUN, np.int64)
    T = np.full((n, m), np.nan)
    s = np.full((n, m), np.nan)
    updates = np.zeros((n, m), np.int64)
    start = np.full((n, m, 3), np.nan)
    final = np.full((n, m, 3), np.nan)
    leg_gains = {k: np.full((n, m), np.nan) for k in _LEG_FIELDS}
    pose = X.copy()
    active = np.arange(n)
    for j in range(m):
        if active.size == 0:
            break
        wp = np.zeros((active.size, 3))
        wp[:, :2] = W[active, j]
        rel = pose[active] - wp  # the pose in the frame of waypoint j
        lim = _take(limits, active)
        trig = _take(trigger, active)
        if sched is not None:
            d, e = leg_start(rel)
            g = sched.gains(d, e, limits=lim)  # projected inside (7)-(8) for the robot's
            if tune_trig:
                trig = sched.trigger(d, e, base=trig)
        else:
            assert gains is not None
            g = _take(gains, active)
        r = simulate(rel, gains=g, limits=lim, trigger=trig, eps=eps, stop=stop,
                     t_max=t_max, throw=False)
        status[active, j] = r.status
        T[active, j] = r.T
        s[active, j] = r.s
        updates[active, j] = r.updates
        start[active, j] = pose[active]
        final[active, j] = r.final + wp
        for k in ("k1", "k2", "eta"):
            leg_gains[k][active, j] = getattr(g, k)
        for k in ("alpha", "gamma"):
            if hasattr(trig, k):
                leg_gains[k][active, j] = getattr(trig, k)
        pose[active] = r.final + wp
        active = active[r.status == int(Status.CONVERGED)]
    return MissionResult(status=status, T=T, s=s, updates=updates, start=start, final=final,
                         leg_gains=leg_gains)


def leg_start(rel: ArrayLike) -> tuple[F, F]:
    """Distance (m) and heading error ``e`` (rad, in ``[-pi, pi)``) of poses ``rel``
    ``(N, 3)`` in the frame of their waypoints: where a leg's scheduled gains are looked
    up.

    Computed by the engines' compiled formulas (:func:`etnav.engine.fleet_schedule.leg_starts`:
    ``hypot(x, y)``, ``wrap(theta - atan2(-y, -x))``), not by NumPy's ``arctan2``, whose
    SIMD kernel gives other last bits on other CPUs: a fleet's first leg then looks its
    gains up at the same bits as :func:`run_missions` on every machine.
    """
    X = np.ascontiguousarray(rel, dtype=np.float64).reshape(-1, 3)
    d = np.empty(X.shape[0])
    e = np.empty(X.shape[0])
    _fs.leg_starts(X, d, e)
    return d, e


def random_missions(n: int, m: int, *, seed: int, side: float = 10.0,
                    min_spacing: float = 1.0) -> tuple[F, F]:
    """N random missions of M waypoints in a square, with a minimum leg length.

    The start position and every waypoint are uniform in ``[0, side]^2`` (m); the start
    heading is uniform in ``[-pi, pi)``. A waypoint closer than ``min_spacing`` (m) to
    the point before it (the start or the previous waypoint) is drawn again until it is
    not (rejection sampling: the result is uniform on the square minus that disc).

    Returns
    -------
    x0 : (N, 3) array
    waypoints : (N, M, 2) array
    """
    w = "random_missions"
    for name, v in (("n", n), ("m", m)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValidationError(name, v, "an integer >= 1", where=w)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValidationError("seed", seed, "an integer >= 0", where=w)
    side = float(check_real("side", side, low=0.0, where=w))
    min_spacing = float(check_real("min_spacing", min_spacing, low=0.0, low_open=False,
                                   high=side / 2, where=w))
    rng = np.random.default_rng(seed)
    x0 = np.empty((n, 3))
    x0[:, :2] = rng.uniform(0.0, side, (n, 2))
    x0[:, 2] = rng.uniform(-np.pi, np.pi, n)
    wps = np.empty((n, m, 2))
    prev = x0[:, :2]
    for j in range(m):
        p = rng.uniform(0.0, side, (n, 2))
        bad = np.hypot(*(p - prev).T) < min_spacing
        while bad.any():
            p[bad] = rng.uniform(0.0, side, (int(bad.sum()), 2))
            bad = np.hypot(*(p - prev).T) < min_spacing
        wps[:, j] = p
        prev = p
    return x0, wps
