"""CLI command ``etnav simulate``: one run, or a batch from a CSV file."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer

from .. import registry
from .._atomic import atomic_path
from ..errors import GainBoundWarning, ValidationError
from ._cases import dashed, goal_of, parse_cell, pose_of, read_cases
from ._output import TABLE_SUFFIXES, rows_table, with_controller, write_table
from ._stages import stage_args as _stage_args
from ._stages import with_stages as _with_stages
from ._table import print_table as _print_table
from ._video import SPEED_HELP, check_video, write_run_video
from .app import (
    check_bag_folder,
    check_out_file,
    command,
    fail,
    requires,
    write_failure,
)

# NumPy, the engines and the stages are imported inside the functions that run them, so
# that ``etnav --help`` and the registration of this command stay cheap (issue: cold start).

#: Columns accepted in every ``--cases`` file (the option names, with ``-`` as ``_``);
#: the parameters of the registered laws and triggers are columns too, by their names
#: (:func:`case_columns`).
CASE_COLUMNS = (
    "distance", "heading", "x", "y", "theta", "k1", "k2", "eta", "u1max", "u2max",
    "controller", "trigger", "alpha", "gamma", "rate", "tie", "eps", "stop", "t_max",
    "noise_xy", "noise_theta", "p_drop", "delay", "disturbance", "slip", "observer", "seed",
    "goal_x", "goal_y",
)
#: ``--tparam`` values kept as text (the rest are numbers): ``tie`` (event), ``inner``
#: (deadband: the wrapped trigger's name).
_TEXT_PARAMS = ("tie", "inner")

#: 0.1.1's options for parameters of the law (``--k1 --k2 --eta``: the efimov law's) and
#: of the trigger (``--rate`` is ``rate_hz``): option name -> parameter name.
_LAW_OPTS = {"k1": "k1", "k2": "k2", "eta": "eta"}
_TRIG_OPTS = {"alpha": "alpha", "gamma": "gamma", "rate": "rate_hz", "tie": "tie"}
#: Not columns by their parameter name: ``rate`` is the trigger's ``rate_hz``, and a
#: ``gamma`` column is the trigger's (the event trigger sets the weight of the law's V).
_NOT_COLUMNS = ("rate_hz",)


def simulate(*args: Any, **kwargs: Any) -> Any:
    """:func:`etnav.simulate`, imported on the first call (the engines are not needed to
    register the command or print its help)."""
    from ..simulate import simulate as run

    return run(*args, **kwargs)


def case_columns() -> tuple[str, ...]:
    """Columns a ``--cases`` file may have now: :data:`CASE_COLUMNS`, then the
    parameters of every registered law and trigger by name (``kp``, ``k``...)."""
    extra: list[str] = []
    for names in [registry.law_parameters(n) for n in registry.laws()] + [
            registry.trigger_parameters(n) for n in registry.triggers()]:
        extra += [p for p in names if p not in CASE_COLUMNS and p not in extra
                  and p not in _NOT_COLUMNS]
    return CASE_COLUMNS + tuple(extra)


def parse_pairs(option: str, texts: list[str] | None, keep_text: tuple[str, ...] = ()
                ) -> dict[str, Any]:
    """``NAME=VALUE`` pairs of repeated ``option`` values, each one pair or a comma list
    (``--param k1=3 --param k2=2,eta=1``); a name given twice is an error. Values are
    numbers, except for the names in ``keep_text`` (kept as text: ``tie=hold``)."""
    out: dict[str, Any] = {}
    for text in texts or ():
        for item in text.split(","):
            name, sep, value = (s.strip() for s in item.partition("="))
            if not sep or not name or not value:
                raise ValidationError(option, text, "NAME=VALUE pairs (k1=3 or k1=3,k2=2)")
            if name in out:
                raise ValidationError(option, text, f"each name once ({name} is given twice)")
            if name in keep_text:
                out[name] = value
                continue
            try:
                out[name] = float(value)
            except ValueError:
                raise ValidationError(f"{option} {name}", value, "a number") from None
    return out


def _kinds_with(param: str, table: dict[str, Any], names: Any) -> str:
    """The registered names whose parameters include ``param`` (``periodic or event``)."""
    return " or ".join(n for n in table if param in names(n)) or "none"


def _named(o: dict[str, Any], own: set[str], row: bool
           ) -> tuple[str, dict[str, Any], str, dict[str, Any]]:
    """The law's and the trigger's names and parameters from option values ``o``.

    ``--k1 --k2 --eta`` (efimov only), ``--param`` and law-parameter columns feed the
    law; ``--alpha --gamma --rate``, ``--tparam`` and trigger-parameter columns the
    trigger (a column naming a parameter of both feeds the trigger). A value that does
    not apply is an error when it is in ``own`` (given for this run or row) and skipped
    otherwise (a command-line default for the rows of a ``--cases`` file that use it).
    """
    from .._validate import check_choice

    prefix = "" if row else "--"
    # an empty name is an error (not the default): only a missing one takes the default
    ctrl = "efimov" if o.get("controller") is None else o["controller"]
    trig = "event" if o.get("trigger") is None else o["trigger"]
    check_choice(f"{prefix}controller", ctrl, tuple(registry.laws()))
    check_choice(f"{prefix}trigger", trig, tuple(registry.triggers()))
    lnames, tnames = registry.law_parameters(ctrl), registry.trigger_parameters(trig)
    lp: dict[str, Any] = {}
    tp: dict[str, Any] = {}

    given: dict[str, bool] = {}  # parameter -> whether its value is the run's own

    def put(dest: dict[str, Any], key: str, name: str, value: Any, mine: bool) -> None:
        tag = f"{'law' if dest is lp else 'trigger'} {name}"
        if tag in given:
            if given[tag] == mine:
                raise ValidationError(f"{prefix}{key}", value, f"one value for {name} (it is "
                                      "also given by another option or column)")
            if not mine:  # a command-line default under a row's own value
                return
        given[tag] = mine
        dest[name] = value

    # the named options of the law (--k1 ...) and of the trigger (--alpha ...), alike
    seams = ((_LAW_OPTS, lnames, lp, "controller", registry.laws(), registry.law_parameters,
              ctrl),
             (_TRIG_OPTS, tnames, tp, "trigger", registry.triggers(),
              registry.trigger_parameters, trig))
    for opts, names, dest, what, table, parameters, chosen in seams:
        for key, name in opts.items():
            if o.get(key) is None:
                continue
            if name in names:
                put(dest, key, name, o[key], key in own)
            elif key in own:
                raise ValidationError(f"{prefix}{key}", o[key], f"{prefix}{key} only with "
                                      f"{prefix}{what} {_kinds_with(name, table, parameters)} "
                                      f"({_which(row, what)} is {chosen})")
    for name, v in (o.get("columns") or {}).items():  # parameter columns of a cases row
        if name in tnames:
            put(tp, name, name, v, True)
        elif name in lnames:
            put(lp, name, name, v, True)
        else:
            raise ValidationError(name, v, f"a column for a controller or trigger that has "
                                  f"{name!r} (this row's controller is {ctrl}: "
                                  f"{', '.join(lnames) or 'no parameters'}; trigger {trig}: "
                                  f"{', '.join(tnames) or 'no parameters'})")
    for opt, dest, names, kind, name_ in (("param", lp, lnames, "controller", ctrl),
                                          ("tparam", tp, tnames, "trigger", trig)):
        for name, v in (o.get(opt) or {}).items():
            if name in names:
                put(dest, f"{opt} {name}", name, v, opt in own)
            elif opt in own:
                raise ValidationError(f"--{opt} {name}", v, f"a parameter of {kind} {name_!r}: "
                                      f"{', '.join(names) or 'it has none'}")
    return ctrl, lp, trig, tp


def _which(row: bool, kind: str) -> str:
    return f"this row's {kind}" if row else f"--{kind}"


def _build(o: dict[str, Any], own: set[str] | None = None, row: bool = False
           ) -> dict[str, Any]:
    """Validated simulate() arguments from option values (None = default); ``own``: the
    keys given for this run (default: every key with a value)."""
    from .._validate import check_choice, check_real
    from ..model.limits import Limits
    from ..simulate import MAX_TICKS

    if own is None:
        own = {k for k, v in o.items() if v is not None}
    ctrl, lp, trig, tp = _named(o, own, row)
    trigger = dashed(registry.get_trigger, trig, tp, _TRIG_OPTS, "--tparam", o, row)
    if "gamma" in lp and getattr(trigger, "v_weight", lambda: None)() is not None:
        raise ValidationError("--param gamma", lp["gamma"],
                              f"no --param gamma with the {trig} trigger: it sets the weight "
                              "of V itself (give --gamma)")
    law = dashed(registry.get_law, ctrl, lp, _LAW_OPTS, "--param", o, row)
    try:
        lim = Limits(**{k: o[k] for k in ("u1max", "u2max") if o.get(k) is not None})
    except ValidationError as exc:  # named by the option (or the column)
        raise ValidationError(f"{'' if row else '--'}{exc.field}", exc.value,
                              exc.allowed) from None
    dash = "" if row else "--"
    eps = check_real(f"{dash}eps", 0.1 if o.get("eps") is None else o["eps"], low=0.0)
    stop = check_choice("stop" if row else "--stop", "crossing" if o.get("stop") is None
                        else o["stop"], ("crossing", "tick"))
    t_max = None if o.get("t_max") is None else check_real("t_max" if row else "--t-max",
                                                           o["t_max"], low=0.0)
    rate = getattr(trigger, "rate_hz", None)
    if t_max is not None and rate is not None and t_max * rate > MAX_TICKS:
        opt = ("t_max", "rate") if row else ("--t-max", "--rate")
        raise ValidationError(opt[0], t_max, f"at most {MAX_TICKS:.0e} samples a run at "
                              f"{opt[1]} {rate:g} Hz: {opt[0]} <= {MAX_TICKS / rate:g} s")
    x0, goal = pose_of(o, row), goal_of(o, row)
    if goal is not None and o.get("x") is None and o.get("y") is None:
        x0[:2] += goal  # --distance/--heading: the pose relative to the waypoint
    return {"x0": x0, "controller": law, "limits": lim, "trigger": trigger,
            "eps": eps, "stop": stop, "t_max": t_max, **_stage_args(o, row),
            **({} if goal is None else {"goal": goal})}


def _gain_warnings(args: dict[str, Any], strict: bool) -> list[str]:
    """(7)-(8) of the efimov law's gains, in words (``strict``: an error); other laws
    have no such check."""
    from ..laws import Efimov

    law = args["controller"]
    if not isinstance(law, Efimov):
        return []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GainBoundWarning)
        return law.gains.check(args["limits"], strict=strict)


@command("simulate")
def simulate_cmd(
    distance: Annotated[float | None, typer.Option("--distance", "-d", help="Initial distance to the waypoint, m.", show_default="2")] = None,  # noqa: E501
    heading: Annotated[float | None, typer.Option(help="Initial heading error, deg, in [-180, 180].", show_default="90")] = None,  # noqa: E501
    x: Annotated[float | None, typer.Option(help="Initial x, m (instead of --distance).")] = None,
    y: Annotated[float | None, typer.Option(help="Initial y, m.")] = None,
    theta: Annotated[float | None, typer.Option(help="Initial heading, rad.")] = None,
    controller: Annotated[str | None, typer.Option(help="Control law, a registered name: efimov (the paper's (5)), aicardi, move-to-point, turn-then-go or an installed plugin's (docs/laws.md).", show_default="efimov")] = None,  # noqa: E501
    param: Annotated[list[str] | None, typer.Option(help="Law parameter NAME=VALUE (repeatable, or a comma list); efimov: k1, k2, eta, gamma.")] = None,  # noqa: E501
    k1: Annotated[float | None, typer.Option(help="Gain k1 > 0 of efimov.", show_default="2")] = None,  # noqa: E501
    k2: Annotated[float | None, typer.Option(help="Gain k2 > 0 of efimov.", show_default="1.5")] = None,  # noqa: E501
    eta: Annotated[float | None, typer.Option(help="Gain eta > 0 of efimov.", show_default="0.25")] = None,  # noqa: E501
    u1max: Annotated[float | None, typer.Option(help="Max linear speed, m/s.", show_default="0.5")] = None,  # noqa: E501
    u2max: Annotated[float | None, typer.Option(help="Max turn rate, rad/s.", show_default="1.65")] = None,  # noqa: E501
    trigger: Annotated[str | None, typer.Option(help="A registered trigger: continuous, periodic, event, self, relative, dynamic, deadband, your own or an installed plugin's (docs/triggers.md).", show_default="event")] = None,  # noqa: E501
    tparam: Annotated[list[str] | None, typer.Option(help="Trigger parameter NAME=VALUE (repeatable, or a comma list); event: alpha, gamma, rate_hz, tie; relative: sigma, heading_weight; dynamic: alpha, lam, theta, eta0; deadband: inner=NAME, du1, du2 and the inner's.")] = None,  # noqa: E501
    alpha: Annotated[float | None, typer.Option(help="Event trigger alpha in (0, 1].", show_default="1")] = None,  # noqa: E501
    gamma: Annotated[float | None, typer.Option(help="Weight gamma > 0 of V.", show_default="1")] = None,  # noqa: E501
    rate: Annotated[float | None, typer.Option(help="Tick rate, Hz, in (0, 10000].", show_default="5")] = None,  # noqa: E501
    tie: Annotated[str | None, typer.Option(help="Event trigger: what a tie in (9) does, send (>=, as printed) or hold (>).", show_default="send")] = None,  # noqa: E501
    eps: Annotated[float | None, typer.Option(help="Target radius, m.", show_default="0.1")] = None,
    stop: Annotated[str | None, typer.Option(help="crossing (exact) or tick.", show_default="crossing")] = None,  # noqa: E501
    t_max: Annotated[float | None, typer.Option("--t-max", help="Time limit, s.", show_default="a cap from the distance and the limits, with a stall rule")] = None,  # noqa: E501
    strict: Annotated[bool, typer.Option(help="Gains violating (7)/(8) are an error (efimov).")] = False,  # noqa: E501
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    cases: Annotated[Path | None, typer.Option(help="CSV of runs, one per row; columns are option names and law/trigger parameters.")] = None,  # noqa: E501
    plot: Annotated[str | None, typer.Option(help="Save path, heading error, V and controls (PNG, SVG, PDF...).")] = None,  # noqa: E501
    noise_xy: Annotated[float | None, typer.Option("--noise-xy", help="Sensor: std of the position noise on x and y, m.", show_default="0")] = None,  # noqa: E501
    noise_theta: Annotated[float | None, typer.Option("--noise-theta", help="Sensor: std of the heading noise, rad.", show_default="0")] = None,  # noqa: E501
    p_drop: Annotated[float | None, typer.Option("--p-drop", help="Sensor: probability in [0, 1) that a tick brings no measurement.", show_default="0")] = None,  # noqa: E501
    delay: Annotated[float | None, typer.Option(help="Actuator: input delay, s.", show_default="0")] = None,  # noqa: E501
    disturbance: Annotated[str | None, typer.Option(help="Actuator: bound of the uniform velocity disturbance, D or D1,D2 (m/s, rad/s).", show_default="0")] = None,  # noqa: E501
    slip: Annotated[str | None, typer.Option(help="Actuator: slip, a scale factor on u1 and u2, S or S1,S2.", show_default="1")] = None,  # noqa: E501
    observer: Annotated[str | None, typer.Option(help="Observer: none (the measurement), predictor or ekf.", show_default="none")] = None,  # noqa: E501
    seed: Annotated[int | None, typer.Option(help="Seed of the stages' random numbers, in [0, 2^53 - 1].", show_default="0")] = None,  # noqa: E501
    mp4: Annotated[str | None, typer.Option(help="Write a video of the run (MP4; ffmpeg comes with imageio-ffmpeg).")] = None,  # noqa: E501
    fps: Annotated[float, typer.Option(help="Frames per second of --mp4 (> 0; plays in real time).")] = 10.0,  # noqa: E501
    speed: Annotated[float | None, typer.Option(metavar="K", help=SPEED_HELP)] = None,
    bag: Annotated[str | None, typer.Option(help="Write a ROS 2 bag of the run into this new folder (rosbag2, MCAP; docs/ros.md).")] = None,  # noqa: E501
    cmd_vel_stamped: Annotated[bool, typer.Option("--cmd-vel-stamped", help="The bag's cmd_vel as geometry_msgs/msg/TwistStamped (header stamped) instead of Twist.")] = False,  # noqa: E501
    goal: Annotated[tuple[float, float] | None, typer.Option(metavar="X Y", help="Waypoint in the world frame, m; --x/--y are world coordinates, --distance/--heading relative to it.", show_default="0 0")] = None,  # noqa: E501
    out: Annotated[str | None, typer.Option("--out", "-o", help="Write the runs as a table, one row each with its inputs (.parquet or .csv).")] = None,  # noqa: E501
    trajectory: Annotated[str | None, typer.Option(help="Write the run's tick and dense trajectory, told apart by a kind column (.parquet or .csv).")] = None,  # noqa: E501
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or notes on stderr (the first-run compile notice); warnings and errors still print.")] = False,  # noqa: E501
) -> None:
    """Simulate one robot regulated to a waypoint (the origin, or --goal), or a CSV batch."""
    from ..laws import Efimov

    opts: dict[str, Any] = {
            "distance": distance, "heading": heading, "x": x, "y": y, "theta": theta,
            "controller": controller, "param": parse_pairs("--param", param) or None,
            "k1": k1, "k2": k2, "eta": eta, "u1max": u1max, "u2max": u2max,
            "trigger": trigger,
            "tparam": parse_pairs("--tparam", tparam, _TEXT_PARAMS) or None,
            "alpha": alpha, "gamma": gamma, "rate": rate, "tie": tie, "eps": eps,
            "stop": stop, "t_max": t_max, "noise_xy": noise_xy, "noise_theta": noise_theta,
            "p_drop": p_drop, "delay": delay, "disturbance": disturbance, "slip": slip,
            "observer": observer, "seed": seed, "goal": goal}
    if tie is not None:
        from .._validate import check_choice  # here: NumPy loads only when a run starts
        from ..triggers.event import TIES

        check_choice("--tie", tie, TIES)
    # output names are checked before any run: a bad suffix must not cost the runs
    out_path = None if out is None else check_out_file("--out", out, TABLE_SUFFIXES)
    traj_path = None
    if trajectory is not None:
        if cases is not None:
            raise ValidationError("--trajectory", trajectory,
                                  "--trajectory only for one run, not with --cases")
        traj_path = check_out_file("--trajectory", trajectory, TABLE_SUFFIXES)
    if cases is None or controller is not None or trigger is not None:
        # checked before any run: an unknown name, or an option the chosen (or default)
        # law or trigger does not take; with --cases, only against names given here
        given = {k for k, v in opts.items() if v is not None}
        if cases is not None:
            given -= {k for k in _LAW_OPTS if controller is None}
            given -= {"param"} if controller is None else set()
            given -= {k for k in _TRIG_OPTS if trigger is None}
            given -= {"tparam"} if trigger is None else set()
        _named(opts, given, row=False)
    if rate is not None:  # named by its option here (the trigger would say rate_hz)
        from .._validate import check_real
        from ..triggers.base import MAX_RATE_HZ

        check_real("--rate", rate, low=0.0, high=MAX_RATE_HZ)
    for opt, names in (("param", registry.law_parameters), ("tparam", registry.trigger_parameters)):
        table = registry.laws() if opt == "param" else registry.triggers()
        for name in opts[opt] or ():
            if not any(name in names(n) for n in table):
                raise ValidationError(f"--{opt} {name}", opts[opt][name],
                                      f"a parameter of a registered {'law' if opt == 'param' else 'trigger'} "  # noqa: E501
                                      f"({'; '.join(f'{n}: ' + (', '.join(names(n)) or '-') for n in table)})")  # noqa: E501
    if strict and controller is not None and controller != "efimov":
        raise ValidationError("--strict", True, "--strict only with --controller efimov (the "
                              f"bounds (7)-(8) are its own; --controller is {controller})")
    plot_path = None
    if plot is not None:
        if cases is not None:
            raise ValidationError("--plot", plot, "--plot only for one run, not with --cases")
        # checked before the run: a bad name must not cost the run (or print a traceback)
        plot_path = check_out_file("--plot", plot, _plot_suffixes())
    if mp4 is not None and cases is not None:
        raise ValidationError("--mp4", mp4, "--mp4 only for one run, not with --cases")
    requires("--fps", "fps", "--mp4", mp4 is not None)
    requires("--speed", "speed", "--mp4", mp4 is not None)
    video = check_video(mp4, fps, speed)
    bag_path = None
    requires("--cmd-vel-stamped", "cmd_vel_stamped", "--bag", bag is not None)
    if bag is not None:
        if cases is not None:
            raise ValidationError("--bag", bag, "--bag only for one run, not with --cases")
        bag_path = check_bag_folder("--bag", bag)
    if cases is not None:
        _run_cases(cases, opts, strict, out_path, quiet)
        return
    args = _build(opts)
    problems = _gain_warnings(args, strict)
    if not quiet:
        _notice(args)
    res = simulate(record=plot_path is not None or video is not None or bag_path is not None
                   or traj_path is not None, **args)
    if out_path is not None:
        write_table(out_path, res.to_pandas())
    if traj_path is not None:
        write_table(traj_path, res.trajectory(0).to_pandas())
    if bag_path is not None:
        from ..ros.bag import write_run_bag

        with write_failure("--bag", bag or ""):
            write_run_bag(bag_path, res, cmd_vel_stamped=cmd_vel_stamped)
    summary = _summary(res, args)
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

        law = args["controller"]
        fig = plot_run(res.trajectory(0), eps=args["eps"],
                       gains=law.gains if isinstance(law, Efimov) else None,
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
    if video is not None:
        write_run_video(res, args, video, fps, speed)
        if not as_json:
            typer.echo(f"saved {video}")
    for saved in (out_path, traj_path):
        if saved is not None and not as_json:
            typer.echo(f"saved {saved}")


def _notice(args: dict[str, Any]) -> bool:
    """The first-run compile notice, for a sampled trigger (the compiled engine), for the
    engine's specialisation this run needs."""
    from ..engine.kernel import paper_method
    from ..laws.base import law_rules
    from ..stages import resolve_stages
    from ..triggers.base import rule_of
    from ._compile import compile_notice

    trigger = args["trigger"]
    if getattr(trigger, "rate_hz", None) is None:
        return False
    law_u, _, law_id = law_rules(args["controller"])
    decide, kind = rule_of(trigger)
    staged = resolve_stages(args.get("sensor"), args.get("actuator"),
                            args.get("observer")) is not None
    return compile_notice("simulate", paper=paper_method(law_u, law_id, decide, kind),
                          staged=staged)


