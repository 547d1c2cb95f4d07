"""The front door: :func:`simulate` one robot or a batch of N, and its result.

Sampled triggers run in the compiled engine (:mod:`etnav._kernel`); the continuous
controller runs through SciPy's ``solve_ivp`` with a terminal event at ``r = eps``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from . import _kernel
from ._jit import CACHE
from ._validate import check_choice, check_real, per_run, states
from .dynamics import arc_step, wrap_angle
from .errors import ValidationError
from .params import Gains, Limits, resolve
from .triggers import Continuous, EventTriggered, SampledTrigger, Trigger, params_matrix

__all__ = ["SimulationResult", "Status", "Trajectory", "default_t_max", "initial_pose", "simulate"]

F = NDArray[np.float64]


class Status(IntEnum):
    """Outcome of one run."""

    CONVERGED = _kernel.CONVERGED
    TIME_LIMIT = _kernel.TIME_LIMIT
    INVALID_INPUT = _kernel.INVALID_INPUT

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    Status.CONVERGED: "converged: reached the eps circle around the waypoint",
    Status.TIME_LIMIT: "time limit reached before the eps circle (raise t_max)",
    Status.INVALID_INPUT: "invalid input",
}


def initial_pose(distance: ArrayLike, heading_error: ArrayLike) -> F:
    """The paper's initial condition: distance ``d`` (m) from the waypoint at the origin
    and initial heading error ``theta_init_tilde`` (rad).

    The robot stands at ``(-d, 0)`` so that ``theta_d = 0`` and its heading equals the
    heading error. Returns a ``(..., 3)`` array.
    """
    d = np.asarray(distance, dtype=np.float64)
    e = np.asarray(heading_error, dtype=np.float64)
    d, e = np.broadcast_arrays(d, e)
    return np.stack([-d, np.zeros_like(d), e], axis=-1)


def default_t_max(r0: ArrayLike, u1max: ArrayLike) -> F:
    """Default time limit, s: ``30 + 4 r0 / u1max``, long enough for any run to finish
    (the straight run takes ``r0 / u1max``; turning and slowing down cost the rest)."""
    return 30.0 + 4.0 * np.asarray(r0, dtype=np.float64) / np.asarray(u1max, dtype=np.float64)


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
    """

    t: F
    X: F
    U: F
    sent: NDArray[np.bool_]
    gamma: float = 1.0

    @property
    def event_times(self) -> F:
        """Times at which a control message was sent, s."""
        return self.t[:-1][self.sent]

    def dense(self, dt: float = 0.01) -> tuple[F, F]:
        """States every ``dt`` seconds (plus the tick times), from the exact arcs.

        Returns ``(t, X)`` with shapes ``(M,)`` and ``(M, 3)``.
        """
        dt = float(check_real("dt", dt, low=0.0, where="Trajectory.dense"))
        ts, xs = [], []
        for k in range(len(self.U)):
            t0, t1 = self.t[k], self.t[k + 1]
            tau = np.arange(0.0, t1 - t0, dt)
            ts.append(t0 + tau)
            xs.append(arc_step(np.broadcast_to(self.X[k], (len(tau), 3)), self.U[k], tau))
        ts.append(self.t[-1:])
        xs.append(self.X[-1:])
        return np.concatenate(ts), np.concatenate(xs)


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

    def __len__(self) -> int:
        return len(self.T)

    @property
    def converged(self) -> NDArray[np.bool_]:
        """Boolean mask of runs that reached the ``eps`` circle."""
        return self.status == Status.CONVERGED

    def to_pandas(self) -> Any:
        """One row per run: status, metrics, message counts and final state."""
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
        if kind == "continuous":
            t, X = self._record[1][i]
            return Trajectory(t=t, X=X, U=np.zeros((0, 2)), sent=np.zeros(0, bool))
        _, rec_X, rec_U, rec_sent, h, gamma = self._record
        k = int(self.n_ticks[i])
        t = np.append(np.arange(k) * h[i], self.T[i])
        return Trajectory(
            t=t, X=rec_X[i, : k + 1].copy(), U=rec_U[i, :k].copy(), sent=rec_sent[i, :k].copy(),
            gamma=float(gamma[i]),
        )


