"""The fleet's onboard collision avoidance, Python side: the robots' footprints and a
scenario's ``[avoidance]`` table. The engine's arrays and the per-robot results
(:class:`~etnav.world.avoidance.Avoidance`) are built in :mod:`etnav.world.avoidance`,
which the single-robot engine shares; re-exported here."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import check_real, per_run
from ..world.avoidance import Avoidance, SafetyFilter, avoid_arrays, collect_avoidance

__all__ = ["Avoidance", "avoid_arrays", "collect_avoidance", "footprints", "parse_avoidance"]

F = NDArray[np.float64]


def footprints(footprint: ArrayLike, n: int) -> F:
    """Validated footprint radii (N,), m (> 0)."""
    fp = check_real("footprint", footprint, low=0.0, allow_array=True,
                    where="simulate_fleet")
    return np.ascontiguousarray(per_run("footprint", fp, n, what="robots"), dtype=np.float64)


def parse_avoidance(table: Any, where: str) -> SafetyFilter | None:
    """A scenario's ``[avoidance]`` table: ``enabled`` (default true) and the fields of
    :class:`~etnav.world.SafetyFilter`; None when ``enabled = false``."""
    from ..config import from_table
    from ..errors import ConfigError

    if not isinstance(table, dict):
        raise ConfigError("avoidance", table, "a table [avoidance]", where=where)
    on = table.get("enabled", True)
    if not isinstance(on, bool):
        raise ConfigError("avoidance.enabled", on, "true or false", where=where)
    p = from_table(SafetyFilter, {k: v for k, v in table.items() if k != "enabled"},
                   where=f"{where} [avoidance]")
    return p if on else None
