"""Chunks stored as they finish, and the executors that compute the missing ones.

Chunk store
-----------
``<root>/chunks/<settings.key>/chunk-0007/{gains,event}.parquet``: one folder per chunk
(= condition, see :mod:`etnav.study.settings`). A chunk is written into a temporary
folder and renamed into place (an atomic ``rename``), so after a killed process a chunk
folder is either complete or absent; each Parquet file also carries the settings key and
the chunk id in its metadata, checked (with the row count) on reuse, so a file damaged
in any other way (disk full, OS crash before the data reached the disk) is recomputed.
``manifest.json`` beside the chunks lists what is done (informational; the folders are
the truth). A run that is killed loses at most the chunks in flight.

Other studies
-------------
A settings object with a ``chunk_plan()`` method (:class:`ChunkPlan`: the number of
chunks, the part names, the chunk function and the expected row count of the first part)
is stored and computed the same way (``etnav compare``, :mod:`etnav.study.compare_run`);
:class:`SweepSettings` has the plan of the sweep above.

Executors
---------
In-process by default (the compiled engine already uses every core). With a Dask
scheduler address or a local cluster, one task per missing chunk is submitted
(``pure=True``, ``retries=2``: a worker that dies costs only its chunk's rerun) and each
result is written as it arrives. Chunks are pure functions of the settings and the chunk
id, so every executor gives the same bits. :func:`execute` is that executor for any
list of tasks: the robustness studies run their cells through it
(:func:`etnav.study.robustness.run_rows`).
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import shutil
import signal
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import pyarrow as pa
import pyarrow.parquet as pq

from .._atomic import atomic_write_text
from .._folder import pid_alive
from .._progress import on_terminal, progress_bar
from ..errors import ValidationError
from .chunk import Tables, run_chunk
from .settings import SweepSettings

T = TypeVar("T")
R = TypeVar("R")

__all__ = ["ChunkPlan", "ChunkStore", "check_executor", "compute_chunks", "pid_alive",
           "plan_of"]

_PARTS = ("gains", "event")


@dataclass(frozen=True)
class ChunkPlan:
    """How a study is cut into chunks.

    Attributes
    ----------
    n_chunks : int
        Number of chunks (ids ``0 .. n_chunks - 1``).
    parts : tuple of str
        Names of the tables of one chunk (one Parquet file each).
    run : callable
        ``run(settings, chunk) -> tuple of DataFrames`` (one per part); a module-level
        function (it is sent to Dask workers), pure in its arguments.
    rows : callable
        ``rows(chunk)``: the row count the first part must have (checked on reuse).
    label : str
        Name of the progress bar.
    """

    n_chunks: int
    parts: tuple[str, ...]
    run: Callable[[Any, int], tuple[Any, ...]]
    rows: Callable[[int], int]
    label: str = "sweep chunks"


def plan_of(settings: Any) -> ChunkPlan:
    """The :class:`ChunkPlan` of ``settings``: its own ``chunk_plan()``, or the sweep's
    for :class:`SweepSettings`."""
    plan = getattr(settings, "chunk_plan", None)
    if plan is not None:
        return plan()  # type: ignore[no-any-return]
    n_gains = settings.n_gains
    return ChunkPlan(settings.n_conditions, _PARTS, run_chunk, lambda c: n_gains)


class ChunkStore:
    """Chunks of one settings key under ``root/chunks/<key>/``.

    Parameters
    ----------
    root : path
        Output folder (created if needed).
    settings : SweepSettings
        Determines the key (folder name) and the expected row counts.
    """

    def __init__(self, root: str | Path, settings: SweepSettings | Any) -> None:
        self.settings = settings
        self.plan = plan_of(settings)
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
            if pid != os.getpid() and not pid_alive(pid):
                shutil.rmtree(p, ignore_errors=True)

    def valid(self, chunk: int) -> bool:
        """Whether chunk ``chunk`` is stored completely for these settings."""
        folder = self.path(chunk)
        try:
            for part in self.plan.parts:
                meta = pq.read_metadata(folder / f"{part}.parquet").metadata or {}
                if meta.get(b"etnav.key") != self.key.encode() or meta.get(
                    b"etnav.chunk"
                ) != str(chunk).encode():
                    return False
            nrows = pq.read_metadata(folder / f"{self.plan.parts[0]}.parquet").num_rows
        except (OSError, pa.ArrowException):
            return False
        return bool(nrows == self.plan.rows(chunk))

    def missing(self) -> list[int]:
        """Chunk ids not validly stored, in order."""
        return [c for c in range(self.plan.n_chunks) if not self.valid(c)]

    def write(self, chunk: int, tables: Tables) -> None:
        """Store chunk ``chunk`` atomically (temporary folder + rename)."""
        final = self.path(chunk)
        tmp = self.dir / f".tmp-{chunk:04d}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        meta = {b"etnav.key": self.key.encode(), b"etnav.chunk": str(chunk).encode()}
        for part, df in zip(self.plan.parts, tables, strict=True):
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
        """The tables of a stored chunk (two for the sweep)."""
        folder = self.path(chunk)
        return tuple(pq.read_table(folder / f"{p}.parquet").to_pandas()  # type: ignore[return-value]
                     for p in self.plan.parts)

    def write_manifest(self, done: list[int], computed: list[int]) -> None:
        """Record which chunks are done (atomic write)."""
        data = {"key": self.key, "n_chunks": self.plan.n_chunks,
                "done": sorted(done), "computed_this_run": sorted(computed),
                "settings": self.settings.to_dict()}
        atomic_write_text(self.dir / "manifest.json", json.dumps(data, indent=1))


def check_executor(scheduler: str | None, local_cluster: int | None) -> None:
    if scheduler is not None and local_cluster is not None:
        raise ValidationError("scheduler", scheduler, "not together with local_cluster")
    if local_cluster is not None and (isinstance(local_cluster, bool) or not isinstance(
            local_cluster, int) or local_cluster < 1):
        raise ValidationError("local_cluster", local_cluster, "an integer >= 1")
    if scheduler is not None and (not isinstance(scheduler, str) or "://" not in scheduler):
        raise ValidationError("scheduler", scheduler, "an address like tcp://host:8786")

@contextlib.contextmanager
def _dask_client(scheduler: str | None, local_cluster: int | None) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
    else:
        # the workers start with Ctrl-C ignored (an ignored signal stays ignored in a new
        # process): the client's interrupt stops them, without a traceback from each
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            cluster = LocalCluster(n_workers=local_cluster, processes=True,
                                   threads_per_worker=1, dashboard_address=None)
        finally:
            if main:
                signal.signal(signal.SIGINT, old)
        with cluster, Client(cluster) as client:
            yield client


def execute(todo: Sequence[T], work: Callable[[T], R], finish: Callable[[T, R], None], *,
            scheduler: str | None = None, local_cluster: int | None = None,
            key: Callable[[T], str] = str) -> str:
    """Compute ``work(t)`` for every task ``t`` of ``todo`` and hand each result to
    ``finish(t, result)`` in this process as it arrives: in-process, in order, or on Dask
    (``scheduler``: an address; ``local_cluster``: that many worker processes), one task
    each (``pure=True``, ``retries=2``; a worker that dies costs only its task's rerun),
    in the order they finish. ``work`` must pickle (a module-level function or a
    ``functools.partial`` of one). Returns the executor's name: ``"local"``, the address
    or ``"local-cluster[N]"``."""
    check_executor(scheduler, local_cluster)
    if not todo or (scheduler is None and local_cluster is None):
        for t in todo:
            finish(t, work(t))
        return "local"
    from distributed import as_completed

    with _dask_client(scheduler, local_cluster) as client:
        futs = {client.submit(work, t, pure=True, retries=2, key=key(t)): t for t in todo}
        for fut in as_completed(futs):
            finish(futs[fut], fut.result())
            fut.release()
    return scheduler or f"local-cluster[{local_cluster}]"


def compute_chunks(
    settings: SweepSettings | Any,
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
    check_executor(scheduler, local_cluster)
    plan = plan_of(settings)
    n = plan.n_chunks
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

    with progress_bar(on_terminal(progress), counts=True) as bar:
        task = bar.add_task(plan.label, total=n)
        for _ in done:
            bar.advance(task)

        def finish_one(c: int, tables: Tables) -> None:
            finish(c, tables)
            bar.advance(task)

        executor = execute(todo, functools.partial(plan.run, settings), finish_one,
                           scheduler=scheduler, local_cluster=local_cluster,
                           key=lambda c: f"etnav-chunk-{settings.key}-{c}")
    if cs is not None:
        for c in range(n):
            if c not in results:
                results[c] = cs.read(c)
    stats = {"chunks": n, "computed": len(computed), "reused": n - len(computed),
             "computed_ids": sorted(computed), "executor": executor}
    return [results[c] for c in range(n)], stats
