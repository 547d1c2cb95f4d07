"""Scenario files (TOML): robots, missions, controller, trigger, network and seed.

A scenario lists its robots one by one (``[[robots]]``) or generates them on a grid
(``[grid]``); see ``docs/fleet.md`` for every key. Errors name the file, the field and
what is allowed (:class:`~etnav.errors.ConfigError`). Built-in scenarios (shipped in
``etnav/fleet/scenarios``) load by name: ``load_scenario("warehouse20")``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import registry
from .._folder import check_safe_name
from ..config import from_table, load_toml
from ..errors import ConfigError, ValidationError
from ..laws import Efimov, Law
from ..laws.gains import Gains
from ..laws.schedule import PRIORITIES, GainSchedule, resolve_schedule
from ..model.limits import Limits
from ..stages import Actuator, Observer, Sensor
from ..triggers import EventTriggered, Periodic, SampledTrigger
from ..world.avoidance import SafetyFilter
from .avoid import parse_avoidance
from .missions import Mission
from .network import GilbertElliott, Link, Network
from .simulate import FleetResult, simulate_fleet
from .world import World, check_world, parse_world, plan_goals

__all__ = ["Scenario", "builtin_scenarios", "load_scenario"]

_TOP = {"name", "description", "seed", "eps", "t_max", "limits", "gains", "controller",
        "trigger", "network", "robots", "grid", "sensor", "actuator", "observer", "map",
        "obstacles", "avoidance"}
_ROBOT = {"pose", "waypoints", "radius", "pass_through", "t_max", "goals", "footprint"}
_GRID = {"rows", "cols", "spacing", "origin", "heading", "route", "radius", "pass_through"}
_NETWORK = {f.name for f in dataclasses.fields(Network)}
_LINK = {f.name for f in dataclasses.fields(Link)}
_STAGES = {"sensor": Sensor, "actuator": Actuator, "observer": Observer}
_BURST = {"loss_rate", "mean_burst", "p_gb", "p_bg", "loss_good", "loss_bad"}


@dataclass(frozen=True, eq=False)
class Scenario:
    """A fleet scenario: everything :func:`~etnav.fleet.simulate_fleet` needs.

    ``controller`` is the control law (a ``[controller]`` table; the efimov law with
    ``gains`` when None, as a ``[gains]`` table or neither gives); ``gains`` are the
    efimov law's gains (default ones for another law). ``sensor``, ``actuator``,
    ``observer`` are the stages (``[sensor]``, ``[actuator]``, ``[observer]`` tables;
    :mod:`etnav.stages`), the identity by default. ``schedule`` (``[gains] schedule =
    "default"`` or a table file) picks the gains per leg instead of ``gains``
    (``docs/scheduling.md``), ``schedule_trigger`` (``[gains] schedule_trigger``,
    default true) whether the event trigger's ``alpha``, ``gamma`` are scheduled too.
    """

    name: str
    x0: np.ndarray
    missions: list[Mission]
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    trigger: SampledTrigger = field(default_factory=EventTriggered)
    network: Network = field(default_factory=Network)
    eps: float = 0.1
    t_max: Any = None
    seed: int = 0
    description: str = ""
    source: str = ""
    controller: Law | None = None
    sensor: Sensor = field(default_factory=Sensor)
    actuator: Actuator = field(default_factory=Actuator)
    observer: Observer = field(default_factory=Observer)
    schedule: GainSchedule | None = None
    schedule_trigger: bool = True
    world: World | None = None
    #: Onboard collision avoidance (``[avoidance]``), or None (off).
    avoidance: SafetyFilter | None = None

    def __post_init__(self) -> None:
        check_safe_name("name", self.name, where="Scenario")  # it names output files

    def _filter(self, avoid: SafetyFilter | bool | None) -> SafetyFilter | None:
        if avoid is None or isinstance(avoid, SafetyFilter):
            return self.avoidance if avoid is None else avoid
        return (self.avoidance or SafetyFilter()) if avoid else None

    @property
    def n_robots(self) -> int:
        return int(self.x0.shape[0])

    def periodic(self) -> Periodic:
        """The periodic controller at the same rate (the baseline of "messages saved")."""
        return Periodic(rate_hz=self.trigger.rate_hz)

    def run(self, *, trigger: SampledTrigger | None = None, network: Network | None = None,
            seed: int | None = None, record: bool = False,
            progress: Callable[[float, int], None] | None = None,
            sensor: Sensor | None = None, actuator: Actuator | None = None,
            observer: Observer | str | None = None,
            schedule: GainSchedule | str | Path | None = None,
            schedule_trigger: bool | None = None,
            avoidance: SafetyFilter | bool | None = None) -> FleetResult:
        """Simulate the scenario, optionally with another trigger, network, seed, stages
        or gain schedule (each given one replaces the scenario's; a schedule replaces its
        fixed gains); ``avoidance``: a filter, True (the scenario's, else the default
        one) or False (off). A recorded run (``record``) also gets its robots' separations and
        clearances at the ticks (:attr:`FleetResult.contacts`)."""
        law = self.controller
        sched = self.schedule if schedule is None else resolve_schedule(schedule)
        # gains are the efimov law's (they replace its own, as simulate_fleet has it)
        kw: dict[str, Any] = ({"controller": law} if law is not None
                              and not isinstance(law, Efimov) else
                              {"gains": self.gains, "controller": law})
        if sched is not None:
            kw = {"schedule": sched, "controller": law, "schedule_trigger":
                  self.schedule_trigger if schedule_trigger is None else schedule_trigger}
        res = simulate_fleet(
            self.x0, self.missions, limits=self.limits, **kw,
            trigger=self.trigger if trigger is None else trigger,
            network=self.network if network is None else network, eps=self.eps,
            t_max=self.t_max, seed=self.seed if seed is None else seed, record=record,
            progress=progress, sensor=self.sensor if sensor is None else sensor,
            actuator=self.actuator if actuator is None else actuator,
            observer=self.observer if observer is None else observer,
            avoidance=self._filter(avoidance), grid=None if self.world is None else
            self.world.grid, footprint=0.25 if self.world is None else self.world.footprint,
        )
        if res.positions is None or res.travelled is None:
            return res
        from ..world.contacts import contacts

        w = self.world  # step: the arc length each robot drove over each interval
        return dataclasses.replace(res, contacts=contacts(
            res.positions, 0.25 if w is None else w.footprint, None if w is None else w.grid,
            step=res.travelled[:, 1:]))


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with etnav."""
    d = resources.files("etnav.fleet") / "scenarios"
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".toml"))