def simulate(
    x0: ArrayLike,
    *,
    gains: Gains | None = None,
    limits: Limits | None = None,
    trigger: Trigger | None = None,
    eps: ArrayLike = 0.1,
    stop: Literal["crossing", "tick"] = "crossing",
    t_max: ArrayLike | None = None,
    record: bool = False,
    throw: bool | None = None,
) -> SimulationResult:
    """Simulate the closed loop (1), (5) under a trigger, from one or N initial states.

    Parameters
    ----------
    x0 : (3,) or (N, 3) array
        Initial states ``[x, y, theta]`` (m, m, rad) relative to the waypoint (origin).
    gains : Gains, optional
        Controller gains; fields may be (N,) arrays. Default :class:`Gains`.
    limits : Limits, optional
        Velocity bounds; fields may be (N,) arrays. Default :class:`Limits` (0.5, 1.65).
    trigger : Trigger, optional
        :class:`~etnav.Continuous`, :class:`~etnav.Periodic`, :class:`~etnav.EventTriggered`
        (the default, ``alpha = 1``, ``gamma = 1``, 5 Hz) or your own ``SampledTrigger``.
    eps : float or (N,) array, default 0.1
        Radius of the target circle, m (> 0).
    stop : {"crossing", "tick"}
        ``"crossing"`` ends each run at the exact moment its arc enters the ``eps`` circle;
        ``"tick"`` at the first tick found inside it.
    t_max : float or (N,) array, optional
        Time limit, s. Default :func:`default_t_max` of the initial distance.
    record : bool
        Keep the tick-by-tick trajectory (see :meth:`SimulationResult.trajectory`).
    throw : bool, optional
        Raise on an invalid initial state. Default: raise for a single run; in a batch,
        mark the row ``INVALID_INPUT`` (with a message) and simulate the others.

    Returns
    -------
    SimulationResult
    """
    gains, limits = resolve(gains, limits)
    trigger = EventTriggered() if trigger is None else trigger
    if not isinstance(trigger, Trigger):
        raise ValidationError("trigger", trigger, "an etnav trigger (Continuous, Periodic, ...)")
    stop = check_choice("stop", stop, ("crossing", "tick"))  # type: ignore[assignment]
    eps_v = check_real("eps", eps, low=0.0, allow_array=True)
    X, single = states(x0)
    n = X.shape[0]
    if throw is None:
        throw = single

    bad = np.asarray(~np.isfinite(X).all(axis=1), dtype=np.bool_)
    messages = [_MESSAGES[Status.CONVERGED]] * n
    for i in np.flatnonzero(bad):
        err = ValidationError(f"x0[{i}]" if not single else "x0", X[i].tolist(), "finite values")
        if throw:
            raise err
        messages[i] = f"invalid input: {err}"
    Xrun = np.where(bad[:, None], np.array([1.0, 0.0, 0.0]), X)

    u1max = per_run("u1max", limits.u1max, n)
    u2max = per_run("u2max", limits.u2max, n)
    eps_a = per_run("eps", eps_v, n)
    r0 = np.hypot(Xrun[:, 0], Xrun[:, 1])
    if t_max is None:
        tmax = default_t_max(r0, u1max)
    else:
        tmax = per_run("t_max", check_real("t_max", t_max, low=0.0, allow_array=True), n)
    k1 = per_run("k1", gains.k1, n)
    k2 = per_run("k2", gains.k2, n)
    eta = per_run("eta", gains.eta, n)

    if isinstance(trigger, Continuous):
        out = _simulate_continuous(Xrun, k1, k2, eta, u1max, u2max, eps_a, tmax, record)
        h = None
    elif isinstance(trigger, SampledTrigger):
        # re-checked here: a user's own SampledTrigger may not validate its fields
        w = type(trigger).__name__
        rate = check_real("rate_hz", trigger.rate_hz, low=0.0, allow_array=True, where=w)
        h = 1.0 / per_run("rate_hz", rate, n)
        gamma = per_run(
            "gamma", check_real("gamma", trigger.gamma_value, low=0.0, allow_array=True, where=w),
            n,
        )
        out = _simulate_sampled(
            trigger, Xrun, k1, k2, eta, u1max, u2max, eps_a, h, tmax, gamma, stop == "tick",
            record,
        )
    else:
        raise ValidationError("trigger", trigger, "Continuous or a SampledTrigger subclass")

    status, T, s, ih, e_init, final, updates, min_iet, mean_iet, n_ticks, rec = out
    status[bad] = Status.INVALID_INPUT
    for i in np.flatnonzero(~bad & (status == Status.TIME_LIMIT)):
        messages[i] = f"{_MESSAGES[Status.TIME_LIMIT]}: t_max = {tmax[i]:.6g} s"
    with np.errstate(divide="ignore", invalid="ignore"):
        m_s = s / (T * u1max)
        m_d = s / np.hypot(final[:, 0] - Xrun[:, 0], final[:, 1] - Xrun[:, 1])
        m_h = ih / e_init
        tf = np.where(T > 0, updates / T, np.nan)
    for a in (T, s, m_s, m_d, m_h, tf, min_iet, mean_iet):
        a[bad] = np.nan
    final[bad] = np.nan
    if isinstance(trigger, Continuous):
        tf[:] = np.nan
    return SimulationResult(
        trigger=trigger.name, status=status, messages=messages, T=T, s=s, m_s=m_s, m_d=m_d,
        m_h=m_h, updates=updates, tf=tf, min_iet=min_iet, mean_iet=mean_iet, x0=X,
        final=final, n_ticks=n_ticks, _record=rec,
    )


def _mixed_order(n: int) -> NDArray[np.int64]:
    """A fixed, well-mixed permutation of ``range(n)`` (multiplicative hashing), so
    that the engine's threads get balanced work whatever the order of the batch."""
    step = 2654435761 % max(n, 1) or 1
    while math.gcd(step, n) != 1:
        step += 1
    return (np.arange(n, dtype=np.int64) * step) % max(n, 1)


