"""Ideal continuous feedback (the reference the sampled triggers are compared with)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .._validate import dataclass_eq
from ..registry import register_trigger
from .base import Trigger

__all__ = ["Continuous"]


@dataclass(frozen=True, eq=False)
class Continuous(Trigger):
    """Ideal continuous feedback: ``U(t) = U(X(t))`` at every instant (``solve_ivp``)."""

    name: ClassVar[str] = "continuous"
    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


register_trigger("continuous", Continuous)
