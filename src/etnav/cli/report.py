"""CLI command ``etnav report`` (registered on :data:`etnav.cli.app`)."""

from __future__ import annotations

from typing import Annotated

import typer

from ..errors import ConfigError, EtnavError
from .app import check_out_file, command, fail


@command()
def report(
    folder: Annotated[str, typer.Argument(metavar="FOLDER", help="Output folder of etnav "
                                          "reproduce, compare, fleet --out or robustness --out.")],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="HTML file to write.", show_default="FOLDER/report.html")] = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the page's path and the notes as one JSON object.")] = False,
    quiet: Annotated[bool, typer.Option(
        "--quiet", "-q", help="No progress bar or notes on stderr.")] = False,
) -> None:
    """Write one self-contained HTML page (opens offline) of an output folder: its
    tables beside the paper's values, interactive figures, settings, versions and the
    command that reruns it."""
    import contextlib
    from pathlib import Path

    from .._folder import folder_lock
    from ..report import make_report
    from ..report.read import detect_kind

    try:
        detect_kind(folder)  # a bad folder is an error before any work
    except ConfigError:  # a damaged table: say so from its records where it has them
        from ..report.verify import verify

        verify(Path(folder))
        raise
    target = check_out_file("--out", out if out is not None else
                            str(Path(folder) / "report.html"), (".html", ".htm"))
    notes: list[str] = []
    # a page written into the folder: the folder's lock (not while a command writes it)
    inside = target.resolve().parent == Path(folder).resolve()
    with folder_lock(folder, "report") if inside else contextlib.nullcontext():
        try:
            path = make_report(folder, target, notes=notes)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            if isinstance(exc, EtnavError):
                raise
            # the last net: a file the checks let through that the page cannot draw
            fail(f"{folder}: a file of the folder is not as etnav writes it "
                 f"({type(exc).__name__}: {exc})")
    if as_json:
        import json

        typer.echo(json.dumps({"report": str(path), "folder": folder, "notes": notes}))
        return
    for n in notes if not quiet else ():
        typer.echo(f"note: {n}", err=True)
    typer.echo(f"report written to {path}")
