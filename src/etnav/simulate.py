"""The front door: :func:`simulate` one robot or a batch of N, and its result.

Sampled triggers run in the compiled engine (:mod:`etnav.engine.kernel`); the continuous
controller runs through SciPy's ``solve_ivp`` with a terminal event at ``r = eps``
(:mod:`etnav.engine.continuous`). The result types are in :mod:`etnav.results`.
"""

from __future__ import annotations

import functools
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._sampled import CHUNK_WORK, REC_BYTES, simulate_sampled
from ._validate import (
    MAX_COORD,
    check_choice,
    check_flag,
    check_real,
    finite_array,
    first_bad,
    per_run,
    states,
)
from .engine.continuous import simulate_continuous
from .engine.heap import keep_heap
from .errors import ValidationError
from .horizon import (
    MAX_TICKS,
    STALL_FRACTION,
    default_t_cap,
    default_t_max,
    initial_pose,
    stall_window,
)
from .laws.base import Law, law_rules
from .laws.efimov import Efimov
from .laws.gains import Gains, resolve, warn_gains
from .laws.resolve import resolve_law
from .model.limits import Limits
from .registry import get_trigger
from .results import (
    _MESSAGES,
    SimulationResult,
    Status,
    Trajectory,
    law_cause,
    likely_cause,
    run_inputs,
    stall_cause,
)
from .stages import Actuator, Observer, Sensor, check_seed, resolve_stages
from .triggers.base import MAX_RATE_HZ, SampledTrigger, Trigger, params_matrix
from .triggers.continuous import Continuous
from .triggers.event import EventTriggered

__all__ = [
    "CHUNK_WORK",
    "REC_BYTES",
    "SimulationResult",
    "Status",
    "Trajectory",
    "default_t_cap",
    "default_t_max",
    "initial_pose",
    "simulate",
    "stall_window",
]

F = NDArray[np.float64]


