"""CLI commands ``etnav tune`` and ``etnav reproduce`` (registered on :data:`etnav.cli.app`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from .._progress import on_terminal
from ._compile import compile_notice
from ._output import number_list
from .app import check_out_file, check_out_folder, command, fail


def _settings(path: Path | None, **changes: Any) -> Any:
    from ..study.settings import SweepSettings

    s = SweepSettings.from_toml(path) if path is not None else SweepSettings()
    changes = {k: v for k, v in changes.items() if v}
    return s.replace(**changes) if changes else s


def _with_w_c(s: Any, w_c: float | None) -> Any:
    if w_c is None:
        return s
    import dataclasses

    return s.replace(priorities=tuple(dataclasses.replace(p, w_c=w_c) for p in s.priorities))


_Sched = Annotated[str | None, typer.Option(
    "--scheduler", help="Dask scheduler address, tcp://HOST:PORT.")]
_Local = Annotated[int | None, typer.Option(
    "--local-cluster", help="Start N local Dask worker processes.")]
_Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")]
_Settings = Annotated[Path | None, typer.Option(
    "--settings", help="Sweep settings TOML (e.g. a saved settings.toml).")]


@command()
def tune(
    distance: Annotated[list[str] | None, typer.Option(
        "--distance", "-d", help="Initial distance(s) d, m (repeat, or a comma list).",
        show_default="0.5,2,5")] = None,
    heading: Annotated[list[str] | None, typer.Option(
        "--heading", help="Initial heading error(s), deg (repeat, or a comma list).",
        show_default="5..175 by 10")] = None,
    settings: _Settings = None,
    w_c: Annotated[float | None, typer.Option(
        "--w-c", help="Communication weight for every priority.")] = None,
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="Write every run (.parquet or .csv).")] = None,
    store: Annotated[str | None, typer.Option(
        "--store", help="Folder for resumable chunk storage.")] = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the best parameters as JSON.")] = False,
    scheduler: _Sched = None,
    local_cluster: _Local = None,
    quiet: _Quiet = False,
) -> None:
    """Sweep k1, k2/k2_min, eta/eta_min (then alpha, gamma) per condition; print the best."""
    from .._atomic import atomic_path
    from ..study.sweep import sweep

    # outputs are checked before the sweep, so a bad name does not cost the sweep
    out_path = None if out is None else check_out_file("--out", out, (".parquet", ".csv"))
    store_path = None if store is None else check_out_folder("--store", store)
    s = _with_w_c(_settings(settings, distances=number_list("--distance", distance),
                            headings_deg=number_list("--heading", heading)), w_c)
    compile_notice("simulate")
    res = sweep(s, store=store_path, scheduler=scheduler, local_cluster=local_cluster,
                progress=on_terminal(not quiet))
    cols = ["d", "heading_deg", "priority", "controller", "k1", "k2", "eta", "alpha", "gamma",
            "m_s", "m_d", "m_h", "tf", "messages_saved"]
    best = res.best[cols]
    if out_path is not None:
        try:
            with atomic_path(out_path) as temp:  # a killed write leaves no half file
                if out_path.suffix.lower() == ".csv":
                    res.runs.to_csv(temp, index=False)
                else:
                    res.runs.to_parquet(temp, index=False)
        except OSError as exc:
            fail(f"--out = {out!r} could not be written: {exc}")
    if as_json:
        typer.echo(json.dumps(json.loads(best.to_json(orient="records")), indent=1))
    else:
        typer.echo(best.to_string(index=False, float_format=lambda v: f"{v:.4g}"))


@command()
def reproduce(
    out: Annotated[str, typer.Option("--out", "-o", help="Output folder.")] = "etnav-reproduce",
    settings: _Settings = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace the settings of a folder that holds other results (its "
                        "old outputs are deleted; stored chunks are kept).")] = False,
    tie: Annotated[str | None, typer.Option(
        "--tie", help="Reading of a tie in (9): send (>=, as printed; the default) or hold "
                      "(>, the strict reading). Table I shows the hold TF in any case.")
    ] = None,
    scheduler: _Sched = None,
    local_cluster: _Local = None,
    quiet: _Quiet = False,
) -> None:
    """Reproduce Sections V-VI: sweeps, Figure 1, Table I, Pareto view, in one folder.

    Stored chunks are reused: an interrupted run (Ctrl-C, kill) continues where it
    stopped when rerun with the same --out. Without --settings, a folder that already
    has a settings.toml is continued with those settings (said on stderr); --settings
    that differ from the folder's are refused unless --force. One process at a time
    writes into a folder (OUT/.lock); report.json is written last, beside complete
    outputs only."""
    import shlex

    from ..study.reproduce import reproduce as run

    if not out.strip():
        fail(f"--out = {out!r} is not allowed; expected a folder path (not empty)")

    def note(message: str) -> None:
        typer.echo(message, err=True)

    compile_notice("simulate")
    chosen = _settings(settings) if settings is not None else None
    if tie is not None:
        # --tie changes the given settings, or else the folder's (a resume), or else the
        # defaults; settings that then differ from the folder's are refused as usual
        if chosen is None:
            saved = Path(out) / "settings.toml"
            chosen = _settings(saved if saved.is_file() else None)
        chosen = chosen.replace(tie=tie)
    try:
        rep = run(out, chosen,
                  scheduler=scheduler, local_cluster=local_cluster,
                  progress=on_terminal(not quiet), force=force, notify=note)
    except KeyboardInterrupt:
        # Typer would turn this into a silent exit 130: say what is kept and how to go on
        typer.echo(f"interrupted: finished chunks are kept in {Path(out) / 'chunks'}; resume "
                   f"with: etnav reproduce --out {shlex.quote(out)}", err=True)
        # SystemExit, not typer.Exit: cli.main would add its generic "interrupted" line
        raise SystemExit(130) from None
    from .._manifest import write_manifest

    rerun = ["reproduce", "--out", out, "--settings", str(Path(out) / "settings.toml")]
    write_manifest(rep.out, "reproduce", rerun, key=rep.stats["key"])
    st = rep.stats
    if not quiet:
        typer.echo(rep.files["table1_md"].read_text())
    typer.echo(f"{rep.out}: {st['chunks']} chunks ({st['computed']} computed, "
               f"{st['reused']} reused) in {st['total_s']:.1f} s")
