"""Robustness study: sweep the loss rate and the delay of a scenario's network, periodic
and event-triggered side by side.

Each cell (trigger, loss, delay) runs the whole scenario with bursty Gilbert-Elliott loss
of that rate on both links (:meth:`Network.lossy`), keeping every other network setting
of the scenario (capacity, policy, watchdog, keepalives, outages...). Results are appended
to a JSON-lines file as they come, so an interrupted sweep resumes where it stopped.

Resume
------
Every row carries a ``key``: a hash of everything the cell's numbers depend on (the
scenario's robots, missions, gains or control law, limits, ``eps``, ``t_max`` and seed,
the trigger with all its parameters, the cell's whole network -- loss, delay,
``mean_burst``, outages --, :data:`ROW_FORMAT` and the etnav version), as
:attr:`etnav.study.settings.SweepSettings.key` does for the gain sweeps. A rerun reuses
only rows whose key matches; rows of other settings stay in the file and are ignored.
The scenario's *name* is not part of the key. A torn last line (a write interrupted by a
kill) is dropped with a warning and its cell is recomputed; an unreadable line elsewhere
is an error naming the file and the line.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import warnings
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import check_real
from .._version import __version__
from ..errors import ConfigError, ValidationError
from ..fleet.network import Network
from ..fleet.scenario import Scenario
from ..triggers.base import SampledTrigger

__all__ = ["ROW_FORMAT", "cell_key", "robustness_sweep"]

#: Version of the row layout; part of every cell key, so a change of the stored numbers'
#: meaning invalidates stored rows.
ROW_FORMAT = 2

_KEYS = ("robots", "completed", "time_limit", "time_s", "mean_mission_s", "messages",
         "updates", "keepalives", "repairs", "messages_per_robot_s", "watchdog_stops",
         "watchdog_stopped_s", "lost_commands", "lost_reports", "dropped")


def _network(base: Network, loss: float, delay: float, mean_burst: float) -> Network:
    # Only the links change: every other field of the scenario's network (outages
    # included) is kept, whatever fields Network gains later.
    lossy = Network.lossy(loss, delay, mean_burst=mean_burst)
    return base.with_(downlink=lossy.downlink, uplink=lossy.uplink)


def _canon(v: Any) -> Any:
    """A JSON-ready, exact and deterministic image of ``v`` (floats keep every bit)."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        # not the fields kept out of equality: caches (a map's distance fields), which a
        # run may or may not have filled
        return {"type": f"{type(v).__module__}.{type(v).__qualname__}",
                **{f.name: _canon(getattr(v, f.name)) for f in dataclasses.fields(v)
                   if f.compare}}
    if isinstance(v, np.ndarray):
        # integers and booleans are their own image: a map's cells without a Python
        # call each
        data = v.tolist() if v.dtype.kind in "iub" else _canon(v.tolist())
        return {"shape": list(v.shape), "dtype": str(v.dtype), "data": data}
    if isinstance(v, np.generic):
        return _canon(v.item())
    if isinstance(v, float):
        return float.hex(v)  # exact, and inf/nan are plain strings
    if v is None or isinstance(v, bool | int | str):
        return v
    if isinstance(v, list | tuple):
        return [_canon(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _canon(x) for k, x in v.items()}
    if hasattr(v, "__dict__"):  # e.g. a user trigger that is not a dataclass
        return {"type": f"{type(v).__module__}.{type(v).__qualname__}",
                **{k: _canon(x) for k, x in sorted(vars(v).items())}}
    raise TypeError(f"cannot hash a {type(v).__name__} into a robustness cell key")


def cell_key(scenario: Scenario, trigger: SampledTrigger, network: Network, *,
             loss: float, delay: float, mean_burst: float) -> str:
    """Hash of everything the numbers of one cell depend on (see the module docstring).

    Equal settings give equal keys; the scenario's name, description and file path do
    not enter.
    """
    sc = {f: _canon(getattr(scenario, f))
          for f in ("x0", "missions", "gains", "controller", "limits", "eps", "t_max", "seed")}
    stages = ("sensor", "actuator", "observer")
    if not all(getattr(scenario, f).is_identity for f in stages):
        # (only then: the keys of stage-free scenarios stay those they had before)
        sc.update({f: _canon(getattr(scenario, f)) for f in stages})
    if scenario.schedule is not None:  # likewise: gains per leg from a table
        sc.update({f: _canon(getattr(scenario, f)) for f in ("schedule", "schedule_trigger")})
    blob = json.dumps({"scenario": sc, "trigger": _canon(trigger), "network": _canon(network),
                       "loss": _canon(loss), "delay": _canon(delay),
                       "mean_burst": _canon(mean_burst), "format": ROW_FORMAT,
                       "etnav": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _params(trigger: SampledTrigger) -> str:
    """The trigger's parameters as text, e.g. ``alpha=0.5, gamma=1, rate_hz=5``."""
    if not dataclasses.is_dataclass(trigger):
        return ""

    def fmt(v: Any) -> str:
        if isinstance(v, str):  # a named choice (the event trigger's tie='send')
            return v
        a = np.asarray(v)
        return f"{float(a):g}" if a.ndim == 0 else "[" + ", ".join(f"{x:g}" for x in a) + "]"

    return ", ".join(f"{f.name}={fmt(getattr(trigger, f.name))}"
                     for f in dataclasses.fields(trigger))


def _load(path: Path) -> dict[str, dict[str, Any]]:
    """Rows of the JSON-lines file by key. A torn last line is cut off the file (so that
    new rows start on a line of their own) with a warning; a bad line elsewhere raises
    :class:`ConfigError` naming the file and the line."""
    data = path.read_bytes()
    lines = data.split(b"\n")
    done: dict[str, dict[str, Any]] = {}
    good_end = 0  # byte offset after the last line that parsed
    for no, line in enumerate(lines, start=1):
        last = no == len(lines) or (no == len(lines) - 1 and lines[-1] == b"")
        if line.strip():
            try:
                row = json.loads(line)
                if not isinstance(row, dict):
                    raise ValueError("not an object")
            except ValueError:
                if not last:
                    raise ConfigError(f"line {no}", line[:60].decode(errors="replace"),
                                      "one JSON object per line (delete the line or the "
                                      "file to recompute)", where=str(path)) from None
                warnings.warn(f"{path}: line {no} is incomplete (an interrupted write); "
                              "dropped, its cell is recomputed", stacklevel=4)
                with path.open("r+b") as fh:
                    fh.truncate(good_end)
                break
            if isinstance(row.get("key"), str):
                done[row["key"]] = row
        good_end += len(line) + 1
    else:
        if data and not data.endswith(b"\n"):  # a complete last row without its newline
            with path.open("ab") as fh:
                fh.write(b"\n")
    return done


def open_rows(out: str | Path | None) -> tuple[Path | None, dict[str, dict[str, Any]]]:
    """The resumable JSON-lines file ``out`` of a sweep and its finished rows by key
    (:func:`_load`); a new file's folder is created, and without ``out`` the rows are
    kept in memory only: ``(None, {})``."""
    if out is None:
        return None, {}
    path = Path(out)
    if path.exists():
        return path, _load(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path, {}


def append_row(path: Path | None, row: Mapping[str, Any]) -> None:
    """Append one finished row to the sweep's file (flushed and fsynced, so an interrupt
    loses at most the row being written); nothing without a file."""
    if path is None:
        return
    with path.open("a") as fh:
        fh.write(json.dumps(row) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def run_rows(keys: Sequence[str], work: Callable[[int], dict[str, Any]],
             out: str | Path | None, progress: Callable[[int, int], None] | None, *,
             scheduler: str | None = None, local_cluster: int | None = None
             ) -> list[dict[str, Any]]:
    """The rows of a study's cells (``keys``: each cell's key, in order; ``work(j)``:
    cell ``j``'s row without its key): reused from ``out`` where a row has the key,
    computed where missing through the sweeps' executor
    (:func:`etnav.study.store.execute`: in-process, or on Dask with ``scheduler`` or
    ``local_cluster``), each appended to ``out`` as it finishes, so an interrupt anywhere
    loses none. Cells that share a key run once. ``progress(done, total)`` after each
    cell computed or reused. Returns the rows in ``keys`` order."""
    from .store import check_executor, execute

    check_executor(scheduler, local_cluster)
    path, done = open_rows(out)
    first: dict[str, int] = {}
    for j, k in enumerate(keys):
        first.setdefault(k, j)
    todo = [j for k, j in first.items() if k not in done]
    cells_of = Counter(keys)  # a computed row finishes every cell of its key
    count = sum(c for k, c in cells_of.items() if k in done)
    if progress is not None and count:
        progress(count, len(keys))

    def finish(j: int, row: dict[str, Any]) -> None:
        nonlocal count
        row = {**row, "key": keys[j]}
        done[keys[j]] = row
        append_row(path, row)
        count += cells_of[keys[j]]
        if progress is not None:
            progress(count, len(keys))

    execute(todo, work, finish, scheduler=scheduler, local_cluster=local_cluster,
            key=lambda j: f"etnav-cell-{keys[j]}")
    return [done[k] for k in keys]


def _links_cell(scenario: Scenario, cells: Sequence[tuple[Any, ...]], mb: float, j: int
                ) -> dict[str, Any]:
    """Row ``j`` of :func:`robustness_sweep` (a module-level function: it runs on Dask)."""
    trig, lo, d, net, _ = cells[j]
    s = scenario.run(trigger=trig, network=net).summary()
    return {"scenario": scenario.name, "trigger": trig.name, "params": _params(trig),
            "loss": lo, "delay": d, "mean_burst": mb, **{k: s[k] for k in _KEYS}}


def robustness_sweep(
    scenario: Scenario,
    *,
    losses: Sequence[float] = (0.0, 0.1, 0.2, 0.3),
    delays: Sequence[float] = (0.0, 0.05, 0.1, 0.2),
    mean_burst: float = 4.0,
    triggers: Sequence[SampledTrigger] | None = None,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
) -> Any:
    """Run ``scenario`` for every loss rate x delay, for each trigger.

    Parameters
    ----------
    scenario : Scenario
        The scenario; every network setting but the links' loss and delay is kept.
    losses : sequence of float
        Stationary loss rates in [0, 1) (bursty, both links).
    delays : sequence of float
        Fixed delays, s (>= 0), both links.
    mean_burst : float
        Mean burst length of the loss, ticks (>= 1).
    triggers : sequence of SampledTrigger, optional
        Default: the periodic controller at the scenario's rate and the scenario's trigger.
    out : path, optional
        JSON-lines file: rows are appended as cells finish; rows already there are reused
        when their ``key`` matches the cell's (see the module docstring).
    progress : callable, optional
        ``progress(done, total)`` after each cell.
    scheduler, local_cluster : optional
        Run the missing cells on Dask: a scheduler's address (``tcp://host:8786``) or a
        local cluster of that many worker processes (:func:`run_rows`); the same rows.

    Returns
    -------
    pandas.DataFrame
        One row per (trigger, loss, delay), in that order, with the fleet summary's
        numbers, the trigger's parameters (``params``) and the cell's ``key``.

    Raises
    ------
    ValidationError
        For any bad value of the grid, before any cell runs.
    """
    import pandas as pd

    # The whole grid is validated (and every cell's network built) before anything runs.
    ls = [float(check_real("losses", v, low=0.0, high=1.0, low_open=False, high_open=True))
          for v in losses]
    ds = [float(check_real("delays", v, low=0.0, low_open=False)) for v in delays]
    if not ls or not ds:
        raise ValidationError("losses/delays", (losses, delays), "non-empty sequences")
    mb = float(check_real("mean_burst", mean_burst, low=1.0, low_open=False))
    trigs = list(triggers) if triggers is not None else [scenario.periodic(), scenario.trigger]
    for j, t in enumerate(trigs):
        if not isinstance(t, SampledTrigger):
            raise ValidationError(f"triggers[{j}]", t, "an etnav SampledTrigger (periodic or "
                                  "event)")
    if not trigs:
        raise ValidationError("triggers", triggers, "a non-empty sequence")
    cells = []
    for trig in trigs:
        for lo in ls:
            for d in ds:
                net = _network(scenario.network, lo, d, mb)
                key = cell_key(scenario, trig, net, loss=lo, delay=d, mean_burst=mb)
                cells.append((trig, lo, d, net, key))
    rows = run_rows([c[4] for c in cells], functools.partial(_links_cell, scenario, cells, mb),
                    out, progress, scheduler=scheduler, local_cluster=local_cluster)
    return pd.DataFrame([{**r, "scenario": scenario.name} for r in rows])
