"""Read an output folder of etnav for :func:`etnav.report.make_report`: which command
wrote it, its tables (each cell traced to the file it came from), its settings, the
manifest and the command that reruns it. Nothing here draws or writes HTML.

Kinds of folder, told apart by the files present (first match wins):

* ``compare``: ``compare.csv`` (``etnav compare --out``; ``summary.md`` beside it).
* ``reproduce``: ``table1.csv`` (``etnav reproduce --out``; ``settings.toml`` beside it).
* the robustness studies (``etnav robustness --out``), any of them; a folder may hold
  several (all default to ``--out robustness``), of each kind one per scenario, and the
  page then shows each (:func:`detect_studies`):

  - ``robustness``: ``<name>_robustness.parquet`` (the loss x delay study);
  - ``robustness_stages``: ``<name>_robustness_stages.parquet`` (the fleet study over
    the stages, with ``<name>_robustness_stages_run.json``);
  - ``robustness_single``: ``single_robustness.parquet`` (``--single``, with
    ``settings.toml``).
* ``fleet``: ``<name>_summary.json`` (``etnav fleet --out``).
"""

from __future__ import annotations

import dataclasses
import shlex
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from .._manifest import MANIFEST, versions
from ..errors import ValidationError
from ._base import (
    Folder,
    Study,
    Table,
    _first,
    _plain,
    _read_csv,
    _read_json,
    _read_parquet,
    _read_text,
)
from .read_stages import LABELS, fleet_stages, robustness_studies, single
from .verify import verify

__all__ = ["KINDS", "PAPER_TABLE1", "Folder", "Study", "Table", "detect_kind",
           "detect_kinds", "detect_studies", "read_folder"]

#: The kinds of output folder a report is made for.
KINDS = ("compare", "reproduce", "robustness", "robustness_stages", "robustness_single",
         "fleet")

#: The source name of the paper's Table I (the packaged ``etnav/data/paper_table1.csv``).
PAPER_TABLE1 = "etnav/data/paper_table1.csv"

_T1_KEYS = ["d_m", "priority", "controller"]

#: The columns each table must have (what the page and its figures read), by file name
#: or by the end of it (the fleet's and the loss x delay study's, after ``<name>``).
COLUMNS = {"table1.csv": tuple(_T1_KEYS), "compare.csv": ("law", "trigger", "priority"),
           "best.csv": ("d", "heading_deg", "priority", "controller", "k1", "k2", "eta"),
           "pareto.csv": ("d", "priority", "tf", "motion_score", "pareto", "chosen"),
           "_robots.parquet": ("robot", "T", "messages"), "_legs.parquet": ("wx", "wy"),
           "_ticks.parquet": ("robot", "t", "x", "y"),
           "_robustness.parquet": ("trigger", "loss", "delay", "completed", "robots",
                                   "time_s", "messages_per_robot_s")}


def _cols(name: str) -> tuple[str, ...]:
    return COLUMNS.get(name) or next((v for k, v in COLUMNS.items()
                                      if k.startswith("_") and name.endswith(k)), ())


def detect_studies(folder: str | Path) -> tuple[tuple[str, Path | None], ...]:
    """Every study of the folder, in page order: ``(kind, its table file)``. One study
    for a folder of ``compare``, ``reproduce`` or ``fleet`` (file ``None``); for a
    robustness folder each study it holds: the loss x delay studies (one per scenario,
    by scenario name), the fleet studies over the stages (likewise), the single-robot
    study.

    Raises
    ------
    ValidationError
        Not a folder, or none of the files of a known kind in it.
    """
    p = Path(folder)
    if not p.is_dir():
        raise ValidationError("FOLDER", str(folder), "an existing folder")
    if (p / "compare.csv").is_file():
        return (("compare", None),)
    if (p / "table1.csv").is_file():
        return (("reproduce", None),)
    found = robustness_studies(p)
    if found:
        return tuple(found)
    if _first(p, "*_summary.json") is not None:
        return (("fleet", None),)
    raise ValidationError("FOLDER", str(folder), "an output folder of etnav reproduce, compare, "
                          "fleet --out or robustness --out (it has none of compare.csv, "
                          "table1.csv, <name>_robustness.parquet, "
                          "<name>_robustness_stages.parquet, single_robustness.parquet, "
                          "<name>_summary.json)")


def detect_kinds(folder: str | Path) -> tuple[str, ...]:
    """The kinds of study in the folder (:data:`KINDS`), each once, in page order: one
    kind, or the robustness studies' kinds (loss x delay, stages, single robot: in that
    order). A kind with several studies (one per scenario) is named once:
    :func:`detect_studies` lists every study.

    Raises
    ------
    ValidationError
        Not a folder, or none of the files of a known kind in it.
    """
    return tuple(dict.fromkeys(kind for kind, _ in detect_studies(folder)))


