"""Periodic sample-and-hold: a new command at every tick (the paper's 5 Hz baseline)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .._validate import Number, dataclass_eq
from ..engine import step
from ..registry import register_trigger
from .base import SampledTrigger

__all__ = ["Periodic"]


@dataclass(frozen=True, eq=False)
class Periodic(SampledTrigger):
    """Periodic sample-and-hold: a new control at every tick.

    Parameters
    ----------
    rate_hz : float, default 5.0
        Tick rate, Hz (> 0). The paper's controller runs at 5 Hz.
    """

    rate_hz: Number = 5.0
    name: ClassVar[str] = "periodic"
    decide: ClassVar[Any] = step.decide_periodic
    needs_W: ClassVar[bool] = False

    def __post_init__(self) -> None:
        self._check_rate("Periodic")

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


register_trigger("periodic", Periodic)
