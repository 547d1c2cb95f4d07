"""``etnav compare``: every (law, trigger) pair tuned the same way, in one folder.

Each pair (:mod:`etnav.study.compare_run`) is tuned per condition and priority by the
score (11) with the communication weight over its grid (Section V's machinery), then
run with its tuned parameters on seeded held-out poses; the tables compare the methods
(:mod:`etnav.study.compare_tables`). One chunk = one pair, stored as it finishes under
``<out>/chunks/<key>/`` (:mod:`etnav.study.store`), so an interrupted run resumes; the
key covers the settings and the pairs that run. The folder follows the rules of
``etnav reproduce`` (one writer, ``settings.toml`` is the truth, ``--force`` to replace,
``report.json`` last).

Output folder
-------------
``settings.toml``, ``compare.csv`` (the tuned choices), ``heldout.csv``, ``pareto.csv``,
``runs.parquet`` (every run of every grid), ``summary.md``, ``pareto.png/.svg``,
``trajectories.png/.svg``, ``report.json``, ``chunks/``; with a ``[fleet]`` table also
``fleet.csv`` (:mod:`etnav.study.compare_fleet`: every pair's deployed point on the
fleet scenario, per cell of the avoidance and density axes) and its table in
``summary.md``.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._atomic import atomic_path, atomic_write_text
from .._folder import folder_lock, out_path
from ..errors import ConfigError, ValidationError
from . import compare_tables as ct
from .compare_run import ComparePlan, path_conditions, plan_compare
from .compare_settings import CompareSettings
from .store import check_executor, compute_chunks

__all__ = ["OUTPUTS", "CompareReport", "compare"]

#: Every top-level output :func:`compare` may write (``report.json`` apart).
OUTPUTS = ("compare.csv", "heldout.csv", "pareto.csv", "runs.parquet", "summary.md", "fleet.csv",
           "pareto.png", "pareto.svg", "trajectories.png", "trajectories.svg")

@dataclass(frozen=True)
class CompareReport:
    """What :func:`compare` wrote: ``out``, ``files`` (name -> path), ``stats``, the
    tables (``tuned``, ``heldout``, ``summary``; ``fleet``, empty without a
    ``[fleet]`` table) and ``notes`` (pairs not compared)."""

    out: Path
    files: dict[str, Path]
    stats: dict[str, Any]
    tuned: pd.DataFrame = field(repr=False)
    heldout: pd.DataFrame = field(repr=False)
    summary: pd.DataFrame = field(repr=False)
    notes: tuple[str, ...] = ()
    fleet: pd.DataFrame = field(default_factory=pd.DataFrame, repr=False)


def compare(
    out: str | Path = "etnav-compare",
    settings: CompareSettings | None = None,
    *,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    progress: bool = False,
    figures: bool = True,
    force: bool = False,
    notify: Callable[[str], None] | None = None,
) -> CompareReport:
    """Tune every (law, trigger) pair and compare them; write the folder ``out``.

    Parameters
    ----------
    out : path
        Output folder (created if needed).
    settings : CompareSettings, optional
        ``None``: the folder's ``settings.toml`` if there is one (a resume), else the
        defaults. Settings that differ from the folder's are refused unless ``force``.
    scheduler, local_cluster, progress
        As for :func:`etnav.reproduce` (one Dask task per pair).
    figures : bool, default True
        Write ``pareto`` and ``trajectories`` (PNG and SVG).
    force : bool, default False
        Replace the folder's settings (its old outputs are deleted; chunks are kept).
    notify : callable, optional
        ``notify(message)``: which settings are used, which pairs are skipped.
    """
    t0 = time.perf_counter()
    if isinstance(out, str) and not out.strip():
        raise ValidationError("out", out, "a folder path (not empty)")
    if settings is not None and not isinstance(settings, CompareSettings):
        raise ValidationError("settings", settings, "an etnav CompareSettings")
    check_executor(scheduler, local_cluster)
    o = Path(out)
    if o.exists() and not o.is_dir():
        raise ValidationError("out", str(o), "a folder (this is a file)")
    o.mkdir(parents=True, exist_ok=True)
    with folder_lock(o, "compare"):
        saved = o / "settings.toml"
        folder_s: CompareSettings | None = None
        if saved.exists():
            try:
                folder_s = CompareSettings.from_toml(saved)
            except ConfigError:
                if not force:
                    raise
        if settings is None:
            s = folder_s if folder_s is not None else CompareSettings()
            if folder_s is not None and notify is not None:
                notify(f"using the settings saved in {saved}")
        else:
            s = settings
            if folder_s is not None and folder_s != s and not force:
                raise ValidationError(
                    "settings", "the given settings",
                    f"the settings of {saved}: use another --out, or --force to replace "
                    "that folder's results")
        if s.fleet is not None:
            try:  # before anything is written: the scenario and its robots
                s.fleet.load()
            except ValidationError as exc:  # a malformed scenario file names its own field
                if isinstance(exc, ConfigError) and exc.field != "scenario":
                    raise
                raise ValidationError(f"[fleet].{exc.field}", exc.value, exc.allowed) from None
        with contextlib.suppress(FileNotFoundError):
            (o / "report.json").unlink()
        if saved.exists() and folder_s != s:
            for name in OUTPUTS:
                with contextlib.suppress(FileNotFoundError):
                    (o / name).unlink()
        with atomic_path(saved) as tmp:
            s.to_toml(tmp)
        plan = plan_compare(s)
        if notify is not None:
            for n in plan.notes:
                notify(n)
        return _run(o, plan, t0, scheduler=scheduler, local_cluster=local_cluster,
                    progress=progress, figures=figures)


def _run(o: Path, plan: ComparePlan, t0: float, *, scheduler: str | None,
         local_cluster: int | None, progress: bool, figures: bool) -> CompareReport:
    s = plan.settings
    chunks: list[tuple[pd.DataFrame, ...]]
    if plan.pairs:
        got, stats = compute_chunks(plan, store=o, scheduler=scheduler,
                                    local_cluster=local_cluster, progress=progress)
        chunks = list(got)
    else:
        chunks, stats = [], {"chunks": 0, "computed": 0, "reused": 0, "computed_ids": [],
                             "executor": "local"}
    t_runs = time.perf_counter()
    pairs = [plan.pair_names(c) for c in range(len(plan.pairs))]
    empty = pd.DataFrame(columns=["law", "trigger", "priority", "condition", "pose", "status",
                                  "m_s", "m_d", "m_h", "tf", "law_point", "trigger_point",
                                  "d", "heading_deg"])
    runs = pd.concat([c[0] for c in chunks], ignore_index=True) if chunks else empty
    held = pd.concat([c[1] for c in chunks], ignore_index=True) if chunks else empty
    paths = pd.concat([c[2] for c in chunks], ignore_index=True) if chunks else empty
    fleet = (pd.concat([c[3] for c in chunks], ignore_index=True)
             if chunks and s.fleet is not None else pd.DataFrame())
    if len(fleet):  # the pair and its parameters first (pairs differ in parameters)
        lead = ["law", "trigger", "priority", "law_point", "trigger_point"]
        params = [c for c in fleet.columns if c.startswith(("law_", "trigger_"))
                  and c not in lead]
        fleet = fleet[[*lead, *params, *(c for c in fleet.columns
                                         if c not in lead and c not in params)]]
    tuned = ct.tuned_table(s, runs, pairs) if chunks else empty
    held = ct.heldout_table(s, held) if chunks else empty
    motion = ct.motion_scores(s, runs) if chunks else empty
    par = ct.pareto_table(s, motion) if chunks else empty
    summary = ct.summary_frame(s, tuned, held, motion) if chunks else pd.DataFrame()
    files: dict[str, Path] = {"settings": o / "settings.toml"}

    @contextlib.contextmanager
    def put(name: str) -> Iterator[Path]:
        files[name] = out_path(o, name)
        with atomic_path(files[name]) as tmp:
            yield tmp

    with put("compare.csv") as p:
        tuned.to_csv(p, index=False)
    with put("heldout.csv") as p:
        held.to_csv(p, index=False)
    with put("pareto.csv") as p:
        par.to_csv(p, index=False)
    with put("runs.parquet") as p:
        runs.to_parquet(p, index=False)
    if s.fleet is not None:
        with put("fleet.csv") as p:
            fleet.to_csv(p, index=False)
    with put("summary.md") as p:
        p.write_text(ct.summary_md(s, summary, plan.notes, fleet) if len(summary) else
                     "# etnav compare: summary\n\nNo pair could run.\n\n"
                     + "".join(f"- {n}\n" for n in plan.notes))
    t_tables = time.perf_counter()
    if figures and chunks:
        _figures(s, tuned, motion, par, paths, put)
    t_end = time.perf_counter()
    stats = {**stats, "key": plan.key, "pairs": [list(p) for p in pairs],
             "notes": list(plan.notes), "runs_s": t_runs - t0,
             "tables_s": t_tables - t_runs, "figures_s": t_end - t_tables,
             "total_s": t_end - t0}
    atomic_write_text(o / "report.json", json.dumps(
        {"stats": stats, "files": {k: v.name for k, v in files.items()}}, indent=1))
    files["report.json"] = o / "report.json"
    return CompareReport(o, files, stats, tuned, held, summary, plan.notes, fleet)


def tuned_paths(s: CompareSettings, paths: pd.DataFrame
                ) -> dict[str, dict[tuple[str, str], np.ndarray]]:
    """Condition label -> ``{(law, trigger): states (k, 3)}`` from the chunks' paths."""
    out: dict[str, dict[tuple[str, str], np.ndarray]] = {}
    for c in path_conditions(s):
        d, h = s.condition(c)
        sel = paths[paths.condition == c]
        out[f"d = {d:g} m, heading {h:g}°"] = {
            (lw, tr): g.sort_values("tick")[["x", "y", "theta"]].to_numpy()
            for (lw, tr), g in sel.groupby(["law", "trigger"], sort=False)}
    return out


def _figures(s: CompareSettings, tuned: pd.DataFrame, motion: pd.DataFrame,
             par: pd.DataFrame, paths: pd.DataFrame, put: Any) -> None:
    from ..plots import compare as fg

    keys = ["law", "trigger", "priority", "condition", "law_point", "trigger_point"]
    chosen = tuned[tuned.status == "converged"][keys].astype(
        {"law_point": np.int32, "trigger_point": np.int32, "condition": np.int32})
    tm = motion.astype({"law_point": np.int32, "trigger_point": np.int32,
                        "condition": np.int32}).merge(chosen, on=keys)
    means = (tm.groupby(["priority", "d", "law", "trigger"], sort=False)
             .agg(motion_score=("motion_score", "mean"), tf=("tf", "mean")).reset_index())
    for name, fig in (("pareto", fg.pareto_figure(par, means)),
                      ("trajectories", fg.trajectory_figure(
                          tuned_paths(s, paths), priority=s.priorities[0].name))):
        for ext in ("png", "svg"):
            with put(f"{name}.{ext}") as p:
                fig.savefig(p, dpi=110, format=ext,
                            metadata={"Date": None} if ext == "svg" else {"Software": None})
            fig.set_layout_engine("none")
