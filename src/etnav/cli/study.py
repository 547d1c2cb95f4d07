"""CLI commands ``etnav tune``, ``etnav reproduce`` and ``etnav robustness`` (registered on
:data:`etnav.cli.app`; the robustness studies over the stages are in :mod:`etnav.cli._robust`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from .._progress import on_terminal
from ..errors import ValidationError
from ._compile import compile_notice
from ._output import number_list, writing, written_json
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
    import contextlib

    # the chunk store is a folder: one writer at a time (its lock names etnav tune)
    with (contextlib.nullcontext() if store_path is None
          else writing(store_path, "tune", "--store")):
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
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print a JSON summary: the files written, the chunks and Table I.")
    ] = False,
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

    compile_notice("simulate", paper=True)  # law (5) with (9), no stages
    chosen = _settings(settings) if settings is not None else None
    if tie is not None:
        # --tie changes the given settings, or else the folder's (a resume), or else the
        # defaults; settings that then differ from the folder's are refused as usual
        if chosen is None:
            saved = Path(out) / "settings.toml"
            chosen = _settings(saved if saved.is_file() else None)
        chosen = chosen.replace(tie=tie)
    from .._manifest import write_manifest

    rerun = ["reproduce", "--out", out, "--settings", str(Path(out) / "settings.toml")]
    try:
        with writing(out, "reproduce"):  # the manifest (the files' records) too
            rep = run(out, chosen,
                      scheduler=scheduler, local_cluster=local_cluster,
                      progress=on_terminal(not quiet), force=force, notify=note)
            write_manifest(rep.out, "reproduce", rerun, key=rep.stats["key"],
                           files=[p.name for p in rep.files.values()])
    except KeyboardInterrupt:
        # Typer would turn this into a silent exit 130: say what is kept and how to go on
        typer.echo(f"interrupted: finished chunks are kept in {Path(out) / 'chunks'}; resume "
                   f"with: etnav reproduce --out {shlex.quote(out)}", err=True)
        # SystemExit, not typer.Exit: cli.main would add its generic "interrupted" line
        raise SystemExit(130) from None
    st = rep.stats
    if as_json:
        import pandas as pd

        table = rep.files.get("table1_csv")
        typer.echo(json.dumps(written_json(rep.out, rep.files, st) | {
            "table1": [] if table is None else json.loads(
                pd.read_csv(table).to_json(orient="records"))}))
        return
    if not quiet:
        typer.echo(rep.files["table1_md"].read_text())
    typer.echo(f"{rep.out}: {st['chunks']} chunks ({st['computed']} computed, "
               f"{st['reused']} reused) in {st['total_s']:.1f} s")


#: The default of a stage axis: none in the single-robot study, the scenario's value in a
#: fleet's.
_OWN0 = "single 0, fleet the scenario's"
#: A list option of ``robustness``: repeat it, or give a comma list.
_REP = "repeat, or a comma list"


def _list(help: str, default: str, *names: str) -> Any:
    """A list option (its default: ``None``, not given)."""
    return typer.Option(*names, help=help, show_default=default)


@command()
def robustness(
    scenario: Annotated[str | None, typer.Argument(
        metavar="SCENARIO", help="Scenario TOML file or built-in name (the fleet studies); "
        "leave out for the single-robot study.")] = None,
    loss: Annotated[list[str] | None, _list(
        f"Fleet: loss rates (bursty, both links); {_REP}. With a stage option the links are "
        "the scenario's unless --loss or --net-delay is given.", "0,0.1,0.2,0.3")] = None,
    net_delay: Annotated[list[str] | None, _list(
        f"Fleet: network delays, each way, s; {_REP}.", "0,0.05,0.1,0.2", "--net-delay")] = None,
    delay: Annotated[list[str] | None, _list(
        f"Actuator: input delays, s; {_REP} (both studies).", _OWN0)] = None,
    mean_burst: Annotated[float | None, typer.Option(
        help="Fleet: mean loss burst, ticks.", show_default="4")] = None,
    single: Annotated[bool, typer.Option(
        "--single", help="Run the single-robot study (the stage axes below).")] = False,
    settings: Annotated[Path | None, typer.Option(
        help="Single robot: a settings TOML (as written into --out); options override it.")
    ] = None,
    method: Annotated[list[str] | None, typer.Option(
        help="Single robot: law/trigger/observer, e.g. efimov/event/ekf (repeat it).",
        show_default="efimov/event/none and efimov/event/ekf")] = None,
    observer: Annotated[list[str] | None, _list(
        f"Fleet: observer kinds none, predictor, ekf; {_REP} (single robot: part of "
        "--method).", "the scenario's")] = None,
    noise_xy: Annotated[list[str] | None, _list(
        f"Sensor: position noise std values, m; {_REP}.", _OWN0, "--noise-xy")] = None,
    noise_theta: Annotated[list[str] | None, _list(
        f"Sensor: heading noise std values, rad; {_REP}.", _OWN0, "--noise-theta")] = None,
    p_drop: Annotated[list[str] | None, _list(
        f"Sensor: dropout probabilities, in [0, 1); {_REP}.", _OWN0, "--p-drop")] = None,
    disturbance: Annotated[list[str] | None, _list(
        "Actuator: disturbance bounds, m/s and rad/s; one value D or pair D1,D2 each "
        "(repeat it for more).", _OWN0)] = None,
    slip: Annotated[list[str] | None, _list(
        "Actuator: slip factors (> 0); one value S or pair S1,S2 each (repeat it for more).",
        "single 1, fleet the scenario's")] = None,
    distance: Annotated[list[str] | None, _list(
        f"Single robot: initial distances, m; {_REP}.", "0.5,2,5", "--distance", "-d")] = None,
    heading: Annotated[list[str] | None, _list(
        f"Single robot: initial heading errors, deg; {_REP}.", "10,50,90,130,170")] = None,
    avoidance: Annotated[list[str] | None, _list(
        f"Fleet: onboard collision avoidance on or off (on, off); {_REP}.",
        "the scenario's")] = None,
    margin: Annotated[list[str] | None, _list(
        f"Fleet: separation the avoidance keeps beyond the footprints, m; {_REP} "
        "(avoidance on).", "the filter's")] = None,
    sense_radius: Annotated[list[str] | None, _list(
        f"Fleet: how far each robot senses, m; {_REP} (avoidance on).", "the filter's",
        "--sense-radius")] = None,
    fleet_size: Annotated[list[str] | None, _list(
        f"Fleet: robot density, each cell runs the scenario's first N robots on its map; "
        f"{_REP}.", "all of them", "--fleet-size")] = None,
    reps: Annotated[int | None, typer.Option(
        help="Monte Carlo repetitions per cell.", show_default="single 10, fleet 5")] = None,
    seed: Annotated[int | None, typer.Option(
        help="Seed; fleet: of repetition 0, repetition r runs with seed + r.",
        show_default="single 0, fleet the scenario's")] = None,
    out: Annotated[str, typer.Option("--out", "-o",
                                     help="Folder: results (resumable), table and plot.")]
    = "robustness",
    json_out: Annotated[bool, typer.Option("--json", help="Print the rows as JSON.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    scheduler: _Sched = None,
    local_cluster: _Local = None,
) -> None:
    """Sweep loss rate x network delay for a fleet SCENARIO; with a stage option
    (--noise-xy --noise-theta --p-drop --delay --disturbance --slip --observer
    --avoidance --margin --sense-radius --fleet-size --reps --seed) any grid over the
    stages, the onboard collision avoidance, the robot density and the links for the
    SCENARIO, with repetitions over seeds and 95 % intervals; without a SCENARIO the
    single-robot study: any grid over the stages for chosen law/trigger/observer
    methods, with Monte Carlo repetitions and 95 % intervals.

    --delay is the actuator's input delay and --net-delay the network's, in every study.

    Interrupted sweeps resume: OUT/<name>_robustness.jsonl (fleet, loss x delay),
    OUT/<name>_robustness_stages.jsonl (fleet, stages) or OUT/single_robustness.jsonl
    keeps one row per finished cell, keyed by a hash of every setting of the cell; only
    rows with a matching key are reused. --scheduler or --local-cluster runs the cells on
    Dask workers, with the same rows."""
    from ..study.store import check_executor
    from ._robust import fleet_settings_from_options, run_fleet, run_single, settings_from_options

    try:  # before anything runs
        check_executor(scheduler, local_cluster)
    except ValidationError as exc:
        fail(f"--{exc.field.replace('_', '-')} = {exc.value!r} is not allowed; expected "
             f"{exc.allowed.replace('local_cluster', '--local-cluster')}")
    ex = {"scheduler": scheduler, "local_cluster": local_cluster}

    folder = Path(out)
    single_only = {"--single": single or None, "--settings": settings, "--method": method,
                   "--distance": distance, "--heading": heading}
    stage = {"--noise-xy": noise_xy, "--noise-theta": noise_theta, "--p-drop": p_drop,
             "--delay": delay, "--disturbance": disturbance, "--slip": slip}
    avoid = {"--avoidance": avoidance, "--margin": margin, "--sense-radius": sense_radius}
    fleet_stage = {**stage, "--observer": observer, **avoid, "--fleet-size": fleet_size,
                   "--reps": reps, "--seed": seed}
    if scenario is None:
        given = [k for k, v in {**single_only, **fleet_stage}.items() if v is not None]
        if not given:
            fail("robustness needs a SCENARIO (the fleet study) or --single (the "
                 "single-robot study)")
        for opt, v in (("--loss", loss), ("--net-delay", net_delay),
                       ("--mean-burst", mean_burst), *avoid.items(),
                       ("--fleet-size", fleet_size)):
            if v is not None:
                fail(f"{opt} = {_text(v)!r} is not allowed without a SCENARIO; it belongs "
                     "to the fleet study (the single-robot study has no network)")
        if observer is not None:
            fail(f"--observer = {_text(observer)!r} is not allowed without a SCENARIO; in "
                 "the single-robot study the observer is part of --method law/trigger/observer")
        st = settings_from_options(settings, {
            "methods": method, "noise_xy": noise_xy, "noise_theta": noise_theta,
            "p_drop": p_drop, "delay": delay, "disturbance": disturbance, "slip": slip,
            "distances": distance, "headings_deg": heading, "reps": reps, "seed": seed})
        try:
            run_single(st, folder, json_out, quiet, ex)
        except OSError as exc:
            fail(f"--out = {out!r}: {type(exc).__name__}: {exc.strerror or exc}")
        return
    given = [k for k, v in single_only.items() if v is not None]
    if given:
        fail(f"{given[0]} is not allowed with a SCENARIO; it belongs to the single-robot "
             "study (leave SCENARIO out)")
    if all(v is None for v in fleet_stage.values()):
        _fleet_links(scenario, loss, net_delay, mean_burst, folder, json_out, quiet, ex)
        return
    from ..fleet.scenario import load_scenario

    fs = fleet_settings_from_options({
        "observers": observer, "losses": loss, "delays": net_delay, "mean_burst": mean_burst,
        "noise_xy": noise_xy, "noise_theta": noise_theta, "p_drop": p_drop, "tau": delay,
        "disturbance": disturbance, "slip": slip, "avoidance": avoidance, "margin": margin,
        "sense_radius": sense_radius, "fleet_size": fleet_size, "reps": reps, "seed": seed})
    if delay is not None and all(v is None for k, v in fleet_stage.items() if k != "--delay"):
        from .app import note  # the old spelling of the loss x delay study, said once

        note("--delay is the actuator's input delay (a stage axis); the network delay "
             "is --net-delay")
    sc = load_scenario(scenario)
    if fleet_size is not None and max(fs.fleet_size) > sc.n_robots:
        fail(f"--fleet-size = {max(fs.fleet_size)} is not allowed; expected an integer in "
             f"[1, {sc.n_robots}] (the robots of {sc.name})")
    rerun = ["robustness", scenario]
    for opt, v in {"--loss": loss, "--net-delay": net_delay, "--mean-burst": mean_burst,
                   **fleet_stage}.items():
        for item in [] if v is None else v if isinstance(v, list) else [v]:
            rerun += [opt, f"{item:g}" if isinstance(item, float) else str(item)]
    rerun += ["--out", out]
    compile_notice("fleet", robots=len(sc.x0))
    try:
        run_fleet(sc, fs, folder, rerun, json_out, quiet, source=scenario, executor=ex)
    except OSError as exc:
        fail(f"--out = {out!r}: {type(exc).__name__}: {exc.strerror or exc}")


def _text(v: Any) -> str:
    """A list option's values as one comma list (for messages)."""
    return ",".join(v) if isinstance(v, list) else str(v)


