"""The stage options of ``etnav simulate``: ``--noise-xy --noise-theta --p-drop
--delay --disturbance --slip --observer --seed`` and the matching ``--cases`` columns."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any

import typer

from ..errors import ValidationError

#: The stage options and the stage object each feeds.
STAGE_OPTS = {"noise_xy": "sensor", "noise_theta": "sensor", "p_drop": "sensor",
              "delay": "actuator", "disturbance": "actuator", "slip": "actuator",
              "observer": "observer", "seed": "seed"}


# the options as `etnav fleet` declares them (`etnav simulate` has the same, inline)
NoiseXY = Annotated[float | None, typer.Option(
    "--noise-xy", help="Sensor: std of the position noise on x and y, m.", show_default="0")]
NoiseTheta = Annotated[float | None, typer.Option(
    "--noise-theta", help="Sensor: std of the heading noise, rad.", show_default="0")]
PDrop = Annotated[float | None, typer.Option(
    "--p-drop", help="Sensor: probability in [0, 1) that a tick brings no measurement.",
    show_default="0")]
Delay = Annotated[float | None, typer.Option(help="Actuator: input delay, s.",
                                             show_default="0")]
Disturbance = Annotated[str | None, typer.Option(
    help="Actuator: bound of the uniform velocity disturbance, D or D1,D2 (m/s, rad/s).",
    show_default="0")]
Slip = Annotated[str | None, typer.Option(
    help="Actuator: slip, a scale factor on u1 and u2, S or S1,S2.", show_default="1")]
ObserverKind = Annotated[str | None, typer.Option(
    help="Observer: none (the measurement), predictor or ekf.", show_default="none")]


def _pair_text(option: str, v: Any) -> Any:
    """``--disturbance 0.1`` or ``0.1,0.2`` (``0.1;0.2`` in a CSV cell): one value for
    both axes or one each."""
    if v is None or not isinstance(v, str):
        return v
    parts = [p.strip() for p in v.replace(";", ",").split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ValidationError(option, v, "a number or two, u1 and u2 (0.1 or 0.1,0.2)") from None
    if len(vals) not in (1, 2):
        raise ValidationError(option, v, "a number or two, u1 and u2 (0.1 or 0.1,0.2)")
    return vals[0] if len(vals) == 1 else tuple(vals)


def stage_args(o: dict[str, Any], row: bool) -> dict[str, Any]:
    """``sensor``, ``actuator``, ``observer`` and ``seed`` of simulate() from the stage
    options; an error names the option (``--noise-xy``) or column (``noise_xy``)."""
    if all(o.get(k) is None for k in STAGE_OPTS):
        return {}
    # imported here: `etnav simulate --help` must not load the engines
    from ..stages import Actuator, Observer, Sensor, check_seed

    name = (lambda k: k) if row else (lambda k: "--" + k.replace("_", "-"))
    vals: dict[str, Any] = {k: o.get(k) for k in STAGE_OPTS}
    for k in ("disturbance", "slip"):
        vals[k] = _pair_text(name(k), vals[k])
    seed = vals["seed"]
    if isinstance(seed, float) and seed.is_integer():
        seed = int(seed)
    try:
        sensor = Sensor(**{k: vals[k] for k in ("noise_xy", "noise_theta", "p_drop")
                           if vals[k] is not None})
        actuator = Actuator(**{k: vals[k] for k in ("delay", "disturbance", "slip")
                               if vals[k] is not None})
        observer = Observer("none" if vals["observer"] is None else vals["observer"])
        check_seed(0 if seed is None else seed)
    except ValidationError as exc:
        base = exc.field.split("[")[0]
        raise ValidationError(name(base) + exc.field[len(base):], exc.value,
                              exc.allowed) from None
    return {"sensor": sensor, "actuator": actuator, "observer": observer,
            "seed": 0 if seed is None else seed}


def _renamed(exc: ValidationError) -> ValidationError:
    """The error of a stage field, named by its option (``--noise-xy``)."""
    base = exc.field.split("[")[0]
    return ValidationError("--" + base.replace("_", "-") + exc.field[len(base):], exc.value,
                           exc.allowed)


def stage_overrides(o: dict[str, Any], sensor: Any, actuator: Any, observer: Any
                    ) -> tuple[Any, Any, Any]:
    """``sensor``, ``actuator`` and ``observer`` with the stage options given in ``o``
    (``None``: not given) replacing their fields one by one (``etnav fleet`` over a
    scenario's tables); an error names the option."""
    vals = {k: o.get(k) for k in STAGE_OPTS if k != "seed"}
    for k in ("disturbance", "slip"):
        vals[k] = _pair_text("--" + k, vals[k])

    def given(*keys: str) -> dict[str, Any]:
        return {k: vals[k] for k in keys if vals[k] is not None}

    try:
        sensor = dataclasses.replace(sensor, **given("noise_xy", "noise_theta", "p_drop"))
        actuator = dataclasses.replace(actuator, **given("delay", "disturbance", "slip"))
        if vals["observer"] is not None:
            observer = dataclasses.replace(observer, kind=vals["observer"])
    except ValidationError as exc:
        raise _renamed(exc) from None
    return sensor, actuator, observer


def stage_argv(o: dict[str, Any]) -> list[str]:
    """The stage options given in ``o`` as command-line words (for a manifest's rerun)."""
    out: list[str] = []
    for k in STAGE_OPTS:
        if k != "seed" and o.get(k) is not None:
            out += ["--" + k.replace("_", "-"), str(o[k])]
    return out


def with_stages(summary: dict[str, Any], res: Any, args: dict[str, Any]) -> dict[str, Any]:
    """The summary plus, where they say something, the state reports the supervisor
    needed (with the self-triggered rule or stages) and the stages' settings and applied
    velocities."""
    staged = "sensor" in args
    if res.reports is not None and (staged or res.reports[0] != res.n_ticks[0]):
        summary["reports"] = int(res.reports[0])
    if staged:
        summary["stages"] = {
            "sensor": dataclasses.asdict(args["sensor"]),
            "actuator": dataclasses.asdict(args["actuator"]),
            "observer": args["observer"].kind, "seed": args["seed"]}
        if res.u_applied_max is not None:
            summary["u1_applied_max"] = float(res.u_applied_max[0, 0])
            summary["u2_applied_max"] = float(res.u_applied_max[0, 1])
    return summary


