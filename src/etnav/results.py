"""The outcome of :func:`etnav.simulate`: :class:`SimulationResult` (per-run arrays,
tables, summaries), the tick-by-tick :class:`Trajectory` of a recorded run, the run
:class:`Status` codes and the words that explain a run that did not converge.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields, is_dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import check_real
from .engine import kernel
from .errors import ValidationError
from .laws.base import Law
from .laws.efimov import efimov_cause
from .model.unicycle import arc_step

__all__ = ["SimulationResult", "Status", "Trajectory", "flat_columns", "input_columns",
           "named_params", "run_inputs"]

F = NDArray[np.float64]


class Status(IntEnum):
    """Outcome of one run."""

    CONVERGED = kernel.CONVERGED
    TIME_LIMIT = kernel.TIME_LIMIT
    INVALID_INPUT = kernel.INVALID_INPUT
    STALLED = kernel.STALLED

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    Status.CONVERGED: "converged: reached the eps circle around the waypoint",
    Status.TIME_LIMIT: "time limit reached before the eps circle (raise t_max)",
    Status.INVALID_INPUT: "invalid input",
    Status.STALLED: "stalled: no progress towards the waypoint over the stall window",
}


@dataclass(frozen=True)
class Trajectory:
    """Tick-by-tick record of one sampled run.

    Attributes
    ----------
    t : (K + 1,) array
        Tick times, s; the last entry is the end time ``T`` (the ``eps`` crossing).
    X : (K + 1, 3) array
        States at those times.
    U : (K, 2) array
        Control held over each sample.
    sent : (K,) bool array
        Whether a message was sent at each tick.
    observed : (K, 3) array or None
        With stages (:mod:`etnav.stages`): the state the law and the trigger used at each
        tick (the observer's estimate, predicted over the input delay).
    estimate : (K, 3) array or None
        With stages: the observer's estimate of the state at each tick.
    covariance : (K, 3, 3) array or None
        With stages: the ``ekf`` observer's covariance of the estimate; with the other
        observers the sensor's noise covariance ``diag(noise_xy^2, noise_xy^2,
        noise_theta^2)`` (each at least the floor that keeps the EKF well posed), which
        they do not propagate.
    """

    t: F
    X: F
    U: F
    sent: NDArray[np.bool_]
    gamma: float = 1.0
    observed: F | None = None
    estimate: F | None = None
    covariance: F | None = None
    #: Whether the robot applied the held ``U`` (no actuator stage, no onboard filter):
    #: :meth:`dense` needs it.
    applies_U: bool = True

    @property
    def event_times(self) -> F:
        """Times at which a control message was sent, s."""
        return self.t[:-1][self.sent]

    def dense(self, dt: float = 0.01) -> tuple[F, F]:
        """States every ``dt`` seconds (plus the tick times), from the exact arcs.

        Returns ``(t, X)`` with shapes ``(M,)`` and ``(M, 3)``.
        """
        dt = float(check_real("dt", dt, low=0.0, where="Trajectory.dense"))
        if not self.applies_U:
            raise ValidationError("dense", "a run with an actuator stage or avoidance",
                                  "a run whose robot applied the held U (no slip, disturbance, "
                                  "delay or onboard filter): use the tick states X")
        ts, xs = [], []
        for k in range(len(self.U)):
            t0, t1 = self.t[k], self.t[k + 1]
            tau = np.arange(0.0, t1 - t0, dt)
            ts.append(t0 + tau)
            xs.append(arc_step(np.broadcast_to(self.X[k], (len(tau), 3)), self.U[k], tau))
        ts.append(self.t[-1:])
        xs.append(self.X[-1:])
        return np.concatenate(ts), np.concatenate(xs)

    def to_pandas(self, dt: float | None = 0.01) -> Any:
        """The tick and the dense trajectory as one long table, told apart by ``kind``.

        Rows with ``kind == "tick"`` are the ticks ``t, X`` (the last one is the end
        time ``T``), with the control ``u1, u2`` held from that tick to the next (NaN on
        the last row) and ``sent``; with stages, ``obs_*`` and ``est_*`` (the state the
        supervisor used, the observer's estimate; NaN on the last row). Rows with
        ``kind == "dense"`` are :meth:`dense` every ``dt`` seconds (with the ``u1, u2``
        held there; ``sent`` False); none when ``dt`` is None, for the continuous
        controller, or with an actuator stage (the tick states are then the record).
        Positions in m, headings in rad, times in s, in the frame of ``X`` (the world
        frame of :func:`etnav.simulate`).
        """
        import pandas as pd

        k = len(self.U)
        if k:
            U, sent = np.concatenate([self.U, np.full((1, 2), np.nan)]), np.append(self.sent, False)
        else:  # the continuous controller's solver points: no held samples
            U, sent = np.full((len(self.t), 2), np.nan), np.zeros(len(self.t), bool)
        tick: dict[str, Any] = {
            "kind": "tick", "t": self.t, "x": self.X[:, 0], "y": self.X[:, 1],
            "theta": self.X[:, 2], "u1": U[:, 0], "u2": U[:, 1], "sent": sent,
        }
        for tag, a in (("obs", self.observed), ("est", self.estimate)):
            if a is not None:
                a = np.concatenate([a, np.full((1, 3), np.nan)])
                for j, c in enumerate(("x", "y", "theta")):
                    tick[f"{tag}_{c}"] = a[:, j]
        parts = [pd.DataFrame(tick)]
        if dt is not None and k and self.applies_U:
            td, Xd = self.dense(dt)
            seg = np.clip(np.searchsorted(self.t, td, side="right") - 1, 0, k - 1)
            Ud = np.where((td >= self.t[-1])[:, None], np.nan, self.U[seg])
            parts.append(pd.DataFrame({
                "kind": "dense", "t": td, "x": Xd[:, 0], "y": Xd[:, 1], "theta": Xd[:, 2],
                "u1": Ud[:, 0], "u2": Ud[:, 1], "sent": np.zeros(len(td), bool)}))
        return pd.concat(parts, ignore_index=True)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Per-run outcomes of :func:`simulate`; every array has length N.

    Attributes
    ----------
    status : (N,) int8
        :class:`Status` code of each run; ``messages[i]`` says why in words.
    T : end time, s (the ``eps`` crossing, or the tick, or the time limit).
    s : path length ``int |u1| dt``, m.
    m_s, m_d, m_h : the paper's speed, distance and heading indicators.
    updates : control messages sent (initial one included, final zero command not).
    tf : triggering frequency ``updates / T``, Hz.
    min_iet, mean_iet : shortest and mean time between two messages, s (NaN with < 2).
    x0, final : (N, 3) initial and final states.
    """

    trigger: str
    status: NDArray[np.int8]
    messages: list[str]
    T: F
    s: F
    m_s: F
    m_d: F
    m_h: F
    updates: NDArray[np.int64]
    tf: F
    min_iet: F
    mean_iet: F
    x0: F
    final: F
    n_ticks: NDArray[np.int64]
    _record: tuple[Any, ...] | None = field(default=None, repr=False)
    #: Registered name of the control law that ran (``"efimov"``: the paper's (5)).
    controller: str = "efimov"
    #: With an actuator stage: (N, 2) largest applied ``|u1|`` (m/s), ``|u2|`` (rad/s);
    #: the commanded values stay within the limits, the applied ones may not.
    u_applied_max: F | None = None
    #: (N,) state reports the supervisor needed: one per tick, or one per send for the
    #: self-triggered rule (None for the continuous controller).
    reports: NDArray[np.int64] | None = None
    #: (N, 2) waypoint of each run in the world frame, m (None: the origin); ``x0``,
    #: ``final`` and the trajectories are in the world frame.
    goal: F | None = None
    #: The inputs of each run as table columns (:func:`run_inputs`), for :meth:`to_pandas`:
    #: the dict, or a function that builds it (the front door defers the columns' cost,
    #: a few milliseconds per 10^4 runs, to the tables that use them).
    inputs: dict[str, Any] | Callable[[], dict[str, Any]] | None = field(default=None,
                                                                         repr=False)
    #: With onboard avoidance (``simulate(world=..., avoidance=...)``): what the filter did
    #: per run (:class:`etnav.world.avoidance.Avoidance`; ``min_separation`` inf: no
    #: neighbours).
    avoidance: Any = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.T)

    @property
    def converged(self) -> NDArray[np.bool_]:
        """Boolean mask of runs that reached the ``eps`` circle."""
        return self.status == Status.CONVERGED

    def to_pandas(self) -> Any:
        """One row per run: status, metrics, message counts and final state, then the
        run's inputs (:func:`run_inputs`: ``controller``, ``trigger``, ``law_<name>`` and
        ``trigger_<name>`` parameters, limits, stages, seed, ``goal_x``, ``goal_y``).

        Poses (``x0, y0, theta0``, ``x, y, theta``) are in the world frame (the waypoint
        at ``goal_x, goal_y``); the metrics do not depend on the frame."""
        import pandas as pd

        return pd.DataFrame(
            {
                "status": [Status(int(s)).name.lower() for s in self.status],
                "message": self.messages,
                "x0": self.x0[:, 0], "y0": self.x0[:, 1], "theta0": self.x0[:, 2],
                "T": self.T, "s": self.s, "m_s": self.m_s, "m_d": self.m_d, "m_h": self.m_h,
                "updates": self.updates, "tf": self.tf,
                "min_iet": self.min_iet, "mean_iet": self.mean_iet,
                "x": self.final[:, 0], "y": self.final[:, 1], "theta": self.final[:, 2],
                **input_columns(self.inputs),
            }
        )

    def summary(self, i: int = 0) -> dict[str, Any]:
        """A JSON-ready dict for run ``i``."""

        def num(v: Any) -> Any:
            v = float(v)
            return v if math.isfinite(v) else None

        return {
            "converged": bool(self.status[i] == Status.CONVERGED),
            "status": Status(int(self.status[i])).name.lower(),
            "message": self.messages[i],
            "trigger": self.trigger,
            "T": num(self.T[i]), "s": num(self.s[i]),
            "m_s": num(self.m_s[i]), "m_d": num(self.m_d[i]), "m_h": num(self.m_h[i]),
            "updates": int(self.updates[i]), "tf": num(self.tf[i]),
            "min_iet": num(self.min_iet[i]), "mean_iet": num(self.mean_iet[i]),
            "x": num(self.final[i, 0]), "y": num(self.final[i, 1]),
            "theta": num(self.final[i, 2]),
        }

    def trajectory(self, i: int = 0) -> Trajectory:
        """Tick-by-tick record of run ``i`` (needs ``simulate(..., record=True)``)."""
        if self._record is None:
            raise ValidationError("record", False, "True: call simulate(..., record=True)")
        kind = self._record[0]
        g = None if self.goal is None else np.append(self.goal[i], 0.0)

        def world(a: F) -> F:  # a relative pose (the engine's frame) in the world frame
            return a.copy() if g is None else a + g

        if kind == "continuous":
            t, X = self._record[1][i]
            return Trajectory(t=t, X=X if g is None else X + g, U=np.zeros((0, 2)),
                              sent=np.zeros(0, bool))
        _, rec_X, rec_U, rec_sent, h, gamma, rec_obs = self._record
        k = int(self.n_ticks[i])
        t = np.append(np.arange(k) * h[i], self.T[i])
        extra: dict[str, Any] = {}
        if rec_obs is not None:
            o = rec_obs[i, :k]
            cov = np.empty((k, 3, 3))
            for (r, c), j in zip(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)),
                                 range(6, 12), strict=True):
                cov[:, r, c] = cov[:, c, r] = o[:, j]
            extra = {"observed": world(o[:, :3]), "estimate": world(o[:, 3:6]),
                     "covariance": cov, "applies_U": self.u_applied_max is None}
        if self.avoidance is not None:  # the robot applied the filter's commands
            extra["applies_U"] = False
        return Trajectory(
            t=t, X=world(rec_X[i, : k + 1]), U=rec_U[i, :k].copy(), sent=rec_sent[i, :k].copy(),
            gamma=float(gamma[i]), **extra,
        )


