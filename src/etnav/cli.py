"""Command-line interface: ``etnav simulate``, ``etnav tune``, ``etnav reproduce``,
``etnav fleet``, ``etnav robustness``.

Each command module registers itself on :data:`app`; user errors print one line and
exit with code 2 (no traceback).
"""

from __future__ import annotations

import sys

import typer

app = typer.Typer(
    name="etnav",
    help="Event-triggered bounded navigation of unicycle robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def fail(message: str) -> None:
    """Print ``error: message`` on one line to stderr and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def main() -> None:
    """Entry point of the ``etnav`` script."""
    from . import errors

    try:
        app()
    except errors.EtnavError as exc:  # pragma: no cover - commands catch their own
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


# Commands live in their own modules; importing them registers them on ``app``.
from . import _cli_simulate  # noqa: E402,F401
from . import _cli_fleet  # noqa: E402,F401
from . import _cli_tune  # noqa: E402,F401
