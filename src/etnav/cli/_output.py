"""How the commands print numbers (one formatter for every table) and name the law, and
how they open an output folder (:func:`writing`)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._atomic import atomic_path

__all__ = ["TABLE_SUFFIXES", "fmt", "number_list", "rows_table", "with_controller",
           "write_table", "writing", "written_json"]

#: The table formats of ``--out`` and ``--trajectory``.
TABLE_SUFFIXES = (".csv", ".parquet")


def fmt(value: Any, spec: str = ".4g", *, unit: str = "", missing: str = "-") -> str:
    """A table cell: floats with ``spec`` (and ``unit``), ``missing`` for ``None``, other
    values as ``str`` (counts are printed whole).

    ``etnav fleet`` prints ``fmt(v)`` (``0.1235``, ``-``), ``etnav simulate`` prints
    ``fmt(v, ".4f", unit=" Hz", missing="n/a")``.
    """
    if value is None:
        return missing
    if isinstance(value, float):
        return f"{value:{spec}}{unit}"
    return f"{value}{unit}"


def with_controller(summary: dict[str, Any], controller: str) -> dict[str, Any]:
    """``summary`` with ``"controller"`` (the law's registered name) after ``"trigger"``
    (the JSON of ``etnav simulate`` and ``etnav fleet``)."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        out[k] = v
        if k == "trigger":
            out["controller"] = controller
    out.setdefault("controller", controller)
    return out


def rows_table(frames: list[Any]) -> Any:
    """One DataFrame of the rows of a batch: each a one-row DataFrame or a dict (an
    invalid row); ``row`` first, columns a row lacks are empty."""
    import pandas as pd

    parts = [f if isinstance(f, pd.DataFrame) else pd.DataFrame([f]) for f in frames]
    df = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame({"row": []})
    return df[["row", *(c for c in df.columns if c != "row")]]


def write_table(path: Path, df: Any) -> None:
    """Write ``df`` to ``path`` atomically, as Parquet or CSV by its suffix (checked
    before the run by :func:`etnav.cli.app.check_out_file`)."""
    with atomic_path(path) as temp:
        if path.suffix.lower() == ".parquet":
            df.to_parquet(temp, index=False)
        else:
            df.to_csv(temp, index=False)


def number_list(option: str, values: list[str] | None) -> list[float] | None:
    """The numbers of a list option, given repeated, as comma lists, or both
    (``--loss 0 --loss 0.1,0.2`` is ``[0, 0.1, 0.2]``): the one style of list options of
    every command. None when the option is not given."""
    from ..errors import ValidationError

    if not values:
        return None
    out: list[float] = []
    for text in values:
        for item in str(text).split(","):
            if not item.strip():
                continue
            try:
                out.append(float(item))
            except ValueError:
                raise ValidationError(option, text, "numbers, repeated or comma separated "
                                      "(0.5,2 or 0.5 --option 2)") from None
    if not out:
        raise ValidationError(option, ",".join(values), "at least one number")
    return out


@contextlib.contextmanager
def writing(folder: str | Path, command: str, option: str = "--out") -> Iterator[Path]:
    """Create the output ``folder`` and hold its lock as ``command`` for the block
    (:func:`etnav._folder.folder_lock`: one writer per folder, a dead writer's temporaries
    removed). ``option`` names the folder in the error of an existing file. A block that
    fails before writing anything leaves no folder it created (a bad value found by the
    study's own checks must not leave an empty ``--out``)."""
    from .._folder import folder_lock
    from ..errors import ValidationError

    p = Path(folder)
    if p.exists() and not p.is_dir():
        raise ValidationError(option, str(folder), "a folder (it is a file)")
    made = [a for a in (p, *p.parents) if not a.exists()]  # innermost first
    p.mkdir(parents=True, exist_ok=True)
    try:
        with folder_lock(p, command):
            yield p
    except BaseException:
        for a in made:  # those left empty (the lock is gone by now)
            try:
                a.rmdir()
            except OSError:
                break
        raise


def written_json(out: Path, files: dict[str, Path], stats: dict[str, Any]) -> dict[str, Any]:
    """The ``--json`` summary of a study's output folder (``etnav reproduce``, ``etnav
    compare``): the folder, its files by name, the chunks (computed, reused) and the
    timings, s."""
    keep = ("key", "chunks", "computed", "reused", "total_s")
    return {"out": str(out), "files": {k: str(v) for k, v in files.items()},
            **{k: stats[k] for k in keep if k in stats}}
