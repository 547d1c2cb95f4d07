"""The reproduction pipeline: chunked sweeps stored as they finish, resume, Dask, and
the output folder of ``etnav reproduce``.

Chunk store
-----------
``<root>/chunks/<settings.key>/chunk-0007/{gains,event}.parquet``: one folder per chunk
(= condition, see :mod:`etnav.tuning`). A chunk is written into a temporary folder and
renamed into place (an atomic ``rename``), so after a killed process a chunk folder is
either complete or absent; each Parquet file also carries the settings key and the chunk
id in its metadata, checked (with the row count) on reuse, so a file damaged in any other
way (disk full, OS crash before the data reached the disk) is recomputed.
``manifest.json`` beside the chunks lists what is done (informational; the folders are
the truth). A run that is killed loses at most the chunks in flight.

Output folder
-------------
One ``etnav reproduce`` at a time writes into a folder: it holds ``<out>/.lock`` (the
writer's pid) while it runs; a second live process is refused with
:class:`FolderInUseError`, and a lock left by a dead process is taken over. The folder's
``settings.toml`` is the truth about what its outputs mean: without explicit settings a
rerun follows it (and says so through ``notify``); explicit settings that differ are
refused unless ``force=True``, which deletes the old outputs and replaces
``settings.toml`` (stored chunks of both settings are kept: their folder names are the
settings' keys). Every top-level output is written to a hidden temporary name and
renamed into place, and ``report.json`` -- deleted when a run starts -- is written last,
so it never stands beside a missing or partial output.

Executors
---------
In-process by default (the compiled engine already uses every core). With a Dask
scheduler address or a local cluster, one task per missing chunk is submitted
(``pure=True``, ``retries=2``: a worker that dies costs only its chunk's rerun) and each
result is written as it arrives. Chunks are pure functions of the settings and the chunk
id, so every executor gives the same bits.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .._atomic import atomic_path, atomic_write_text
from ..errors import ConfigError, EtnavError, ValidationError
from .settings import SweepResult, SweepSettings, assemble, pareto_table, run_chunk, tradeoff

__all__ = ["ChunkStore", "FolderInUseError", "ReproduceReport", "compute_chunks",
           "reproduce"]

Tables = tuple[pd.DataFrame, pd.DataFrame]
_PARTS = ("gains", "event")

#: Every top-level output :func:`reproduce` may write (``report.json`` apart).
OUTPUTS = ("runs.parquet", "event_runs.parquet", "best.parquet", "best.csv", "table1.csv",
           "table1.md", "table1_comparison.csv", "pareto.csv", "tradeoff.csv",
           "figure1.png", "figure1.svg", "pareto.png", "pareto.svg")


class FolderInUseError(EtnavError, RuntimeError):
    """Another live process is writing into the output folder (it holds the lock)."""


class ChunkStore:
    """Chunks of one settings key under ``root/chunks/<key>/``.

    Parameters
    ----------
    root : path
        Output folder (created if needed).
    settings : SweepSettings
        Determines the key (folder name) and the expected row counts.
    """

    def __init__(self, root: str | Path, settings: SweepSettings) -> None:
        self.settings = settings
        self.key = settings.key
        self.dir = Path(root) / "chunks" / self.key
        self.dir.mkdir(parents=True, exist_ok=True)
        self._clean_stale_tmp()

    def path(self, chunk: int) -> Path:
        """Folder of chunk ``chunk``."""
        return self.dir / f"chunk-{chunk:04d}"

    def _clean_stale_tmp(self) -> None:
        for p in self.dir.glob(".tmp-*"):
            try:
                pid = int(p.name.split("-")[2])
            except (IndexError, ValueError):
                pid = -1
            if pid != os.getpid() and not _alive(pid):
                shutil.rmtree(p, ignore_errors=True)

    def valid(self, chunk: int) -> bool:
        """Whether chunk ``chunk`` is stored completely for these settings."""
        folder = self.path(chunk)
        try:
            for part in _PARTS:
                meta = pq.read_metadata(folder / f"{part}.parquet").metadata or {}
                if meta.get(b"etnav.key") != self.key.encode() or meta.get(
                    b"etnav.chunk"
                ) != str(chunk).encode():
                    return False
            nrows = pq.read_metadata(folder / "gains.parquet").num_rows
        except (OSError, pa.ArrowException):
            return False
        return bool(nrows == self.settings.n_gains)

    def missing(self) -> list[int]:
        """Chunk ids not validly stored, in order."""
        return [c for c in range(self.settings.n_conditions) if not self.valid(c)]

    def write(self, chunk: int, tables: Tables) -> None:
        """Store chunk ``chunk`` atomically (temporary folder + rename)."""
        final = self.path(chunk)
        tmp = self.dir / f".tmp-{chunk:04d}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        meta = {b"etnav.key": self.key.encode(), b"etnav.chunk": str(chunk).encode()}
        for part, df in zip(_PARTS, tables, strict=True):
            table = pa.Table.from_pandas(df, preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
            pq.write_table(table, tmp / f"{part}.parquet")
        if final.exists():  # an invalid leftover (e.g. other settings): replace it
            shutil.rmtree(final)
        try:
            os.rename(tmp, final)
        except OSError:  # another writer finished it first
            shutil.rmtree(tmp, ignore_errors=True)
            if not self.valid(chunk):
                raise

    def read(self, chunk: int) -> Tables:
        """The two tables of a stored chunk."""
        folder = self.path(chunk)
        g, e = (pq.read_table(folder / f"{p}.parquet").to_pandas() for p in _PARTS)
        return g, e

    def write_manifest(self, done: list[int], computed: list[int]) -> None:
        """Record which chunks are done (atomic write)."""
        data = {"key": self.key, "n_chunks": self.settings.n_conditions,
                "done": sorted(done), "computed_this_run": sorted(computed),
                "settings": self.settings.to_dict()}
        atomic_write_text(self.dir / "manifest.json", json.dumps(data, indent=1))


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _check_executor(scheduler: str | None, local_cluster: int | None) -> None:
    if scheduler is not None and local_cluster is not None:
        raise ValidationError("scheduler", scheduler, "not together with local_cluster")
    if local_cluster is not None and (isinstance(local_cluster, bool) or not isinstance(
            local_cluster, int) or local_cluster < 1):
        raise ValidationError("local_cluster", local_cluster, "an integer >= 1")
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise ValidationError("scheduler", scheduler, "an address like tcp://host:8786")


def _lock_pid(lock: Path) -> int | None:
    """The pid in a lock file; ``None`` if there is no lock, -1 if it is unreadable."""
    try:
        return int(lock.read_text().strip())
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return -1


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[Path]:
    """Hold ``folder/.lock`` (created exclusively, holding our pid) for the block."""
    lock = folder / ".lock"
    me = os.getpid()
    for _ in range(10):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            pid = _lock_pid(lock)
            if pid is None:  # released meanwhile
                continue
            if pid == -1:
                # being written by its owner (microseconds) or left torn by a dead one
                with contextlib.suppress(FileNotFoundError):
                    if time.time() - lock.stat().st_mtime < 10.0:
                        time.sleep(0.1)
                        continue
            elif pid == me or _alive(pid):
                raise FolderInUseError(
                    f"{folder} is in use by another etnav reproduce (pid {pid}, lock file "
                    f"{lock}); wait for it to finish or use another --out (delete the lock "
                    "file only if no such process is running)") from None
            # a dead owner's lock: take it over unless someone else did meanwhile
            if _lock_pid(lock) == pid:
                with contextlib.suppress(FileNotFoundError):
                    lock.unlink()
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{me}\n")
        break
    else:
        raise FolderInUseError(f"{folder}: could not take the lock file {lock}; retry")
    try:
        yield lock
    finally:
        if _lock_pid(lock) == me:
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()


def _differences(a: SweepSettings, b: SweepSettings) -> list[str]:
    """Names (``table.key``) of the settings that differ between ``a`` and ``b``."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for t in sorted(set(da) | set(db)):
        ta, tb = da.get(t, {}), db.get(t, {})
        out += [f"{t}.{k}" for k in sorted(set(ta) | set(tb)) if ta.get(k) != tb.get(k)]
    return out