def named_params(obj: Any) -> dict[str, Any]:
    """A law's or a trigger's parameters by name: its dataclass fields (a nested
    dataclass, such as :class:`~etnav.Gains`, by its own fields), then the names of
    ``param_names`` that are no field (values of ``params()``)."""
    out: dict[str, Any] = {}
    if is_dataclass(obj):
        for f in fields(obj):
            v = getattr(obj, f.name)
            if is_dataclass(v) and not isinstance(v, type):
                for g in fields(v):
                    out.setdefault(g.name, getattr(v, g.name))
            else:
                out.setdefault(f.name, v)
    names = tuple(getattr(obj, "param_names", ()))
    if names and hasattr(obj, "params"):
        for name, v in zip(names, obj.params(), strict=False):
            out.setdefault(name, v)
    return out


def flat_columns(obj: Any, n: int, prefix: str) -> dict[str, Any]:
    """A settings dataclass as table columns of length ``n``, ``<prefix>_<field>``; a
    nested dataclass by ``<prefix>_<field>_<its field>`` (a network's links)."""
    out: dict[str, Any] = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if is_dataclass(v) and not isinstance(v, type):
            out.update(flat_columns(v, n, f"{prefix}_{f.name}"))
        else:
            out[f"{prefix}_{f.name}"] = _column(v, n)
    return out


