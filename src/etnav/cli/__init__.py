"""Command-line interface (the Typer app is :data:`etnav.cli.app.app`)."""

from .app import app, main

__all__ = ["app", "main"]
