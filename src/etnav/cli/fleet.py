"""CLI command ``etnav fleet`` (registered on :data:`etnav.cli.app`; ``etnav robustness`` is
in :mod:`etnav.cli.study`)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
from pathlib import Path
from typing import Annotated, Any

import typer

from .._atomic import atomic_path, atomic_write_text
from .._progress import on_terminal, progress_bar
from ._compile import compile_notice, compile_timer
from ._output import fmt, with_controller, writing
from ._stages import (
    Delay,
    Disturbance,
    NoiseTheta,
    NoiseXY,
    ObserverKind,
    PDrop,
    Slip,
    stage_argv,
    stage_overrides,
)
from ._video import SPEED_HELP, check_video, write_fleet_video
from .app import (
    check_bag_folder,
    check_out_folder,
    command,
    fail,
    given,
    note,
    requires,
    write_failure,
)

_SHOW = (
    ("robots", "robots"), ("completed", "missions completed"),
    ("time_limit", "time limit reached"), ("time_s", "fleet completion time (s)"),
    ("mean_mission_s", "mean mission time (s)"), ("messages", "messages (commands sent)"),
    ("updates", "  trigger updates"), ("keepalives", "  keepalives"), ("repairs", "  repairs"),
    ("messages_per_robot_s", "messages per robot per second"),
    ("channel_mean_per_tick", "channel load, mean per tick"),
    ("channel_max_per_tick", "channel load, max per tick"),
    ("channel_capacity", "channel capacity per tick"),
    ("channel_max_queued", "max queued"), ("dropped", "dropped (capacity)"),
    ("lost_commands", "commands lost"), ("lost_reports", "state reports lost"),
    ("watchdog_stops", "watchdog stops"), ("watchdog_stopped_s", "time stopped by watchdog (s)"),
    ("periodic_messages", "periodic controller's messages"),
    ("saved_vs_periodic", "messages saved vs periodic"),
    ("realtime_factor", "faster than real time"),
    ("realtime_factor_no_compile", "  without compile time"),
    ("compile_s", "compile / cache load (s)"),
)


@command()
def fleet(
    scenario: Annotated[str, typer.Argument(metavar="SCENARIO", help="Scenario TOML file, "
                                                 "or a built-in name (warehouse20, "
                                                 "scale1000, swap16, swap64, corridor, "
                                                 "clutter).")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as one JSON "
                                                          "object.")] = False,
    out: Annotated[str | None, typer.Option("--out", "-o", help="Folder for Parquet results, "
                                                 "plots and the animation.")] = None,
    compare: Annotated[bool, typer.Option(help="Also run the periodic controller on the "
                                               "same scenario (messages saved).")] = True,
    animation: Annotated[bool, typer.Option(help="Write the animation into --out: GIF and "
                                                 "MP4 (the MP4 through the ffmpeg bundled "
                                                 "with imageio-ffmpeg; no system ffmpeg "
                                                 "needed).")] = True,
    speed: Annotated[float | None, typer.Option(metavar="K", help=SPEED_HELP)] = None,
    seed: Annotated[int | None, typer.Option(help="Override the scenario's seed: in "
                                                "[0, 2^64 - 1], [0, 2^53 - 1] with stages.")
                                ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    mp4: Annotated[str | None, typer.Option(help="Write a video of the run (MP4; ffmpeg "
                                                 "comes with imageio-ffmpeg).")] = None,
    fps: Annotated[float, typer.Option(help="Frames per second of --mp4 (> 0; plays in "
                                            "real time).")] = 10.0,
    bag: Annotated[str | None, typer.Option(help="Write a ROS 2 bag of the run into this "
                                                 "new folder (rosbag2, MCAP).")] = None,
    cmd_vel_stamped: Annotated[bool, typer.Option(
        "--cmd-vel-stamped", help="The bag's cmd_vel as geometry_msgs/msg/TwistStamped "
        "(header stamped) instead of Twist.")] = False,
    noise_xy: NoiseXY = None,
    noise_theta: NoiseTheta = None,
    p_drop: PDrop = None,
    delay: Delay = None,
    disturbance: Disturbance = None,
    slip: Slip = None,
    observer: ObserverKind = None,
    schedule: Annotated[str | None, typer.Option(
        help="Gains per leg from a tuned table: default, speed, distance or a .csv / .toml "
             "file (replaces the scenario's gains or [gains] schedule).")] = None,
    map_file: Annotated[str | None, typer.Option(
        "--map", help="A map_server yaml file or built-in map in place of the scenario's "
        "[map] file: starts and waypoints are checked on it, goals planned on it.")] = None,
    avoid: Annotated[bool | None, typer.Option(
        "--avoid/--no-avoid", help="Onboard collision avoidance on or off; without either, "
        "as the scenario's [avoidance] table says. On: with its settings or the filter's "
        "defaults.")] = None,
    margin: Annotated[float | None, typer.Option(
        metavar="M", help="Separation the avoidance keeps beyond the footprints, m (>= 0; "
        "turns avoidance on).")] = None,
    sense_radius: Annotated[float | None, typer.Option(
        metavar="R", help="How far each robot senses robots and obstacles, m (> 0; turns "
        "avoidance on).")] = None,
    replan_window: Annotated[float | None, typer.Option(
        metavar="S", help="When the supervisor replans a stuck robot: after S s without "
        "progress to its waypoint (>= 0; 0: never; needs a map; turns avoidance on).")
    ] = None,
) -> None:
    """Run a fleet scenario: progress bar, then a summary (or --json). The stage options
    replace the fields of the scenario's [sensor], [actuator] and [observer] tables;
    --schedule its gains."""
    from ..fleet.scenario import load_scenario

    stage_opts = {"noise_xy": noise_xy, "noise_theta": noise_theta, "p_drop": p_drop,
                  "delay": delay, "disturbance": disturbance, "slip": slip,
                  "observer": observer}
    held = contextlib.ExitStack()  # --out's lock, from the run to the manifest
    try:
        sc = load_scenario(scenario, map_file=map_file)
        sensor, actuator, obs = stage_overrides(stage_opts, sc.sensor, sc.actuator, sc.observer)
        if seed is not None:  # [0, 2**64 - 1]; [0, 2**53 - 1] with stages
            from ..fleet.simulate import check_fleet_seed

            check_fleet_seed(seed, staged=not (sensor.is_identity and actuator.is_identity
                                               and obs.is_identity), field="--seed")
        if schedule is not None:
            sc = _with_schedule(sc, schedule)
        sc = _with_avoidance(sc, avoid, margin, sense_radius, replan_window)
        runs = [("event" if sc.trigger.name == "event" else sc.trigger.name, sc.trigger)]
        if compare and sc.trigger.name != "periodic":
            runs.append(("periodic", sc.periodic()))
        out_dir = None
        if out is not None:
            # checked before the run: a bad --out must not cost the run
            out_dir = check_out_folder("--out", out)
            _check_outputs(out, out_dir, _outputs(sc.name, [r[0] for r in runs], animation))
        if given("animation") and out is None:  # harmless: said, not refused
            note(f"--{'' if animation else 'no-'}animation does nothing without --out")
        requires("--fps", "fps", "--mp4", mp4 is not None)
        video = check_video(mp4, fps, speed)
        requires("--cmd-vel-stamped", "cmd_vel_stamped", "--bag", bag is not None)
        if bag is not None:
            check_bag_folder("--bag", bag)
        # a recorded run also gets its robots' separations (the summary's contacts)
        record = (out_dir is not None or video is not None or bag is not None
                  or len(sc.x0) <= CONTACTS_MAX)
        import numpy as np

        from ..fleet.simulate import AVOID_T_MAX
        from ..simulate import default_t_max

        tmax = sc.t_max if sc.t_max is not None else float(np.max(default_t_max(
            [m.length(sc.x0[i]) for i, m in enumerate(sc.missions)], sc.limits.u1max))) * (
            1.0 if sc.avoidance is None else AVOID_T_MAX)
        results = {}
        compile_s: dict[str, float] = {}
        if out_dir is not None:  # one writer per folder (after the checks: they cost nothing)
            held.enter_context(writing(out_dir, "fleet"))
        compile_notice("fleet", robots=len(sc.x0))
        # drawn unless --quiet, and only where stderr is a terminal (not in pipes or logs)
        prog = progress_bar(on_terminal(not quiet))
        with prog:
            for label, trig in runs:
                task = prog.add_task(f"{sc.name} ({label})", total=float(np.max(tmax)),
                                     info="")

                def cb(t: float, active: int, task: Any = task) -> None:
                    prog.update(task, completed=t, info=f"{active} robots active")

                with compile_timer() as compiled:
                    results[label] = sc.run(trigger=trig, seed=seed, record=record,
                                            progress=cb, sensor=sensor, actuator=actuator,
                                            observer=obs)
                compile_s[label] = compiled.seconds
                prog.update(task, completed=float(np.max(tmax)))
        main = results[runs[0][0]]
        summary = with_controller(
            main.summary(results.get("periodic") if len(runs) > 1 else None),
            "efimov" if sc.controller is None else sc.controller.name)
        summary["scenario"] = sc.name
        if "gains" not in summary:  # fixed gains (a schedule's are in the result's summary)
            summary["gains"] = _fixed_gains(sc)
        if not (sensor.is_identity and actuator.is_identity and obs.is_identity):
            summary["stages"] = {"sensor": dataclasses.asdict(sensor),
                                 "actuator": dataclasses.asdict(actuator),
                                 "observer": obs.kind}
            if main.u_applied_max is not None:
                summary["u1_applied_max"] = float(np.max(main.u_applied_max[:, 0]))
                summary["u2_applied_max"] = float(np.max(main.u_applied_max[:, 1]))
        # the engine's own speed: wall time less Numba's compile (or cache load) time
        engine_s = main.wall_time - compile_s[runs[0][0]]
        summary["compile_s"] = compile_s[runs[0][0]]
        summary["realtime_factor_no_compile"] = (main.sim_time / engine_s if engine_s > 0
                                                 else None)
        if out_dir is not None:
            _write(out_dir, sc.name, results, runs[0][0], summary, animation, speed,
                   world=sc.world)
            from ..fleet.scenario import builtin_scenarios

            copy = out_dir / f"{sc.name}_scenario.toml"  # the exact settings, kept
            rerun = ["fleet", scenario if scenario in builtin_scenarios() else str(copy),
                     "--out", str(out)]
            rerun += ([] if seed is None else ["--seed", str(seed)]) + (
                [] if compare else ["--no-compare"]) + stage_argv(stage_opts) + (
                [] if schedule is None else ["--schedule", str(Path(schedule).resolve())
                                             if schedule.endswith((".csv", ".toml"))
                                             else schedule])
            rerun += [] if speed is None else ["--speed", repr(speed)]
            rerun += [] if map_file is None else ["--map", map_file if not Path(
                map_file).suffix else str(Path(map_file).resolve())]
            rerun += [] if avoid is None else ["--avoid" if avoid else "--no-avoid"]
            rerun += [] if margin is None else ["--margin", repr(margin)]
            rerun += [] if sense_radius is None else ["--sense-radius", repr(sense_radius)]
            rerun += [] if replan_window is None else ["--replan-window", repr(replan_window)]
            from .._manifest import write_manifest  # importlib.metadata: not for --help

            _copy_scenario(scenario, copy)
            written = _outputs(sc.name, [r[0] for r in runs], animation)
            write_manifest(out_dir, "fleet", rerun, scenario=sc.name,
                           seed=sc.seed if seed is None else seed,
                           files=[*written, *(f"{copy.stem}_schedule{e}"
                                              for e in (".csv", ".toml"))])
            held.close()
        if video is not None:
            write_fleet_video(main, sc.name, video, fps, speed, world=sc.world)
        if bag is not None:
            from ..ros.bag import write_fleet_bag

            with write_failure("--bag", bag):
                write_fleet_bag(bag, main, scenario=sc.name, world=sc.world,
                                cmd_vel_stamped=cmd_vel_stamped)
    except OSError as exc:  # e.g. the disk filled up while writing
        fail(f"--out = {out!r} could not be written: {exc}" if out is not None
             else f"{type(exc).__name__}: {exc}")
    finally:
        held.close()
    if json_out:
        typer.echo(json.dumps(summary))
        return
    from rich.console import Console
    from rich.table import Table

    law = "" if summary["controller"] == "efimov" else f", {summary['controller']} law"
    tbl = Table(title=f"etnav fleet {sc.name} ({summary['trigger']} trigger{law})")
    tbl.add_column("quantity")
    tbl.add_column("value", justify="right")
    g = summary.get("gains")
    if g is not None:
        tbl.add_row("gains", f"scheduled per leg ({g['schedule']}"
                    f"{', alpha/gamma too' if g['alpha_gamma_scheduled'] else ''})"
                    if g["kind"] == "scheduled" else
                    ", ".join(f"{k} = {fmt(g[k])}" for k in ("k1", "k2", "eta")))
    for key, lab in _SHOW:
        tbl.add_row(lab, fmt(summary.get(key)))
    ct = summary.get("contacts")
    if ct is not None:
        tbl.add_row("collisions (robot pairs, at ticks)", fmt(ct["collisions"]))
        tbl.add_row("smallest gap between robots, m", fmt(ct["min_gap_m"]))
        if ct["min_clearance_m"] is not None:
            tbl.add_row("robots touching obstacles", fmt(ct["obstacle_contacts"]))
    av = summary.get("avoidance")
    if av is not None:
        tbl.add_row("avoidance: filter active, share of robot time", fmt(av["active_share"]))
        tbl.add_row("avoidance: deadlocks (unresolved)",
                    f"{fmt(av['deadlocks'])} ({fmt(av['unresolved'])})")
        tbl.add_row("supervisor replans (no path found)",
                    f"{fmt(av['replans'])} ({fmt(av['replans_failed'])})")
    Console().print(tbl)
    bad = [m for m, st in zip(main.messages, main.status, strict=True) if st != 0]
    for m in bad[:10]:
        typer.echo(f"  {m}")
    if out_dir is not None:
        typer.echo(f"results written to {out_dir}")


#: Fleets of at most this many robots are recorded by ``etnav fleet`` even without
#: ``--out``, for their separations (``contacts`` in the summary).
CONTACTS_MAX = 2000


def _with_avoidance(sc: Any, avoid: bool | None, margin: float | None,
                    sense_radius: float | None, replan_window: float | None = None) -> Any:
    """The scenario with ``--avoid/--no-avoid``, ``--margin``, ``--sense-radius`` and
    ``--replan-window``."""
    from ..errors import ValidationError
    from ..world.avoidance import SafetyFilter

    tuned = {k: v for k, v in (("margin", margin), ("sense_radius", sense_radius),
                               ("replan_window", replan_window)) if v is not None}
    if avoid is False:
        for k in tuned:
            raise ValidationError(f"--{k.replace('_', '-')}", tuned[k], "no --"
                                  f"{k.replace('_', '-')} with --no-avoid (it tunes the "
                                  "avoidance)")
        return dataclasses.replace(sc, avoidance=None)
    if avoid is None and not tuned:
        return sc
    base = sc.avoidance or SafetyFilter()
    for k, v in tuned.items():
        try:
            base = dataclasses.replace(base, **{k: v})
        except ValidationError as exc:
            raise ValidationError(f"--{k.replace('_', '-')}", v, exc.allowed) from None
    return dataclasses.replace(sc, avoidance=base)


def _with_schedule(sc: Any, value: str) -> Any:
    """The scenario with ``--schedule``'s table in place of its gains."""
    from ..laws.schedule import PRIORITIES, resolve_schedule

    names = ("default", *PRIORITIES)
    if value not in names and not value.endswith((".csv", ".toml")):
        fail(f"--schedule = {value!r} is not allowed; expected one of "
             f"{', '.join(names)} or a .csv / .toml gain table")
    if value not in names and not Path(value).is_file():
        fail(f"--schedule = {value!r} is not allowed; expected an existing .csv / .toml "
             "gain table (no such file)")
    if sc.controller is not None and sc.controller.name != "efimov":
        fail(f"--schedule is not allowed with the scenario's {sc.controller.name!r} law; "
             "expected the paper's law (efimov)")
    return dataclasses.replace(sc, schedule=resolve_schedule(value))


