"""CLI commands ``etnav supervise``, ``etnav robot`` and ``etnav live``: the live link over
Zenoh (registered on :data:`etnav.cli.app`; ``docs/ros.md``)."""

from __future__ import annotations

import json
from typing import Annotated, Any

import typer

from ._output import fmt
from .app import command, fail

_PORT = typer.Option(help="Router port on 127.0.0.1.")
_SCALE = typer.Option(help="Simulated seconds per wall-clock second.")
_RUN = typer.Option(help="Run id (the control keys' prefix); the same for every process.")
_NETEM = typer.Option("--network-model", help="Apply the scenario's [network] (loss, bursts, "
                      "delay, jitter, reordering, duplicates, outages; the fleet's own draws) "
                      "to the live link; every process of the run must have it.")
_SECURE = typer.Option("--secure", help="TLS, logins and access control (docs/ros.md): "
                       "connect over TLS and log in with the credentials of --secure-dir.")
_SECURE_DIR = typer.Option("--secure-dir", metavar="DIR", help="Folder of a security setup "
                           "(made by etnav live --secure --secure-dir DIR or "
                           "etnav.ros.security.make_security); implies --secure.")
_TIMEOUT = "Wall-clock limit, s"
_SCENARIO = typer.Argument(metavar="SCENARIO", help="Scenario TOML file or built-in name.")


def _security(secure: bool, folder: str | None) -> Any:
    """The security setup of ``--secure --secure-dir DIR`` (``--secure-dir`` alone is
    enough); None without either. ``--secure`` alone is an error here: a process of a
    multi-host run logs in with credentials made beforehand."""
    if folder is None:
        if secure:
            from ..errors import ValidationError

            raise ValidationError("--secure", True, "--secure with --secure-dir DIR, the "
                                  "folder of the credentials (made by etnav live --secure "
                                  "--secure-dir DIR or etnav.ros.security.make_security)")
        return None
    from pathlib import Path

    from ..errors import ValidationError
    from ..ros.security import Security

    sec = Security(Path(folder))
    if not sec.users.is_file():
        raise ValidationError("--secure-dir", folder, "a folder made by etnav live --secure "
                              "--secure-dir DIR (or etnav.ros.security.make_security)")
    return sec


def _scale(k: float) -> float:
    if not k > 0 or k != k or k == float("inf"):
        fail(f"--time-scale = {k} is not allowed; expected a number > 0")
    return k


def _seconds(option: str, v: float) -> float:
    """A duration option: finite and > 0 (``--lost-after``, ``--timeout``)."""
    from .._validate import check_real

    return float(check_real(option, v, low=0.0))


def _run_id(v: str) -> str:
    from ..ros.link import check_run

    return check_run("--run", v)