@contextlib.contextmanager
def _progress(enabled: bool, total: int, text: str) -> Iterator[Callable[[], None]]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    show = enabled and sys.stderr.isatty()
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), disable=not show, transient=False) as bar:
        task = bar.add_task(text, total=total)
        yield lambda: bar.advance(task)


@contextlib.contextmanager
def _dask_client(scheduler: str | None, local_cluster: int | None) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
    else:
        with LocalCluster(n_workers=local_cluster, processes=True, threads_per_worker=1,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            yield client


def compute_chunks(
    settings: SweepSettings,
    *,
    store: str | Path | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    progress: bool = False,
) -> tuple[list[Tables], dict[str, Any]]:
    """Every chunk's tables, in chunk order: read from ``store`` where present, computed
    (in-process or on Dask) and stored where missing.

    Returns ``(tables, stats)`` with ``stats = {"chunks", "computed", "reused",
    "computed_ids", "executor"}``.
    """
    _check_executor(scheduler, local_cluster)
    n = settings.n_conditions
    cs = ChunkStore(store, settings) if store is not None else None
    todo = cs.missing() if cs is not None else list(range(n))
    results: dict[int, Tables] = {}
    computed: list[int] = []
    todo_set = set(todo)
    done = [c for c in range(n) if c not in todo_set]

    def finish(c: int, tables: Tables) -> None:
        if cs is not None:
            cs.write(c, tables)
            done.append(c)
            computed.append(c)
            cs.write_manifest(done, computed)
        else:
            computed.append(c)
        results[c] = tables

    executor = "local"
    with _progress(progress, n, "sweep chunks") as advance:
        for _ in done:
            advance()
        if todo and (scheduler is not None or local_cluster is not None):
            from distributed import as_completed

            executor = scheduler or f"local-cluster[{local_cluster}]"
            with _dask_client(scheduler, local_cluster) as client:
                futs = {client.submit(run_chunk, settings, c, pure=True, retries=2,
                                      key=f"etnav-chunk-{settings.key}-{c}"): c for c in todo}
                for fut in as_completed(futs):
                    finish(futs[fut], fut.result())
                    fut.release()
                    advance()
        else:
            for c in todo:
                finish(c, run_chunk(settings, c))
                advance()
    if cs is not None:
        for c in range(n):
            if c not in results:
                results[c] = cs.read(c)
    stats = {"chunks": n, "computed": len(computed), "reused": n - len(computed),
             "computed_ids": sorted(computed), "executor": executor}
    return [results[c] for c in range(n)], stats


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
        raise ValidationError("settings", settings, "an etnav.tuning.SweepSettings")
    _check_executor(scheduler, local_cluster)
    o = Path(out)
    if o.exists() and not o.is_dir():
        raise ValidationError("out", str(o), "a folder (this is a file)")
    o.mkdir(parents=True, exist_ok=True)
    with _folder_lock(o):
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
        files[name] = o / fn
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

        for name, fig in (("figure1", fg.figure1(res)), ("pareto", fg.pareto_figure(par))):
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