def _fixed_gains(sc: Any) -> dict[str, Any] | None:
    """``{"kind": "fixed", "k1", "k2", "eta"}`` of the paper's law (lists: per robot)."""
    if sc.controller is not None and sc.controller.name != "efimov":
        return None
    import numpy as np

    g = sc.gains if sc.controller is None else sc.controller.gains
    return {"kind": "fixed", **{k: (float(v) if np.ndim(v) == 0 else np.asarray(v).tolist())
                                for k in ("k1", "k2", "eta") for v in [getattr(g, k)]}}


def _outputs(name: str, labels: list[str], anim: bool) -> list[str]:
    """The file names ``fleet --out`` writes (in the order :func:`_write` writes them)."""
    names = [f"{name}_{label}_{table}.parquet" for label in labels for table in ("robots", "legs")]
    names += [f"{name}_{labels[0]}_ticks.parquet"]
    names += [f"{name}_summary.json", f"{name}_paths.png", f"{name}_channel.png",
              f"{name}_scenario.toml", "manifest.json"]
    return names + ([f"{name}.gif", f"{name}.mp4"] if anim else [])


def _check_outputs(value: str, out: Path, names: list[str]) -> None:
    """An output name taken by a folder would fail only after the run: refuse it first."""
    from .._folder import out_path
    from ..errors import ValidationError

    for n in names:
        out_path(out, n, field="scenario name")  # every output inside --out
        if (out / n).is_dir():
            raise ValidationError("--out", value, f"a folder where {n} can be written "
                                  f"({out / n} is a folder)")


