"""The sweep of Sections V and VI as a whole: :func:`sweep` (the front door) and
:class:`SweepResult`, assembled from the chunks in chunk order with the table of the
best parameters per condition, priority and controller."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._validate import check_choice
from ..errors import ValidationError
from .chunk import Tables
from .settings import SweepSettings
from .store import compute_chunks

__all__ = ["SweepResult", "assemble", "sweep"]


_BEST_COLS = ["condition", "d", "heading_deg", "priority", "controller", "k1", "k2_ratio",
              "eta_ratio", "k2", "eta", "alpha", "gamma", "status", "T", "s", "m_s", "m_d",
              "m_h", "updates", "tf", "score", "messages_saved"]


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Result of :func:`sweep`.

    Attributes
    ----------
    settings : SweepSettings
    runs : DataFrame
        The gain sweep (periodic controller), one row per (condition, gain set); see
        :func:`run_chunk`. Sorted by ``condition``, then ``run``.
    event_runs : DataFrame
        The event-trigger sweep, one row per (condition, priority, alpha, gamma).
    best : DataFrame
        One row per (condition, priority, controller in {"periodic", "et"}): the chosen
        parameters and their metrics; ``messages_saved = 1 - updates_et /
        updates_periodic`` on the same condition and priority (ET rows).
    stats : dict
        How the chunks were obtained (``computed``, ``reused``, ``chunks``).
    """

    settings: SweepSettings
    runs: pd.DataFrame
    event_runs: pd.DataFrame
    best: pd.DataFrame
    stats: dict[str, Any] = field(default_factory=dict)

    def to_pandas(self) -> pd.DataFrame:
        """The tidy gain-sweep table (one row per run)."""
        return self.runs

    def best_for(self, priority: str, controller: str = "periodic") -> pd.DataFrame:
        """The ``best`` rows of one priority and controller, one per condition."""
        check_choice("priority", priority, self.settings.priority_names)
        check_choice("controller", controller, ("periodic", "et"))
        b = self.best
        return b[(b.priority == priority) & (b.controller == controller)].reset_index(drop=True)


def assemble(settings: SweepSettings,
             chunks: Sequence[Tables],
             stats: dict[str, Any] | None = None) -> SweepResult:
    """Concatenate chunk tables (in chunk order) into a :class:`SweepResult`."""
    if len(chunks) != settings.n_conditions:
        raise ValidationError("chunks", len(chunks), f"{settings.n_conditions} chunk tables")
    runs = pd.concat([c[0] for c in chunks], ignore_index=True)
    events = pd.concat([c[1] for c in chunks], ignore_index=True)
    return SweepResult(settings, runs, events, _best_table(settings, runs, events),
                       dict(stats or {}))


def _best_table(s: SweepSettings, runs: pd.DataFrame, events: pd.DataFrame) -> pd.DataFrame:
    rows: list[dict[str, Any]] = []
    per_best = {p.name: runs[runs[f"best_{p.name}"]].set_index("condition")
                for p in s.priorities}
    ev_best = events[events["best"]].set_index(["condition", "priority"], drop=False)
    nan = float("nan")
    for c in range(s.n_conditions):
        d, h = s.condition(c)
        for p in s.priorities:
            base = {"condition": c, "d": d, "heading_deg": h, "priority": p.name}
            if c in per_best[p.name].index:
                r = per_best[p.name].loc[c]
                prow = {**base, "controller": "periodic",
                        **{k: r[k] for k in ("k1", "k2_ratio", "eta_ratio", "k2", "eta",
                                             "status", "T", "s", "m_s", "m_d", "m_h",
                                             "updates", "tf")},
                        "alpha": nan, "gamma": nan, "score": r[f"score_{p.name}"],
                        "messages_saved": 0.0}
            else:
                prow = {**base, "controller": "periodic", "status": "no_converged_candidate"}
            rows.append(prow)
            if (c, p.name) in ev_best.index:
                e = ev_best.loc[(c, p.name)]
                if isinstance(e, pd.DataFrame):
                    e = e.iloc[0]
                erow = {**base, "controller": "et",
                        **{k: e[k] for k in ("k1", "k2_ratio", "eta_ratio", "k2", "eta",
                                             "alpha", "gamma", "status", "T", "s", "m_s",
                                             "m_d", "m_h", "updates", "tf", "score")}}
                erow["messages_saved"] = 1.0 - float(e["updates"]) / float(prow["updates"])
            else:
                erow = {**base, "controller": "et", "status": "no_converged_candidate"}
            rows.append(erow)
    out = pd.DataFrame(rows, columns=_BEST_COLS)
    out["status"] = out["status"].astype(str)
    for col in ("updates",):
        out[col] = out[col].astype("Int64")
    for col in ("k1", "k2_ratio", "eta_ratio", "k2", "eta", "alpha", "gamma", "T", "s",
                "m_s", "m_d", "m_h", "tf", "score", "messages_saved"):
        out[col] = out[col].astype(np.float64)
    return out

# --- the front door -----------------------------------------------------------------------


def sweep(
    settings: SweepSettings | None = None,
    *,
    store: str | Path | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    progress: bool = False,
    **changes: Any,
) -> SweepResult:
    """Run the gain sweep and the event-trigger sweep of Sections V and VI.

    Parameters
    ----------
    settings : SweepSettings, optional
        Default: the paper's grid (:class:`SweepSettings` defaults).
    store : path, optional
        Folder in which chunks are stored as they finish (Parquet); a later call with
        the same settings and store reuses them and computes only what is missing.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``) to send chunks to.
    local_cluster : int, optional
        Start this many local Dask worker processes for the sweep.
    progress : bool
        Show a progress bar (only on a terminal).
    **changes
        Field changes applied to ``settings`` (``distances=[2.0]``, ...).

    Returns
    -------
    SweepResult
    """
    s = settings if settings is not None else SweepSettings()
    if not isinstance(s, SweepSettings):
        raise ValidationError("settings", s, "an etnav.SweepSettings")
    if changes:
        s = s.replace(**changes)
    chunks, stats = compute_chunks(s, store=store, scheduler=scheduler,
                                   local_cluster=local_cluster, progress=progress)
    return assemble(s, chunks, stats)