def _resolve(name_or_path: str | Path) -> Path:
    """The file of a scenario given by path or by built-in name.

    An existing *file* is taken as given; otherwise a built-in name wins, so that a
    folder that happens to share the name (``--out warehouse20``) does not hide the
    built-in scenario. A folder that is no built-in name is an error, as is a name
    that is neither.
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    names = builtin_scenarios()
    if str(name_or_path) in names:
        return Path(str(resources.files("etnav.fleet") / "scenarios" / f"{name_or_path}.toml"))
    known = "a scenario TOML file or a built-in scenario (" + ", ".join(names) + ")"
    if p.is_dir():
        raise ConfigError("scenario", str(name_or_path), f"{known}; this is a folder")
    if p.exists():
        raise ConfigError("scenario", str(name_or_path), f"{known}; this is not a regular file")
    if p.suffix == ".toml":
        raise ConfigError("scenario", str(name_or_path), f"{known}; no such file")
    raise ConfigError("scenario", str(name_or_path), known)


def load_scenario(name_or_path: str | Path, *, map_file: str | Path | None = None
                  ) -> Scenario:
    """Read a scenario file, or a built-in scenario by name; ``map_file`` (a
    ``map_server`` YAML or a built-in map) replaces its ``[map]`` file or gives it one."""
    path = _resolve(name_or_path)
    data = load_toml(path)
    if map_file is not None:
        mt = {k: v for k, v in dict(data.get("map", {})).items()
              if k not in ("bounds", "resolution")}
        m = Path(map_file)
        mt["file"] = str(m.resolve()) if m.suffix else str(map_file)
        data = {**data, "map": mt}
    return parse_scenario(data, where=str(path))


class _Ctx:
    def __init__(self, where: str) -> None:
        self.where = where

    def err(self, fld: str, value: Any, allowed: str) -> ConfigError:
        return ConfigError(fld, value, allowed, where=self.where)

    def table(self, table: Any, name: str) -> dict[str, Any]:
        if not isinstance(table, dict):
            raise self.err(name, table, "a table of key = value pairs")
        return table

    def keys(self, table: Any, allowed: set[str], name: str) -> dict[str, Any]:
        self.table(table, name)
        for k in table:
            if k not in allowed:
                raise self.err(f"{name}.{k}" if name else k, table[k],
                               "one of " + ", ".join(sorted(allowed)))
        return table

    def build(self, name: str, fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
        try:
            return fn(*args, **kw)
        except ConfigError:
            raise
        except ValidationError as exc:
            raise self.err(f"{name}.{exc.field}", exc.value, exc.allowed) from None
        except TypeError as exc:
            raise self.err(name, kw or args, str(exc)) from None


def parse_scenario(data: dict[str, Any], *, where: str = "<scenario>") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (``where`` names the file)."""
    c = _Ctx(where)
    c.keys(data, _TOP, "")
    name = data.get("name", Path(where).stem)
    if not isinstance(name, str):
        raise c.err("name", name, "a string")
    # the name goes into the output files' names: never a path out of --out
    try:
        check_safe_name("name", name, hint="" if "name" in data else
                        "; this one is the file's name: set name = \"...\" in the file")
    except ValidationError as exc:
        raise c.err("name", name, exc.allowed) from None
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise c.err("seed", seed, "an integer >= 0")
    eps = data.get("eps", 0.1)
    if isinstance(eps, bool) or not isinstance(eps, int | float) or not eps > 0:
        raise c.err("eps", eps, "a number > 0 (m)")
    t_max = data.get("t_max")
    if t_max is not None and (isinstance(t_max, bool) or not isinstance(t_max, int | float)
                              or not t_max > 0):
        raise c.err("t_max", t_max, "a number > 0 (s)")
    limits = from_table(Limits, data.get("limits", {}), where=f"{where} [limits]")
    gt = c.table(data.get("gains", {}), "gains")
    schedule, sched_trig = _schedule(c, gt, where)
    gains = from_table(Gains, {k: v for k, v in gt.items()
                               if k not in ("schedule", "schedule_trigger")},
                       where=f"{where} [gains]")
    law = None
    if "controller" in data:
        if "gains" in data:
            raise c.err("gains", data["gains"], "no [gains] table with [controller] (the "
                        "efimov law's gains go into [controller]: kind = \"efimov\", k1 = ...)")
        law = _controller(c, data["controller"])
        if isinstance(law, Efimov):
            gains = law.gains
    trigger = _trigger(c, data.get("trigger", {}))
    if "gamma" in data.get("controller", {}) and trigger.v_weight() is not None:
        # the event trigger's gamma replaces the law's (0.1.1's API): refuse, not ignore
        raise c.err("controller.gamma", data["controller"]["gamma"],
                    f"no gamma in [controller] with trigger kind = {trigger.name!r} (its "
                    "gamma sets the weight of V: give trigger.gamma)")
    network = _network(c, data.get("network", {}))
    stages = {name: _stage(c, data.get(name, {}), name) for name in _STAGES}
    avoid = parse_avoidance(data["avoidance"], where) if "avoidance" in data else None
    if ("robots" in data) == ("grid" in data):
        raise c.err("robots", "both" if "robots" in data else "neither",
                    "exactly one of [[robots]] (a list of robots) or [grid]")
    tables = data["robots"] if isinstance(data.get("robots"), list) else []
    world = parse_world(data, tables, where)
    if "robots" in data:
        x0, missions, tmax_list, given = _robots(c, data["robots"], world, float(eps))
        if any(v is not None for v in tmax_list):
            base = 0.0 if t_max is None else float(t_max)
            if t_max is None:
                raise c.err("robots[].t_max", "set", "only together with a top-level t_max")
            t_max = np.array([base if v is None else v for v in tmax_list])
    else:
        x0, missions = _grid(c, data["grid"], seed)
        given = list[Mission | None](missions)
        if world is not None:
            world = dataclasses.replace(world, footprint=np.full(len(x0), world.radius))
    if world is not None:
        check_world(world, x0, given, where)
    n = int(x0.shape[0])
    _per_robot_lengths(c, data, n)
    for j, o in enumerate(network.outages):
        if not -1 <= o[0] < n:
            raise c.err(f"network.outages[{j}].robot", o[0],
                        f"-1 (all robots) or a robot index 0..{n - 1} ({n} robots)")
    return Scenario(name=name, x0=x0, missions=missions, gains=gains, limits=limits,
                    trigger=trigger, network=network, eps=float(eps), t_max=t_max, seed=seed,
                    description=str(data.get("description", "")), source=where,
                    controller=law, schedule=schedule, schedule_trigger=sched_trig,
                    world=world, avoidance=avoid, **stages)