def ticks_frame(r: Any) -> Any:
    """One row per robot and tick of a recorded fleet run: ``robot, t`` (s), ``x, y``
    (m), ``theta`` (rad), ``travelled`` (m, the arc driven over the sample ending at the
    tick: :attr:`etnav.fleet.FleetResult.travelled`) and the tick's flags ``watchdog,
    sent, retired`` (:class:`etnav.fleet.TickFlag`); what ``etnav report`` animates."""
    import numpy as np
    import pandas as pd

    from ..fleet.result import TickFlag

    n, k, _ = r.positions.shape
    fl = r.flags.reshape(-1)
    return pd.DataFrame({
        "robot": np.repeat(np.arange(n), k), "t": np.tile(r.times, n),
        "x": r.positions[:, :, 0].reshape(-1), "y": r.positions[:, :, 1].reshape(-1),
        "theta": r.positions[:, :, 2].reshape(-1), "travelled": r.travelled.reshape(-1),
        "watchdog": (fl & TickFlag.WATCHDOG).astype(bool),
        "sent": (fl & TickFlag.SENT).astype(bool),
        "retired": (fl & TickFlag.RETIRED).astype(bool)})


def _copy_scenario(scenario: str, dest: Path) -> None:
    """The scenario's TOML beside the results (the exact settings of the run). A gain
    schedule read from a file (``[gains] schedule``, relative to the scenario) is copied
    beside it as ``<copy stem>_schedule.<ext>`` and the copy names that file, so that the
    copy reruns from the output folder alone."""
    import shutil

    from ..config import dump_toml, load_toml
    from ..fleet.scenario import _resolve
    from ..laws.schedule import PRIORITIES

    src = _resolve(scenario)
    text = src.read_text(encoding="utf-8")
    data = load_toml(src)
    sched = data.get("gains", {}).get("schedule") if isinstance(data.get("gains"), dict) \
        else None
    if isinstance(sched, str) and sched not in ("default", *PRIORITIES):
        table = Path(sched) if Path(sched).is_absolute() else src.parent / sched
        local = dest.with_name(f"{dest.stem}_schedule{table.suffix}")
        # a rerun from the copy into its own folder: the table is already in place
        if not (local.exists() and table.exists() and local.samefile(table)):
            shutil.copyfile(table, local)
        data["gains"]["schedule"] = local.name
        dump_toml(data, dest)  # (the comments of the original are not kept here)
        return
    atomic_write_text(dest, text)


