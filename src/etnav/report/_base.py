"""What :mod:`etnav.report` shows of an output folder (:class:`Folder`, :class:`Table`)
and the small readers the kinds of folder share. Nothing here draws or writes HTML."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

__all__ = ["MAX_ROWS", "Folder", "Study", "Table"]

#: Rows of a table shown in the page at most (the file has them all; the page says so).
MAX_ROWS = 500


@dataclass(frozen=True)
class Table:
    """One table of the page, every cell traced to a source.

    Attributes
    ----------
    title : str
        The heading shown above it.
    frame : DataFrame
        What is shown, one column per displayed column.
    origin : dict
        Displayed column -> ``(source, source column)``; ``source`` a key of
        :attr:`Folder.sources`.
    rows : dict
        Source -> the source's row number (0-based, as read) of each displayed row.
    note : str
        A sentence under the title (what the table is, where the rest is).
    missing : dict
        Displayed column -> what a missing value of it shows (``"n/a (1 repetition)"``:
        an interval of one repetition); ``"–"`` for the others.
    """

    title: str
    frame: pd.DataFrame
    origin: dict[str, tuple[str, str]]
    rows: dict[str, list[int]]
    note: str = ""
    missing: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """One study of an output folder: a folder of ``etnav robustness --out`` may hold
    several (the three kinds of study, and several of one kind, one per scenario).

    Attributes
    ----------
    id : str
        Unique in the folder: the kind where the folder holds one study of that kind,
        else ``"kind:name"`` (``"robustness_stages:warehouse20"``).
    kind : str
        One of :data:`etnav.report.read.KINDS`.
    name : str
        The scenario's name (the single-robot study: ``"single robot"``; the other
        kinds: as :attr:`Folder.name`).
    label : str
        What the page calls it (``"loss x delay study of warehouse20"``).
    data : dict
        The DataFrames its figures draw, under its kind's keys (``"robustness"``,
        ``"stages"``, ``"single"``, ``"ticks"``...).
    facts : dict
        What its reader found for the figures (a study over the stages: ``axes``,
        ``level``, ``fixed``); empty for the other kinds.
    settings : tuple of str
        The names of its settings files (those the folder has are in
        :attr:`Folder.settings`).
    rerun : str
        The command that reruns it.
    rerun_from : str
        Where :attr:`rerun` comes from.
    """

    id: str
    kind: str
    name: str
    label: str
    data: dict[str, pd.DataFrame] = field(default_factory=dict)
    facts: dict[str, Any] = field(default_factory=dict)
    settings: tuple[str, ...] = ()
    rerun: str = ""
    rerun_from: str = ""


@dataclass(frozen=True)
class Folder:
    """What a report shows of one output folder.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    path : Path
        The folder.
    name : str
        The scenario's name (fleet, robustness) or the kind.
    sources : dict
        Source name (a file name in the folder, or :data:`PAPER_TABLE1`) -> the
        DataFrame as read from it; the tables' cells come from these.
    tables : tuple of Table
    data : dict
        DataFrames the figures draw (``"ticks"``: poses per robot and tick...), those of
        every study: under its kind's keys (``"robustness"``, ``"stages"``...) where the
        folder holds one study of that kind, else under ``"<study id>/<key>"``
        (:attr:`Study.id`; each study's own, under the plain keys: :attr:`parts`).
    summary : dict
        The fleet run's ``<name>_summary.json`` (empty for the other kinds).
    settings : list of (str, str)
        ``(file name, text)`` of the settings files found.
    texts : list of (str, str)
        Other text files shown as they are (``summary.md``).
    manifest : dict or None
        ``manifest.json`` where the folder has one.
    versions : dict
        The manifest's versions, else those of the running etnav (``versions_from``
        says which).
    versions_from : str
    rerun : str
        The shell command that reruns the folder.
    rerun_from : str
        Where :attr:`rerun` comes from (the manifest, or rebuilt from the files).
    studies : tuple of (str, str)
        ``(kind, label)`` of every study the page shows, :attr:`kind` first: a
        robustness folder may hold several (loss x delay studies, fleet studies over
        the stages -- one per scenario each --, the single-robot study; a kind repeats
        where it has several); one entry for the other kinds.
    reruns : tuple of (str, str, str)
        ``(label, command, where it comes from)`` of each study, in :attr:`studies`
        order (the first is :attr:`rerun`).
    facts : dict
        Study id (:attr:`Study.id`: the kind where the folder holds one study of that
        kind) -> what its reader found for the figures (a study over the stages: its
        swept ``axes``, the intervals' ``level``, the ``fixed`` axes as text).
    parts : tuple of Study
        Every study, in :attr:`studies` order: what each figure and rerun comes from.
    notes : tuple of str
        What the reader should know of the folder's files (no file records: an older
        etnav; a recorded file missing).
    """

    kind: str
    path: Path
    name: str
    sources: dict[str, pd.DataFrame]
    tables: tuple[Table, ...]
    data: dict[str, pd.DataFrame] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    settings: list[tuple[str, str]] = field(default_factory=list)
    texts: list[tuple[str, str]] = field(default_factory=list)
    manifest: dict[str, Any] | None = None
    versions: dict[str, str] = field(default_factory=dict)
    versions_from: str = ""
    rerun: str = ""
    rerun_from: str = ""
    studies: tuple[tuple[str, str], ...] = ()
    reruns: tuple[tuple[str, str, str], ...] = ()
    facts: dict[str, dict[str, Any]] = field(default_factory=dict)
    parts: tuple[Study, ...] = ()
    notes: tuple[str, ...] = ()


def _first(folder: Path, pattern: str) -> Path | None:
    found = sorted(p for p in folder.glob(pattern) if p.is_file())
    return found[0] if found else None


def _plain(df: pd.DataFrame, source: str, title: str, note: str = "",
           columns: list[str] | None = None) -> Table:
    """A table showing ``df`` (a source) as it is -- or its ``columns`` --, at most
    :data:`MAX_ROWS` rows."""
    cols = list(df.columns) if columns is None else [c for c in columns if c in df.columns]
    shown = df[cols].head(MAX_ROWS)
    if len(df) > MAX_ROWS:
        note = (note + " " if note else "") + (f"First {MAX_ROWS} of {len(df)} rows; "
                                               f"{source} has them all.")
    return Table(title, shown.reset_index(drop=True), {c: (source, c) for c in cols},
                 {source: list(range(len(shown)))}, note)


def _columns(folder: Path, name: str, df: pd.DataFrame, columns: tuple[str, ...],
             kind: str) -> pd.DataFrame:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        from .verify import damaged

        got = ", ".join(map(str, list(df.columns)[:8])) + (", ..." if df.shape[1] > 8 else "")
        raise damaged(folder, name, f"a {kind} with columns [{got}]", f"a {kind} with the "
                      f"columns etnav writes (missing: {', '.join(missing)})")
    return df


def _read_csv(folder: Path, name: str, sources: dict[str, pd.DataFrame],
              columns: tuple[str, ...] = ()) -> pd.DataFrame | None:
    """The CSV table ``name`` of the folder (``None`` where it has none), kept in
    ``sources``; a file that is no CSV table with ``columns`` is a
    :class:`~etnav.errors.ConfigError` naming it."""
    p = folder / name
    if not p.is_file():
        return None
    try:
        df = pd.read_csv(p)
    except (ValueError, pd.errors.ParserError) as exc:  # EmptyDataError, UnicodeDecodeError
        from .verify import damaged

        what = "an empty file" if p.stat().st_size == 0 else f"{type(exc).__name__}: {exc}"
        raise damaged(folder, name, what, "a CSV table with a header row, as etnav writes "
                      "it") from None
    sources[name] = _columns(folder, name, df, columns, "CSV table")
    return df


def _read_parquet(folder: Path, name: str, sources: dict[str, pd.DataFrame],
                  columns: tuple[str, ...] = ()) -> pd.DataFrame | None:
    """The Parquet table ``name`` of the folder (``None`` where it has none), kept in
    ``sources``; a file that is no Parquet table with ``columns`` is a
    :class:`~etnav.errors.ConfigError` naming it."""
    import pyarrow as pa

    p = folder / name
    if not p.is_file():
        return None
    try:
        df = pd.read_parquet(p)
    except (OSError, ValueError, pa.ArrowException) as exc:  # ArrowInvalid: cut or empty
        from .verify import damaged

        what = "an empty file" if p.stat().st_size == 0 else f"{type(exc).__name__}: {exc}"
        raise damaged(folder, name, what, "a Parquet table, as etnav writes it") from None
    sources[name] = _columns(folder, name, df, columns, "Parquet table")
    return df


def _read_text(folder: Path, name: str) -> str:
    """The UTF-8 text file ``name`` of the folder; another encoding (or bytes) is a
    :class:`~etnav.errors.ConfigError` naming it."""
    try:
        return (folder / name).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        from .verify import damaged

        raise damaged(folder, name, f"UnicodeDecodeError: {exc}", "a UTF-8 text file, as "
                      "etnav writes it") from None


def _read_json(folder: Path, name: str) -> dict[str, Any]:
    """The JSON object in the file ``name`` of the folder; anything else (empty, cut,
    not UTF-8, a list) is a :class:`~etnav.errors.ConfigError` naming it."""
    from .verify import damaged

    text = _read_text(folder, name)
    try:
        data = json.loads(text)
    except ValueError as exc:
        what = "an empty file" if not text.strip() else f"JSONDecodeError: {exc}"
        raise damaged(folder, name, what, "a JSON object, as etnav writes it") from None
    if not isinstance(data, dict):
        raise damaged(folder, name, f"a JSON {type(data).__name__}", "a JSON object, as "
                      "etnav writes it")
    return data
