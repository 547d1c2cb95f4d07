"""The studies of ``etnav robustness`` over the stages (the command is in
:mod:`etnav.cli.study`):

* the single-robot study (``--single``, a settings file or stage axes, no scenario):
  the options into :class:`~etnav.study.stages_sweep.StageSweepSettings`,
  :func:`~etnav.study.stages_sweep.stage_sweep` into ``--out``, the table, the settings
  and the figures;
* the fleet study over the stages (a scenario with a stage axis, ``--observer``,
  ``--reps`` or ``--seed``): the options into
  :class:`~etnav.study.fleet_stages_sweep.FleetSweepSettings`,
  :func:`~etnav.study.fleet_stages_sweep.fleet_stage_sweep` into ``--out``, the table
  and the figures.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from .._atomic import atomic_path, atomic_write_text
from .._folder import out_path
from .._manifest import file_records
from .._progress import on_terminal, progress_bar
from ..errors import ValidationError
from ..report.read_stages import NO_INTERVAL, repetitions
from ._output import writing
from .app import fail

#: Option of each settings field (for messages), and the fields an axis option sets.
OPTIONS = {"noise_xy": "--noise-xy", "noise_theta": "--noise-theta", "p_drop": "--p-drop",
           "delay": "--delay", "disturbance": "--disturbance", "slip": "--slip",
           "methods": "--method", "distances": "--distance", "headings_deg": "--heading",
           "reps": "--reps", "seed": "--seed"}
#: The files the single-robot study writes into ``--out``.
JSONL, TABLE, SETTINGS = "single_robustness.jsonl", "single_robustness.parquet", "settings.toml"
#: The single-robot study's records of its files (:func:`etnav._manifest.file_records`).
RECORDS = "single_robustness_files.json"


def _numbers(option: str, texts: list[str] | str, pairs: bool) -> list[Any]:
    """The values of a list option, repeated or comma lists (``["0,0.05"]`` ->
    ``[0.0, 0.05]``). With ``pairs`` (``--disturbance``, ``--slip``) each repeat is one
    value, a number or a pair ``u1,u2`` (``["0.05,0.1", "0.2"]`` -> ``[(0.05, 0.1),
    0.2]``); 0.3's ``u1:u2`` pairs in a comma list (``"0.05:0.1,0.2"``) are still read,
    with a deprecation warning."""
    from .app import deprecated

    texts = [texts] if isinstance(texts, str) else list(texts)
    out: list[Any] = []
    old = pairs and any(":" in t for t in texts)
    if old:
        deprecated(f"{option} u1:u2", f"{option} u1,u2 (repeat {option} for more values)")
    for text in texts:
        items = [text] if pairs and not old else text.split(",")
        for item in (t.strip() for t in items):
            if not item:
                continue
            try:
                sep = ":" if old else ","
                parts = [float(p) for p in item.split(sep)] if pairs else [float(item)]
            except ValueError:
                parts = []
            if len(parts) == 1:
                out.append(parts[0])
            elif len(parts) == 2:
                out.append(tuple(parts))
            else:
                shape = ("one number D or pair D1,D2 each (repeat the option for more)"
                         if pairs else "numbers, repeated or comma separated")
                fail(f"{option} = {text!r} is not allowed; expected {shape}")
    if not out:
        fail(f"{option} = {','.join(texts)!r} is not allowed; expected at least one value")
    return out


def _method(spec: str) -> Any:
    from ..study.stages_sweep import Method

    try:
        return Method.parse(spec)
    except ValidationError as exc:
        fail(f"--method = {spec!r} is not allowed; expected law/trigger/observer with "
             f"registered names ({exc.field}: {exc.allowed})")


def settings_from_options(settings_file: Path | None, given: dict[str, Any],
                          names: dict[str, str] | None = None) -> Any:
    """The study's settings: the file's (or the defaults), with each option given
    replacing its field. A bad value fails naming the option (``names`` overrides
    :data:`OPTIONS`), the value and the range."""
    from ..study.stages_sweep import StageSweepSettings

    options = {**OPTIONS, **(names or {})}
    changes: dict[str, Any] = {}
    for field, v in given.items():
        if v is None:
            continue
        opt = options[field]
        if field == "methods":
            changes[field] = tuple(_method(m) for m in v)
        elif field in ("reps", "seed"):
            changes[field] = v
        else:
            changes[field] = _numbers(opt, v, field in ("disturbance", "slip"))
    base = (StageSweepSettings.from_toml(settings_file) if settings_file is not None
            else StageSweepSettings())
    try:
        return base.replace(**changes) if changes else base
    except ValidationError as exc:
        field = exc.field.split("[")[0]
        if field not in options or field not in changes:
            raise
        at = exc.field[len(field):]
        fail(f"{options[field]}{at} = {exc.value!r} is not allowed; expected {exc.allowed}")


def run_single(settings: Any, out: Path, json_out: bool, quiet: bool,
               executor: dict[str, Any] | None = None) -> None:
    """Run the study into ``out`` and print its table (or the rows as JSON);
    ``executor``: ``scheduler`` and ``local_cluster`` (Dask) for the study."""
    import matplotlib.pyplot as plt

    from ..plots.robustness import plot_stage_sweep
    from ..study.stages_sweep import AXES, stage_sweep

    if out.exists() and not out.is_dir():
        fail(f"--out = {str(out)!r} is not allowed; expected a folder (it is a file)")
    import warnings

    def show(message: Any, *args: Any, **kwargs: Any) -> None:  # a torn last line
        typer.echo(f"warning: {message}", err=True)

    varying = [a for a in AXES if len(getattr(settings, a)) > 1]
    names = [SETTINGS, TABLE, *(f"single_robustness_{a}.png" for a in varying)]
    prog = progress_bar(on_terminal(not quiet), counts=True)
    with writing(out, "robustness"):
        settings.to_toml(out / SETTINGS)  # the run can be repeated with --settings
        with prog, warnings.catch_warnings():
            warnings.showwarning = show
            task = prog.add_task("robustness (single robot)", total=len(settings.cells()))

            def cb(done: int, total: int) -> None:
                prog.update(task, total=total, completed=done)

            df = stage_sweep(settings, out=out / JSONL, progress=cb, **(executor or {}))
        with atomic_path(out / TABLE) as tmp:
            df.to_parquet(tmp)  # disturbance and slip as [u1, u2] list columns
        for a in varying:
            fig = plot_stage_sweep(df, a, confidence=settings.confidence)
            with atomic_path(out_path(out, f"single_robustness_{a}.png")) as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            plt.close(fig)
        # the records of the files (the study has no manifest: its settings rerun it)
        atomic_write_text(out / RECORDS, json.dumps(
            {"command": "robustness", "files": file_records(out, names)}, indent=1))
    if json_out:
        typer.echo(df.to_json(orient="records"))
        return
    cols = ["method", *varying, "distance", "converged", "T", "m_d", "messages_per_s"]
    table = df[cols].copy()
    for m in ("T", "m_d", "messages_per_s"):
        table[m] = [f"{v:.4g} " + (NO_INTERVAL if settings.reps == 1 else
                                   f"[{lo:.4g}, {hi:.4g}]") for v, lo, hi in
                   zip(df[m], df[f"{m}_lo"], df[f"{m}_hi"], strict=True)]
    typer.echo(table.to_string(index=False))
    typer.echo(f"results written to {out} (intervals: {100 * settings.confidence:g} %, "
               f"{repetitions(settings.reps)})")


# --- the fleet study -------------------------------------------------------------------

#: Option of each field of :class:`~etnav.study.fleet_stages_sweep.FleetSweepSettings`.
FLEET_OPTIONS = {"observers": "--observer", "losses": "--loss", "delays": "--net-delay",
                 "mean_burst": "--mean-burst", "noise_xy": "--noise-xy",
                 "noise_theta": "--noise-theta", "p_drop": "--p-drop", "tau": "--delay",
                 "disturbance": "--disturbance", "slip": "--slip", "avoidance": "--avoidance",
                 "margin": "--margin", "sense_radius": "--sense-radius",
                 "fleet_size": "--fleet-size", "reps": "--reps", "seed": "--seed"}
#: The words of --avoidance.
ON_OFF = {"on": True, "off": False, "true": True, "false": False, "yes": True, "no": False}


def fleet_settings_from_options(given: dict[str, Any]) -> Any:
    """:class:`~etnav.study.fleet_stages_sweep.FleetSweepSettings` from the options'
    texts (``None``: not given, the scenario's value); a bad value fails naming the
    option, the value and the range."""
    from ..study.fleet_stages_sweep import FleetSweepSettings

    kw: dict[str, Any] = {}
    for field, v in given.items():
        if v is None:
            continue
        opt = FLEET_OPTIONS[field]
        if field in ("reps", "seed", "mean_burst"):
            kw[field] = v
        elif field == "observers":
            kw[field] = [t.strip() for text in v for t in text.split(",") if t.strip()]
        elif field == "avoidance":
            words = [t.strip() for text in v for t in text.split(",") if t.strip()]
            for w in words:
                if w.lower() not in ON_OFF:
                    fail(f"--avoidance = {w!r} is not allowed; expected on or off (a comma "
                         "list: on,off)")
            kw[field] = [ON_OFF[w.lower()] for w in words]
        elif field == "fleet_size":
            kw[field] = [_count(t) for text in v for t in text.split(",") if t.strip()]
        else:
            kw[field] = _numbers(opt, v, field in ("disturbance", "slip"))
    try:
        return FleetSweepSettings(**kw)
    except ValidationError as exc:
        field = exc.field.split("[")[0]
        if field not in FLEET_OPTIONS:
            raise
        fail(f"{FLEET_OPTIONS[field]}{exc.field[len(field):]} = {exc.value!r} is not "
             f"allowed; expected {exc.allowed}")


def _count(text: str) -> int:
    """A robot count of ``--fleet-size`` (an integer >= 1)."""
    try:
        n = int(text.strip())
    except ValueError:
        n = 0
    if n < 1:
        fail(f"--fleet-size = {text.strip()!r} is not allowed; expected an integer >= 1 "
             "(robots; a comma list: 5,10,20)")
    return n


def fleet_files(name: str) -> dict[str, str]:
    """The files the fleet study over the stages writes into ``--out`` (not
    ``<name>_robustness.*``: those are the loss x delay study's, which the folder may
    hold too)."""
    stem = f"{name}_robustness_stages"
    return {"jsonl": f"{stem}.jsonl", "table": f"{stem}.parquet", "run": f"{stem}_run.json",
            "png": stem + "_{axis}.png"}


def run_fleet(scenario: Any, settings: Any, out: Path, rerun: list[str], json_out: bool,
              quiet: bool, source: str | None = None,
              executor: dict[str, Any] | None = None) -> None:
    """Run the fleet study over the stages into ``out``; print its table (or the rows
    as JSON). ``rerun``: the command's words after ``etnav`` (recorded in the run file);
    ``source``: the scenario as given (its copy ``<name>_scenario.toml`` is written);
    ``executor``: ``scheduler`` and ``local_cluster`` (Dask) for the study."""
    import warnings

    import matplotlib.pyplot as plt

    from .._manifest import manifest
    from ..plots.robustness import plot_fleet_stage_sweep
    from ..study.fleet_stages_sweep import fleet_stage_sweep
    from .fleet import _copy_scenario

    if out.exists() and not out.is_dir():
        fail(f"--out = {str(out)!r} is not allowed; expected a folder (it is a file)")
    files = fleet_files(scenario.name)
    cells = settings.cells(scenario)  # validates the methods and the seeds before any run
    names = [files["table"], *(files["png"].format(axis=a) for a in settings.swept)]
    names += [] if source is None else [f"{scenario.name}_scenario.toml"]
    paths = [out_path(out, n) for n in [*names, files["jsonl"], files["run"]]]

    def show(message: Any, *args: Any, **kwargs: Any) -> None:  # a torn last line
        typer.echo(f"warning: {message}", err=True)

    prog = progress_bar(on_terminal(not quiet), counts=True)
    with writing(out, "robustness"):
        with prog, warnings.catch_warnings():
            warnings.showwarning = show
            task = prog.add_task(f"robustness {scenario.name} (stages)", total=len(cells))

            def cb(done: int, total: int) -> None:
                prog.update(task, total=total, completed=done)

            df = fleet_stage_sweep(scenario, settings, out=paths[-2], progress=cb,
                                   **(executor or {}))
        with atomic_path(paths[0]) as tmp:
            df.to_parquet(tmp)
        for a, p in zip(settings.swept, paths[1:], strict=False):
            fig = plot_fleet_stage_sweep(df, a, confidence=settings.confidence, metrics=(
                "completed_fraction", "time_s", "messages_per_robot_s",
                *(("collisions",) if settings.avoiding else ())))
            with atomic_path(p) as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            plt.close(fig)
        if source is not None:
            _copy_scenario(source, paths[len(names) - 1])
        # the run file last: the records of the files written
        atomic_write_text(paths[-1], json.dumps(
            manifest("robustness", rerun, scenario=scenario.name,
                     files=file_records(out, names)), indent=1))
    if json_out:
        typer.echo(df.to_json(orient="records"))
        return
    cols = ["method", *settings.swept]
    table = df[cols].copy()
    for m in ("completed_fraction", "time_s", "messages_per_robot_s",
              *(("collisions",) if settings.avoiding else ())):
        table[m] = [f"{v:.4g} " + (NO_INTERVAL if settings.reps == 1 else
                                   f"[{lo:.4g}, {hi:.4g}]") for v, lo, hi in
                    zip(df[m], df[f"{m}_lo"], df[f"{m}_hi"], strict=True)]
    typer.echo(table.to_string(index=False))
    typer.echo(f"results written to {out} (intervals: {100 * settings.confidence:g} %, "
               f"{repetitions(settings.reps)})")