def _schedule(c: _Ctx, gt: dict[str, Any], where: str) -> tuple[GainSchedule | None, bool]:
    """``[gains] schedule`` (a shipped table's name or a .csv / .toml file, relative to
    the scenario file) and ``schedule_trigger``; a schedule excludes fixed gains."""
    trig = gt.get("schedule_trigger", True)
    if not isinstance(trig, bool):
        raise c.err("gains.schedule_trigger", trig, "true or false")
    if "schedule" not in gt:
        if "schedule_trigger" in gt:
            raise c.err("gains.schedule_trigger", trig, "only with gains.schedule")
        return None, True
    v = gt["schedule"]
    fixed = sorted(set(gt) - {"schedule", "schedule_trigger"})
    if fixed:
        raise c.err(f"gains.{fixed[0]}", gt[fixed[0]], "no fixed gains with gains.schedule "
                    "(the schedule sets them per leg)")
    names = ("default", *PRIORITIES)
    if not isinstance(v, str) or not (v in names or v.endswith((".csv", ".toml"))):
        raise c.err("gains.schedule", v, f"one of {', '.join(map(repr, names))} or a .csv / "
                    ".toml table file (relative to the scenario file)")
    src = v if v in names else Path(where).parent / v if where != "<scenario>" else Path(v)
    try:
        return resolve_schedule(src), trig
    except ValidationError as exc:
        raise c.err("gains.schedule", v, f"a gain table: {exc}") from None


