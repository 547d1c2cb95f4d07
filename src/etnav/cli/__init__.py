"""Command-line interface: ``etnav simulate``, ``etnav tune``, ``etnav reproduce``,
``etnav fleet``, ``etnav robustness``, ``etnav report``, ``etnav compare``, ``etnav plan``
(:mod:`etnav.cli.plan`), and the live link's ``etnav supervise``, ``etnav robot`` and
``etnav live`` (:mod:`etnav.cli.live`).

:mod:`etnav.cli.app` holds the Typer app and what the commands share; the commands live
in :mod:`etnav.cli.simulate`, :mod:`etnav.cli.fleet` (``fleet``),
:mod:`etnav.cli.study` (``tune``, ``reproduce``, ``robustness``) and :mod:`etnav.cli.compare`
(``compare``). Importing this package registers them all; user errors print one line
and exit with code 2 (no traceback).
"""

from __future__ import annotations

from . import (  # noqa: F401  (importing a command module registers it)
    compare,
    fleet,
    live,
    plan,
    report,
    simulate,
    study,
)
from .app import app, main

__all__ = ["app", "main"]