def simulate(
    x0: ArrayLike,
    *,
    gains: Gains | None = None,
    limits: Limits | None = None,
    trigger: Trigger | str | None = None,
    eps: ArrayLike = 0.1,
    stop: Literal["crossing", "tick"] = "crossing",
    t_max: ArrayLike | None = None,
    record: bool = False,
    throw: bool | None = None,
    controller: Law | str | None = None,
    sensor: Sensor | None = None,
    actuator: Actuator | None = None,
    observer: Observer | str | None = None,
    seed: int = 0,
    goal: ArrayLike | None = None,
    world: Any = None,
    avoidance: Any = None,
    radius: float = 0.25,
) -> SimulationResult:
    """Simulate the closed loop (1) under a control law and a trigger, from one or N
    initial states.

    Parameters
    ----------
    x0 : (3,) or (N, 3) array
        Initial states ``[x, y, theta]`` (m, m, rad) in the world frame, whose origin is
        the waypoint unless ``goal`` says otherwise; real, finite, ``|x|, |y| <= 1e8`` m
        (:data:`~etnav._validate.MAX_COORD`, as for ``goal``).
    gains : Gains, optional
        Gains of the paper's law (5); fields may be (N,) arrays. Default :class:`Gains`.
        Short for ``controller=Efimov(gains=gains)``.
    limits : Limits, optional
        Velocity bounds; fields may be (N,) arrays. Default :class:`Limits` (0.5, 1.65).
    trigger : Trigger or str, optional
        :class:`~etnav.Continuous`, :class:`~etnav.Periodic`, :class:`~etnav.EventTriggered`
        (the default, ``alpha = 1``, ``gamma = 1``, 5 Hz), your own ``SampledTrigger``, or
        a name registered in :mod:`etnav.registry` (``"event"``: default parameters).
        A sampled trigger's ``rate_hz`` is at most 1e4 Hz
        (:data:`~etnav.triggers.base.MAX_RATE_HZ`), and a run at most :data:`MAX_TICKS`
        (1e9) samples.
    eps : float or (N,) array, default 0.1
        Radius of the target circle, m (> 0).
    stop : {"crossing", "tick"}
        ``"crossing"`` ends each run at the exact moment its arc enters the ``eps`` circle;
        ``"tick"`` at the first tick found inside it.
    t_max : float or (N,) array, optional
        Hard time limit, s: a sampled run ends ``TIME_LIMIT`` at the first tick at or
        after it (so ``T < t_max + 1 / rate_hz``; a rate whose period exceeds ``t_max``
        is rejected). Default (``None``): sampled runs get the generous cap
        :func:`default_t_cap` and stop early only on evidence, as ``STALLED``, when
        their distance to the waypoint has not fallen by 0.1 % within
        :func:`stall_window`; the message names the likely cause. The continuous
        trigger's default is :func:`default_t_max`.
    record : bool
        Keep the tick-by-tick trajectory (see :meth:`SimulationResult.trajectory`).
    throw : bool, optional
        Raise on an invalid initial state. Default: raise for a single run; in a batch,
        mark the row ``INVALID_INPUT`` (with a message) and simulate the others.
    controller : Law or str, optional
        The control law (:mod:`etnav.laws`): a law object or a registered name. Default
        the paper's law (5), :class:`~etnav.laws.Efimov` with ``gains``.
    sensor, actuator, observer : optional
        The stages between the robot and the supervisor (:mod:`etnav.stages`): a noisy
        :class:`~etnav.stages.Sensor`, an :class:`~etnav.stages.Actuator` with slip,
        disturbance and delay, an :class:`~etnav.stages.Observer` (or its kind,
        ``"none"``, ``"predictor"``, ``"ekf"``). Default: the identity (the stage-free
        run, bit for bit). Sampled triggers only.
    seed : int, default 0
        Seed of the stages' random numbers, in [0, 2**53). A draw depends only on the
        seed, the run's index in the batch, the tick and its slot: same seed, same bits.
    goal : (2,) or (N, 2) array, optional
        The waypoint ``[x, y]`` in the world frame, m (default the origin). The runs are
        simulated relative to it (a translation: the heading is unchanged) and
        ``x0``, ``final`` and the trajectories come back in the world frame; the
        metrics (``T``, ``s``, ``m_*``, messages) do not depend on the frame.
    world, avoidance, radius : optional
        Onboard collision avoidance against a map: ``world`` an
        :class:`~etnav.world.OccupancyGrid` in the frame of ``x0`` and ``goal``,
        ``avoidance`` a :class:`~etnav.world.SafetyFilter` (None, the default: off), and
        the robot's footprint ``radius`` (m, > 0). Each run is alone on the map with the
        fleet's filter, between the command it holds and its wheels
        (:mod:`etnav.engine.fleet_avoid`; no neighbours, no replanning); the trigger
        sees the pose as before. Sampled triggers at one rate; ``result.avoidance``
        holds the filter's figures (:class:`etnav.world.avoidance.Avoidance`).

    Returns
    -------
    SimulationResult

    Warns
    -----
    GainBoundWarning
        When gains violate (7) or (8) for some run (one warning for the batch), unless
        these gains were already checked against these limits by :meth:`Gains.check`.

    Notes
    -----
    ``tf = updates / T``, except that a run that ends within its first sample counts
    one sample period (its one message was that sample's), so ``tf`` never exceeds
    ``rate_hz`` there instead of growing like ``1 / T``. ``m_d = s / |displacement|`` is
    at least 1 (values a few ulps below 1 from round-off are set to 1), and NaN when
    the displacement is below ``1e-9`` of the distances involved (round-off would then
    dominate it). A batch is run in parts of about :data:`CHUNK_WORK` robot-samples, so
    that Ctrl-C stops it within about a second; the results do not depend on the parts.
    """
    keep_heap()  # freed arrays are reused by the next call (etnav.engine.heap)
    _, limits = resolve(None, limits)
    law = resolve_law(controller, gains)
    trigger = EventTriggered() if trigger is None else trigger
    if isinstance(trigger, str):
        trigger = get_trigger(trigger)
    if not isinstance(trigger, Trigger):
        raise ValidationError("trigger", trigger, "an etnav trigger (Continuous, Periodic, ...)")
    stop = check_choice("stop", stop, ("crossing", "tick"))  # type: ignore[assignment]
    stages = _stages(sensor, actuator, observer, seed)
    if stages is not None and not isinstance(trigger, SampledTrigger):
        raise ValidationError("trigger", trigger.name, "a sampled trigger with sensor, "
                              "actuator or observer stages")
    if (world is not None or avoidance is not None) and not isinstance(trigger, SampledTrigger):
        raise ValidationError("trigger", trigger.name, "a sampled trigger with avoidance")
    record = check_flag("record", record)
    if throw is not None:
        throw = check_flag("throw", throw)
    eps_v = check_real("eps", eps, low=0.0, allow_array=True)
    X, single = states(x0)
    n = X.shape[0]
    if throw is None:
        throw = single
    goal_a = _goal(goal, n)
    Xw, X = X, X if goal_a is None else X - np.column_stack([goal_a, np.zeros(n)])

    # the common case, every pose finite and resolved, in one pass over the array each
    far = np.abs(Xw[:, :2]) > MAX_COORD  # NaN compares False: not far, not finite
    bad = (np.zeros(n, dtype=np.bool_) if np.isfinite(X).all() and not far.any()
           else np.asarray(~np.isfinite(X).all(axis=1) | far.any(axis=1), dtype=np.bool_))
    messages = [_MESSAGES[Status.CONVERGED]] * n
    messages_bad = bool(bad.any())
    for i in np.flatnonzero(bad):
        err = ValidationError(f"x0[{i}]" if not single else "x0", Xw[i].tolist(),
                              f"positions within +-{MAX_COORD:g} m (MAX_COORD: float64 "
                              "resolves a target radius there)" if far[i].any() and np.isfinite(
                                  X[i]).all() else "finite values")
        if throw:
            raise err
        messages[i] = f"invalid input: {err}"
    Xrun = X.copy()  # the runs' states: an invalid pose runs a neutral one
    if messages_bad:
        Xrun[bad] = [1.0, 0.0, 0.0]

    u1max = per_run("u1max", limits.u1max, n)
    u2max = per_run("u2max", limits.u2max, n)
    eps_a = per_run("eps", eps_v, n)
    r0 = np.hypot(Xrun[:, 0], Xrun[:, 1])
    efimov = isinstance(law, Efimov)
    if isinstance(law, Efimov):
        gains = law.gains
        k1 = per_run("k1", gains.k1, n)
        k2 = per_run("k2", gains.k2, n)
        eta = per_run("eta", gains.eta, n)
        warn_gains(gains, limits, k1, k2, eta, u1max, u2max)
        again = k1
    else:
        law.warn(limits, u1max, u2max)
        again = per_run("approach_gain()", law.approach_gain(), n)
        k1 = k2 = eta = np.full(n, np.nan)  # (5)'s gains: unused by another law
    user_tmax = t_max is not None
    if user_tmax:
        tmax = per_run("t_max", check_real("t_max", t_max, low=0.0, allow_array=True), n)

    if isinstance(trigger, Continuous):
        if not user_tmax:
            tmax = default_t_max(r0, u1max)
        law_u, _, law_id = law_rules(law)
        out = simulate_continuous(Xrun, law_u, law_id, params_matrix(law, n), u1max, u2max,
                                  eps_a, tmax, record)
        h = None
    elif isinstance(trigger, SampledTrigger):
        # re-checked here: a user's own SampledTrigger may not validate its fields
        w = type(trigger).__name__
        rate = check_real("rate_hz", trigger.rate_hz, low=0.0, high=MAX_RATE_HZ,
                          allow_array=True, where=w)
        h = 1.0 / per_run("rate_hz", rate, n)
        vw = trigger.v_weight()
        if vw is not None:  # the trigger's gamma sets the law's V weight (0.1.1's API)
            law = law.with_v_weight(check_real("gamma", vw, low=0.0, allow_array=True, where=w))
        if trigger.needs_W and not law.has_W:
            raise ValidationError("trigger", trigger.name,
                                  f"a trigger that does not need W: the law {law.name!r} has "
                                  "no Lyapunov function")
        if user_tmax:
            stall_k = np.full(n, np.iinfo(np.int64).max)  # never: a given t_max is the rule
        else:
            far = _far_starts(r0, u1max, h, bad, single, throw, messages)
            if far.any():  # marked INVALID_INPUT (throw=False): run a neutral state
                bad |= far
                Xrun[far] = [1.0, 0.0, 0.0]
                r0[far] = 1.0
            # the cap is a safety net: at most MAX_TICKS samples (tiny u2max)
            tmax = np.minimum(default_t_cap(r0, u1max, u2max, again, eps_a), MAX_TICKS * h)
            with np.errstate(over="ignore", invalid="ignore"):
                win = np.minimum(np.ceil(stall_window(again, u1max, u2max, h) / h), 2.0**62)
            stall_k = win.astype(np.int64)
        _check_ticks(tmax, h, user_tmax, bad, single)
        avoid = _avoid(world, avoidance, radius, h, Xw, goal_a, bad, single)
        out = simulate_sampled(
            trigger, law, Xrun, u1max, u2max, eps_a, h, tmax, stall_k, stop == "tick", record,
            stages, avoid,
        )
    else:
        raise ValidationError("trigger", trigger, "Continuous or a SampledTrigger subclass")

    status, T, s, ih, e_init, final, updates, min_iet, mean_iet, n_ticks, rec = out[:11]
    u_app = out[11] if len(out) > 11 else None
    avd = out[12] if len(out) > 12 else None
    status[bad] = Status.INVALID_INPUT
    for i in np.flatnonzero(~bad & (status == Status.TIME_LIMIT)):
        if user_tmax:
            messages[i] = f"{_MESSAGES[Status.TIME_LIMIT]}: t_max = {tmax[i]:.6g} s"
        else:
            messages[i] = (
                f"time limit reached before the eps circle: the default cap t_max = "
                f"{tmax[i]:.6g} s (see default_t_cap) ran out while the run still made "
                "progress; pass a larger t_max"
            )
            cause = None if h is None else (
                likely_cause(k1[i], k2[i], eta[i], u1max[i], u2max[i], float(h[i]),
                              eps_a[i], stop) if efimov else
                law_cause(law, int(i), u1max[i], u2max[i], float(h[i]), eps_a[i], stop))
            if cause is not None:
                messages[i] += f"; likely cause: {cause}"
    for i in np.flatnonzero(~bad & (status == Status.STALLED)):
        assert h is not None  # only sampled runs stall
        hi = float(h[i])
        cause = (likely_cause(k1[i], k2[i], eta[i], u1max[i], u2max[i], hi, eps_a[i], stop)
                 if efimov else law_cause(law, int(i), u1max[i], u2max[i], hi, eps_a[i], stop))
        turned = bool(np.cos(final[i, 2] - Xrun[i, 2]) < 1.0 - 1e-12)
        messages[i] = _stall_message(trigger, final[i], T[i], hi, again[i], u1max[i], u2max[i],
                                     cause, (int(updates[i]), int(n_ticks[i]), float(s[i]),
                                             float(r0[i]), turned))
    with np.errstate(divide="ignore", invalid="ignore"):
        m_s = s / (T * u1max)
        disp = np.hypot(final[:, 0] - Xrun[:, 0], final[:, 1] - Xrun[:, 1])
        scale = np.maximum(r0, np.hypot(final[:, 0], final[:, 1]))
        # a path is never shorter than its chord: below 1 is round-off; a displacement
        # within 1e-9 of the distances is round-off itself (NaN, see Notes)
        m_d = np.where(disp > 1e-9 * scale, np.maximum(s / disp, 1.0), np.nan)
        span = T if h is None else np.maximum(T, h)  # a run within one sample: one period
        tf = np.where(T > 0, updates / span, np.nan)
        m_h = ih / e_init
    for a in (T, s, m_s, m_d, m_h, tf, min_iet, mean_iet):
        a[bad] = np.nan
    final[bad] = np.nan
    if isinstance(trigger, Continuous):
        tf[:] = np.nan
    if goal_a is not None:
        final[:, :2] += goal_a
    # the input columns are built when a table asks for them (to_pandas)
    inputs = functools.partial(run_inputs, law, trigger, n, u1max=u1max, u2max=u2max,
                               eps=eps_a, stop=stop, stages=stages, seed=seed, goal=goal_a)
    return SimulationResult(
        trigger=trigger.name, status=status, messages=messages, T=T, s=s, m_s=m_s, m_d=m_d,
        m_h=m_h, updates=updates, tf=tf, min_iet=min_iet, mean_iet=mean_iet, x0=Xw,
        final=final, n_ticks=n_ticks, _record=rec, controller=law.name,
        u_applied_max=None if u_app is None or stages is None or stages[1].is_identity
        else u_app,
        reports=None if h is None else (
            n_ticks.copy() if getattr(trigger, "reports_every_tick", True) else updates.copy()),
        goal=goal_a, inputs=inputs,
        avoidance=None if avd is None else _collect(avd, avoidance, status, messages),
    )


