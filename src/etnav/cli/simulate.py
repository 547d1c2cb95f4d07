"""CLI command ``etnav simulate``: one run, or a batch from a CSV file."""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from .._atomic import atomic_path
from .._validate import check_choice, check_real
from ..config import decode_utf8
from ..errors import ConfigError, GainBoundWarning, ValidationError
from ..laws.gains import Gains
from ..model.limits import Limits
from ..simulate import initial_pose, simulate
from ..triggers import TRIGGERS, make_trigger
from ._output import fmt
from .app import check_out_file, command, fail

#: Columns accepted in ``--cases`` files (the option names, with ``-`` as ``_``).
CASE_COLUMNS = (
    "distance", "heading", "x", "y", "theta", "k1", "k2", "eta", "u1max", "u2max",
    "trigger", "alpha", "gamma", "rate", "eps", "stop", "t_max",
)
_TEXT = ("trigger", "stop")
#: The pose columns of a ``--cases`` file: one of these sets, complete (or the same
#: options on the command line), so that no row runs from a silently defaulted pose.
POSE_COLUMNS = (("distance", "heading"), ("x", "y", "theta"))
#: Options that only some triggers use: given with another trigger they are errors,
#: not silently ignored.
_ONLY_FOR = {"alpha": ("event",), "gamma": ("event",), "rate": ("periodic", "event")}


def _check_applicable(trigger: str, given: dict[str, Any], prefix: str, where: str) -> None:
    """Reject ``alpha``/``gamma``/``rate`` given for a trigger that does not use them."""
    for key, kinds in _ONLY_FOR.items():
        if given.get(key) is not None and trigger not in kinds:
            raise ValidationError(f"{prefix}{key}", given[key],
                                  f"{prefix}{key} only with {prefix}trigger "
                                  f"{' or '.join(kinds)} ({where} is {trigger})")


def _pose(o: dict[str, Any]) -> np.ndarray:
    """Initial pose from ``x, y, theta`` (rad) or ``distance, heading`` (deg)."""
    xyz = [o.get(k) for k in ("x", "y", "theta")]
    if any(v is not None for v in xyz):
        if o.get("distance") is not None or o.get("heading") is not None:
            raise ValidationError("pose", "x/y/theta and distance/heading",
                                  "either --x/--y/--theta or --distance/--heading, not both")
        x, y, th = (0.0 if v is None else v for v in xyz)
        if o.get("x") is None and o.get("y") is None:
            raise ValidationError("x, y", "not given", "a position when --theta is given")
        return np.array([x, y, th], dtype=float)
    d = check_real("distance", 2.0 if o.get("distance") is None else o["distance"], low=0.0)
    hd = 90.0 if o.get("heading") is None else o["heading"]
    hd = check_real("heading", hd, low=-180.0, high=180.0, low_open=False, high_open=False)
    return initial_pose(d, math.radians(hd))


def _build(o: dict[str, Any]) -> dict[str, Any]:
    """Validated simulate() arguments from option values (None = default)."""
    g = Gains(**{k: o[k] for k in ("k1", "k2", "eta") if o.get(k) is not None})
    lim = Limits(**{k: o[k] for k in ("u1max", "u2max") if o.get(k) is not None})
    trig = make_trigger(o.get("trigger") or "event", alpha=o.get("alpha"),
                        gamma=o.get("gamma"), rate_hz=o.get("rate"))
    eps = check_real("eps", 0.1 if o.get("eps") is None else o["eps"], low=0.0)
    stop = check_choice("stop", o.get("stop") or "crossing", ("crossing", "tick"))
    t_max = None if o.get("t_max") is None else check_real("t_max", o["t_max"], low=0.0)
    return {"x0": _pose(o), "gains": g, "limits": lim, "trigger": trig, "eps": eps,
            "stop": stop, "t_max": t_max}


def _gain_warnings(args: dict[str, Any], strict: bool) -> list[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GainBoundWarning)
        return args["gains"].check(args["limits"], strict=strict)


