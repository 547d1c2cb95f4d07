"""The one progress bar of etnav's long runs (sweep chunks, fleet runs, robustness
cells): a Rich bar on stderr, so that stdout carries only the results, with the time
elapsed and the estimated time remaining. Commands draw it only where stderr is a
terminal (:func:`on_terminal`), never into a pipe or a log file."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["on_terminal", "progress_bar"]


def on_terminal(wanted: bool) -> bool:
    """Whether to show a bar that was asked for: only where stderr is a terminal (a bar
    in a log file or a pipe is noise)."""
    return wanted and sys.stderr.isatty()


def progress_bar(enabled: bool, *, counts: bool = False) -> Any:
    """A Rich ``Progress`` on stderr; use it as a context manager and add tasks to it.

    Parameters
    ----------
    enabled : bool
        ``False`` gives a bar that draws nothing.
    counts : bool, default False
        Show ``done/total`` of each task; otherwise a free text field ``info`` (pass
        ``info=...`` to ``add_task`` and ``update``).
    """
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    middle = MofNCompleteColumn() if counts else TextColumn("{task.fields[info]}")
    return Progress(TextColumn("{task.description}"), BarColumn(), middle, TimeElapsedColumn(),
                    TextColumn("eta"), TimeRemainingColumn(), console=Console(stderr=True),
                    disable=not enabled, transient=False)
