"""What an output folder records about how it was made: ``manifest.json``.

The commands that write a folder (``etnav reproduce``, ``compare``, ``fleet --out``,
``robustness``) write :func:`manifest` beside their results, so that ``etnav report`` can
show the exact command and versions and a reader can rerun it.

The manifest's ``files`` records each output as it was written: ``{name: {"bytes",
"sha256", "rows"}}`` (:func:`file_record`; ``rows`` for CSV and Parquet tables), so that
``etnav report`` can tell a truncated, replaced or damaged file from the one etnav wrote.
A folder several commands write into (a robustness folder of several scenarios, a fleet
run beside them) keeps the other outputs' records (:func:`write_manifest` merges them).
"""

from __future__ import annotations

import csv
import hashlib
import json
import platform
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

from ._atomic import atomic_write_text
from ._version import __version__

__all__ = ["MANIFEST", "file_record", "file_records", "manifest", "versions",
           "write_manifest"]

#: The file name of the manifest in an output folder.
MANIFEST = "manifest.json"

#: Distributions whose versions decide the numbers (and the figures) of a run.
_DISTS = ("numpy", "numba", "scipy", "pandas", "pyarrow", "matplotlib", "dask")


def versions() -> dict[str, str]:
    """``{name: version}`` of etnav, Python, the platform and the numerical libraries
    (``"not installed"`` for a missing one)."""
    out = {"etnav": __version__, "python": platform.python_version(),
           "platform": platform.platform()}
    for d in _DISTS:
        try:
            out[d] = metadata.version(d)
        except metadata.PackageNotFoundError:
            out[d] = "not installed"
    return out


def manifest(command: str, rerun: list[str], **extra: Any) -> dict[str, Any]:
    """The manifest of a folder: the ``command`` name, the arguments that rerun it
    (``rerun``, after ``etnav``: the options that decide the results, as given),
    :func:`versions`, and ``extra`` (JSON-ready)."""
    return {"command": command, "rerun": ["etnav", *rerun], "versions": versions(), **extra}


def file_record(path: str | Path) -> dict[str, Any]:
    """``{"bytes", "sha256"}`` of a file, and ``"rows"`` (data rows, header apart) of a
    ``.csv`` or ``.parquet`` table."""
    p = Path(path)
    h = hashlib.sha256()
    with p.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    rec: dict[str, Any] = {"bytes": p.stat().st_size, "sha256": h.hexdigest()}
    if p.suffix == ".csv":
        with p.open(newline="", encoding="utf-8") as fh:
            rec["rows"] = max(sum(1 for _ in csv.reader(fh)) - 1, 0)
    elif p.suffix == ".parquet":
        import pyarrow.parquet as pq

        rec["rows"] = int(pq.ParquetFile(p).metadata.num_rows)
    return rec


def file_records(folder: str | Path, names: Iterable[str]) -> dict[str, dict[str, Any]]:
    """:func:`file_record` of each of ``names`` that is a file in ``folder``."""
    f = Path(folder)
    return {n: file_record(f / n) for n in dict.fromkeys(names) if (f / n).is_file()}


def write_manifest(folder: str | Path, command: str, rerun: list[str], *,
                   files: Iterable[str] = (), **extra: Any) -> Path:
    """Write :func:`manifest` as ``folder/manifest.json`` (atomically) and return its path.

    ``files``: the names of the outputs the command wrote (:func:`file_records`; those
    missing are left out); the records of the folder's other files in the old manifest
    are kept where those files are still there."""
    path = Path(folder) / MANIFEST
    new = file_records(folder, [n for n in files if n != MANIFEST])
    old: dict[str, Any] = {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and isinstance(data.get("files"), dict):
            old = {k: v for k, v in data["files"].items()
                   if k not in new and (Path(folder) / k).is_file()}
    except (OSError, ValueError):
        pass  # none, or damaged: this run's records only
    atomic_write_text(path, json.dumps(manifest(command, rerun, **extra,
                                                files=dict(sorted({**old, **new}.items()))),
                                       indent=1))
    return path