def _column(v: Any, n: int) -> Any:
    """``v`` as a table column of length ``n``: numbers and per-run arrays as float64,
    None (a setting that is off) as NaN, a string or a flag repeated, anything else as
    its text."""
    if v is None:
        return np.full(n, np.nan)
    if isinstance(v, str | bool | np.bool_):
        return [v] * n
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return [str(v)] * n
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape == (n,):
        return a.copy()
    return [str(v)] * n


def input_columns(inputs: dict[str, Any] | Callable[[], dict[str, Any]] | None
                  ) -> dict[str, Any]:
    """The ``inputs`` of a result as columns: built now when deferred, empty when None."""
    if inputs is None:
        return {}
    return inputs() if callable(inputs) else inputs


def run_inputs(law: Any, trigger: Any, n: int, *, u1max: Any, u2max: Any, eps: Any = None,
               stop: str | None = None, stages: Any = None, seed: int | None = None,
               goal: F | None = None, stage_columns: bool = True) -> dict[str, Any]:
    """The inputs of N runs as table columns (each of length ``n``): ``controller`` and
    ``trigger`` (the registered names), ``law_<name>`` and ``trigger_<name>`` for
    their parameters (:func:`named_params`), ``u1max, u2max`` (m/s, rad/s), ``eps`` (m),
    ``stop``; ``stages`` ``(Sensor, Actuator, Observer, seed)`` as ``noise_xy, noise_theta,
    bias_x, bias_y, bias_theta, p_drop, delay, disturbance_u1, disturbance_u2, slip_u1,
    slip_u2, observer, q_v, q_w`` (the identity's values when None; none of these with
    ``stage_columns=False``) and ``seed``; ``goal_x, goal_y`` (m, world frame; 0 when
    ``goal`` is None; not with ``stage_columns=False``)."""
    from .stages import Actuator, Observer, Sensor

    cols: dict[str, Any] = {"controller": [law.name] * n, "trigger": [trigger.name] * n}
    for prefix, obj in (("law", law), ("trigger", trigger)):
        for name, v in named_params(obj).items():
            cols[f"{prefix}_{name}"] = _column(v, n)
    cols["u1max"], cols["u2max"] = _column(u1max, n), _column(u2max, n)
    if eps is not None:
        cols["eps"] = _column(eps, n)
    if stop is not None:
        cols["stop"] = [stop] * n
    if not stage_columns:
        if seed is not None:
            cols["seed"] = np.full(n, int(seed), dtype=np.uint64)  # fleet seeds reach 2**64 - 1
        return cols
    sen, act, obs, sd = stages if stages is not None else (Sensor(), Actuator(), Observer(),
                                                           seed)
    stage = {"noise_xy": sen.noise_xy, "noise_theta": sen.noise_theta,
             "bias_x": sen.bias[0], "bias_y": sen.bias[1], "bias_theta": sen.bias[2],
             "p_drop": sen.p_drop, "delay": act.delay,
             "disturbance_u1": act.disturbance[0], "disturbance_u2": act.disturbance[1],
             "slip_u1": act.slip[0], "slip_u2": act.slip[1], "observer": obs.kind,
             "q_v": np.nan if obs.q_v is None else obs.q_v,
             "q_w": np.nan if obs.q_w is None else obs.q_w}
    cols.update({k: _column(v, n) for k, v in stage.items()})
    if sd is not None:
        cols["seed"] = np.full(n, int(sd), dtype=np.int64)
    g = np.zeros((n, 2)) if goal is None else goal
    cols["goal_x"], cols["goal_y"] = g[:, 0].copy(), g[:, 1].copy()
    return cols