def _summary(res: Any, args: dict[str, Any]) -> dict[str, Any]:
    """The JSON summary of run 0, with the waypoint when it is not the origin."""

    from ._table import law_parameters, trigger_parameters

    out = _with_stages(with_controller(res.summary(0), res.controller), res, args)
    out["initial_pose"] = [float(v) for v in args["x0"]]  # x, y (m), theta (rad)
    out["gains"] = law_parameters(args["controller"])
    out["trigger_parameters"] = trigger_parameters(args["trigger"])
    if "goal" in args:
        out["goal"] = [float(v) for v in args["goal"]]
    return out


def _plot_suffixes() -> tuple[str, ...]:
    """File extensions Matplotlib can save (``.png``, ``.svg``, ``.pdf``...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(f".{e}" for e in sorted(FigureCanvasBase.get_supported_filetypes()))


def _run_cases(path: Path, defaults: dict[str, Any], strict: bool,
               out_path: Path | None = None, quiet: bool = False) -> None:
    """One JSON line per CSV row, in order; a bad row prints its error and the rest run.
    With ``out_path``, the rows also as one table (:meth:`SimulationResult.to_pandas`
    of each, with its ``row``; an invalid row has its status and message only).

    Exit code 1 if any row was invalid, 0 otherwise (the table is written either way).
    """
    cli = {k for k, v in defaults.items() if v is not None}
    rows, required = read_cases(path, cli, case_columns())
    n_bad = 0
    frames: list[Any] = []
    noticed = quiet  # -q: no compile notice
    for i, row in enumerate(rows, start=1):
        try:
            o = dict(defaults)
            own: set[str] = set()
            columns: dict[str, Any] = {}
            for k, v in row.items():
                parsed = parse_cell(k, v)
                if parsed is None:
                    continue
                if k in CASE_COLUMNS:
                    o[k] = parsed
                    own.add(k)
                else:  # a law's or a trigger's parameter by its name
                    columns[k] = parsed
            o["columns"] = columns
            for k in required:
                if o.get(k) is None:
                    raise ValidationError(k, row.get(k, ""),
                                          f"a number (the {k} column is required; "
                                          "this cell is empty)")
            # the row's own values must suit its law and trigger; a command-line value
            # is a default for the rows whose law or trigger uses it
            args = _build(o, own, row=True)
            problems = _gain_warnings(args, strict)
            if i == 1 or not noticed:
                noticed = _notice(args)
            res = simulate(**args)
            out = {"row": i, **_summary(res, args), "warnings": problems}
            if out_path is not None:
                frames.append(res.to_pandas().assign(row=i))
        except ValidationError as exc:
            n_bad += 1
            out = {"row": i, "converged": False, "status": "invalid_input",
                   "message": f"row {i}: {exc}"}
            if out_path is not None:
                frames.append({"row": i, "status": out["status"], "message": out["message"]})
        typer.echo(json.dumps(out))
    if out_path is not None:
        write_table(out_path, rows_table(frames))
    if n_bad:
        typer.echo(f"error: {n_bad} of {len(rows)} rows of {path} were invalid", err=True)
        raise typer.Exit(code=1)
