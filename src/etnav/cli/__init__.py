"""Command-line interface: ``etnav simulate``, ``etnav tune``, ``etnav reproduce``,
``etnav fleet``, ``etnav robustness``, ``etnav compare``.

:mod:`etnav.cli.app` holds the Typer app and what the commands share; the commands live
in :mod:`etnav.cli.simulate`, :mod:`etnav.cli.fleet` (``fleet``, ``robustness``),
:mod:`etnav.cli.study` (``tune``, ``reproduce``) and :mod:`etnav.cli.compare`
(``compare``). Importing this package registers them all; user errors print one line
and exit with code 2 (no traceback).
"""

from __future__ import annotations

from . import compare, fleet, simulate, study  # noqa: F401  (importing a command module registers it)
from .app import app, main

__all__ = ["app", "main"]