def _print(summary: dict[str, Any], title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    from .fleet import _SHOW

    tbl = Table(title=title)
    tbl.add_column("quantity")
    tbl.add_column("value", justify="right")
    for key, lab in _SHOW:
        tbl.add_row(lab, fmt(summary.get(key)))
    live = summary.get("live", {})
    for key, lab in (("tick_lateness_ms", "supervisor tick lateness (ms)"),
                     ("report_latency_ms", "odom latency (ms)"),
                     ("command_latency_ms", "cmd_vel latency (ms)")):
        d = live.get(key) or {}
        tbl.add_row(f"{lab} p50 / p99 / max", " / ".join(fmt(d.get(q), ".3g")
                                                          for q in ("p50", "p99", "max")))
    Console().print(tbl)


def _avoid_note(sc: Any) -> None:
    """Say once that the live link's simulated robots have no onboard safety filter."""
    if sc.avoidance is not None:
        from .app import note

        note(f"{sc.name}'s [avoidance] is not on the live link: its robots run without "
             "the onboard collision avoidance (etnav fleet simulates it)")


def _bag_split(bag: str | None, split: str | None) -> Any:
    """``--bag-split``, checked: a size or duration (etnav.ros.bagstream.parse_split), and
    only with ``--bag``."""
    if split is None:
        return None
    from ..errors import ValidationError
    from ..ros.bagstream import parse_split

    if bag is None:
        raise ValidationError("--bag-split", split, "--bag-split with --bag FOLDER (the bag "
                              "it splits)")
    return parse_split("--bag-split", split)


def _new_file(option: str, value: str) -> Any:
    """A file the command writes: its folder exists and it does not exist yet."""
    from pathlib import Path

    from ..errors import ValidationError

    p = Path(value)
    if p.exists():
        raise ValidationError(option, value, "a file that does not exist yet")
    if not p.absolute().parent.is_dir():
        raise ValidationError(option, value, f"a path in an existing folder "
                              f"({p.absolute().parent} is not one)")
    return p


def _robot_range(spec: str, n: int) -> list[int]:
    """The robots ``A:B`` (``robot_A`` .. ``robot_<B-1>``, Python's slice) of ``n``."""
    from ..errors import ValidationError

    allowed = f"A:B with 0 <= A < B <= {n} (robot_A .. robot_<B-1>)"
    try:
        a, b = (int(v) for v in spec.split(":"))
    except ValueError:
        raise ValidationError("--robots", spec, allowed) from None
    if not 0 <= a < b <= n:
        raise ValidationError("--robots", spec, allowed)
    return list(range(a, b))


@command()
def robot(
    scenario: Annotated[str, _SCENARIO],
    name: Annotated[list[str] | None, typer.Option(
        help="Robot name: robot_<i> of the scenario. Repeat it to run several robots in "
             "one process (a robot host: one Zenoh session, one tick loop).")] = None,
    robots: Annotated[str | None, typer.Option(
        help="The robots A:B of the scenario (robot_A .. robot_<B-1>) in one process, "
             "instead of --name.")] = None,
    port: Annotated[int, _PORT] = 7447,
    time_scale: Annotated[float, _SCALE] = 1.0,
    run: Annotated[str, _RUN] = "etnav",
    secure: Annotated[bool, _SECURE] = False,
    secure_dir: Annotated[str | None, _SECURE_DIR] = None,
    timeout: Annotated[float, typer.Option(help=f"{_TIMEOUT}, to wait for the start.")]
    = 120.0,
    network_model: Annotated[bool, _NETEM] = False,
    command_log: Annotated[str | None, typer.Option(
        "--command-log", metavar="FILE", help="Write a CSV row per command received to "
        "this new file as it comes (seq,put_ns,arrival_ns,robot: sequence number, the "
        "supervisor's put and the arrival in wall ns, the robot's index among this "
        "process's); the report keeps counts and latency quantiles only.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Run simulated robots: exact unicycle motion, watchdog, odometry every tick."""
    from ..errors import ValidationError
    from ..fleet.scenario import load_scenario
    from ..ros.link import Endpoint
    from ..ros.netem import LinkModel
    from ..ros.scenario import check_live_scenario, robot_lifetimes, robot_limits, robot_names

    wait = _seconds("--timeout", timeout)
    run = _run_id(run)
    if (name is None) == (robots is None):
        raise ValidationError("--name", name, "one or more --name, or --robots A:B (one "
                              "of the two)")
    log_path = _new_file("--command-log", command_log) if command_log is not None else None
    sc = load_scenario(scenario)
    _avoid_note(sc)
    check_live_scenario(sc, "robot")
    names = robot_names(sc)
    if robots is not None:
        idx = _robot_range(robots, len(names))
    else:
        assert name is not None
        for nm in name:
            if nm not in names:
                raise ValidationError("--name", nm, f"a robot of {sc.name}: robot_0 .. "
                                      f"robot_{len(names) - 1}")
        idx = [names.index(nm) for nm in dict.fromkeys(name)]  # (once each, in order)
    h = 1.0 / float(sc.trigger.rate_hz)
    life = robot_lifetimes(sc)
    sec = _security(secure, secure_dir)
    ep = Endpoint(port, tls=sec is not None)
    models = [LinkModel(sc.network, sc.seed, i, h) for i in idx] if network_model else None
    if len(idx) > 1:
        from ..ros.host import run_host

        if sec is not None:
            raise ValidationError("--secure-dir", secure_dir, "one robot per process (a login is "
                                  "one robot's): a single --name")
        hrep = run_host([names[i] for i in idx], sc.x0[idx], h, ep, run=run,
                        time_scale=_scale(time_scale), watchdog=sc.network.watchdog,
                        lifetime=float(life[idx].max()), wait=wait, models=models,
                        discard_stale=sc.network.discard_stale, limits=robot_limits(sc, idx),
                        command_log=log_path, n_total=len(names))
        if json_out:
            typer.echo(hrep.to_json())
        else:
            typer.echo(f"{len(idx)} robots: {hrep.ticks} ticks, {hrep.commands} "
                       f"commands, {hrep.watchdog_stops} watchdog stops, ended by "
                       f"{hrep.ended_by}")
        return
    from ..ros.robot import run_robot

    i = idx[0]
    rep = run_robot(names[i], sc.x0[i], h, ep, run=run, time_scale=_scale(time_scale),
                    watchdog=sc.network.watchdog, lifetime=float(life[i]), wait=wait,
                    security=sec, model=models[0] if models else None,
                    discard_stale=sc.network.discard_stale, limits=robot_limits(sc, [i]),
                    command_log=log_path)
    if json_out:
        from ..ros.stats import report_dict

        typer.echo(json.dumps(report_dict(rep)))
    else:
        typer.echo(f"{names[i]}: {rep.ticks} ticks, {rep.commands} commands, "
                   f"{rep.watchdog_stops} watchdog stops, ended by {rep.ended_by}")


def _foxglove_port(port: int | None) -> int | None:
    """``--foxglove PORT``, checked: a TCP port in [0, 65535] (0: a free one)."""
    from ..errors import ValidationError

    if port is not None and not 0 <= port <= 65535:
        raise ValidationError("--foxglove", port, "a TCP port in [0, 65535] (0: a free one)")
    return port


_STAMPED = typer.Option("--cmd-vel-stamped", help="Send the commands as "
                        "geometry_msgs/msg/TwistStamped (the type of recent ROS 2 "
                        "controllers) instead of Twist, on the link and in the bag.")
_BAG = typer.Option(help="Record a ROS 2 bag into this new folder, written as the run goes "
                   "(docs/ros.md).")
_SPLIT = typer.Option("--bag-split", metavar="SIZE|DURATION", help="Start a new part of the "
                      "bag (one folder, one metadata.yaml) at this size of messages (e.g. "
                      "500MB, 1GiB) or span of simulated time (e.g. 600s, 10min, 1h).")
_FOXGLOVE = typer.Option("--foxglove", metavar="PORT", help="Serve the run live to the "
                          "Foxglove app on this port of 127.0.0.1 (0: a free one; Open "
                          "connection, Foxglove WebSocket; docs/ros.md).")


@command()
def supervise(
    scenario: Annotated[str, _SCENARIO],
    port: Annotated[int, _PORT] = 7447,
    time_scale: Annotated[float, _SCALE] = 1.0,
    run: Annotated[str, _RUN] = "etnav",
    bag: Annotated[str | None, _BAG] = None,
    bag_split: Annotated[str | None, _SPLIT] = None,
    timeout: Annotated[float, typer.Option(help=f"{_TIMEOUT}, to wait for the robots.")]
    = 120.0,
    secure: Annotated[bool, _SECURE] = False,
    secure_dir: Annotated[str | None, _SECURE_DIR] = None,
    lost_after: Annotated[float, typer.Option(help="Mark a robot lost after this many "
                                                   "simulated s without a report.")] = 30.0,
    network_model: Annotated[bool, _NETEM] = False,
    foxglove: Annotated[int | None, _FOXGLOVE] = None,
    cmd_vel_stamped: Annotated[bool, _STAMPED] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
    = False,
) -> None:
    """Supervise the scenario's live robots: missions and event trigger over Zenoh."""
    from ..fleet.scenario import load_scenario
    from ..ros.bagstream import BagStream
    from ..ros.link import Endpoint
    from ..ros.scenario import robot_names
    from ..ros.supervisor import run_supervisor
    from .app import check_bag_folder

    wait = _seconds("--timeout", timeout)
    lost_after = _seconds("--lost-after", lost_after)
    run = _run_id(run)
    split = _bag_split(bag, bag_split)
    sc = load_scenario(scenario)
    bag_path = check_bag_folder("--bag", bag) if bag is not None else None
    sec = _security(secure, secure_dir)
    fox = _foxglove_port(foxglove)
    stream = None
    if bag_path is not None:
        stream = BagStream(bag_path, robot_names(sc), metadata={
            "etnav_scenario": sc.name, "etnav_link": "live"}, cmd_vel_stamped=cmd_vel_stamped,
            split=split)
    try:
        # bounded memory: the bag streamed as the run goes, no tracks kept
        res = run_supervisor(sc, Endpoint(port, tls=sec is not None), run=run,
                             time_scale=_scale(time_scale), wait=wait, security=sec,
                             lost_after=lost_after, emulate=network_model,
                             foxglove_port=fox, cmd_vel_stamped=cmd_vel_stamped,
                             record=False, bag=stream)
    finally:
        if stream is not None:
            stream.close()
    summary = res.summary()
    summary["controller"] = "efimov" if sc.controller is None else sc.controller.name
    summary["scenario"] = sc.name
    if stream is not None:
        summary["live"]["bag"] = {"path": str(stream.path), "parts": len(stream.parts),
                                  "messages": stream.messages, "error": stream.error}
        if stream.interrupted:  # (Ctrl-C while the last part was being finished)
            summary["live"]["interrupted"] = True
    if json_out:
        typer.echo(json.dumps(summary))
    else:
        _print(summary, f"etnav supervise {sc.name} (live, x{time_scale:g})")
    if summary["live"].get("interrupted"):  # Ctrl-C: the missions so far, then 130
        raise typer.Exit(130)


@command()
def live(
    scenario: Annotated[str, _SCENARIO],
    time_scale: Annotated[float, _SCALE] = 1.0,
    bag: Annotated[str | None, _BAG] = None,
    bag_split: Annotated[str | None, _SPLIT] = None,
    port: Annotated[int | None, typer.Option(help="Router port.", show_default="a free one")]
    = None,
    timeout: Annotated[float, typer.Option(help=f"{_TIMEOUT}.")] = 600.0,
    secure: Annotated[bool, typer.Option("--secure", help="TLS, logins and access control "
                                         "(docs/ros.md), with a CA and credentials made "
                                         "for this run (or kept in --secure-dir).")] = False,
    secure_dir: Annotated[str | None, typer.Option(
        "--secure-dir", metavar="DIR", help="Folder of a security setup to use, made there "
        "when it has none (to reuse on other hosts); implies --secure.")] = None,
    network_model: Annotated[bool, _NETEM] = False,
    foxglove: Annotated[int | None, _FOXGLOVE] = None,
    cmd_vel_stamped: Annotated[bool, _STAMPED] = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
    = False,
) -> None:
    """Router, supervisor and the robots (in robot hosts) on loopback; the fleet's summary."""
    from ..fleet.scenario import load_scenario
    from ..ros.live import run_live
    from .app import check_bag_folder

    sc = load_scenario(scenario)
    _avoid_note(sc)
    timeout = _seconds("--timeout", timeout)
    fox = _foxglove_port(foxglove)
    _bag_split(bag, bag_split)  # (checked here; the supervisor parses it)
    bag_path = check_bag_folder("--bag", bag) if bag is not None else None
    import tempfile
    from pathlib import Path

    from ..ros.security import Security, make_security

    with tempfile.TemporaryDirectory(prefix="etnav-secure-") as tmp:
        names = [f"robot_{i}" for i in range(sc.n_robots)]
        kept = None if secure_dir is None else Security(Path(secure_dir))
        sec = (kept if kept is not None and kept.users.is_file() else
               make_security(secure_dir, names) if secure_dir is not None else
               make_security(tmp, names) if secure else None)
        summary = run_live(scenario, sc.n_robots, time_scale=_scale(time_scale), bag=bag_path,
                           bag_split=bag_split,
                           port=port, timeout=timeout, security=sec,
                           network_model=network_model, foxglove_port=fox,
                           cmd_vel_stamped=cmd_vel_stamped)
    if json_out:
        typer.echo(json.dumps(summary))
    else:
        _print(summary, f"etnav live {sc.name} (x{time_scale:g})")
    if summary["live"].get("interrupted"):  # Ctrl-C: the missions so far, then 130
        raise typer.Exit(130)


@command()
def router(
    scenario: Annotated[str, _SCENARIO],
    port: Annotated[int, _PORT] = 7447,
    secure: Annotated[bool, _SECURE] = False,
    secure_dir: Annotated[str | None, _SECURE_DIR] = None,
    timeout: Annotated[float | None, typer.Option(
        help=f"{_TIMEOUT}: stop after it.", show_default="until Ctrl-C")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print the router's endpoint as "
                                                          "one JSON object.")] = False,
) -> None:
    """Run a Zenoh router on loopback with the configuration and security etnav live
    uses (scouting off; with --secure-dir, TLS, logins and the access control of the
    scenario's robots), for etnav supervise and etnav robot started by hand. Ctrl-C
    stops it."""
    import sys
    import time

    from ..fleet.scenario import load_scenario
    from ..ros.link import Endpoint, session_config

    sc = load_scenario(scenario)
    wait = None if timeout is None else _seconds("--timeout", timeout)
    sec = _security(secure, secure_dir)
    ep = Endpoint(port, tls=sec is not None)
    names = [f"robot_{i}" for i in range(sc.n_robots)]
    import zenoh

    try:
        session = zenoh.open(session_config("router", ep, sec, robots=names))
    except Exception as exc:  # zenoh.ZError: the port taken, a bad certificate
        fail(f"--port = {port} could not be listened on ({ep.locator}): {exc}")
    info = {"router": ep.locator, "scenario": sc.name, "robots": len(names),
            "secure": sec is not None}
    if json_out:
        typer.echo(json.dumps(info))
    else:
        typer.echo(f"router listening on {ep.locator} for {sc.name} ({len(names)} robots"
                   f"{', TLS with logins' if sec is not None else ''}); Ctrl-C stops it")
    sys.stdout.flush()
    end = None if wait is None else time.monotonic() + wait
    try:
        while end is None or time.monotonic() < end:
            time.sleep(0.1)
    except KeyboardInterrupt:
        if not json_out:
            typer.echo("router stopped")
    finally:
        session.close()
