"""CLI command ``etnav plan`` (registered on :data:`etnav.cli.app`)."""

from __future__ import annotations

from typing import Annotated

import typer

from .app import check_out_file, command


@command()
def plan(
    map_file: Annotated[str, typer.Argument(metavar="MAP", help="Map: a map_server YAML "
                                            "file (image, resolution, origin, ...).")],
    start: Annotated[tuple[float, float], typer.Option(
        "--start", help="Start position x y, m.", metavar="X Y")],
    goal: Annotated[tuple[float, float], typer.Option(
        "--goal", help="Goal waypoint x y, m.", metavar="X Y")],
    radius: Annotated[float, typer.Option(
        "--radius", help="Robot footprint radius, m (> 0).")] = 0.25,
    corridor: Annotated[float | None, typer.Option(
        "--corridor", help="Room kept beside each segment for law (5)'s lateral "
        "deviation, m (>= 0).", show_default="0.2")] = None,
    plot: Annotated[str | None, typer.Option(
        "--plot", help="Save path of a figure of the map and the plan (.png, .pdf, .svg).")
    ] = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the plan as one JSON object.")] = False,
) -> None:
    """Plan a collision-free path on a map and print the waypoints the robot follows
    (grid search on the map inflated by the radius, pruned to line-of-sight segments)."""
    import math

    from ..errors import ValidationError
    from ..world import DEFAULT_CORRIDOR, load_map, plan_path

    for name, v in (("--start", start), ("--goal", goal)):
        if not all(math.isfinite(c) for c in v):
            raise ValidationError(name, list(v), "two finite numbers x y (m)")
    out = check_out_file("--plot", plot, (".png", ".pdf", ".svg")) if plot else None
    grid = load_map(map_file)
    p = plan_path(grid, start, goal, radius=radius,
                  corridor=DEFAULT_CORRIDOR if corridor is None else corridor)
    if out is not None:
        import matplotlib.pyplot as plt

        from ..plots.world import plot_plan

        fig = plot_plan(grid, p)
        fig.savefig(out, dpi=150)
        plt.close(fig)
    if as_json:
        import json

        d = {"map": map_file, **p.to_dict(), "plot": str(out) if out else None}
        typer.echo(json.dumps(d))
        return
    n = len(p.waypoints)
    typer.echo(f"plan on {map_file}: {n} waypoint{'' if n == 1 else 's'}, {p.length:.2f} m, "
               f"clearance >= {p.clearance:.2f} m (radius {p.radius:g} m, corridor "
               f"{p.corridor:g} m{'' if p.corridor or corridor == 0 else ': not kept'})")
    typer.echo(f"  start   {p.start[0]:9.3f} {p.start[1]:9.3f}")
    for k, (x, y) in enumerate(p.waypoints, start=1):
        typer.echo(f"  {k:>5}   {x:9.3f} {y:9.3f}")
    if out is not None:
        typer.echo(f"figure written to {out}")
