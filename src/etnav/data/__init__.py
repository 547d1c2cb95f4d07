"""Facts shipped with etnav: the paper's published values.

``paper_table1.csv`` is Table I of Efimov, Khalili and Liu, *Global event-triggered
regulation of unicycle dynamics by bounded control*: the metrics at 5 and 175 deg
initial heading error and the average triggering frequency, as printed in the paper
(``#`` lines are comments).

``schedule_speed.csv`` and ``schedule_distance.csv`` are the tuned gains of ``etnav
reproduce`` at its default settings (event-trigger rows of each priority), the default
tables of :class:`etnav.laws.schedule.GainSchedule`; ``scripts/make_schedule.py`` makes
them.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["data_path", "paper_table1_text"]


def data_path(name: str) -> Path:
    """The path of the packaged data file ``name`` (an installed file of etnav)."""
    return Path(str(resources.files(__name__) / name))


def paper_table1_text() -> str:
    """The packaged ``paper_table1.csv`` (the paper's Table I), as text."""
    return (resources.files(__name__) / "paper_table1.csv").read_text(encoding="utf-8")
