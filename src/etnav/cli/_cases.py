"""Reading a ``--cases`` CSV file of ``etnav simulate`` as a whole, before any row runs."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from ..errors import ConfigError, ValidationError

#: The pose columns of a ``--cases`` file: one of these sets, complete (or the same
#: options on the command line), so that no row runs from a silently defaulted pose.
POSE_COLUMNS = (("distance", "heading"), ("x", "y", "theta"))
#: Text (not number) columns.
TEXT = ("controller", "trigger", "stop", "observer", "disturbance", "slip", "tie", "inner")


def read_cases(path: Path, cli: set[str], known: tuple[str, ...]
               ) -> tuple[list[dict[str, str]], tuple[str, ...]]:
    """Read and check a ``--cases`` file as a whole before any row runs.

    Parameters
    ----------
    path
        The CSV file: UTF-8 text (a byte-order mark is accepted), a header row of
        known, distinct column names, then one or more rows with exactly as many cells.
    cli
        Names of the options given on the command line (they stand in for a column).
    known
        The columns allowed (:func:`etnav.cli.simulate.case_columns`).

    Returns
    -------
    rows
        One ``{column: cell}`` dict per row, cells stripped.
    required
        The pose columns every row must fill (``distance, heading`` or ``x, y, theta``).

    Raises
    ------
    ConfigError
        Anything malformed about the file: the CLI exits with code 2, running nothing.
    """
    from ..config import decode_utf8  # NumPy: not at the import of the commands

    if path.is_dir():
        raise ConfigError("--cases", str(path), "a CSV file, not a folder")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError("--cases", str(path), f"a readable CSV file ({exc.strerror})") from None
    text = decode_utf8(raw, str(path), "CSV", field="--cases")
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    records: list[tuple[int, list[str]]] = []
    try:
        for rec in reader:
            if rec:  # a blank line is no row (as csv.DictReader has it)
                records.append((reader.line_num, rec))
    except csv.Error as exc:
        raise ConfigError("CSV", str(exc), "well-formed CSV",
                          where=f"{path} line {reader.line_num}") from None
    if not records:
        raise ConfigError("--cases", str(path), "a CSV file with a header row")
    cols = [c.strip() for c in records[0][1]]
    for c in cols:
        if c not in known:
            raise ConfigError(f"{path}: column {c!r}", c, "one of " + ", ".join(known))
        if cols.count(c) > 1:
            raise ConfigError(f"{path}: column {c!r}", c,
                              f"each column once (it appears {cols.count(c)} times)")
    required = _required_pose(path, set(cols), cli)
    rows = []
    for line, rec in records[1:]:
        if len(rec) != len(cols):
            raise ConfigError("cells", len(rec), f"{len(cols)}, one per header column",
                              where=f"{path} line {line}")
        rows.append({k: v.strip() for k, v in zip(cols, rec, strict=True)})
    if not rows:
        raise ConfigError("rows", 0, "at least one row below the header", where=str(path))
    return rows, required


def _required_pose(path: Path, cols: set[str], cli: set[str]) -> tuple[str, ...]:
    """The pose columns a cases file must have: one complete form, named by the header
    or by command-line options."""
    polar, cart = (set(f) for f in POSE_COLUMNS)
    if cols & polar and cols & cart:
        raise ConfigError(f"{path}: columns", ", ".join(sorted(cols & (polar | cart))),
                          "either distance, heading or x, y, theta, not both")
    form = POSE_COLUMNS[1] if cols & cart or (cli & cart and not cols & polar) else POSE_COLUMNS[0]
    for k in form:
        if k not in cols and k not in cli:
            raise ConfigError("columns", ", ".join(sorted(cols)),
                              "the pose of every row: columns distance and heading, or x, y "
                              f"and theta ({k!r} is missing; or give --{k} on the command line)",
                              where=str(path))
    return form


def parse_cell(name: str, text: str | None) -> Any:
    if text is None or text == "":
        return None
    if name in TEXT:
        return text
    try:
        return float(text)
    except ValueError:
        raise ValidationError(name, text, "a number") from None