def _fleet_links(scenario: str, losses: list[str] | None, delays: list[str] | None,
                 mean_burst: float | None, out: Path, json_out: bool, quiet: bool,
                 executor: dict[str, Any] | None = None) -> None:
    """The loss x network delay study of ``etnav robustness SCENARIO`` (no stage option)."""
    import warnings

    from .._atomic import atomic_path
    from .._folder import out_path
    from .._progress import progress_bar
    from ..fleet.scenario import load_scenario
    from ..plots.fleet import plot_robustness
    from ..study.robustness import robustness_sweep
    from .fleet import _copy_scenario

    ls = number_list("--loss", losses) or [0.0, 0.1, 0.2, 0.3]
    ds = number_list("--net-delay", delays) or [0.0, 0.05, 0.1, 0.2]
    loss, delay = (",".join(f"{v:g}" for v in vs) for vs in (ls, ds))
    mean_burst = 4.0 if mean_burst is None else mean_burst

    def show(message: Any, *args: Any, **kwargs: Any) -> None:
        typer.echo(f"warning: {message}", err=True)

    try:
        sc = load_scenario(scenario)
        if out.exists() and not out.is_dir():
            fail(f"--out = {str(out)!r} is not allowed; expected a folder (it is a file)")
        compile_notice("fleet", robots=len(sc.x0))
        prog = progress_bar(on_terminal(not quiet))
        task = prog.add_task(f"robustness {sc.name}", total=1.0, info="")
        names = [f"{sc.name}_robustness.{e}" for e in ("parquet", "png")]
        names.append(f"{sc.name}_scenario.toml")
        paths = [out_path(out, n) for n in names]  # every output inside --out
        with writing(out, "robustness"), prog, warnings.catch_warnings():
            warnings.showwarning = show

            def cb(done: int, total: int) -> None:
                prog.update(task, total=total, completed=done, info=f"{done}/{total} cells")

            # validates the whole grid (and creates --out) before the first cell runs
            df = robustness_sweep(sc, losses=ls, delays=ds, mean_burst=mean_burst,
                                  out=out / f"{sc.name}_robustness.jsonl", progress=cb,
                                  **(executor or {}))
            import matplotlib.pyplot as plt

            with atomic_path(paths[0]) as tmp:
                df.to_parquet(tmp)
            fig = plot_robustness(df)
            with atomic_path(paths[1]) as tmp:
                fig.savefig(tmp, dpi=120, format="png")
            plt.close(fig)
            from .._manifest import write_manifest

            _copy_scenario(scenario, paths[2])
            write_manifest(out, "robustness", ["robustness", scenario, "--loss", loss,
                                               "--net-delay", delay, "--mean-burst",
                                               f"{mean_burst:g}", "--out", str(out)],
                           scenario=sc.name, files=names)
    except OSError as exc:
        fail(f"--out = {str(out)!r}: {type(exc).__name__}: {exc.strerror or exc}")
    if json_out:
        typer.echo(df.to_json(orient="records"))
        return
    cols = ["trigger", "loss", "delay", "completed", "time_s", "messages_per_robot_s",
            "watchdog_stops"]
    typer.echo(df[cols].to_string(index=False))
    typer.echo(f"results written to {out}")