def _save_png(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as temp:
            fig.savefig(temp, dpi=120, format="png")
    finally:
        plt.close(fig)


def _write(out: Path, name: str, results: dict[str, Any], main: str, summary: dict[str, Any],
           anim: bool, speed: float | None = None, world: Any = None) -> None:
    """Write every output; each file appears complete or not at all (a kill while
    writing leaves a hidden ``.<name>.tmp-<pid>``, never a truncated result)."""
    from ..plots import fleet as fleet_plots

    out.mkdir(parents=True, exist_ok=True)
    for label, res in results.items():
        for table, kind in (("robots", "robot"), ("legs", "leg")):
            with atomic_path(out / f"{name}_{label}_{table}.parquet") as temp:
                res.to_pandas(kind).to_parquet(temp)
    r = results[main]
    with atomic_path(out / f"{name}_{main}_ticks.parquet") as temp:
        ticks_frame(r).to_parquet(temp)
    atomic_write_text(out / f"{name}_summary.json", json.dumps(summary, indent=2))
    _save_png(fleet_plots.plot_paths(r, world=world), out / f"{name}_paths.png")
    _save_png(fleet_plots.plot_channel(r, results.get("periodic") if main != "periodic" else None),
              out / f"{name}_channel.png")
    if anim:
        fleet_plots.animate(r, out / f"{name}.gif", speed=speed,  # GIF and MP4, atomic
                            world=world)