def detect_kind(folder: str | Path) -> str:
    """The kind of output folder (:data:`KINDS`): the first of :func:`detect_kinds`.

    Raises
    ------
    ValidationError
        Not a folder, or none of the files of a known kind in it.
    """
    return detect_kinds(folder)[0]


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

    ours = _read_csv(p, "table1.csv", sources, _cols("table1.csv"))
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
        df = _read_csv(p, name, sources, _cols(name))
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
    summary = _read_json(p, sp.name)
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
            df = _read_parquet(p, fn, sources, _cols(fn))
            if df is not None:
                data[f"{label}_{what}"] = df
                if what == "robots":
                    tables.append(_plain(df, fn, f"Robots ({label} trigger)",
                                         "One row per robot: start pose (m, rad), mission "
                                         "time T (s), path length s (m), messages..."))
    ticks = _read_parquet(p, f"{name}_{main}_ticks.parquet", {}, _cols("_ticks.parquet"))
    if ticks is not None:
        data["ticks"] = ticks
    rerun = f"etnav fleet {shlex.quote(str(summary.get('scenario', name)))} --out " \
            f"{shlex.quote(str(p))}"
    return {"name": name, "tables": tables, "data": data, "rerun": rerun, "summary": summary,
            "settings": [f"{name}_scenario.toml"]}


def _robustness(p: Path, sources: dict[str, pd.DataFrame], fp: Path) -> dict[str, Any]:
    name = fp.name.removesuffix("_robustness.parquet")
    df = _read_parquet(p, fp.name, sources, _cols("_robustness.parquet"))
    assert df is not None
    tables = [_plain(df, fp.name, "Every cell of the sweep", "One row per trigger, loss rate "
                     "and delay (s): completion time (s), messages per robot per second...")]

    def grid(col: str) -> str:
        return ",".join(f"{v:g}" for v in sorted(df[col].unique()))

    # the scenario copy where the folder has it (a scenario read from a file is named
    # by its copy; a built-in one's copy is its text): as the fleet study's rebuild
    copy = p / f"{name}_scenario.toml"
    words = ["etnav", "robustness", str(copy) if copy.is_file() else name, "--loss",
             grid("loss"), "--net-delay", grid("delay")]
    if "mean_burst" in df.columns:
        words += ["--mean-burst", f"{float(df['mean_burst'].iloc[0]):g}"]
    got: dict[str, Any] = {
        "name": name, "label": f"{LABELS['robustness']} of {name}", "tables": tables,
        "data": {"robustness": df}, "rerun": shlex.join([*words, "--out", str(p)]),
        "settings": [f"{name}_scenario.toml"]}
    # manifest.json is the last run's: with several loss x delay studies in the folder
    # (or an etnav fleet run into it), the others' records were overwritten
    man = _manifest(p, MANIFEST)
    if man is not None and (man.get("command") != "robustness"
                            or man.get("scenario", name) != name):
        other = (f"the {LABELS['robustness']} of {man.get('scenario')}"
                 if man.get("command") == "robustness" else f"an etnav {man.get('command')} run")
        got.update(manifest=None, unrecorded=f"{MANIFEST} records {other}",
                   rerun_from=f"rebuilt from the folder's files ({MANIFEST} records {other})")
    return got


def _compare(p: Path, sources: dict[str, pd.DataFrame]) -> dict[str, Any]:
    df = _read_csv(p, "compare.csv", sources, _cols("compare.csv"))
    assert df is not None
    tables = [_plain(df, "compare.csv", "Every law, trigger, priority and condition",
                     "Tuned parameters and metrics (T in s, s in m, rates per s).")]
    rerun = f"etnav compare --out {shlex.quote(str(p))}"
    if (p / "settings.toml").is_file():
        rerun += f" --settings {shlex.quote(str(p / 'settings.toml'))}"
    return {"name": "compare", "tables": tables, "data": {"compare": df}, "rerun": rerun,
            "settings": ["settings.toml"], "texts": ["summary.md"]}


#: Kind -> its reader: ``(folder, sources)``, and the study's table file for the
#: robustness studies.
_READERS: dict[str, Callable[..., dict[str, Any]]] = {
    "reproduce": _reproduce, "fleet": _fleet, "robustness": _robustness,
    "robustness_stages": fleet_stages, "robustness_single": single, "compare": _compare}


def _manifest(p: Path, name: str | None) -> dict[str, Any] | None:
    """The JSON file ``name`` of the folder (a manifest), ``None`` where it has none."""
    if name is None or not (p / name).is_file():
        return None
    return _read_json(p, name)