def _simulate_sampled(
    trigger: SampledTrigger, X: F, k1: F, k2: F, eta: F, u1max: F, u2max: F, eps: F, h: F,
    tmax: F, gamma: F, stop_at_tick: bool, record: bool,
) -> tuple[Any, ...]:
    n = X.shape[0]
    tparams = params_matrix(trigger, n)
    status = np.empty(n, np.int8)
    T, s, ih, e_init = (np.empty(n) for _ in range(4))
    final = np.empty((n, 3))
    updates = np.empty(n, np.int64)
    min_iet, first, last = (np.empty(n) for _ in range(3))
    n_ticks = np.empty(n, np.int64)
    if record:
        kmax = int(np.max(np.ceil(tmax / h - 1e-9))) + 1
        rec_X = np.full((n, kmax + 1, 3), np.nan)
        rec_U = np.full((n, kmax, 2), np.nan)
        rec_sent = np.zeros((n, kmax), np.bool_)
    else:
        rec_X, rec_U, rec_sent = np.empty((1, 1, 3)), np.empty((1, 1, 2)), np.empty((1, 1), bool)
    rule = type(trigger).decide
    kind = _kernel.BUILTIN_KIND.get(rule, -1)
    kernel = _kernel.run_batch if kind >= 0 else _kernel.run_batch_uncached
    kernel(
        None if kind >= 0 else rule, kind, _mixed_order(n), np.ascontiguousarray(X), k1, k2,
        eta, u1max, u2max, eps, h, tmax, gamma, tparams, stop_at_tick, record, status, T, s,
        ih, e_init, final, updates, min_iet, first, last, n_ticks, rec_X, rec_U, rec_sent,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        mean_iet = np.where(updates > 1, (last - first) / (updates - 1), np.nan)
    rec = ("sampled", rec_X, rec_U, rec_sent, h, gamma) if record else None
    return status, T, s, ih, e_init, final, updates, min_iet, mean_iet, n_ticks, rec


@nb.njit(cache=CACHE)
def _continuous_rhs(z, k1, k2, eta, u1max, u2max):  # pragma: no cover - compiled
    x, y, th = z[0], z[1], z[2]
    c, s = math.cos(th), math.sin(th)
    r2 = x * x + y * y
    e = _kernel.wrap(th - math.atan2(-y, -x))
    u1, u2 = _kernel.control(x * c + y * s, x * s - y * c, e, r2, k1, k2, eta, u1max, u2max)
    out = np.empty(5)
    out[0] = u1 * c
    out[1] = u1 * s
    out[2] = u2
    out[3] = abs(u1)
    out[4] = abs(e)
    return out


def _simulate_continuous(
    X: F, k1: F, k2: F, eta: F, u1max: F, u2max: F, eps: F, tmax: F, record: bool
) -> tuple[Any, ...]:
    n = X.shape[0]
    status = np.full(n, Status.TIME_LIMIT, np.int8)
    T, s, ih = np.zeros(n), np.zeros(n), np.zeros(n)
    e_init = np.abs(wrap_angle(X[:, 2] - np.arctan2(-X[:, 1], -X[:, 0])))
    final = X.copy()
    traj = []
    for i in range(n):
        z0 = np.array([*X[i], 0.0, 0.0])
        e2 = eps[i] ** 2
        if z0[0] ** 2 + z0[1] ** 2 <= e2:
            status[i] = Status.CONVERGED
            traj.append((np.zeros(1), X[i : i + 1].copy()))
            continue
        args = (k1[i], k2[i], eta[i], u1max[i], u2max[i])

        def reach(t: float, z: F, *_: Any, e2: float = e2) -> float:
            return z[0] * z[0] + z[1] * z[1] - e2

        reach.terminal = True  # type: ignore[attr-defined]
        reach.direction = -1  # type: ignore[attr-defined]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = solve_ivp(
                lambda t, z, *a: _continuous_rhs(z, *a), (0.0, tmax[i]), z0, args=args,
                events=reach, rtol=1e-10, atol=1e-12, dense_output=False,
            )
        zf = sol.y[:, -1] if sol.t_events[0].size == 0 else sol.y_events[0][0]
        tf_ = sol.t[-1] if sol.t_events[0].size == 0 else sol.t_events[0][0]
        if sol.t_events[0].size:
            status[i] = Status.CONVERGED
        T[i], s[i], ih[i] = tf_, zf[3], zf[4]
        final[i] = [zf[0], zf[1], float(wrap_angle(zf[2]))]
        if record:
            traj.append((np.append(sol.t, tf_), np.vstack([sol.y[:3].T, zf[:3]])))
    nan = np.full(n, np.nan)
    rec = ("continuous", traj) if record else None
    return (status, T, s, ih, e_init, final, np.zeros(n, np.int64), nan.copy(), nan.copy(),
            np.zeros(n, np.int64), rec)