def _per_robot_lengths(c: _Ctx, data: dict[str, Any], n: int) -> None:
    """A per-robot list (``alpha = [0.5, 0.7]``) must give one value per robot."""
    for table in ("gains", "controller", "limits", "trigger"):
        for key, v in data.get(table, {}).items():
            if isinstance(v, list) and len(v) != n:
                raise c.err(f"{table}.{key}", v, f"a number or a list of {n} numbers, one per "
                            f"robot ({n} robots; the list has {len(v)})")


def _kind(c: _Ctx, t: dict[str, Any], table: str, names: dict[str, Any], default: str,
          fit: Callable[[Any], bool], what: str) -> str:
    """The ``kind`` of a ``[controller]`` or ``[trigger]`` table: a registered name."""
    kind = t.pop("kind", default)
    ok = [n for n in names if fit(names[n])]
    if not isinstance(kind, str) or kind not in ok:
        raise c.err(f"{table}.kind", kind, " or ".join(map(repr, ok)) + f" (a registered {what})")
    return kind


def _controller(c: _Ctx, t: Any) -> Law:
    """The law of a ``[controller]`` table: ``kind`` (default "efimov") and its
    parameters by name (:func:`etnav.registry.law_parameters`)."""
    t = dict(c.table(t, "controller"))
    kind = _kind(c, t, "controller", registry.laws(), "efimov", lambda f: True, "control law")
    c.keys(t, set(registry.law_parameters(kind)) | {"kind"}, "controller")
    law = c.build("controller", registry.get_law, kind, **t)
    if not isinstance(law, Law):
        raise c.err("controller.kind", kind, "a law (the registered factory built "
                    f"{type(law).__name__})")
    return law


