"""The files of an output folder against the records etnav wrote beside them, and the
errors of a damaged file, for :mod:`etnav.report.read`.

Each command records the size, SHA-256 and (tables) row count of every output it writes
(:func:`etnav._manifest.file_record`): ``manifest.json``'s ``files`` (``reproduce``,
``compare``, ``fleet --out``, the loss x delay study), the run file of a fleet study over
the stages (``<name>_robustness_stages_run.json``), ``single_robustness_files.json`` of
the single-robot study. :func:`verify` refuses a file that matches none of its records
(cut, replaced, edited); a folder of an older etnav, without records, is read as before,
with a note.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .._manifest import MANIFEST, file_record
from ..errors import ConfigError

__all__ = ["RECORDS", "damaged", "verify"]

#: The files that hold records, as glob patterns in the folder.
RECORDS = (MANIFEST, "*_robustness_stages_run.json", "single_robustness_files.json")


def damaged(folder: Path, name: str, value: str, expected: str) -> ConfigError:
    """The error of a file of the folder that cannot be read as what it should be."""
    return ConfigError(name, value, expected, where=str(folder))


def _load(folder: Path, name: str) -> dict[str, Any]:
    try:
        data = json.loads((folder / name).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:  # JSONDecodeError, UnicodeDecodeError
        raise damaged(folder, name, f"{type(exc).__name__}: {exc}", "a JSON object (a "
                      "manifest as etnav writes it)") from None
    if not isinstance(data, dict):
        raise damaged(folder, name, f"a JSON {type(data).__name__}", "a JSON object (a "
                      "manifest as etnav writes it)")
    return data


def _describe(rec: dict[str, Any]) -> str:
    rows = f"{rec['rows']} rows, " if "rows" in rec else ""
    return f"{rows}{rec.get('bytes')} bytes, sha256 {str(rec.get('sha256'))[:12]}..."


def verify(folder: Path) -> list[str]:
    """Check every recorded file of ``folder`` that is there against its records (one
    that matches any of them is the file etnav wrote: a scenario copy may be recorded by
    two studies). Returns notes for the reader: record files without records (an older
    etnav), recorded files that are missing.

    Raises
    ------
    ConfigError
        A record file is not a JSON object, or a file matches none of its records (the
        message names the file, what it is and what was recorded).
    """
    recs: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    old: list[str] = []
    for pattern in RECORDS:
        for rp in sorted(folder.glob(pattern)):
            if not rp.is_file():
                continue
            files = _load(folder, rp.name).get("files")
            if not isinstance(files, dict):
                old.append(rp.name)
                continue
            for name, rec in files.items():
                if isinstance(rec, dict):
                    recs.setdefault(str(name), []).append((rp.name, rec))
    notes = []
    if old or not recs:
        what = (f"{', '.join(old)} {'has' if len(old) == 1 else 'have'} no file records"
                if old else "the folder has no manifest with file records")
        notes.append(f"{folder}: {what} (written by an older etnav): its files were read "
                     "as they are, not checked against what etnav wrote")
    for name, got in sorted(recs.items()):
        p = folder / name
        if not p.is_file():
            notes.append(f"{folder}: {got[0][0]} records {name}, which is missing")
            continue
        found = _hashed(p)
        if any(found["sha256"] == rec.get("sha256") for _, rec in got):
            continue
        try:
            found = file_record(p)  # its rows too, where it is still a table
        except Exception:  # a damaged table: any parser's error
            pass
        src, rec = got[-1]
        raise damaged(folder, name, _describe(found),
                      f"{_describe(rec)} as {src} records it: the file was changed, cut or "
                      "replaced after etnav wrote it (rerun the command that wrote the "
                      "folder)")
    return notes


def _hashed(p: Path) -> dict[str, Any]:
    """``{"bytes", "sha256"}`` of a file."""
    import hashlib

    h = hashlib.sha256()
    with p.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return {"bytes": p.stat().st_size, "sha256": h.hexdigest()}
