"""Robustness study: sweep the loss rate and the delay of a scenario's network, periodic
and event-triggered side by side.

Each cell (trigger, loss, delay) runs the whole scenario with bursty Gilbert-Elliott loss
of that rate on both links (:meth:`Network.lossy`), keeping the scenario's capacity,
policy and watchdog. Results are appended to a JSON-lines file as they come, so an
interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ._validate import check_real
from .errors import ValidationError
from .network import Network
from .scenario import Scenario
from .triggers import SampledTrigger

__all__ = ["robustness_sweep"]

_KEYS = ("robots", "completed", "time_limit", "time_s", "mean_mission_s", "messages",
         "updates", "keepalives", "repairs", "messages_per_robot_s", "watchdog_stops",
         "watchdog_stopped_s", "lost_commands", "lost_reports", "dropped")


def _network(base: Network, loss: float, delay: float, mean_burst: float) -> Network:
    return Network.lossy(loss, delay, mean_burst=mean_burst, capacity=base.capacity,
                         policy=base.policy, queue_limit=base.queue_limit,
                         watchdog=base.watchdog, keepalive=base.keepalive,
                         keepalive_ticks=base.keepalive_ticks, repair=base.repair,
                         predict=base.predict, discard_stale=base.discard_stale)


def robustness_sweep(
    scenario: Scenario,
    *,
    losses: Sequence[float] = (0.0, 0.1, 0.2, 0.3),
    delays: Sequence[float] = (0.0, 0.05, 0.1, 0.2),
    mean_burst: float = 4.0,
    triggers: Sequence[SampledTrigger] | None = None,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Any:
    """Run ``scenario`` for every loss rate x delay, for each trigger.

    Parameters
    ----------
    scenario : Scenario
        The scenario; its network's capacity, policy and watchdog are kept.
    losses : sequence of float
        Stationary loss rates in [0, 1) (bursty, both links).
    delays : sequence of float
        Fixed delays, s (>= 0), both links.
    mean_burst : float
        Mean burst length of the loss, ticks (>= 1).
    triggers : sequence of SampledTrigger, optional
        Default: the periodic controller at the scenario's rate and the scenario's trigger.
    out : path, optional
        JSON-lines file: rows are appended as cells finish; rows already there are reused.
    progress : callable, optional
        ``progress(done, total)`` after each cell.

    Returns
    -------
    pandas.DataFrame
        One row per (trigger, loss, delay) with the fleet summary's numbers.
    """
    import pandas as pd

    ls = [float(check_real("losses", v, low=0.0, high=1.0, low_open=False, high_open=True))
          for v in losses]
    ds = [float(check_real("delays", v, low=0.0, low_open=False)) for v in delays]
    if not ls or not ds:
        raise ValidationError("losses/delays", (losses, delays), "non-empty sequences")
    trigs = list(triggers) if triggers is not None else [scenario.periodic(), scenario.trigger]
    done: dict[tuple[str, float, float], dict[str, Any]] = {}
    path = Path(out) if out is not None else None
    if path is not None and path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                if row.get("scenario") == scenario.name:
                    done[(row["trigger"], row["loss"], row["delay"])] = row
    cells = [(t, lo, d) for t in trigs for lo in ls for d in ds]
    rows = []
    for j, (trig, lo, d) in enumerate(cells):
        key = (trig.name, lo, d)
        if key not in done:
            res = scenario.run(trigger=trig, network=_network(scenario.network, lo, d, mean_burst))
            s = res.summary()
            row = {"scenario": scenario.name, "trigger": trig.name, "loss": lo, "delay": d,
                   **{k: s[k] for k in _KEYS}}
            done[key] = row
            if path is not None:
                with path.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
        rows.append(done[key])
        if progress is not None:
            progress(j + 1, len(cells))
    return pd.DataFrame(rows)
