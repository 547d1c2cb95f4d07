"""The fleet front door: :func:`simulate_fleet` N robots with their missions, a central
supervisor and a lossy network, as one batch in the compiled engine.

With a perfect network (:meth:`Network.perfect`, the default) and one waypoint per
robot the run equals :func:`etnav.simulate` of every robot bit for bit (``T``, ``s``,
metrics, ``updates``, final state), ``stop="crossing"`` at the last waypoint. The rules
(timing, supervisor, watchdog, keepalives, capacity) are in ``docs/fleet.md``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import MAX_COORD, check_real, per_run, states
from ..engine import fleet_belief as FB
from ..engine import fleet_kernel as K
from ..engine import fleet_schedule as FSC
from ..engine import fleet_stages as FS
from ..engine import fleet_state as S
from ..engine import stages as ST
from ..engine.fleet_network import draw_map
from ..engine.heap import keep_heap
from ..engine.warm import warming
from ..errors import ValidationError
from ..laws.base import Law, law_rules
from ..laws.efimov import Efimov
from ..laws.gains import Gains, resolve
from ..laws.resolve import resolve_law
from ..laws.schedule import GainSchedule, resolve_schedule
from ..model.limits import Limits
from ..registry import get_trigger
from ..results import flat_columns, run_inputs
from ..simulate import default_t_max
from ..stages import MAX_SEED, Actuator, Observer, Sensor, resolve_stages, stage_matrix
from ..triggers.base import SampledTrigger, Trigger, params_matrix, rule_of, state_matrix
from ..triggers.event import EventTriggered
from ..world.avoidance import SafetyFilter
from ..world.grid import OccupancyGrid
from .avoid import avoid_arrays, collect_avoidance, footprints
from .missions import Mission, pack_missions
from .network import Network
from .replan import Replanner
from .result import FleetResult, MissionStatus, collect_result
from .world import FLEET_CORRIDOR, PASS_RADIUS

__all__ = ["MAX_FLEET_SEED", "FleetResult", "MissionStatus", "check_fleet_seed",
           "simulate_fleet"]

#: Largest fleet seed: the network's counter-based draws take it as a 64-bit Philox key.
MAX_FLEET_SEED = 2**64 - 1

#: With avoidance, the default time limit is this many times :func:`etnav.default_t_max`.
AVOID_T_MAX = 2.0

#: Keys of :attr:`FleetResult.leg_gains` (columns of the engine's per-leg record).
LEG_GAIN_FIELDS = ("k1", "k2", "eta", "alpha", "gamma", "d_start", "e_start")

F = NDArray[np.float64]
I64 = NDArray[np.int64]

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
    sensor: Sensor | None = None,
    actuator: Actuator | None = None,
    observer: Observer | str | None = None,
    schedule: GainSchedule | str | Path | None = None,
    schedule_trigger: bool = True,
    avoidance: SafetyFilter | None = None,
    footprint: ArrayLike = 0.25,
    grid: OccupancyGrid | None = None,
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
        Time limit per robot, s. Default :func:`etnav.default_t_max` of the mission length
        (twice that with ``avoidance``: :data:`AVOID_T_MAX`).
    seed : int, default 0
        Seed of the network's random numbers, in [0, 2**64 - 1] ([0, 2**53 - 1] with
        stages, below; :func:`check_fleet_seed`): the key of their
        counter-based Philox draws of (seed, robot, tick, slot); same seed, same bits,
        whatever the thread count or ``chunk_ticks``.
    record : bool
        Keep every robot's pose at every tick (:attr:`FleetResult.positions`).
    progress : callable, optional
        Called as ``progress(sim_time_s, active_robots)`` after each chunk of ticks.
    chunk_ticks : int, default 50
        Ticks per compiled call (between two calls ``progress`` is called; results do
        not depend on it).
    controller : Law or str, optional
        The control law (:mod:`etnav.laws`), as in :func:`etnav.simulate`.
    sensor, actuator, observer : optional
        The stages of :func:`etnav.simulate` (:mod:`etnav.stages`): the sensor perturbs
        the pose of each state report the supervisor receives, the observer (or its kind)
        runs in the supervisor per robot, the actuator on the robot (slip, disturbance,
        input delay). Their draws are keyed by ``seed`` (then in [0, 2**53)) and the robot
        index. Default: the identity (the stage-free engine, bit for bit). On a perfect
        network a staged fleet equals :func:`etnav.simulate` with the same stages and
        seed bit for bit (``docs/fleet.md``).
    schedule : GainSchedule, str or path, optional
        Gains per leg from a tuned table (:func:`etnav.laws.schedule.resolve_schedule`:
        a :class:`~etnav.laws.schedule.GainSchedule`, ``"default"``, ``"speed"``,
        ``"distance"`` or a ``.csv`` / ``.toml`` file): at the supervisor's first report
        of each leg, looked up at the observed distance to the new waypoint and heading
        error, projected inside (7)-(8) for the robot's limits (``docs/scheduling.md``).
        The paper's law only: excludes ``gains`` and another ``controller``.
    schedule_trigger : bool, default True
        With a schedule that tunes them and an :class:`~etnav.EventTriggered` trigger,
        take its ``alpha``, ``gamma`` per leg too (False: the law's gains only).
    avoidance : SafetyFilter, optional
        Onboard collision avoidance (:mod:`etnav.engine.fleet_avoid`): each robot filters
        the command it holds against the robots it senses and ``grid``'s obstacles, and
        takes a detour out of a deadlock. Default None: none (the robots are points that
        pass through each other). With an actuator stage the filter acts on the command
        taking effect, before slip and disturbance; with a sensor stage each robot senses
        its neighbours with its ``noise_xy`` per axis (and the map exactly); the margin
        absorbs both.
    footprint : float or (N,) array, default 0.25
        The robots' footprint radii, m (> 0), for ``avoidance``.
    grid : OccupancyGrid, optional
        The map whose blocked cells the filter keeps the robots from (``avoidance``).

    Returns
    -------
    FleetResult
    """
    keep_heap()  # freed arrays are reused by the next call (etnav.engine.heap)
    _, limits = resolve(None, limits)
    sched = resolve_schedule(schedule)
    if sched is not None:
        _check_schedule(gains, controller, schedule_trigger)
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
        raise ValidationError("network", network, "an etnav.Network")
    check_fleet_seed(seed)
    if isinstance(chunk_ticks, bool) or not isinstance(chunk_ticks, int) or chunk_ticks < 1:
        raise ValidationError("chunk_ticks", chunk_ticks, "an integer >= 1")
    stages = _stages(sensor, actuator, observer, seed)
    X, _ = states(x0, what="robot", min_rows=1)
    n = X.shape[0]
    if isinstance(missions, Mission):
        missions = [missions] * n
    missions = list(missions)
    if len(missions) != n:
        raise ValidationError("missions", f"{len(missions)} missions", f"{n}, one per robot")
    for j, m in enumerate(missions):
        if not isinstance(m, Mission):
            raise ValidationError(f"missions[{j}]", m, "an etnav.Mission")
    eps_a = per_run("eps", check_real("eps", eps, low=0.0, allow_array=True), n,
                    what="robots")
    h = 1.0 / float(trigger.rate_hz)

    bad: NDArray[np.bool_] = np.asarray(~np.isfinite(X).all(axis=1))
    far = np.flatnonzero((np.abs(X[:, :2]) > MAX_COORD).any(axis=1))
    if far.size:  # beyond float64's resolution of a waypoint's radius
        raise ValidationError(f"x0[{far[0]}]", X[far[0]].tolist(),
                              f"positions within +-{MAX_COORD:g} m (MAX_COORD)")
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
        # with avoidance robots wait for each other and detour: twice the time
        tmax = default_t_max(lengths, u1max) * (1.0 if avoidance is None else AVOID_T_MAX)
    else:
        tmax = per_run("t_max", check_real("t_max", t_max, low=0.0, allow_array=True), n,
                       what="robots")
    kmax = np.ceil(tmax / h - 1e-9).astype(np.int64)

    dn, up = network.downlink, network.uplink
    netf, neti = network._packed(h, n)
    qlim = int(neti[S.N_QLIM])
    outages = np.array([list(o) for o in network.outages], dtype=np.float64).reshape(-1, 3)
    B = 2 * (math.ceil(dn.max_delay / h) + 2) + 8
    R = math.ceil(up.max_delay / h) + 3

    rs_f = np.zeros((n, S.NRF))
    rs_i = np.zeros((n, S.NRI), np.int64)
    sp_f = np.zeros((n, S.NSF))
    sp_i = np.zeros((n, S.NSI), np.int64)
    inbox_f = np.zeros((n, B, S.NIF))
    inbox_i = np.zeros((n, B, S.NII), np.int64)
    inbox_n = np.zeros(n, np.int64)
    rep_f = np.zeros((n, R, S.NPF))
    rep_i = np.zeros((n, R, S.NPI), np.int64)
    out_f = np.zeros((n, S.NMF))
    out_i = np.full((n, S.NMI), S.MSG_NONE, np.int64)
    qn = qlim if network.capacity else 1
    queue_f = np.zeros((qn, S.NMF))
    queue_i = np.zeros((qn, S.NMI), np.int64)
    qstate = np.zeros(S.NQ, np.int64)
    leg_f = np.full((n, mmax, S.NLF), np.nan)
    leg_i = np.zeros((n, mmax, S.NLI), np.int64)
    ktot = int(kmax.max()) + 2
    chan = np.zeros((ktot, S.NC), np.int64)
    if record:
        # pose, held velocity (3:5), emitted command (5:7), arc driven (7) per tick
        # (fleet_kernel); with stages the supervisor's estimate and its covariance
        # (8:20, fleet_stages.record_estimate)
        rec_X = np.full((n, ktot, 8 if stages is None else FS.REC_STAGED), np.nan)
        rec_flag = np.zeros((n, ktot), np.int8)
    else:
        rec_X = np.zeros((1, 1, 3))
        rec_flag = np.zeros((1, 1), np.int8)
    # built-in rules by number (cached kernel), a user's rule as a compiled argument; a
    # small fleet runs the serial loop (K.kernel_for)
    decide, kind = rule_of(trigger)
    law_u, law_w, law_id = law_rules(law)
    kernel = K.kernel_for(n, decide is None and law_u is None)
    # a first-use compile shares its work with a helper process (etnav.engine.warm)
    with warming("fleet", kernel):
        S.init_fleet(np.ascontiguousarray(Xrun), wp, rad, nwp, ~bad, rs_f, rs_i, sp_f, sp_i, leg_f)

        stg = None if stages is None else _stage_arrays(stages, h, n, u1max, u2max, up, B)
        tune_trig = (sched is not None and schedule_trigger and sched.tunes_trigger
                     and isinstance(trigger, EventTriggered))
        sch = None if sched is None else _schedule_arrays(sched, tune_trig, n, mmax)
        avd = None if avoidance is None else avoid_arrays(
            avoidance, footprints(footprint, n), grid, h, Xrun,
            *((0.0, 0) if stages is None else (stages[0].noise_xy, stages[3])))
        # The kernel draws its random numbers itself, counter-based: Philox4x64-10 of
        # (seed, NETWORK, robot, tick, slot) (etnav.engine.rng), only for the slots of the
        # network's features (draw_map; none on a perfect network).
        key = np.uint64(seed)
        dmap = draw_map(up, dn)
        rp = None  # the supervisor's replanning between ticks (etnav.fleet.replan)
        if avoidance is not None and avoidance.replan_window > 0 and grid is not None \
                and stg is None and avd is not None:
            rp = Replanner(avoidance, grid, avd[0], h, seed, dn, PASS_RADIUS, FLEET_CORRIDOR)
            arr = {"wp": wp, "rad": rad, "pthru": pthru, "nwp": nwp, "leg_f": leg_f,
                   "leg_i": leg_i, "sch_rec": None if sch is None else sch[4], "rs_f": rs_f,
                   "rs_i": rs_i, "sp_f": sp_f, "sp_i": sp_i, "rep_f": rep_f, "rep_i": rep_i,
                   "inbox_i": inbox_i, "queue_i": queue_i, "af": avd[10], "ai": avd[11],
                   "x0": Xrun, "ins": np.zeros(pthru.shape, np.bool_)}
        t_wall = time.perf_counter()
        k = 0
        active = n
        while k < ktot and active > 0:
            k_end = min(k + chunk_ticks, ktot)
            if rp is not None:  # a chunk ends at every check (the same whatever chunk_ticks)
                if k > 0 and k % rp.every == 0:
                    rp.check(k, arr)
                    wp, rad, pthru, leg_f, leg_i = (arr[a] for a in
                                                    ("wp", "rad", "pthru", "leg_f", "leg_i"))
                    if sch is not None:
                        sch = (*sch[:4], arr["sch_rec"])
                k_end = min(k_end, rp.next_check(k))
            sent = np.zeros((n, k_end - k), np.int8)
            active = kernel(
                law_u, law_w, law_id, lawp, decide, kind, k, k_end, h, key, dmap, u1max,
                u2max, tparams, tstate, kmax, wp, rad, pthru, nwp, netf, neti, outages, rs_f,
                rs_i, inbox_f, inbox_i, inbox_n, sp_f, sp_i, rep_f, rep_i, out_f, out_i,
                queue_f, queue_i, qstate, leg_f, leg_i, chan, sent, record, rec_X, rec_flag,
                stg, sch, avd,
            )
            k = k_end
            if progress is not None:
                progress(k * h, int(active))
    wall = time.perf_counter() - t_wall
    # ticks recorded: up to the last a robot moved or its supervisor still sent to it
    # (a completed robot whose final report was lost keeps receiving keepalives)
    nt = int(max(np.max(rs_i[:, S.RNTICKS]), np.max(rs_i[:, S.RLASTK]))) + 1 if n else 0
    res = collect_result(trigger, h, X, bad, missions, rs_f, rs_i, sp_f, sp_i, leg_f, leg_i,
                         wp, nwp, lengths, u1max, tmax, chan[: max(int(qstate[S.Q_TICKS]), 1)],
                         network, wall, record, rec_X, rec_flag, nt)
    inputs = run_inputs(law, trigger, n, u1max=u1max, u2max=u2max, eps=eps_a, seed=seed,
                        stage_columns=False)
    u_app = None
    if stages is not None:  # the stages' columns (no goal: the missions give the waypoints)
        cols = run_inputs(law, trigger, n, u1max=u1max, u2max=u2max, stages=stages)
        inputs.update({k: v for k, v in cols.items() if k not in inputs
                       and k not in ("goal_x", "goal_y", "seed")})
        if not stages[1].is_identity:
            u_app = stg[2][:, FB.A1MAX:FB.A2MAX + 1].copy()  # type: ignore[index]
    inputs.update(flat_columns(network, n, "network"))
    leg_gains = None
    if sch is not None:
        assert sched is not None
        leg_gains = _leg_gains(sch[4], trigger, tune_trig, tparams, lawp)
        inputs["schedule"] = [sched.priority or "custom"] * n
        inputs["schedule_trigger"] = [tune_trig] * n
        for col in ("law_k1", "law_k2", "law_eta") + (
                ("law_gamma", "trigger_alpha", "trigger_gamma") if tune_trig else ()):
            if col in inputs:  # per leg: FleetResult.leg_gains
                inputs[col] = np.full(n, np.nan)
    avo = None if avd is None else collect_avoidance(
        avd, avoidance, res.completed,  # type: ignore[arg-type]
        None if rp is None else rp.sent, None if rp is None else rp.failed)
    return dataclasses.replace(res, inputs=inputs, u_applied_max=u_app, leg_gains=leg_gains,
                               avoidance=avo)


