"""The table ``etnav simulate`` prints for one run (Rich)."""

from __future__ import annotations

from typing import Any

from .. import registry
from ._output import fmt


def _law_text(law: Any) -> tuple[str, str]:
    """The table row naming the law and its parameters."""
    from ..laws import Efimov  # here: `etnav simulate --help` must not load the engines

    if isinstance(law, Efimov):
        g = law.gains
        return "gains k1, k2, eta", f"{g.k1:.4g}, {g.k2:.4g}, {g.eta:.4g}"
    names = registry.law_parameters(law.name)
    vals = ", ".join(f"{n}={fmt(getattr(law, n, None))}" for n in names if hasattr(law, n))
    return f"controller {law.name}", vals or "-"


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
        _law_text(args["controller"]),
        ("limits u1max, u2max", f"{lim.u1max:.4g} m/s, {lim.u2max:.4g} rad/s"),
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