def _trigger(c: _Ctx, t: Any) -> SampledTrigger:
    """The trigger of a ``[trigger]`` table: ``kind`` (default "event"), a registered
    sampled trigger, and its parameters by name."""
    t = dict(c.table(t, "trigger"))

    def sampled(f: Any) -> bool:
        return isinstance(f, type) and issubclass(f, SampledTrigger)

    kind = _kind(c, t, "trigger", registry.triggers(), "event", sampled, "sampled trigger")
    allowed = set(registry.trigger_parameters(kind))
    for k in t:
        if k not in allowed:
            raise c.err(f"trigger.{k}", t[k], f"no such key for kind = {kind!r} (its keys: "
                        f"kind, {', '.join(sorted(allowed))})")
    return c.build("trigger", registry.get_trigger, kind, **t)  # type: ignore[no-any-return]


def _stage(c: _Ctx, t: Any, name: str) -> Any:
    """A ``[sensor]``, ``[actuator]`` or ``[observer]`` table: the fields of
    :class:`~etnav.stages.Sensor`, :class:`~etnav.stages.Actuator` or
    :class:`~etnav.stages.Observer` (``kind`` for the observer's)."""
    cls = _STAGES[name]
    t = dict(c.keys(t, {f.name for f in dataclasses.fields(cls)}, name))
    try:
        return cls(**t)
    except ValidationError as exc:
        # the observer's kind is checked under the name "observer"
        fld = "kind" if (name, exc.field) == ("observer", "observer") else exc.field
        raise c.err(f"{name}.{fld}", exc.value, exc.allowed) from None


def _link(c: _Ctx, t: Any, name: str) -> Link:
    t = dict(c.keys(t, _LINK, name))
    if "burst" in t:
        b = dict(c.keys(t["burst"], _BURST, f"{name}.burst"))
        if "loss_rate" in b or "mean_burst" in b:
            extra = set(b) - {"loss_rate", "mean_burst"}
            if extra:
                k = sorted(extra)[0]
                raise c.err(f"{name}.burst.{k}", b[k],
                            "not together with loss_rate/mean_burst")
            t["burst"] = c.build(f"{name}.burst", GilbertElliott.from_rate,
                                 b.get("loss_rate", 0.0), b.get("mean_burst", 4.0))
        else:
            t["burst"] = c.build(f"{name}.burst", GilbertElliott, **b)
    return c.build(name, Link, **t)  # type: ignore[no-any-return]


def _network(c: _Ctx, t: Any) -> Network:
    t = dict(c.keys(t, _NETWORK, "network"))
    for d in ("downlink", "uplink"):
        if d in t:
            t[d] = _link(c, t[d], f"network.{d}")
    if "outages" in t:
        o = t["outages"]
        if not isinstance(o, list):
            raise c.err("network.outages", o, "a list of [robot, t_start, t_end]")
        t["outages"] = tuple(tuple(x) if isinstance(x, list) else x for x in o)
    return c.build("network", Network, **t)  # type: ignore[no-any-return]


def _mission(c: _Ctx, r: dict[str, Any], name: str) -> Mission:
    if "waypoints" not in r:
        raise c.err(f"{name}.waypoints", None, "a list of [x, y] waypoints (m)")
    return c.build(name, Mission, r["waypoints"], r.get("radius"), r.get("pass_through", False))  # type: ignore[no-any-return]


