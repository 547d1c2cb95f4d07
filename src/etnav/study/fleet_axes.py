"""The axes of the fleet robustness study over the stages
(:mod:`etnav.study.fleet_stages_sweep`): validation of each axis's values, and the fleet
of a cell with a ``fleet_size`` axis.

``fleet_size`` is the robot density axis: a cell with ``fleet_size = n`` runs the
scenario's first ``n`` robots (in the scenario's order, with their missions, footprints,
per-robot parameters and time limits) on the same map and network, so that the density
on the map grows with ``n``. The network's draws are counter-based by robot index, so
robot ``i`` sees the same draws in every cell that has it (common random numbers).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._validate import check_real
from ..errors import ValidationError
from ..fleet.scenario import Scenario
from ..world.avoidance import SafetyFilter
from .stages_sweep import _axis

__all__ = ["first_robots"]

_W = "FleetSweepSettings"


def _stage_axis(name: str, values: Any) -> tuple[Any, ...] | None:
    if values is None:
        return None
    field = "delay" if name == "tau" else name  # the Actuator's name of tau
    try:
        return _axis(field, values)
    except ValidationError as exc:
        raise ValidationError(name + exc.field[len(field):], exc.value, exc.allowed,
                              where=_W) from None


def _link_axis(name: str, values: Any, high: float | None) -> tuple[float, ...] | None:
    if values is None:
        return None
    if isinstance(values, str | bytes) or not isinstance(values, Sequence | np.ndarray) \
            or len(values) == 0:
        raise ValidationError(name, values, "a non-empty list of numbers", where=_W)
    out: list[float] = []
    for j, v in enumerate(values):
        x = float(check_real(f"{name}[{j}]", v, low=0.0, high=high, low_open=False,
                             high_open=True, where=_W))
        if x in out:
            raise ValidationError(f"{name}[{j}]", v, "distinct values (it is repeated)",
                                  where=_W)
        out.append(x)
    return tuple(out)


def _field(axis: str) -> str:
    return {"loss": "losses", "delay": "delays"}.get(axis, axis)


def _avoid_axis(name: str, values: Any) -> tuple[Any, ...] | None:
    if values is None:
        return None

    def check(v: Any) -> Any:
        if name != "avoidance":  # the filter's own check: finite, in range
            return getattr(SafetyFilter(**{name: v}), name)
        if not isinstance(v, bool | np.bool_):
            raise ValidationError(name, v, "true or false")
        return bool(v)

    return _axis(name, values, check, _W)


def _size_axis(values: Any) -> tuple[int, ...] | None:
    """``fleet_size``: distinct robot counts >= 1 (at most the scenario's: checked
    against it by :func:`first_robots`)."""
    if values is None:
        return None

    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValidationError("fleet_size", v, "an integer >= 1 (robots)")
        return int(v)

    return _axis("fleet_size", values, check, _W)


def _first(obj: Any, n: int, total: int) -> Any:
    """``obj`` (a frozen parameter dataclass, or None) with every per-robot array field
    (first dimension ``total``) cut to its first ``n`` rows."""
    if obj is None or not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        return obj
    cut = {f.name: v[:n] for f in dataclasses.fields(obj) if f.init
           for v in [getattr(obj, f.name)]
           if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == total}
    return dataclasses.replace(obj, **cut) if cut else obj


def first_robots(scenario: Scenario, n: int) -> Scenario:
    """The scenario with its first ``n`` robots only (the module doc); the scenario
    itself where ``n`` is its number of robots.

    Raises
    ------
    ValidationError
        ``n`` not an integer in ``[1, scenario.n_robots]``.
    """
    total = scenario.n_robots
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= total:
        raise ValidationError("fleet_size", n, f"an integer in [1, {total}] (the robots of "
                              f"{scenario.name})", where=_W)
    n = int(n)
    if n == total:
        return scenario
    t_max = scenario.t_max
    if isinstance(t_max, np.ndarray) and t_max.ndim >= 1:
        t_max = t_max[:n]
    world = scenario.world
    if world is not None:
        world = dataclasses.replace(world, footprint=np.asarray(world.footprint)[:n])
    return dataclasses.replace(
        scenario, x0=scenario.x0[:n], missions=list(scenario.missions[:n]), t_max=t_max,
        world=world, gains=_first(scenario.gains, n, total),
        limits=_first(scenario.limits, n, total), trigger=_first(scenario.trigger, n, total),
        controller=_first(scenario.controller, n, total))