def likely_cause(k1: float, k2: float, eta: float, u1max: float, u2max: float, h: float,
                  eps: float, stop: str) -> str | None:
    """Why a sampled run of (5) may fail to converge, in words, or None when nothing in
    its settings explains it (the checks are in order of likelihood)."""
    cause = efimov_cause(k1, k2, eta, u1max, u2max, h)
    return cause if cause is not None else tick_cause(u1max, h, eps, stop)


def law_cause(law: Law, i: int, u1max: float, u2max: float, h: float, eps: float,
               stop: str) -> str | None:
    """:func:`likely_cause` for any law: the law's own reasons, then the stop rule's."""
    cause = law.likely_cause(i, u1max, u2max, h)
    return cause if cause is not None else tick_cause(u1max, h, eps, stop)


def tick_cause(u1max: float, h: float, eps: float, stop: str) -> str | None:
    if stop == "tick" and eps < u1max * h:
        return (
            f"stop='tick' with eps = {eps:.4g} m below the step u1max h = {u1max * h:.4g} m "
            "(the ticks can jump over the circle): use stop='crossing' or a larger eps"
        )
    return None


def stall_cause(event: bool, heading_weight: float | None, updates: int, n_ticks: int,
                s: float, r0: float, turned: bool) -> str:
    """Why a stalled run made no progress, from what it did, when its settings explain
    nothing (:func:`likely_cause`): the trigger never re-sent its first command, or
    re-sent it rarely (less than once in :data:`RARE_SENDS` ticks), while the robot
    moved or turned in place; else the held control chattered (often re-sent)."""
    still = s <= 1e-9 * max(r0, 1.0)  # no motion: a path length of round-off
    did = ("turned in place" if turned else "stood still") if still else \
        f"drove on (path length s = {s:.4g} m, no closer)"
    fix = ("raise heading_weight (0 watches the position only) or lower sigma"
           if heading_weight is not None else "raise alpha or gamma" if event else
           "use a trigger that re-sends (periodic, event) or a tighter rule")
    if updates <= 1:
        return (f"the trigger sent the first command only ({updates} update in {n_ticks} "
                f"ticks): its rule never fired again while the robot {did} under that held "
                f"command; {fix}")
    if updates * RARE_SENDS < n_ticks:
        return (f"the trigger re-sent rarely ({updates} updates in {n_ticks} ticks): the "
                f"robot {did} under stale commands; {fix}")
    return (("the robot turned in place: " if still else "") + (
        "the held control chatters (the event trigger sends too rarely: raise alpha, "
        "gamma or rate_hz)" if event else
        "the sampled control chatters: raise rate_hz or lower the gains"))


#: A stalled run whose trigger sent less than once in this many ticks re-sent "rarely"
#: (:func:`stall_cause`): it drove on stale commands rather than chattering.
RARE_SENDS = 100