def _check_schedule(gains: Any, controller: Any, schedule_trigger: Any) -> None:
    """A schedule sets the paper's law's gains: no explicit gains, no other law."""
    if gains is not None:
        raise ValidationError("gains", gains, "None when a schedule is given (it sets the "
                              "gains per leg)", where="simulate_fleet")
    if controller is not None and not (
            controller == "efimov" or (isinstance(controller, Efimov)
                                       and controller == Efimov())):
        raise ValidationError("controller", getattr(controller, "name", controller),
                              "None or the default 'efimov' law when a schedule is given "
                              "(it schedules the paper's law (5))", where="simulate_fleet")
    if not isinstance(schedule_trigger, bool):
        raise ValidationError("schedule_trigger", schedule_trigger, "True or False",
                              where="simulate_fleet")


def _schedule_arrays(sched: GainSchedule, tune_trig: bool, n: int, mmax: int
                     ) -> tuple[Any, ...]:
    """The ``sch`` tuple of :mod:`etnav.engine.fleet_schedule` (its layout is there)."""
    tab = np.full((sched.distances.size, sched.headings_deg.size, FSC.NFIELD), np.nan)
    for f, name in enumerate(sched.fields):
        tab[:, :, f] = getattr(sched, name)
    return (np.ascontiguousarray(sched.distances), np.deg2rad(sched.headings_deg), tab,
            np.array([int(tune_trig)], np.int64), np.full((n, mmax, FSC.NREC), np.nan))


