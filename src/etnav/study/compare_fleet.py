"""The fleet part of ``etnav compare`` (its ``[fleet]`` table): every (law, trigger) pair,
with the one parameter point it would deploy, run on a fleet scenario over the world's
axes -- the onboard filter on or off, its ``margin`` and ``sense_radius``, the robot
density (``fleet_size``).

Deployed point
--------------
A fleet runs one parameter point for all its legs, so a pair's point here is not the
per-condition tuned choice of the single-robot tables but the point of its grid with
the highest mean score (11) (with ``w_c``) over the conditions, for the priority
``priority`` (default the settings' first). Only conditions where some point of the
pair converged count; a point that failed at one of them is not deployable. A pair with
no deployable point gets rows with ``status = "no_tuned_parameters"``.

Cells
-----
The product of ``fleet_size`` (the scenario's first ``n`` robots,
:func:`etnav.study.fleet_axes.first_robots`; default all), ``avoidance`` (default off
and on), ``margin`` and ``sense_radius`` (default the scenario's ``[avoidance]``, else
:class:`~etnav.world.avoidance.SafetyFilter`'s; they only enter cells with the filter
on). Each cell runs the scenario ``reps`` times with the seeds ``seed + r`` (``seed``:
the scenario's), on its own network, recorded so that the contacts are counted
(:mod:`etnav.world.contacts`). The filter keeps the scenario's other settings, its
replanning included. The row holds the mean over the repetitions of
:data:`FLEET_METRICS`.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, ValidationError
from ..laws.efimov import Efimov
from ..world.avoidance import SafetyFilter

__all__ = ["FLEET_METRICS", "FleetCompare", "deployed_point", "fleet_rows"]

_W = "FleetCompare"

#: The numbers of a fleet row (means over the repetitions), from
#: :meth:`etnav.fleet.FleetResult.summary`.
FLEET_METRICS = ("completed_fraction", "time_s", "mean_mission_s", "messages",
                 "messages_per_robot_s", "watchdog_stops", "collisions", "obstacle_contacts",
                 "min_gap_m", "min_clearance_m", "filter_active_share", "deadlocks",
                 "unresolved_deadlocks", "replans")


@dataclass(frozen=True)
class FleetCompare:
    """The ``[fleet]`` table of :class:`~etnav.study.compare_settings.CompareSettings`.

    Parameters
    ----------
    scenario : str, default ``"clutter"``
        A built-in scenario (``etnav fleet --list``) or a scenario TOML file.
    avoidance : sequence of bool, default ``(False, True)``
        The onboard safety filter off, on.
    margin, sense_radius : sequence of float, optional
        The filter's ``margin`` (m, >= 0) and ``sense_radius`` (m, > 0); default the
        scenario's filter's.
    fleet_size : sequence of int, optional
        Robot counts (the scenario's first ``n``); default all its robots.
    priority : str, optional
        The priority whose score picks the deployed point; default the first.
    reps : int, default 1
        Runs per cell, seeds ``seed + r``.
    """

    scenario: str = "clutter"
    avoidance: tuple[bool, ...] = (False, True)
    margin: tuple[float, ...] | None = None
    sense_radius: tuple[float, ...] | None = None
    fleet_size: tuple[int, ...] | None = None
    priority: str | None = None
    reps: int = 1

    def __post_init__(self) -> None:
        from .fleet_axes import _avoid_axis, _size_axis

        s = object.__setattr__
        if not isinstance(self.scenario, str) or not self.scenario.strip():
            raise ValidationError("scenario", self.scenario,
                                  "a built-in scenario name or a scenario .toml path", where=_W)
        for f in ("avoidance", "margin", "sense_radius"):
            v = getattr(self, f)
            if v is not None or f == "avoidance":
                try:
                    s(self, f, _avoid_axis(f, v))
                except ValidationError as exc:
                    raise ValidationError(exc.field, exc.value, exc.allowed, where=_W) from None
        try:
            s(self, "fleet_size", _size_axis(self.fleet_size))
        except ValidationError as exc:
            raise ValidationError(exc.field, exc.value, exc.allowed, where=_W) from None
        if self.priority is not None and not isinstance(self.priority, str):
            raise ValidationError("priority", self.priority, "a priority's name", where=_W)
        if isinstance(self.reps, bool) or not isinstance(self.reps, int) or self.reps < 1:
            raise ValidationError("reps", self.reps, "an integer >= 1", where=_W)

    def to_dict(self) -> dict[str, Any]:
        """The TOML table (the unset optional axes left out)."""
        d: dict[str, Any] = {"scenario": self.scenario, "avoidance": list(self.avoidance),
                             "reps": self.reps}
        for f in ("margin", "sense_radius", "fleet_size", "priority"):
            v = getattr(self, f)
            if v is not None:
                d[f] = list(v) if isinstance(v, tuple) else v
        return d

    @classmethod
    def from_table(cls, table: Any, where: str) -> FleetCompare:
        """From the ``[fleet]`` table; errors are :class:`ConfigError` naming
        ``[fleet].<field>``."""
        if not isinstance(table, Mapping):
            raise ConfigError("[fleet]", table, "a table", where=where)
        names = [f.name for f in dataclasses.fields(cls)]
        for k, v in table.items():
            if k not in names:
                raise ConfigError(f"[fleet].{k}", v, "one of " + ", ".join(names), where=where)
        try:
            return cls(**dict(table))
        except ValidationError as exc:
            raise ConfigError(f"[fleet].{exc.field}", exc.value, exc.allowed,
                              where=where) from None

    def load(self) -> Any:
        """The :class:`~etnav.fleet.scenario.Scenario` (checked against ``fleet_size``)."""
        from ..fleet.scenario import load_scenario

        sc = load_scenario(self.scenario)
        for j, n in enumerate(self.fleet_size or ()):
            if n > sc.n_robots:
                raise ValidationError(f"fleet_size[{j}]", n, f"an integer in [1, "
                                      f"{sc.n_robots}] (the robots of {sc.name})")
        return sc

    def cells(self, scenario: Any) -> list[dict[str, Any]]:
        """Every cell (``fleet_size, avoidance, margin, sense_radius``; the last fastest;
        ``margin`` and ``sense_radius`` None with the filter off)."""
        base = scenario.avoidance or SafetyFilter()
        out: list[dict[str, Any]] = []
        for n, on in itertools.product(self.fleet_size or (scenario.n_robots,),
                                       self.avoidance):
            if not on:
                out.append({"fleet_size": n, "avoidance": False, "margin": None,
                            "sense_radius": None})
                continue
            for m, r in itertools.product(self.margin or (base.margin,),
                                          self.sense_radius or (base.sense_radius,)):
                out.append({"fleet_size": n, "avoidance": True, "margin": m,
                            "sense_radius": r})
        return out


def deployed_point(scores: np.ndarray) -> int:
    """The deployed point (module doc) of a pair from its scores ``(conditions,
    points)`` (``-inf``: did not converge); ``-1`` where no point is deployable."""
    sc = np.asarray(scores, dtype=np.float64)
    some = np.isfinite(sc).any(axis=1)  # conditions where some point converged
    if not some.any():
        return -1
    with np.errstate(invalid="ignore"):
        mean = sc[some].mean(axis=0)
    mean = np.where(np.isfinite(mean), mean, -np.inf)
    return int(np.argmax(mean)) if np.isfinite(mean).any() else -1


def _values(summary: Mapping[str, Any]) -> dict[str, float]:
    """:data:`FLEET_METRICS` of one recorded run's summary: the fleet robustness study's
    numbers (:func:`etnav.study.fleet_stages_sweep.rep_values`) and the rest of its
    contacts and avoidance figures."""
    from .fleet_stages_sweep import rep_values

    c = summary["contacts"]
    av = summary.get("avoidance") or {}
    extra = {"obstacle_contacts": c["obstacle_contacts"], "min_clearance_m":
             c["min_clearance_m"], "unresolved_deadlocks": av.get("unresolved", 0),
             "replans": av.get("replans", 0)}
    out = {**rep_values(summary),
           **{k: float("nan") if v is None else float(v) for k, v in extra.items()}}
    return {m: out[m] for m in FLEET_METRICS}


def fleet_rows(fc: FleetCompare, law: Any, trigger: Any, head: Mapping[str, Any]
               ) -> pd.DataFrame:
    """Every cell of ``fc`` run with ``law`` and ``trigger`` (None: no deployable
    point); ``head`` (the pair, priority and point columns) starts every row."""
    from .fleet_axes import first_robots

    sc = fc.load()
    rows = []
    for cell in fc.cells(sc):
        sub = first_robots(sc, cell["fleet_size"])
        row: dict[str, Any] = {**head, "scenario": sc.name, **cell,
                               "reps": fc.reps, "seed": sc.seed}
        if law is None:
            rows.append({**row, "status": "no_tuned_parameters",
                         **{m: float("nan") for m in FLEET_METRICS}})
            continue
        kw: dict[str, Any] = {"controller": law, "schedule": None}
        if isinstance(law, Efimov):
            kw["gains"] = law.gains
        run_sc = dataclasses.replace(sub, **kw)
        filt: SafetyFilter | bool = False
        if cell["avoidance"]:
            filt = dataclasses.replace(sub.avoidance or SafetyFilter(), margin=cell["margin"],
                                       sense_radius=cell["sense_radius"])
        per = [_values(run_sc.run(trigger=trigger, seed=sc.seed + r, record=True,
                                  avoidance=filt).summary()) for r in range(fc.reps)]
        rows.append({**row, "status": "ran",
                     **{m: float(np.mean([p[m] for p in per])) for m in FLEET_METRICS}})
    return pd.DataFrame(rows)
