"""CLI command ``etnav compare`` (registered on :data:`etnav.cli.app`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from .._progress import on_terminal
from .app import check_out_file, command, fail

_REP = "repeat, or a comma list"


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
    fleet: Annotated[str | None, typer.Option(
        "--fleet", metavar="SCENARIO", help="Also run every pair, with its deployed point, "
        "on this fleet scenario (TOML file or built-in name), collision avoidance off and "
        "on: the settings' [fleet] table.")] = None,
    avoidance: Annotated[list[str] | None, typer.Option(
        help=f"Fleet: onboard collision avoidance on or off (on, off); {_REP}.",
        show_default="off,on")] = None,
    margin: Annotated[list[str] | None, typer.Option(
        help=f"Fleet: separation the avoidance keeps beyond the footprints, m; {_REP} "
        "(avoidance on).", show_default="the filter's")] = None,
    sense_radius: Annotated[list[str] | None, typer.Option(
        "--sense-radius", help=f"Fleet: how far each robot senses, m; {_REP} (avoidance "
        "on).", show_default="the filter's")] = None,
    fleet_size: Annotated[list[str] | None, typer.Option(
        "--fleet-size", help="Fleet: robot density, each cell runs the scenario's first N "
        f"robots on its map; {_REP}.", show_default="all of them")] = None,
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
    s = _with_fleet(s, fleet, {"avoidance": avoidance, "margin": margin,
                               "sense_radius": sense_radius, "fleet_size": fleet_size})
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


def _with_fleet(s: Any, scenario: str | None, axes: dict[str, list[str] | None]) -> Any:
    """The settings with ``--fleet`` and its axes in their ``[fleet]`` table (None: the
    settings as given, or the defaults' None where nothing is given)."""
    import dataclasses

    from ..errors import ConfigError, ValidationError
    from ..study.compare_fleet import FleetCompare
    from ..study.compare_settings import CompareSettings
    from ._robust import FLEET_OPTIONS, fleet_settings_from_options

    given = {k: v for k, v in axes.items() if v is not None}
    if scenario is None and not given:
        return s
    base = None if s is None else s.fleet
    if scenario is None and base is None:
        opt = FLEET_OPTIONS[next(iter(given))]
        fail(f"{opt} needs --fleet SCENARIO (or a [fleet] table in --settings)")
    fs = fleet_settings_from_options(given)  # each option checked, errors naming it
    fc = base or FleetCompare(scenario=scenario or "clutter")
    kw: dict[str, Any] = {k: getattr(fs, k) for k in given}
    if scenario is not None:
        kw["scenario"] = scenario
    try:
        fc = dataclasses.replace(fc, **kw)
        fc.load()  # the scenario exists, and has the robots of --fleet-size
    except ValidationError as exc:
        if isinstance(exc, ConfigError) and exc.field != "scenario":
            fail(str(exc))  # a malformed scenario file: its own message
        f = exc.field.split("[")[0]
        opt = FLEET_OPTIONS.get(f, "--fleet")
        fail(f"{opt}{exc.field[len(f):]} = {exc.value!r} is not allowed; expected "
             f"{exc.allowed}")
    return dataclasses.replace(s or CompareSettings(), fleet=fc)