def _print_table(summary: dict[str, Any], args: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    g, lim = args["gains"], args["limits"]
    tbl = Table(title=f"etnav simulate ({summary['trigger']} trigger)", show_header=True)
    tbl.add_column("quantity")
    tbl.add_column("value", justify="right")
    x0 = args["x0"]
    rows = [
        ("initial pose x, y, theta", f"{x0[0]:.4g} m, {x0[1]:.4g} m, {x0[2]:.4g} rad"),
        ("gains k1, k2, eta", f"{g.k1:.4g}, {g.k2:.4g}, {g.eta:.4g}"),
        ("limits u1max, u2max", f"{lim.u1max:.4g} m/s, {lim.u2max:.4g} rad/s"),
        ("status", summary["message"]),
        ("T (time to eps circle)", f"{summary['T']:.4f} s"),
        ("s (path length)", f"{summary['s']:.4f} m"),
        ("m_s (speed)", fmt(summary["m_s"], ".4f", missing="n/a")),
        ("m_d (distance)", fmt(summary["m_d"], ".4f", missing="n/a")),
        ("m_h (heading)", fmt(summary["m_h"], ".4f", missing="n/a")),
        ("messages sent", str(summary["updates"])),
        ("triggering frequency", fmt(summary["tf"], ".4f", unit=" Hz", missing="n/a")),
        ("final x, y, theta", f"{summary['x']:.4f}, {summary['y']:.4f}, {summary['theta']:.4f}"),
    ]
    for r in rows:
        tbl.add_row(*r)
    Console().print(tbl)


def _read_cases(path: Path, cli: set[str]) -> tuple[list[dict[str, str]], tuple[str, ...]]:
    """Read and check a ``--cases`` file as a whole before any row runs.

    Parameters
    ----------
    path
        The CSV file: UTF-8 text (a byte-order mark is accepted), a header row of
        known, distinct column names, then one or more rows with exactly as many cells.
    cli
        Names of the options given on the command line (they stand in for a column).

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
        if c not in CASE_COLUMNS:
            raise ConfigError(f"{path}: column {c!r}", c, "one of " + ", ".join(CASE_COLUMNS))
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


def _parse_cell(name: str, text: str | None) -> Any:
    if text is None or text == "":
        return None
    if name in _TEXT:
        return text
    try:
        return float(text)
    except ValueError:
        raise ValidationError(name, text, "a number") from None


@command("simulate")
def simulate_cmd(
    distance: Annotated[float | None, typer.Option(help="Initial distance to the waypoint, m (default 2).")] = None,  # noqa: E501
    heading: Annotated[float | None, typer.Option(help="Initial heading error, deg, in [-180, 180] (default 90).")] = None,  # noqa: E501
    x: Annotated[float | None, typer.Option(help="Initial x, m (instead of --distance).")] = None,
    y: Annotated[float | None, typer.Option(help="Initial y, m.")] = None,
    theta: Annotated[float | None, typer.Option(help="Initial heading, rad.")] = None,
    k1: Annotated[float | None, typer.Option(help="Gain k1 > 0 (default 2).")] = None,
    k2: Annotated[float | None, typer.Option(help="Gain k2 > 0 (default 1.5).")] = None,
    eta: Annotated[float | None, typer.Option(help="Gain eta > 0 (default 0.25).")] = None,
    u1max: Annotated[float | None, typer.Option(help="Max linear speed, m/s (0.5).")] = None,
    u2max: Annotated[float | None, typer.Option(help="Max turn rate, rad/s (1.65).")] = None,
    trigger: Annotated[str | None, typer.Option(help="continuous, periodic or event (default event).")] = None,  # noqa: E501
    alpha: Annotated[float | None, typer.Option(help="Event trigger alpha in (0, 1] (1).")] = None,
    gamma: Annotated[float | None, typer.Option(help="Weight gamma > 0 of V (1).")] = None,
    rate: Annotated[float | None, typer.Option(help="Tick rate, Hz (5).")] = None,
    eps: Annotated[float | None, typer.Option(help="Target radius, m (0.1).")] = None,
    stop: Annotated[str | None, typer.Option(help="crossing (exact) or tick.")] = None,
    t_max: Annotated[float | None, typer.Option("--t-max", help="Time limit, s.")] = None,
    strict: Annotated[bool, typer.Option(help="Gains violating (7)/(8) are an error.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    cases: Annotated[Path | None, typer.Option(help="CSV of runs, one per row; columns are option names.")] = None,  # noqa: E501
    plot: Annotated[str | None, typer.Option(help="Save path, heading error, V and controls (PNG, SVG, PDF...).")] = None,  # noqa: E501
) -> None:
    """Simulate one robot regulated to a waypoint at the origin (or a CSV batch)."""
    opts = {"distance": distance, "heading": heading, "x": x, "y": y, "theta": theta,
            "k1": k1, "k2": k2, "eta": eta, "u1max": u1max, "u2max": u2max,
            "trigger": trigger, "alpha": alpha, "gamma": gamma, "rate": rate, "eps": eps,
            "stop": stop, "t_max": t_max}
    if trigger is not None and trigger not in TRIGGERS:
        fail(f"--trigger = {trigger!r} is not allowed; expected one of {', '.join(TRIGGERS)}")
    plot_path = None
    if trigger is not None:
        _check_applicable(trigger, opts, "--", "--trigger")
    if plot is not None:
        if cases is not None:
            raise ValidationError("--plot", plot, "--plot only for one run, not with --cases")
        # checked before the run: a bad name must not cost the run (or print a traceback)
        plot_path = check_out_file("--plot", plot, _plot_suffixes())
    if cases is not None:
        _run_cases(cases, opts, strict)
        return
    args = _build(opts)
    problems = _gain_warnings(args, strict)
    res = simulate(record=plot_path is not None, **args)
    summary = res.summary(0)
    if as_json:
        summary["warnings"] = problems
        typer.echo(json.dumps(summary))
    else:
        for p in problems:
            typer.echo(f"warning: {p}", err=True)
        _print_table(summary, args)
    if plot_path is not None:
        import matplotlib.pyplot as plt

        from ..plots.run import plot_run

        fig = plot_run(res.trajectory(0), eps=args["eps"], gains=args["gains"],
                       limits=args["limits"], title=f"{res.trigger} trigger")
        try:
            with atomic_path(plot_path) as temp:
                fig.savefig(temp, dpi=120, format=plot_path.suffix[1:].lower())
        except (OSError, ValueError) as exc:  # full disk, a format the backend lacks
            fail(f"--plot = {plot!r} could not be written: {exc}")
        finally:
            plt.close(fig)
        if not as_json:
            typer.echo(f"saved {plot_path}")


def _plot_suffixes() -> tuple[str, ...]:
    """File extensions Matplotlib can save (``.png``, ``.svg``, ``.pdf``...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(f".{e}" for e in sorted(FigureCanvasBase.get_supported_filetypes()))


def _run_cases(path: Path, defaults: dict[str, Any], strict: bool) -> None:
    """One JSON line per CSV row, in order; a bad row prints its error and the rest run.

    Exit code 1 if any row was invalid, 0 otherwise.
    """
    cli = {k for k, v in defaults.items() if v is not None}
    rows, required = _read_cases(path, cli)
    n_bad = 0
    for i, row in enumerate(rows, start=1):
        try:
            o = dict(defaults)
            own = {}
            for k, v in row.items():
                parsed = _parse_cell(k, v)
                if parsed is not None:
                    o[k] = own[k] = parsed
            for k in required:
                if o.get(k) is None:
                    raise ValidationError(k, row.get(k, ""),
                                          f"a number (the {k} column is required; "
                                          "this cell is empty)")
            # the row's own alpha/gamma/rate must suit its trigger; a command-line value
            # is a default for the rows whose trigger uses it
            trig = str(o.get("trigger") or "event")
            if trig in TRIGGERS:  # an unknown name is reported by _build
                _check_applicable(trig, own, "", "this row's trigger")
            args = _build(o)
            problems = _gain_warnings(args, strict)
            res = simulate(**args)
            out = {"row": i, **res.summary(0), "warnings": problems}
        except ValidationError as exc:
            n_bad += 1
            out = {"row": i, "converged": False, "status": "invalid_input",
                   "message": f"row {i}: {exc}"}
        typer.echo(json.dumps(out))
    if n_bad:
        typer.echo(f"error: {n_bad} of {len(rows)} rows of {path} were invalid", err=True)
        raise typer.Exit(code=1)
