"""CLI command ``etnav compare`` (registered on :data:`etnav.cli.app`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .._progress import on_terminal
from .app import check_out_file, command, fail


@command("compare")
def compare_cmd(
    out: Annotated[str, typer.Option("--out", "-o", help="Output folder.")] = "etnav-compare",
    settings: Annotated[Path | None, typer.Option(
        "--settings", help="Compare settings TOML (e.g. a saved settings.toml, or one "
                           "written by --write-settings).")] = None,
    write_settings: Annotated[str | None, typer.Option(
        "--write-settings", help="Write the settings (the defaults, or --settings) to this "
                                 ".toml file and exit: a template to edit.")] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace the settings of a folder that holds other results.")
    ] = False,
    figures: Annotated[bool, typer.Option(
        "--figures/--no-figures", help="Write pareto and trajectories (PNG, SVG).")] = True,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address, tcp://HOST:PORT.")] = None,
    local_cluster: Annotated[int | None, typer.Option(
        "--local-cluster", help="Start N local Dask worker processes.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")] = False,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print a JSON summary: the files written, the chunks and the summary "
                       "table (one row per pair).")] = False,
) -> None:
    """Tune every registered (law, trigger) pair with the score (11) plus a communication
    weight on the paper's 54 conditions, evaluate them on held-out random poses, and
    write compare.csv, heldout.csv, summary.md and figures into one folder.

    Stored chunks (one per pair) are reused: an interrupted run continues where it
    stopped when rerun with the same --out. Laws or triggers of the settings that are
    not registered are skipped, with a note in summary.md."""
    import json
    import shlex

    from ..study.compare import compare
    from ..study.compare_settings import CompareSettings

    s = CompareSettings.from_toml(settings) if settings is not None else None
    if write_settings is not None:
        path = check_out_file("--write-settings", write_settings, (".toml",))
        (s or CompareSettings()).to_toml(path)
        typer.echo(json.dumps({"settings": str(path)}) if as_json else f"wrote {path}")
        return
    if not out.strip():
        fail(f"--out = {out!r} is not allowed; expected a folder path (not empty)")

    def note(message: str) -> None:
        typer.echo(message, err=True)

    from .._manifest import write_manifest
    from ._output import writing

    rerun = ["compare", "--out", out, "--settings", str(Path(out) / "settings.toml")]
    try:
        with writing(out, "compare"):  # the manifest (the files' records) too
            rep = compare(out, s, scheduler=scheduler, local_cluster=local_cluster,
                          progress=on_terminal(not quiet), figures=figures, force=force,
                          notify=note)
            write_manifest(rep.out, "compare", rerun, key=rep.stats["key"],
                           files=[p.name for p in rep.files.values()])
    except KeyboardInterrupt:
        typer.echo(f"interrupted: finished chunks are kept in {Path(out) / 'chunks'}; resume "
                   f"with: etnav compare --out {shlex.quote(out)}", err=True)
        raise SystemExit(130) from None
    st = rep.stats
    if as_json:
        from ._output import written_json

        typer.echo(json.dumps(written_json(rep.out, rep.files, st) | {
            "notes": list(rep.notes),
            "summary": json.loads(rep.summary.to_json(orient="records"))}))
        return
    if not quiet:
        typer.echo(rep.files["summary.md"].read_text())
    typer.echo(f"{rep.out}: {st['chunks']} pairs ({st['computed']} computed, "
               f"{st['reused']} reused) in {st['total_s']:.1f} s")
