"""Reading a ``--cases`` CSV file of ``etnav simulate`` as a whole, before any row runs;
the pose and the waypoint of a run from its options or its row (:func:`pose_of`,
:func:`goal_of`)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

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
    goal = [c for c in ("goal_x", "goal_y") if c in cols]
    if len(goal) == 1:  # every row would fail alike: the file is malformed
        raise ConfigError("columns", ", ".join(cols), "both goal_x and goal_y, or neither "
                          f"({'goal_y' if goal == ['goal_x'] else 'goal_x'!r} is missing)",
                          where=str(path))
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


def pose_of(o: dict[str, Any], row: bool = False) -> np.ndarray:
    """Initial pose from ``x, y, theta`` (rad) or ``distance, heading`` (deg); an error
    names the option (``--heading``), or the column of a ``--cases`` row (``row``)."""
    import numpy as np

    from .._validate import MAX_COORD, check_real
    from ..simulate import initial_pose

    xyz = [o.get(k) for k in ("x", "y", "theta")]
    if any(v is not None for v in xyz):
        if o.get("distance") is not None or o.get("heading") is not None:
            raise ValidationError("pose", "x/y/theta and distance/heading",
                                  "either --x/--y/--theta or --distance/--heading, not both")
        x, y, th = (0.0 if v is None else v for v in xyz)
        if o.get("x") is None and o.get("y") is None:
            raise ValidationError("x, y" if row else "--x, --y", "not given",
                                  "a position when --theta is given")
        return np.array([x, y, th], dtype=float)
    dash = "" if row else "--"
    d = check_real(f"{dash}distance", 2.0 if o.get("distance") is None else o["distance"], low=0.0,
                   high=MAX_COORD)
    hd = 90.0 if o.get("heading") is None else o["heading"]
    hd = check_real(f"{dash}heading", hd, low=-180.0, high=180.0, low_open=False, high_open=False)
    return initial_pose(d, math.radians(hd))


def goal_of(o: dict[str, Any], row: bool = False) -> np.ndarray | None:
    """The waypoint from a row's ``goal_x, goal_y`` cells (both or neither) or else from
    ``--goal X Y``, world frame, m; None for the origin."""
    import numpy as np

    from .._validate import MAX_COORD, check_real

    gx, gy = o.get("goal_x"), o.get("goal_y")
    if gx is None and gy is None:
        if o.get("goal") is None:
            return None
        (gx, gy), names = o["goal"], ("--goal X", "--goal Y")
    elif gx is None or gy is None:
        raise ValidationError("goal_x, goal_y", f"{gx}, {gy}", "both cells or neither")
    else:
        names = ("goal_x", "goal_y") if row else ("--goal X", "--goal Y")
    return np.array([check_real(k, v, low=-MAX_COORD, high=MAX_COORD, low_open=False)
                     for k, v in zip(names, (gx, gy), strict=True)], dtype=float)


def dashed(make: Any, name: str, params: dict[str, Any], opts: dict[str, str], many: str,
            o: dict[str, Any], row: bool) -> Any:
    """``make(name, **params)``; a bad parameter is named by its option (``--k1``,
    ``--tparam sigma``), or by its column in a ``--cases`` row."""
    try:
        return make(name, **params)
    except ValidationError as exc:
        if row or exc.field not in params:
            raise
        key = next((k for k, v in opts.items() if v == exc.field and o.get(k) is not None), None)
        raise ValidationError(f"--{key}" if key else f"{many} {exc.field}", exc.value,
                              exc.allowed) from None