def _collect(avd: tuple[Any, ...], p: Any, status: NDArray[np.int8], messages: list[str]
             ) -> Any:
    """The filter's :class:`~etnav.world.avoidance.Avoidance`; the message of a run it held up
    says so (a filter is not a planner)."""
    a = p._collect(avd, status == Status.CONVERGED)
    for i in np.flatnonzero((status == Status.STALLED) | (status == Status.TIME_LIMIT)):
        if a.active_s[i] > 0:
            messages[i] += (f"; the onboard filter held up the robot for {a.active_s[i]:.4g} s "
                            f"({int(a.deadlocks[i])} deadlocks): for an obstacle between "
                            "the start and the goal, plan waypoints (etnav.world.plan_path)")
    return a


def _avoid(world: Any, avoidance: Any, radius: Any, h: F, Xw: F, goal: F | None,
           bad: NDArray[np.bool_], single: bool) -> tuple[Any, ...] | None:
    """The checked ``avoid`` argument of :func:`simulate_sampled`, or None (off)."""
    if world is None and avoidance is None:
        return None
    # by their methods: the world layer sits above this one (tests/test_layout.py); the
    # filter's own arrays check the types (etnav.world.avoidance.avoid_arrays)
    if not callable(getattr(world, "clearance_at", None)):
        raise ValidationError("world", world, "an etnav.world.OccupancyGrid with avoidance")
    if not callable(getattr(avoidance, "_arrays", None)):
        raise ValidationError("avoidance", avoidance, "an etnav.world.SafetyFilter with a world")
    r = float(check_real("radius", radius, low=0.0))
    if h.size and not (h == h[0]).all():
        raise ValidationError("rate_hz", "one per run", "one rate for every run with avoidance")
    clear = world.clearance_at(Xw[:, :2])
    blocked = np.flatnonzero(~bad & ~(clear >= r))
    if blocked.size:
        i = int(blocked[0])
        raise ValidationError("x0" if single else f"x0[{i}]", Xw[i].tolist(),
                              f"a start at least radius = {r:g} m from the map's obstacles "
                              f"and inside it (clearance there {clear[i]:.3g} m)")
    return avoidance, world, r, goal, np.ascontiguousarray(Xw[:, :2])