def _leg_gains(rec: F, trigger: Any, tune_trig: bool, tparams: F, lawp: F
               ) -> dict[str, F]:
    """``{k1, k2, eta, alpha, gamma, d_start, e_start}: (N, M)`` each leg's parameters
    and the distance (m) and ``|e|`` (rad) they were looked up at (NaN: leg not
    started; ``alpha``, ``gamma`` the trigger's own when not scheduled, NaN for a
    trigger without them)."""
    out = {f: rec[:, :, i].copy() for i, f in enumerate(LEG_GAIN_FIELDS)}
    if not tune_trig and isinstance(trigger, EventTriggered):
        started = ~np.isnan(out["k1"])
        out["alpha"] = np.where(started, tparams[:, :1], np.nan)
        out["gamma"] = np.where(started, lawp[:, 3:4], np.nan)
    return out


def _stages(sensor: Any, actuator: Any, observer: Any, seed: Any
            ) -> tuple[Sensor, Actuator, Observer, int] | None:
    """Validated stages, or None when all are the identity (the stage-free engine; the
    fleet's seed may then take any 64-bit value)."""
    st = resolve_stages(sensor, actuator, observer)
    return None if st is None else (*st, check_fleet_seed(seed, staged=True))


def check_fleet_seed(seed: Any, staged: bool = False, field: str = "seed") -> int:
    """A fleet's seed as an int: in [0, :data:`MAX_FLEET_SEED`] (2**64 - 1, the Philox
    key of the network's draws), and in [0, :data:`etnav.stages.MAX_SEED`] (2**53 - 1)
    with stages (``staged``: their draws keep it in a float64); else a
    :class:`ValidationError` naming ``field`` (``--seed`` on the command line)."""
    top, why = ((MAX_SEED, "with sensor, actuator or observer stages (their draws keep it "
                 "in a float64)") if staged else (MAX_FLEET_SEED, "(the Philox key)"))
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not (
            0 <= int(seed) <= top):
        raise ValidationError(field, seed, f"an integer in [0, {top}] = [0, 2**"
                              f"{top.bit_length()} - 1] {why}")
    return int(seed)


def _stage_arrays(stages: tuple[Sensor, Actuator, Observer, int], h: float, n: int, u1max: F,
                  u2max: F, up: Any, inbox_len: int) -> tuple[Any, ...]:
    """The ``stg`` tuple of :mod:`etnav.engine.fleet_stages` (its layout is there)."""
    sen, act, obs, seed = stages
    rows, n_hist = stage_matrix(sen, act, obs, np.full(n, h), u1max, u2max, seed)
    # no report older than G ticks can still arrive (the uplink's longest delay)
    g = math.ceil(up.max_delay / h - 1e-9) + 2
    a = int(np.max(rows[:, ST.TAU_A])) if n else 0
    # at most inbox_len + 2 events (arrivals, the watchdog) per sample live a + 2 samples
    nd = (a + 2) * (inbox_len + 2)
    return (rows, np.zeros((n, n_hist + g + 3, 2)), np.zeros((n, FS.NSTF)),
            np.zeros((n, FS.NSTI), np.int64), np.zeros((n, 3, 3)),
            np.zeros((n, nd, 4)), np.array([g], np.int64))


