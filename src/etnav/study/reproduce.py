"""The output folder of ``etnav reproduce``: Sections V-VI in one folder, resumable.

The sweep's chunks are stored under ``<out>/chunks/`` (:mod:`etnav.study.store`), so a
rerun computes only what is missing.

Output folder
-------------
One etnav command at a time writes into a folder: it holds ``<out>/.lock`` (the
writer's pid and command, :func:`etnav._folder.folder_lock`) while it runs; a second live
process is refused with :class:`FolderInUseError`, and a lock left by a dead process is
taken over. The folder's
``settings.toml`` is the truth about what its outputs mean: without explicit settings a
rerun follows it (and says so through ``notify``); explicit settings that differ are
refused unless ``force=True``, which deletes the old outputs and replaces
``settings.toml`` (stored chunks of both settings are kept: their folder names are the
settings' keys). Every top-level output is written to a hidden temporary name and
renamed into place, and ``report.json`` -- deleted when a run starts -- is written last,
so it never stands beside a missing or partial output.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._atomic import atomic_path, atomic_write_text
from .._folder import FolderInUseError, folder_lock, out_path
from ..errors import ConfigError, ValidationError
from .analysis import pareto_table, tradeoff
from .settings import SweepSettings
from .store import check_executor, compute_chunks
from .sweep import SweepResult, assemble

__all__ = ["OUTPUTS", "FolderInUseError", "ReproduceReport", "reproduce"]

#: Every top-level output :func:`reproduce` may write (``report.json`` apart).
OUTPUTS = ("runs.parquet", "event_runs.parquet", "best.parquet", "best.csv", "table1.csv",
           "table1.md", "table1_comparison.csv", "pareto.csv", "tradeoff.csv",
           "figure1.png", "figure1.svg", "pareto.png", "pareto.svg")


def _differences(a: SweepSettings, b: SweepSettings) -> list[str]:
    """Names (``table.key``) of the settings that differ between ``a`` and ``b``."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for t in sorted(set(da) | set(db)):
        ta, tb = da.get(t, {}), db.get(t, {})
        out += [f"{t}.{k}" for k in sorted(set(ta) | set(tb)) if ta.get(k) != tb.get(k)]
    return out


# --- the output folder --------------------------------------------------------------------


@dataclass(frozen=True)
class ReproduceReport:
    """What :func:`reproduce` wrote and how long it took.

    Attributes
    ----------
    out : Path
        The output folder.
    files : dict
        Output name -> path.
    stats : dict
        Chunk statistics (see :func:`compute_chunks`) and timings, s.
    result : SweepResult
    """

    out: Path
    files: dict[str, Path]
    stats: dict[str, Any]
    result: SweepResult = field(repr=False)


def reproduce(
    out: str | Path = "etnav-reproduce",
    settings: SweepSettings | None = None,
    *,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    progress: bool = False,
    figures: bool = True,
    force: bool = False,
    notify: Callable[[str], None] | None = None,
) -> ReproduceReport:
    """Run Sections V-VI and write the paper's outputs into ``out``.

    Files (see ``docs/reproduce.md``): ``settings.toml``, ``runs.parquet``,
    ``event_runs.parquet``, ``best.parquet``, ``best.csv``, ``table1.csv``, ``table1.md``,
    ``table1_comparison.csv``, ``tradeoff.csv``, ``pareto.csv``, ``figure1.png/.svg``,
    ``pareto.png/.svg``, ``report.json`` (written last), and the chunk store ``chunks/``.
    Re-running with the same settings reuses the stored chunks.

    Parameters
    ----------
    out : path
        Output folder (created if needed; not an empty string).
    settings : SweepSettings, optional
        ``None``: the settings saved in ``out/settings.toml`` if there are any (a resume;
        ``notify`` is told), else the defaults. Settings that differ from the folder's are
        refused (:class:`~etnav.errors.ValidationError`) unless ``force``.
    scheduler, local_cluster, progress
        See :func:`compute_chunks`.
    figures : bool, default True
        Write Figure 1 and the Pareto figure.
    force : bool, default False
        Replace the folder's settings with ``settings``: the old outputs are deleted
        before the run (stored chunks are kept, under their own settings key).
    notify : callable, optional
        ``notify(message)`` for what the user should know (e.g. which settings are used).

    Raises
    ------
    FolderInUseError
        Another live process is writing into ``out``.
    """
    t0 = time.perf_counter()
    if isinstance(out, str) and not out.strip():
        raise ValidationError("out", out, "a folder path (not empty)")
    if settings is not None and not isinstance(settings, SweepSettings):
        raise ValidationError("settings", settings, "an etnav.SweepSettings")
    check_executor(scheduler, local_cluster)
    o = Path(out)
    if o.exists() and not o.is_dir():
        raise ValidationError("out", str(o), "a folder (this is a file)")
    o.mkdir(parents=True, exist_ok=True)
    with folder_lock(o, "reproduce"):
        saved = o / "settings.toml"
        folder_s: SweepSettings | None = None
        if saved.exists():
            try:
                folder_s = SweepSettings.from_toml(saved)
            except ConfigError:
                if not force:
                    raise
        if settings is None:
            s = folder_s if folder_s is not None else SweepSettings()
            if folder_s is not None and notify is not None:
                notify(f"using the settings saved in {saved} (key {s.key})")
        else:
            s = settings
            if folder_s is not None and folder_s != s and not force:
                diff = ", ".join(_differences(folder_s, s)) or "the key"
                raise ValidationError(
                    "settings", f"key {s.key}",
                    f"the settings of {saved} (key {folder_s.key}; they differ in {diff}): "
                    "use another --out, or --force to replace that folder's results")
        # report.json goes first: while outputs are being (re)written none claims success
        with contextlib.suppress(FileNotFoundError):
            (o / "report.json").unlink()
        if saved.exists() and folder_s != s:  # force: no output of other settings survives
            for name in OUTPUTS:
                with contextlib.suppress(FileNotFoundError):
                    (o / name).unlink()
        with atomic_path(saved) as tmp:
            s.to_toml(tmp)
        return _run(o, s, t0, scheduler=scheduler, local_cluster=local_cluster,
                    progress=progress, figures=figures)


