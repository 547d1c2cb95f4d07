"""Command-line interface: ``etnav simulate``, ``etnav tune``, ``etnav reproduce``,
``etnav fleet``, ``etnav robustness``, ``etnav report``, and the live link's
``etnav supervise``, ``etnav robot`` and ``etnav live`` (:mod:`etnav.cli.live`).

:mod:`etnav.cli.app` holds the Typer app and what the commands share; the commands live
in :mod:`etnav.cli.simulate`, :mod:`etnav.cli.fleet` (``fleet``, ``robustness``) and
:mod:`etnav.cli.study` (``tune``, ``reproduce``). Importing this package registers them
all; user errors print one line and exit with code 2 (no traceback).
"""

from __future__ import annotations

from . import fleet, live, report, simulate, study  # noqa: F401  (importing a command module registers it)
from .app import app, main

__all__ = ["app", "main"]
