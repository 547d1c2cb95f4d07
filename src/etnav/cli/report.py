"""CLI command ``etnav report`` (registered on :data:`etnav.cli.app`)."""

from __future__ import annotations

from typing import Annotated

import typer

from .app import check_out_file, command


@command()
def report(
    folder: Annotated[str, typer.Argument(help="Output folder of etnav reproduce, compare, "
                                               "fleet --out or robustness --out.")],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="HTML file to write.", show_default="FOLDER/report.html")] = None,
) -> None:
    """Write one self-contained HTML page (opens offline) of an output folder: its
    tables beside the paper's values, interactive figures, settings, versions and the
    command that reruns it."""
    from pathlib import Path

    from ..report import make_report
    from ..report.read import detect_kind

    detect_kind(folder)  # a bad folder is an error before any work
    target = check_out_file("--out", out if out is not None else
                            str(Path(folder) / "report.html"), (".html", ".htm"))
    path = make_report(folder, target)
    typer.echo(f"report written to {path}")