def _goal(goal: ArrayLike | None, n: int) -> F | None:
    """The waypoint of each run as an (n, 2) array (m), or None for the origin."""
    if goal is None:
        return None
    g = finite_array("goal", goal, "a finite [x, y] (m), or one per run, shape (N, 2)")
    first_bad("goal", g, np.abs(g) > MAX_COORD,
               f"coordinates within +-{MAX_COORD:g} m (MAX_COORD: float64 resolves a "
               "target radius there)")
    if g.shape not in ((2,), (n, 2)):
        raise ValidationError("goal.shape", g.shape, f"(2,) or ({n}, 2): [x, y], m")
    return np.ascontiguousarray(np.broadcast_to(g, (n, 2)), dtype=np.float64)


def _stages(sensor: Any, actuator: Any, observer: Any, seed: Any
            ) -> tuple[Sensor, Actuator, Observer, int] | None:
    """Validated stages and seed, or None when all are the identity (the stage-free
    engine); the seed is checked either way."""
    seed = check_seed(seed)
    st = resolve_stages(sensor, actuator, observer)
    return None if st is None else (*st, seed)


def _far_starts(r0: F, u1max: F, h: F, bad: NDArray[np.bool_], single: bool, throw: bool,
                messages: list[str]) -> NDArray[np.bool_]:
    """Initial states too far to cover within :data:`MAX_TICKS` samples: raised (with
    ``throw``) or given an ``invalid input`` message, like a non-finite state."""
    with np.errstate(over="ignore", invalid="ignore"):
        far = ~(r0 / (u1max * h) <= MAX_TICKS) & ~bad
    for i in np.flatnonzero(far):
        err = ValidationError(
            f"x0{'' if single else f'[{i}]'} distance", float(r0[i]),
            f"a distance the robot covers within {MAX_TICKS:.0e} samples at u1max = "
            f"{u1max[i]:.6g} m/s and rate_hz = {1.0 / h[i]:.6g}: at most "
            f"{MAX_TICKS * u1max[i] * h[i]:.6g} m",
        )
        if throw:
            raise err
        messages[i] = f"invalid input: {err}"
    return far