def _robots(c: _Ctx, robots: Any, world: World | None, eps: float
            ) -> tuple[np.ndarray, list[Mission], list[Any], list[Mission | None]]:
    """Poses, missions, per-robot ``t_max`` and the missions given as waypoints (None
    for a robot whose ``goals`` were planned)."""
    if not isinstance(robots, list) or not robots:
        raise c.err("robots", robots, "a non-empty list of [[robots]] tables")
    poses: list[list[float]] = []
    missions: list[Mission] = []
    tmax: list[Any] = []
    given: list[Mission | None] = []
    for i, r in enumerate(robots):
        name = f"robots[{i}]"
        c.keys(r, _ROBOT, name)
        pose = r.get("pose")
        if (not isinstance(pose, list) or len(pose) != 3
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in pose)
                or not np.isfinite(pose).all()):
            raise c.err(f"{name}.pose", pose, "[x, y, theta] (m, m, rad), finite numbers")
        poses.append([float(v) for v in pose])
        if "footprint" in r and world is None:
            raise c.err(f"{name}.footprint", r["footprint"], "a footprint in a scenario "
                        "with a [map] or [[obstacles]]")
        if "goals" in r:
            if "waypoints" in r or "radius" in r or "pass_through" in r:
                raise c.err(f"{name}.goals", r["goals"], "goals without waypoints, radius "
                            "or pass_through (the planner makes the waypoints)")
            if world is None:
                raise c.err(f"{name}.goals", r["goals"], "goals in a scenario with a [map] "
                            "or [[obstacles]] (the planner needs the world)")
            missions.append(plan_goals(world, i, (poses[-1][0], poses[-1][1]), r["goals"],
                                       eps, c.where))
            given.append(None)
        else:
            missions.append(_mission(c, r, name))
            given.append(missions[-1])
        tm = r.get("t_max")
        if tm is not None and (isinstance(tm, bool) or not isinstance(tm, int | float)
                               or not tm > 0):
            raise c.err(f"{name}.t_max", tm, "a number > 0 (s)")
        tmax.append(tm)
    return np.array(poses), missions, tmax, given


def _grid(c: _Ctx, g: Any, seed: int) -> tuple[np.ndarray, list[Mission]]:
    g = c.keys(g, _GRID, "grid")
    for k in ("rows", "cols"):
        v = g.get(k)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise c.err(f"grid.{k}", v, "an integer >= 1")
    sp = g.get("spacing", 4.0)
    sp = [sp, sp] if isinstance(sp, int | float) and not isinstance(sp, bool) else sp
    if not (isinstance(sp, list) and len(sp) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in sp)):
        raise c.err("grid.spacing", g.get("spacing"), "a number > 0 or [dx, dy] (m)")
    origin = g.get("origin", [0.0, 0.0])
    if not (isinstance(origin, list) and len(origin) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in origin)):
        raise c.err("grid.origin", origin, "[x, y] (m)")
    heading = g.get("heading", "random")
    rows, cols = g["rows"], g["cols"]
    n = rows * cols
    gx, gy = np.meshgrid(origin[0] + np.arange(cols) * sp[0], origin[1] + np.arange(rows) * sp[1])
    if heading == "random":
        th = np.random.default_rng(np.random.SeedSequence([seed, 1])).uniform(-np.pi, np.pi, n)
    elif isinstance(heading, int | float) and not isinstance(heading, bool):
        th = np.full(n, float(heading))
    else:
        raise c.err("grid.heading", heading, "'random' or a number (rad)")
    x0 = np.c_[gx.ravel(), gy.ravel(), th]
    if "route" not in g:
        raise c.err("grid.route", None, "a list of [dx, dy] waypoints relative to each start")
    route = g["route"]
    proto = _mission(c, {"waypoints": route, "radius": g.get("radius"),
                         "pass_through": g.get("pass_through", False)}, "grid")
    missions = [Mission(proto.waypoints + x0[i, :2], proto.radius, proto.pass_through)
                for i in range(n)]
    return x0, missions
