"""Facts shipped with etnav: the paper's published values.

``paper_table1.csv`` is Table I of Efimov, Khalili and Liu, *Global event-triggered
regulation of unicycle dynamics by bounded control*: the metrics at 5 and 175 deg
initial heading error and the average triggering frequency, as printed in the paper
(``#`` lines are comments).
"""

from __future__ import annotations

from importlib import resources

__all__ = ["paper_table1_text"]


def paper_table1_text() -> str:
    """The packaged ``paper_table1.csv`` (the paper's Table I), as text."""
    return (resources.files(__name__) / "paper_table1.csv").read_text(encoding="utf-8")