def _check_ticks(tmax: F, h: F, user_tmax: bool, bad: NDArray[np.bool_], single: bool) -> None:
    """Reject time limits shorter than a sample or longer than :data:`MAX_TICKS` samples."""
    short = (h > tmax) & ~bad
    if short.any():
        i = int(np.argmax(short))
        at = "" if single else f"[{i}]"
        which = "t_max" if user_tmax else "the default time limit"
        raise ValidationError(
            f"rate_hz{at}", float(1.0 / h[i]),
            f"a rate whose sample period does not exceed {which} = {tmax[i]:.6g} s: "
            f"rate_hz >= {1.0 / tmax[i]:.6g} Hz",
        )
    with np.errstate(over="ignore", invalid="ignore"):
        over = ~(tmax / h <= MAX_TICKS) & ~bad
    if over.any():  # only a given t_max: the default is capped
        i = int(np.argmax(over))
        at = "" if single else f"[{i}]"
        raise ValidationError(
            f"t_max{at}", float(tmax[i]),
            f"at most {MAX_TICKS:.0e} samples at rate_hz = {1.0 / h[i]:.6g}: "
            f"t_max <= {MAX_TICKS * h[i]:.6g} s",
        )


def _stall_message(trigger: Trigger, final: F, T: float, h: float, again: float,
                   u1max: float, u2max: float, cause: str | None, did: tuple[Any, ...]
                   ) -> str:
    """The one-line message of a ``STALLED`` run, with its likely cause: from its
    settings, else from what it did (``did``: updates, ticks, path, start, turned)."""
    r = float(np.hypot(final[0], final[1]))
    win = float(stall_window(again, u1max, u2max, h))
    if cause is None:
        hw = getattr(trigger, "heading_weight", None)
        cause = stall_cause(isinstance(trigger, EventTriggered),
                            None if hw is None else float(np.max(hw)), *did)
    return (f"stalled at T = {T:.6g} s: the distance to the waypoint ({r:.4g} m) did not "
            f"fall by {100 * STALL_FRACTION:g} % in {win:.4g} s; likely cause: {cause}")
