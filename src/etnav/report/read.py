"""Read an output folder of etnav for :func:`etnav.report.make_report`: which command
wrote it, its tables (each cell traced to the file it came from), its settings, the
manifest and the command that reruns it. Nothing here draws or writes HTML.

Kinds of folder, told apart by the files present (first match wins):

* ``compare``: ``compare.csv`` (``etnav compare --out``; ``summary.md`` beside it).
* ``reproduce``: ``table1.csv`` (``etnav reproduce --out``; ``settings.toml`` beside it).
* ``robustness``: ``<name>_robustness.parquet`` (``etnav robustness --out``).
* ``fleet``: ``<name>_summary.json`` (``etnav fleet --out``).
"""

from __future__ import annotations

import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .._manifest import MANIFEST, versions
from ..errors import ValidationError

__all__ = ["KINDS", "PAPER_TABLE1", "Folder", "Table", "detect_kind", "read_folder"]

#: The kinds of output folder a report is made for.
KINDS = ("compare", "reproduce", "robustness", "fleet")

#: The source name of the paper's Table I (the packaged ``etnav/data/paper_table1.csv``).
PAPER_TABLE1 = "etnav/data/paper_table1.csv"

#: Rows of a table shown in the page at most (the file has them all; the page says so).
MAX_ROWS = 500