def _versions(parts: list[tuple[dict[str, Any], dict[str, Any] | None]]
              ) -> tuple[dict[str, str], str]:
    """The versions shown and where they come from: the first study's record that has
    them; the other studies' records are compared with it."""
    recs = [(got, man, got.get("manifest", MANIFEST)) for got, man in parts]
    first = next(((g, m, n) for g, m, n in recs if m is not None and m.get("versions")), None)
    if first is None:
        got0, name = recs[0][0], recs[0][2]
        why = (got0["unrecorded"] if "unrecorded" in got0 else f"it has no {name}" if name
               else f"the {got0['label']} records none")
        return versions(), (f"Not recorded in this folder ({why}): these are the versions "
                            "that made this report")
    vers = {str(k): str(v) for k, v in first[1]["versions"].items()}
    text = f"As recorded in {first[2]} when the folder was written"
    if len(parts) > 1:
        text = f"As recorded in {first[2]} when the {first[0]['label']} was written"
        for got, man, name in recs:
            if got is first[0]:
                continue
            other = {str(k): str(v) for k, v in ((man or {}).get("versions") or {}).items()}
            diff = {k: v for k, v in other.items() if vers.get(k) != v}
            text += (f"; the {got['label']} recorded none" + (
                f" ({got['unrecorded']})" if "unrecorded" in got else "") if not other else
                     f"; {name} ({got['label']}) records the same" if not diff else
                     f"; {name} ({got['label']}) records " +
                     ", ".join(f"{k} {v}" for k, v in diff.items()))
    return vers, text


def read_folder(folder: str | Path) -> Folder:
    """Read an output folder of etnav (its studies from :func:`detect_studies`): every
    study it holds.

    Raises
    ------
    ValidationError
        Not an output folder of a known kind.
    ConfigError
        A file of the folder is damaged: a manifest (``manifest.json``,
        ``<name>_robustness_stages_run.json``) that is no JSON object, a table that does
        not parse or lacks its columns, a text that is not UTF-8, or a file that matches
        none of its records (:func:`etnav.report.verify.verify`). The message names the
        file.
    """
    p = Path(folder).absolute()  # the page and the rerun command name it in full
    # first: a file cut or changed after etnav wrote it is refused as such
    notes = verify(p) if p.is_dir() else []
    found = detect_studies(p)
    count = Counter(kind for kind, _ in found)
    sources: dict[str, pd.DataFrame] = {}
    parts = []
    for kind, table in found:
        got = (_READERS[kind](p, sources) if table is None
               else _READERS[kind](p, sources, table))
        got.setdefault("label", got["name"])
        got["id"] = kind if count[kind] == 1 else f"{kind}:{got['name']}"
        parts.append((got, _manifest(p, got.get("manifest", MANIFEST))))
    vers, vfrom = _versions(parts)
    studies = []
    for (kind, _), (got, man) in zip(found, parts, strict=True):
        if man is not None and man.get("rerun"):
            rerun = (shlex.join(str(a) for a in man["rerun"]), str(got.get("manifest",
                                                                           MANIFEST)))
        else:
            missing = got.get("manifest", MANIFEST)
            rerun = (got["rerun"], got.get(
                "rerun_from", f"rebuilt from the folder's files (no {missing})"))
        studies.append(Study(id=got["id"], kind=kind, name=got["name"], label=got["label"],
                             data=got["data"], facts=got.get("info", {}),
                             settings=tuple(got["settings"]), rerun=rerun[0],
                             rerun_from=rerun[1]))
    many = len(parts) > 1
    tables: list[Table] = []
    names: dict[str, None] = {}
    texts_: dict[str, None] = {}
    data: dict[str, pd.DataFrame] = {}
    for (got, _), st in zip(parts, studies, strict=True):
        tables += [dataclasses.replace(t, title=f"{got['label']}: {t.title}") if many
                   else t for t in got["tables"]]
        names.update(dict.fromkeys(got["settings"]))
        texts_.update(dict.fromkeys(got.get("texts", [])))
        data.update({k if st.id == st.kind else f"{st.id}/{k}": v
                     for k, v in got["data"].items()})

    def texts(names: list[str]) -> list[tuple[str, str]]:
        return [(n, _read_text(p, n)) for n in names if (p / n).is_file()]

    got, man = parts[0]
    return Folder(kind=found[0][0], path=p, name=got["name"], sources=sources,
                  tables=tuple(tables), data=data, summary=got.get("summary", {}),
                  settings=texts(list(names)), texts=texts(list(texts_)), manifest=man,
                  versions=vers, versions_from=vfrom, rerun=studies[0].rerun,
                  rerun_from=studies[0].rerun_from,
                  studies=tuple((s.kind, s.label) for s in studies),
                  reruns=tuple((s.label, s.rerun, s.rerun_from) for s in studies),
                  facts={s.id: s.facts for s in studies if s.facts}, parts=tuple(studies),
                  notes=tuple(notes))