def _run(o: Path, s: SweepSettings, t0: float, *, scheduler: str | None,
         local_cluster: int | None, progress: bool, figures: bool) -> ReproduceReport:
    from . import table1 as t1

    chunks, stats = compute_chunks(s, store=o, scheduler=scheduler,
                                   local_cluster=local_cluster, progress=progress)
    t_sweep = time.perf_counter()
    res = assemble(s, chunks, stats)
    files: dict[str, Path] = {"settings": o / "settings.toml"}

    @contextlib.contextmanager
    def put(name: str, fn: str) -> Iterator[Path]:
        # every output under a temporary name, renamed into place when complete
        files[name] = out_path(o, fn)
        with atomic_path(files[name]) as tmp:
            yield tmp

    with put("runs", "runs.parquet") as p:
        res.runs.to_parquet(p, index=False)
    with put("event_runs", "event_runs.parquet") as p:
        res.event_runs.to_parquet(p, index=False)
    with put("best", "best.parquet") as p:
        res.best.to_parquet(p, index=False)
    with put("best_csv", "best.csv") as p:
        res.best.to_csv(p, index=False)
    ours = t1.table1(res)
    cmp = t1.compare(ours, t1.paper_table1()) if t1.comparable(res) else None
    with put("table1_csv", "table1.csv") as p:
        t1.write_csv(ours, p)
    with put("table1_md", "table1.md") as p:
        p.write_text(t1.to_markdown(ours, cmp))
    if cmp is not None:
        with put("table1_comparison", "table1_comparison.csv") as p:
            cmp.to_csv(p, index=False)
    par = pareto_table(res)
    with put("pareto_csv", "pareto.csv") as p:
        par.to_csv(p, index=False)
    trade = tradeoff(res)
    with put("tradeoff", "tradeoff.csv") as p:
        trade.to_csv(p, index=False)
    t_tables = time.perf_counter()
    if figures:
        from ..plots import paper as fg

        for name, fig in (("figure1", fg.figure1(res)), ("pareto", fg.pareto_figure(
                par, rate_hz=res.settings.rate_hz))):
            for ext in ("png", "svg"):
                # the temporary name has no suffix: the format is given explicitly
                with put(f"{name}_{ext}", f"{name}.{ext}") as p:
                    fig.savefig(p, dpi=120, format=ext, metadata=_fig_meta(ext))
                fig.set_layout_engine("none")  # keep the layout of the first save
    t_end = time.perf_counter()
    stats = {**stats, "key": s.key, "sweep_s": t_sweep - t0,
             "tables_s": t_tables - t_sweep, "figures_s": t_end - t_tables,
             "total_s": t_end - t0}
    report = {"stats": stats, "files": {k: v.name for k, v in files.items()}}
    # last: report.json exists only beside complete outputs
    atomic_write_text(o / "report.json", json.dumps(report, indent=1))
    files["report"] = o / "report.json"
    return ReproduceReport(out=o, files=files, stats=stats, result=res)


def _fig_meta(ext: str) -> dict[str, Any]:
    # No creation dates: the same results give the same figure files.
    if ext == "svg":
        return {"Date": None}
    return {"Software": None}
