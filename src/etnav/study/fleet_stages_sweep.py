"""Fleet robustness study over the stages: any grid over the sensor, actuator and
observer of a fleet scenario, combined with the loss rate x network delay of its links,
with repetitions over seeds and 95 % intervals per cell.

:func:`etnav.study.robustness.robustness_sweep` sweeps only the links of a scenario (one
run per cell); :mod:`etnav.study.stages_sweep` sweeps the stages of a single robot. This
module is both at once, for a fleet.

Vocabulary
----------
method
    A (trigger, observer) pair, written ``"event/ekf"``: the trigger is the scenario's
    own (``"scenario"``), the periodic controller at its rate (``"periodic"``) or any
    :class:`~etnav.triggers.base.SampledTrigger`; the law and its gains are the
    scenario's. The observer keeps the scenario's ``q_v``, ``q_w`` and changes its kind.
axes
    ``losses`` (stationary rate of the bursty loss on both links, as in
    :func:`~etnav.study.robustness.robustness_sweep`), ``delays`` (the links' fixed
    delay, s) and the stage axes :data:`STAGE_AXES`: ``noise_xy`` (m), ``noise_theta``
    (rad), ``p_drop``, ``tau`` (the actuator's input delay, s: the single-robot study's
    ``delay``), ``disturbance`` ((m/s, rad/s) pairs) and ``slip`` (pairs). An axis left
    ``None`` takes the scenario's value (its ``[sensor]``, ``[actuator]`` tables; both
    link axes ``None``: its network unchanged, the rows' ``loss`` and ``delay`` are then
    ``None``). With a world, the avoidance axes :data:`AVOID_AXES`: ``avoidance`` (the
    onboard filter on or off), its ``margin`` (m) and ``sense_radius`` (m); the rest of
    the filter is the scenario's ``[avoidance]`` (else the defaults). They enter the grid
    (after the stage axes) only where one of them is given, and such a study records its
    runs for the contacts (:data:`AVOID_METRICS`). ``fleet_size``, the robot density
    axis: the scenario's first ``n`` robots on the same map
    (:func:`etnav.study.fleet_axes.first_robots`), first in the grid where given; a cell
    of all the robots is the cell without the axis (the same key). The grid is the
    product of the axes (``fleet_size``, :data:`AXES` order, then :data:`AVOID_AXES`,
    last fastest).
cell
    One method and one value of every axis: ``reps`` runs of the whole scenario,
    repetition ``r`` with the seed ``seed + r`` (``seed``: the scenario's by default).
    Every cell uses the same seeds, so repetition ``r`` of one cell and of another see
    the same network and stage draws where their settings agree (common random
    numbers), and raising ``reps`` keeps the first repetitions. Repetition 0 of a cell
    without stages and with the default seed is the run of the loss x delay study.

Statistics
----------
Per repetition, the fleet summary's numbers (:data:`METRICS`: the completed fraction of
the missions, the fleet completion time, the mean mission time, the messages (commands
sent), the trigger's updates among them, messages per robot per second, watchdog
stops); the cell reports the mean over the repetitions
with the Student t interval of :func:`etnav.study.stages_sweep.t_interval` (the same
code as the single-robot study: ``mean +- t_{(1+c)/2, n-1} s / sqrt(n)``, NaN with one
repetition, zero width where every repetition gives the same number), and each
repetition's value (``<metric>_values``).

Resume
------
Rows are appended to a JSON-lines file as cells finish (flushed, fsynced). Each row
carries a ``key``: the SHA-256 of everything its numbers depend on (the scenario's
content -- robots, missions, gains or law, limits, ``eps``, ``t_max``, schedule; not its
name --, the trigger with all its parameters, the cell's whole network, sensor,
actuator and observer, the loss, delay and ``mean_burst``, the seed and ``reps``, the
confidence, :data:`ROW_FORMAT` and the etnav version). A rerun reuses only rows whose
key matches, so changing one axis value recomputes exactly the cells that have it; a
torn last line is dropped with a warning and recomputed (:func:`robustness._load`).
The keys of :func:`etnav.study.robustness.cell_key` are not these (another row
layout): the loss x delay study keeps its files and keys.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import check_real
from .._version import __version__
from ..errors import ValidationError
from ..fleet.network import Network
from ..fleet.scenario import Scenario
from ..stages import MAX_SEED, OBSERVERS, Actuator, Observer, Sensor, check_seed
from ..triggers.base import SampledTrigger
from ..world.avoidance import SafetyFilter
from .fleet_axes import _avoid_axis, _field, _link_axis, _size_axis, _stage_axis, first_robots
from .robustness import _canon, _network, _params, run_rows
from .stages_sweep import _num, t_interval

__all__ = ["ALL_AXES", "AVOID_AXES", "AVOID_METRICS", "AXES", "FLEET_AXES", "METRICS", "ROW_FORMAT",
           "STAGE_AXES", "FleetSweepSettings", "cell_key", "fleet_stage_sweep", "run_cell"]

#: Version of the row layout; part of every key.
ROW_FORMAT = 1
#: The stage axes, in the grid's order (``tau``: the input delay, s).
STAGE_AXES = ("noise_xy", "noise_theta", "p_drop", "tau", "disturbance", "slip")
#: Every axis of the grid, in its order (the last varies fastest); ``delay`` is the
#: network's.
AXES = ("loss", "delay", *STAGE_AXES)
#: The numbers of a cell; each has a mean, ``_lo``, ``_hi``, ``_n`` and ``_values`` column.
METRICS = ("completed_fraction", "time_s", "mean_mission_s", "messages", "updates",
           "messages_per_robot_s", "watchdog_stops")
#: The robot density axis, before :data:`AXES` in the grid, only where given.
FLEET_AXES = ("fleet_size",)
#: The avoidance axes, after :data:`AXES` in the grid, only where one is given.
AVOID_AXES = ("avoidance", "margin", "sense_radius")
#: Every axis a table of the study may have, in the grid's order.
ALL_AXES = (*FLEET_AXES, *AXES, *AVOID_AXES)
#: The further numbers of a study with an avoidance axis (recorded runs): colliding pairs
#: and the smallest footprint gap at the ticks, deadlocks, the filter's active share.
AVOID_METRICS = ("collisions", "min_gap_m", "deadlocks", "filter_active_share")
_PAIRS = ("disturbance", "slip")
#: Scenario fields that do not enter a key: labels, and what the cell sets itself.
_UNKEYED = ("name", "description", "source", "seed", "trigger", "network", "sensor",
            "actuator", "observer")
_W = "FleetSweepSettings"


@dataclass(frozen=True)
class FleetSweepSettings:
    """Everything that determines a fleet robustness study, besides the scenario.

    Parameters
    ----------
    triggers : sequence of "periodic", "scenario" or SampledTrigger, default both names
        ``"scenario"``: the scenario's trigger; ``"periodic"``: the periodic controller
        at its rate (:meth:`Scenario.periodic`).
    observers : sequence of {"none", "predictor", "ekf"}, optional
        Observer kinds. Default: the scenario's observer.
    losses : sequence of float, optional
        Stationary loss rates in [0, 1) (bursty, both links).
    delays : sequence of float, optional
        Network delays, s (>= 0), both links. With ``losses``: the links are replaced by
        :meth:`Network.lossy` links, the other network settings kept; a link axis left
        out is then ``(0,)``. Both left out: the scenario's network unchanged.
    mean_burst : float, default 4
        Mean burst length of the loss, ticks (>= 1).
    noise_xy, noise_theta, p_drop, tau : sequence of float, optional
        Values of each stage axis: m, rad, probability in [0, 1), s (input delay).
        Default: the scenario's.
    disturbance, slip : sequence of float or (u1, u2) pairs, optional
        Disturbance bounds (m/s, rad/s, >= 0) and slip factors (> 0). Default: the
        scenario's.
    avoidance : sequence of bool, optional
        The onboard safety filter off (False) or on (True); default on where ``margin``
        or ``sense_radius`` is given.
    margin, sense_radius : sequence of float, optional
        Values of the filter's ``margin`` (m, >= 0) and ``sense_radius`` (m, > 0).
        Default: the scenario's filter's (else :class:`~etnav.world.SafetyFilter`'s).
    fleet_size : sequence of int, optional
        Robot counts (>= 1, at most the scenario's): each cell runs the scenario's first
        ``n`` robots on its map. Default: all of them, no axis.
    reps : int, default 5
        Repetitions per cell (>= 1; >= 2 for an interval): runs with seeds
        ``seed, seed + 1, ...``.
    seed : int, optional
        First seed; default the scenario's.
    confidence : float, default 0.95
        Level of the intervals, in (0, 1).
    """

    triggers: tuple[Any, ...] = ("periodic", "scenario")
    observers: tuple[str, ...] | None = None
    losses: tuple[float, ...] | None = None
    delays: tuple[float, ...] | None = None
    mean_burst: float = 4.0
    noise_xy: tuple[float, ...] | None = None
    noise_theta: tuple[float, ...] | None = None
    p_drop: tuple[float, ...] | None = None
    tau: tuple[float, ...] | None = None
    disturbance: tuple[tuple[float, float], ...] | None = None
    slip: tuple[tuple[float, float], ...] | None = None
    avoidance: tuple[bool, ...] | None = None
    margin: tuple[float, ...] | None = None
    sense_radius: tuple[float, ...] | None = None
    fleet_size: tuple[int, ...] | None = None
    reps: int = 5
    seed: int | None = None
    confidence: float = 0.95

    def __post_init__(self) -> None:
        s = object.__setattr__
        tr = self.triggers
        if isinstance(tr, str | SampledTrigger) or not isinstance(tr, Sequence) or not tr:
            raise ValidationError("triggers", tr, "a non-empty list of 'periodic', "
                                  "'scenario' or SampledTrigger objects", where=_W)
        for j, t in enumerate(tr):
            if not (t in ("periodic", "scenario") or isinstance(t, SampledTrigger)):
                raise ValidationError(f"triggers[{j}]", t, "'periodic', 'scenario' or an "
                                      "etnav SampledTrigger (periodic or event)", where=_W)
        s(self, "triggers", tuple(tr))
        if self.observers is not None:
            obs = self.observers
            if isinstance(obs, str) or not isinstance(obs, Sequence) or not obs:
                raise ValidationError("observers", obs, "a non-empty list of observer kinds",
                                      where=_W)
            for j, o in enumerate(obs):
                if o not in OBSERVERS:
                    raise ValidationError(f"observers[{j}]", o, "one of " +
                                          ", ".join(map(repr, OBSERVERS)), where=_W)
            if len(set(obs)) != len(obs):
                raise ValidationError("observers", list(obs), "distinct kinds", where=_W)
            s(self, "observers", tuple(obs))
        s(self, "losses", _link_axis("losses", self.losses, 1.0))
        s(self, "delays", _link_axis("delays", self.delays, None))
        s(self, "mean_burst", float(check_real("mean_burst", self.mean_burst, low=1.0,
                                               low_open=False, where=_W)))
        for a in STAGE_AXES:
            s(self, a, _stage_axis(a, getattr(self, a)))
        for a in AVOID_AXES:
            s(self, a, _avoid_axis(a, getattr(self, a)))
        s(self, "fleet_size", _size_axis(self.fleet_size))
        r = self.reps
        if isinstance(r, bool) or not isinstance(r, int | np.integer) or r < 1:
            raise ValidationError("reps", r, "an integer >= 1", where=_W)
        s(self, "reps", int(r))
        if self.seed is not None:
            try:
                seed = check_seed(self.seed)
            except ValidationError as exc:
                raise ValidationError("seed", self.seed, exc.allowed, where=_W) from None
            if seed + self.reps - 1 > MAX_SEED:
                raise ValidationError("seed", seed, f"an integer in [0, {MAX_SEED} - reps + "
                                      "1] (repetition r runs with seed + r)", where=_W)
            s(self, "seed", seed)
        s(self, "confidence", float(check_real("confidence", self.confidence, low=0.0,
                                               high=1.0, high_open=True, where=_W)))

    def replace(self, **changes: Any) -> FleetSweepSettings:
        """A copy with some fields changed; unknown names are errors."""
        names = {f.name for f in dataclasses.fields(self)}
        for k, v in changes.items():
            if k not in names:
                raise ValidationError(k, v, "a FleetSweepSettings field: " +
                                      ", ".join(sorted(names)), where=_W)
        return dataclasses.replace(self, **changes)

    @property
    def swept(self) -> tuple[str, ...]:
        """The axes given with more than one value (the figures' x-axes)."""
        return tuple(a for a in ALL_AXES if len(getattr(self, _field(a)) or ()) > 1)

    @property
    def avoiding(self) -> bool:
        """Whether an avoidance axis is given (:data:`AVOID_AXES`)."""
        return any(getattr(self, a) is not None for a in AVOID_AXES)

    # --- what a scenario makes of them ------------------------------------------------

    def seeds(self, scenario: Scenario) -> list[int]:
        """The seed of each repetition."""
        first = scenario.seed if self.seed is None else self.seed
        if first + self.reps - 1 > MAX_SEED:
            raise ValidationError("seed", first, f"a seed <= {MAX_SEED} - reps + 1 (the "
                                  "scenario's; give FleetSweepSettings.seed)", where=_W)
        return [first + r for r in range(self.reps)]

    def methods(self, scenario: Scenario) -> list[tuple[str, SampledTrigger, Observer]]:
        """``(label, trigger, observer)`` of every method, triggers major."""
        trigs: list[SampledTrigger] = []
        for t in self.triggers:
            trig = (scenario.periodic() if t == "periodic" else scenario.trigger
                    if t == "scenario" else t)
            if trig not in trigs:  # a periodic scenario's own trigger is its baseline
                trigs.append(trig)
        names = [t.name for t in trigs]
        if len(set(names)) != len(names):
            raise ValidationError("triggers", list(self.triggers), "triggers of distinct "
                                  f"names (these resolve to {names})", where=_W)
        kinds = self.observers or (scenario.observer.kind,)
        return [(f"{t.name}/{k}", t, dataclasses.replace(scenario.observer, kind=k))
                for t in trigs for k in kinds]

    def grid(self, scenario: Scenario) -> list[dict[str, Any]]:
        """Every combination of the axes' values (``{axis: value}``, :data:`AXES` order,
        the last fastest), the scenario's value where an axis is ``None``."""
        own = {"noise_xy": scenario.sensor.noise_xy, "noise_theta": scenario.sensor.noise_theta,
               "p_drop": scenario.sensor.p_drop, "tau": scenario.actuator.delay,
               "disturbance": scenario.actuator.disturbance, "slip": scenario.actuator.slip}
        links = self.losses is not None or self.delays is not None
        vals: list[tuple[Any, ...]] = [
            (self.losses or (0.0,)) if links else (None,),
            (self.delays or (0.0,)) if links else (None,)]
        vals += [getattr(self, a) or (own[a],) for a in STAGE_AXES]
        names: tuple[str, ...] = AXES
        if self.avoiding:
            base = scenario.avoidance or SafetyFilter()
            vals += [self.avoidance or (True,), self.margin or (base.margin,),
                     self.sense_radius or (base.sense_radius,)]
            names = (*AXES, *AVOID_AXES)
        if self.fleet_size is not None:
            for j, n in enumerate(self.fleet_size):  # at most the scenario's robots
                if n > scenario.n_robots:
                    raise ValidationError(f"fleet_size[{j}]", n, "an integer in [1, "
                                          f"{scenario.n_robots}] (the robots of "
                                          f"{scenario.name})", where=_W)
            vals.insert(0, self.fleet_size)
            names = (*FLEET_AXES, *names)
        return [dict(zip(names, c, strict=True)) for c in itertools.product(*vals)]

    def cells(self, scenario: Scenario) -> list[tuple[str, SampledTrigger, Observer,
                                                      dict[str, Any]]]:
        """``(label, trigger, observer, axes)`` of every cell: method major, then the grid."""
        grid = self.grid(scenario)
        return [(*m, g) for m in self.methods(scenario) for g in grid]


def _filter(scenario: Scenario, axes: Mapping[str, Any]) -> SafetyFilter | None:
    """The cell's safety filter (the scenario's without an avoidance axis), without the
    supervisor's replanning: it does not run with stages, so no cell has it."""
    if "avoidance" not in axes:
        f = scenario.avoidance
        return None if f is None else dataclasses.replace(f, replan_window=0.0)
    if not axes["avoidance"]:
        return None
    return dataclasses.replace(scenario.avoidance or SafetyFilter(), margin=axes["margin"],
                               sense_radius=axes["sense_radius"], replan_window=0.0)


def _cell_setup(scenario: Scenario, settings: FleetSweepSettings, axes: Mapping[str, Any]
                ) -> tuple[Network, Sensor, Actuator]:
    net = (scenario.network if axes["loss"] is None else
           _network(scenario.network, axes["loss"], axes["delay"], settings.mean_burst))
    # the scenario's other stage fields (the sensor's bias) are kept
    sensor = dataclasses.replace(scenario.sensor, noise_xy=axes["noise_xy"],
                                 noise_theta=axes["noise_theta"], p_drop=axes["p_drop"])
    actuator = Actuator(disturbance=axes["disturbance"], slip=axes["slip"], delay=axes["tau"])
    return net, sensor, actuator


def scenario_json(scenario: Scenario) -> str:
    """The scenario's part of every :func:`cell_key` blob (a study computes it once)."""
    return json.dumps({f.name: _canon(getattr(scenario, f.name))
                       for f in dataclasses.fields(scenario) if f.name not in _UNKEYED},
                      sort_keys=True)


def cell_key(scenario: Scenario, settings: FleetSweepSettings, trigger: SampledTrigger,
             observer: Observer, axes: Mapping[str, Any], scenario_part: str | None = None
             ) -> str:
    """SHA-256 (hex) of everything the numbers of one cell depend on (module docstring).

    Other methods and other axis values do not enter, so changing them leaves this
    cell's rows valid; the scenario's name, description and file path do not either.
    ``scenario_part``: :func:`scenario_json` of the cell's fleet (``scenario``, or its
    first ``fleet_size`` robots), where already computed."""
    seeds = settings.seeds(scenario)
    if "fleet_size" in axes:
        scenario = first_robots(scenario, axes["fleet_size"])
    net, sensor, actuator = _cell_setup(scenario, settings, axes)
    blob = json.dumps({
        "scenario": "\0SCENARIO", "trigger": _canon(trigger), "observer": _canon(observer),
        "network": _canon(net), "sensor": _canon(sensor), "actuator": _canon(actuator),
        "loss": _canon(axes["loss"]), "delay": _canon(axes["delay"]),
        "mean_burst": _canon(settings.mean_burst if axes["loss"] is not None else None),
        "seeds": seeds, "confidence": _canon(settings.confidence),
        "format": ROW_FORMAT, "etnav": __version__,
        # only with an avoidance axis, so that the other studies keep their keys
        **({"avoidance": _canon(_filter(scenario, axes))} if "avoidance" in axes else {})},
        sort_keys=True)
    # the scenario spliced in: the same bytes as dumping it inside the dict
    part = scenario_json(scenario) if scenario_part is None else scenario_part
    blob = blob.replace('"\\u0000SCENARIO"', part, 1)
    return hashlib.sha256(blob.encode()).hexdigest()


def rep_values(summary: Mapping[str, Any]) -> dict[str, float]:
    """The :data:`METRICS` of one run from its :meth:`FleetResult.summary` (NaN where the
    summary has none)."""
    def num(v: Any) -> float:
        return float("nan") if v is None else float(v)

    out = {"completed_fraction": summary["completed"] / summary["robots"],
           **{m: num(summary[m]) for m in METRICS if m != "completed_fraction"}}
    if "contacts" in summary:  # a recorded run (a study with an avoidance axis)
        av = summary.get("avoidance") or {}
        out.update(collisions=float(summary["contacts"]["collisions"]),
                   min_gap_m=num(summary["contacts"]["min_gap_m"]),
                   deadlocks=float(av.get("deadlocks", 0)),
                   filter_active_share=num(av.get("active_share", 0.0)))
    return out


def run_cell(scenario: Scenario, settings: FleetSweepSettings, label: str,
             trigger: SampledTrigger, observer: Observer, axes: Mapping[str, Any]
             ) -> dict[str, Any]:
    """Run one cell's repetitions and return its row (without the key): the settings,
    counts summed over the repetitions and, per metric, the mean, interval bounds,
    number of repetitions with a value and the values (NaN as ``None``)."""
    seeds = settings.seeds(scenario)
    if "fleet_size" in axes:
        scenario = first_robots(scenario, axes["fleet_size"])
    net, sensor, actuator = _cell_setup(scenario, settings, axes)
    filt = _filter(scenario, axes)
    metrics = (*METRICS, *AVOID_METRICS) if "avoidance" in axes else METRICS
    per: dict[str, list[float]] = {m: [] for m in metrics}
    counts = {"completed": 0, "time_limit": 0, "lost_commands": 0, "lost_reports": 0}
    for seed in seeds:
        s = scenario.run(trigger=trigger, network=net, seed=seed, sensor=sensor,
                         actuator=actuator, observer=observer, record="avoidance" in axes,
                         avoidance=False if filt is None else filt).summary()
        for m, v in rep_values(s).items():
            per[m].append(v)
        for k in counts:
            counts[k] += int(s[k])
    row: dict[str, Any] = {
        "scenario": scenario.name, "method": label, "trigger": trigger.name,
        "params": _params(trigger), "observer": observer.kind,
        **{a: list(v) if a in _PAIRS else v for a, v in axes.items()},
        "mean_burst": settings.mean_burst if axes["loss"] is not None else None,
        "robots": scenario.n_robots, "reps": settings.reps, "seed": seeds[0], **counts}
    for m, xs in per.items():
        mean, lo, hi, n = t_interval(np.array(xs), settings.confidence)
        row.update({m: _num(mean), f"{m}_lo": _num(lo), f"{m}_hi": _num(hi), f"{m}_n": n,
                    f"{m}_values": [_num(x) for x in xs]})
    return row


def _cell_row(scenario: Scenario, settings: FleetSweepSettings, cells: Sequence[Any],
              j: int) -> dict[str, Any]:  # module-level: it runs on Dask
    return run_cell(scenario, settings, *cells[j])


def fleet_stage_sweep(scenario: Scenario, settings: FleetSweepSettings | None = None, *,
                      out: str | Path | None = None,
                      progress: Callable[[int, int], None] | None = None,
                      scheduler: str | None = None, local_cluster: int | None = None) -> Any:
    """Run every cell of ``settings`` on ``scenario`` (reusing finished ones from ``out``).

    Parameters
    ----------
    scenario : Scenario
    settings : FleetSweepSettings, optional
        Default: ``FleetSweepSettings()`` (the scenario as it is, periodic and its own
        trigger, 5 repetitions).
    out : path, optional
        JSON-lines file: each cell's row is appended (flushed, fsynced) as it finishes;
        rows already there are reused when their ``key`` matches (module docstring).
    progress : callable, optional
        ``progress(done, total)`` after each cell.
    scheduler, local_cluster : optional
        Run the missing cells on Dask: a scheduler's address or a local cluster of that
        many worker processes (:func:`etnav.study.robustness.run_rows`); the same rows.

    Returns
    -------
    pandas.DataFrame
        One row per cell in :meth:`FleetSweepSettings.cells` order: ``scenario``,
        ``method``, ``trigger``, ``params``, ``observer``, the axes (:data:`AXES`;
        ``disturbance`` and ``slip`` as ``[u1, u2]`` lists), ``mean_burst``, ``robots``,
        ``reps``, ``seed``, counts summed over the repetitions (``completed``,
        ``time_limit``, ``lost_commands``, ``lost_reports``), ``<metric>``,
        ``<metric>_lo``, ``<metric>_hi``, ``<metric>_n`` and ``<metric>_values`` for
        each of :data:`METRICS`, and ``key``.

    Raises
    ------
    ValidationError
        For bad settings, before any cell runs.
    """
    import pandas as pd

    if not isinstance(scenario, Scenario):
        raise ValidationError("scenario", scenario, "an etnav Scenario (load_scenario)")
    settings = FleetSweepSettings() if settings is None else settings
    if not isinstance(settings, FleetSweepSettings):
        raise ValidationError("settings", settings, "a FleetSweepSettings")
    # every cell's key (hence its network and stages) is built before the first runs
    cells = settings.cells(scenario)
    parts: dict[int | None, str] = {}  # per fleet size
    for *_, axes in cells:
        n = axes.get("fleet_size")
        if n not in parts:
            parts[n] = scenario_json(scenario if n is None else first_robots(scenario, n))
    keys = [cell_key(scenario, settings, *c[1:], scenario_part=parts[c[3].get("fleet_size")])
            for c in cells]
    rows = run_rows(keys, functools.partial(_cell_row, scenario, settings, cells), out,
                    progress, scheduler=scheduler, local_cluster=local_cluster)
    df = pd.DataFrame([{**r, "scenario": scenario.name} for r in rows])
    for m in (*METRICS, *(AVOID_METRICS if settings.avoiding else ())):
        for col in (m, f"{m}_lo", f"{m}_hi"):
            df[col] = pd.to_numeric(df[col], errors="coerce").astype(float)  # None: NaN
    return df