_T1_KEYS = ["d_m", "priority", "controller"]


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
    """

    title: str
    frame: pd.DataFrame
    origin: dict[str, tuple[str, str]]
    rows: dict[str, list[int]]
    note: str = ""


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
        DataFrames the figures draw (``"ticks"``: poses per robot and tick...).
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


def _first(folder: Path, pattern: str) -> Path | None:
    found = sorted(p for p in folder.glob(pattern) if p.is_file())
    return found[0] if found else None


def detect_kind(folder: str | Path) -> str:
    """The kind of output folder (:data:`KINDS`), from the files present.

    Raises
    ------
    ValidationError
        Not a folder, or none of the files of a known kind in it.
    """
    p = Path(folder)
    if not p.is_dir():
        raise ValidationError("DIR", str(folder), "an existing folder")
    if (p / "compare.csv").is_file():
        return "compare"
    if (p / "table1.csv").is_file():
        return "reproduce"
    if _first(p, "*_robustness.parquet") is not None:
        return "robustness"
    if _first(p, "*_summary.json") is not None:
        return "fleet"
    raise ValidationError("DIR", str(folder), "an output folder of etnav reproduce, compare, "
                          "fleet --out or robustness --out (it has none of compare.csv, "
                          "table1.csv, <name>_robustness.parquet, <name>_summary.json)")


def _plain(df: pd.DataFrame, source: str, title: str, note: str = "") -> Table:
    """A table showing ``df`` (a source) as it is, at most :data:`MAX_ROWS` rows."""
    shown = df.head(MAX_ROWS)
    if len(df) > MAX_ROWS:
        note = (note + " " if note else "") + (f"First {MAX_ROWS} of {len(df)} rows; "
                                               f"{source} has them all.")
    return Table(title, shown.reset_index(drop=True), {c: (source, c) for c in df.columns},
                 {source: list(range(len(shown)))}, note)


def _read_csv(folder: Path, name: str, sources: dict[str, pd.DataFrame]) -> pd.DataFrame | None:
    p = folder / name
    if not p.is_file():
        return None
    sources[name] = pd.read_csv(p)
    return sources[name]


def _read_parquet(folder: Path, name: str,
                  sources: dict[str, pd.DataFrame]) -> pd.DataFrame | None:
    p = folder / name
    if not p.is_file():
        return None
    sources[name] = pd.read_parquet(p)
    return sources[name]


def table1_side_by_side(ours: pd.DataFrame, paper: pd.DataFrame) -> Table:
    """Our Table I with the paper's value beside each of ours (rows matched on distance,
    priority and controller; a row the paper lacks shows empty paper cells)."""
    a = ours.reset_index(drop=True).assign(_r_ours=lambda d: d.index)
    b = paper.reset_index(drop=True).assign(_r_paper=lambda d: d.index)
    m = a.merge(b, on=_T1_KEYS, how="left", suffixes=("", " (paper)"))
    shown = pd.DataFrame({k: m[k] for k in _T1_KEYS})
    origin = {k: ("table1.csv", k) for k in _T1_KEYS}
    for c in [c for c in ours.columns if c not in _T1_KEYS]:
        shown[f"{c} ours"] = m[c]
        origin[f"{c} ours"] = ("table1.csv", c)
        if c in paper.columns:
            shown[f"{c} paper"] = m[f"{c} (paper)"]
            origin[f"{c} paper"] = (PAPER_TABLE1, c)
    rows_p = [int(v) if v == v else -1 for v in m["_r_paper"]]  # -1: no such paper row
    return Table("Table I: ours beside the paper's", shown, origin,
                 {"table1.csv": [int(v) for v in m["_r_ours"]], PAPER_TABLE1: rows_p},
                 "Each metric at the first and last heading of the sweep for the best gains "
                 "(m_s: speed, m_d: distance, m_h: heading; avg_tf_hz: mean triggering "
                 "frequency of the event trigger, Hz); 'paper' is the paper's Table I.")


def _reproduce(p: Path, sources: dict[str, pd.DataFrame]) -> dict[str, Any]:
    from ..study.table1 import paper_table1

    ours = _read_csv(p, "table1.csv", sources)
    assert ours is not None  # detect_kind saw it
    paper = paper_table1()
    sources[PAPER_TABLE1] = paper
    tables = [table1_side_by_side(ours, paper)]
    data: dict[str, pd.DataFrame] = {"table1": ours, "paper": paper}
    for name, title, note in (
            ("best.csv", "Best gains per condition", "The tuned gains and metrics of every "
             "condition (d in m, heading in deg), priority and controller."),
            ("pareto.csv", "Event trigger: every (alpha, gamma) pair", "Means over the "
             "headings; pareto marks the non-dominated pairs, chosen the pair picked."),
            ("tradeoff.csv", "Communication weight trade-off", "")):
        df = _read_csv(p, name, sources)
        if df is not None:
            data[name.removesuffix(".csv")] = df
            tables.append(_plain(df, name, title, note))
    rerun = f"etnav reproduce --out {shlex.quote(str(p))}"
    if (p / "settings.toml").is_file():
        rerun += f" --settings {shlex.quote(str(p / 'settings.toml'))}"
    return {"name": "reproduce", "tables": tables, "data": data, "rerun": rerun,
            "settings": ["settings.toml"]}


def _fleet(p: Path, sources: dict[str, pd.DataFrame]) -> dict[str, Any]:
    sp = _first(p, "*_summary.json")
    assert sp is not None
    name = sp.name.removesuffix("_summary.json")
    summary = json.loads(sp.read_text(encoding="utf-8"))
    main = str(summary.get("trigger", "event"))
    rows = [{"quantity": k, "value": v} for k, v in summary.items()
            if isinstance(v, int | float) and not isinstance(v, bool)]
    sm = pd.DataFrame(rows)
    sources[sp.name] = sm
    tables = [_plain(sm, sp.name, "Summary", f"The fleet run of {name} ({main} trigger; "
                     "times in s, rates per s).")]
    data: dict[str, pd.DataFrame] = {}
    for label in (main, "periodic") if main != "periodic" else (main,):
        for what in ("robots", "legs"):
            fn = f"{name}_{label}_{what}.parquet"
            df = _read_parquet(p, fn, sources)
            if df is not None:
                data[f"{label}_{what}"] = df
                if what == "robots":
                    tables.append(_plain(df, fn, f"Robots ({label} trigger)",
                                         "One row per robot: start pose (m, rad), mission "
                                         "time T (s), path length s (m), messages..."))
    ticks = _read_parquet(p, f"{name}_{main}_ticks.parquet", {})
    if ticks is not None:
        data["ticks"] = ticks
    rerun = f"etnav fleet {shlex.quote(str(summary.get('scenario', name)))} --out " \
            f"{shlex.quote(str(p))}"
    return {"name": name, "tables": tables, "data": data, "rerun": rerun, "summary": summary,
            "settings": [f"{name}_scenario.toml"]}


def _robustness(p: Path, sources: dict[str, pd.DataFrame]) -> dict[str, Any]:
    fp = _first(p, "*_robustness.parquet")
    assert fp is not None
    name = fp.name.removesuffix("_robustness.parquet")
    df = _read_parquet(p, fp.name, sources)
    assert df is not None
    tables = [_plain(df, fp.name, "Every cell of the sweep", "One row per trigger, loss rate "
                     "and delay (s): completion time (s), messages per robot per second...")]

    def grid(col: str) -> str:
        return ",".join(f"{v:g}" for v in sorted(df[col].unique()))

    rerun = (f"etnav robustness {shlex.quote(name)} --loss {grid('loss')} --delay "
             f"{grid('delay')}")
    if "mean_burst" in df.columns:
        rerun += f" --mean-burst {float(df['mean_burst'].iloc[0]):g}"
    rerun += f" --out {shlex.quote(str(p))}"
    return {"name": name, "tables": tables, "data": {"robustness": df}, "rerun": rerun,
            "settings": [f"{name}_scenario.toml"]}


def _compare(p: Path, sources: dict[str, pd.DataFrame]) -> dict[str, Any]:
    df = _read_csv(p, "compare.csv", sources)
    assert df is not None
    tables = [_plain(df, "compare.csv", "Every law, trigger, priority and condition",
                     "Tuned parameters and metrics (T in s, s in m, rates per s).")]
    rerun = f"etnav compare --out {shlex.quote(str(p))}"
    if (p / "settings.toml").is_file():
        rerun += f" --settings {shlex.quote(str(p / 'settings.toml'))}"
    return {"name": "compare", "tables": tables, "data": {"compare": df}, "rerun": rerun,
            "settings": ["settings.toml"], "texts": ["summary.md"]}


_READERS = {"reproduce": _reproduce, "fleet": _fleet, "robustness": _robustness,
            "compare": _compare}


def read_folder(folder: str | Path) -> Folder:
    """Read an output folder of etnav (its kind from :func:`detect_kind`).

    Raises
    ------
    ValidationError
        Not an output folder of a known kind.
    ConfigError
        ``manifest.json`` is not valid JSON.
    """
    from ..errors import ConfigError

    p = Path(folder).absolute()  # the page and the rerun command name it in full
    kind = detect_kind(p)
    sources: dict[str, pd.DataFrame] = {}
    got = _READERS[kind](p, sources)
    man = None
    if (p / MANIFEST).is_file():
        try:
            man = json.loads((p / MANIFEST).read_text(encoding="utf-8"))
        except ValueError as exc:
            raise ConfigError(MANIFEST, str(exc), "valid JSON", where=str(p)) from None
    if man is not None and man.get("versions"):
        vers = {str(k): str(v) for k, v in man["versions"].items()}
        vfrom = f"As recorded in {MANIFEST} when the folder was written"
    else:
        vers = versions()
        vfrom = (f"Not recorded in this folder (it has no {MANIFEST}): these are the "
                 "versions that made this report")
    if man is not None and man.get("rerun"):
        rerun, rfrom = shlex.join(str(a) for a in man["rerun"]), MANIFEST
    else:
        rerun, rfrom = got["rerun"], "rebuilt from the folder's files (no manifest.json)"

    def texts(names: list[str]) -> list[tuple[str, str]]:
        return [(n, (p / n).read_text(encoding="utf-8")) for n in names if (p / n).is_file()]

    return Folder(kind=kind, path=p, name=got["name"], sources=sources,
                  tables=tuple(got["tables"]), data=got["data"],
                  summary=got.get("summary", {}), settings=texts(got["settings"]),
                  texts=texts(got.get("texts", [])), manifest=man, versions=vers,
                  versions_from=vfrom, rerun=rerun, rerun_from=rfrom)
