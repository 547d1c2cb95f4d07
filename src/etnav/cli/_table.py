"""The table ``etnav simulate`` prints for one run (Rich)."""

from __future__ import annotations

from typing import Any

from .. import registry
from ._output import fmt


def _plain(v: Any) -> Any:
    """A parameter's value for JSON: a number, a name (a wrapped trigger's), or text."""
    if isinstance(v, bool | int | float | str) or v is None:
        return v
    return getattr(v, "name", str(v))


def law_parameters(law: Any) -> dict[str, Any]:
    """The law's parameters by name (the efimov law's gains ``k1, k2, eta`` first)."""
    from ..laws import Efimov  # here: `etnav simulate --help` must not load the engines

    out: dict[str, Any] = {}
    if isinstance(law, Efimov):
        out = {k: float(getattr(law.gains, k)) for k in ("k1", "k2", "eta")}
    for n in registry.law_parameters(law.name):
        if n not in out and hasattr(law, n):
            out[n] = _plain(getattr(law, n))
    return out


def trigger_parameters(trigger: Any) -> dict[str, Any]:
    """The trigger's parameters by name (those it has: a deadband's inner's too)."""
    out: dict[str, Any] = {}
    for n in registry.trigger_parameters(trigger.name):
        if hasattr(trigger, n):
            out[n] = _plain(getattr(trigger, n))
    return out


def _stages_text(summary: dict[str, Any]) -> str:
    """The stages that ran, with the fields that are not the identity's."""
    st = summary.get("stages")
    if not st:
        return "none"
    from ..stages import Actuator, Sensor

    parts = []
    for kind, ident in (("sensor", Sensor()), ("actuator", Actuator())):
        changed = [f"{k} {fmt(v)}" for k, v in st[kind].items() if v != getattr(ident, k)]
        if changed:
            parts.append(f"{kind} ({', '.join(changed)})")
    if st["observer"] != "none":
        parts.append(f"observer {st['observer']}")
    return "; ".join(parts) + f"; seed {st['seed']}" if parts else f"none (seed {st['seed']})"


def _params_text(params: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {fmt(v)}" for k, v in params.items()) or "-"


def print_table(summary: dict[str, Any], args: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    lim = args["limits"]
    tbl = Table(title=f"etnav simulate ({summary['trigger']} trigger)", show_header=True)
    tbl.add_column("quantity")
    tbl.add_column("value", justify="right")
    x0 = args["x0"]
    rows = [
        ("initial pose x, y, theta", f"{x0[0]:.4g} m, {x0[1]:.4g} m, {x0[2]:.4g} rad"),
        (f"controller {summary['controller']}", _params_text(summary["gains"])),
        ("limits u1max, u2max", f"{lim.u1max:.4g} m/s, {lim.u2max:.4g} rad/s"),
        (f"trigger {summary['trigger']}", _params_text(summary["trigger_parameters"])),
        ("stages", _stages_text(summary)),
        ("status", summary["message"]),
        ("T (time to eps circle)", f"{summary['T']:.4f} s"),
        ("s (path length)", f"{summary['s']:.4f} m"),
        ("m_s (speed)", fmt(summary["m_s"], ".4f", missing="n/a")),
        ("m_d (distance)", fmt(summary["m_d"], ".4f", missing="n/a")),
        ("m_h (heading)", fmt(summary["m_h"], ".4f", missing="n/a")),
        ("messages sent", str(summary["updates"])),
        ("triggering frequency", fmt(summary["tf"], ".4f", unit=" Hz", missing="n/a")),
        ("final x, y, theta", f"{summary['x']:.4f}, {summary['y']:.4f}, {summary['theta']:.4f}"),
    ]
    for r in rows:
        tbl.add_row(*r)
    Console().print(tbl)
