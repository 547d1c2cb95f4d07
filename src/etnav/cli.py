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


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``etnav`` script.

    Usage errors (unknown option, bad value type) and etnav validation errors print one
    line ``error: ...`` and exit with code 2.
    """
    from . import errors

    try:
        rv = app(args=argv, standalone_mode=False)
    except errors.EtnavError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        sys.exit(130)
    except Exception as exc:
        # click's UsageError/ClickException (typer may vendor click, so match by shape)
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            typer.echo(f"error: {exc.format_message()}", err=True)
            sys.exit(2)
        raise
    sys.exit(rv if isinstance(rv, int) else 0)


@app.callback()
def _root() -> None:
    """Event-triggered bounded navigation of unicycle robots (etnav)."""


# Commands live in their own modules; importing them registers them on ``app``.
from . import (  # noqa: E402
    _cli_fleet,  # noqa: F401
    _cli_simulate,  # noqa: F401
    _cli_tune,  # noqa: F401
)
