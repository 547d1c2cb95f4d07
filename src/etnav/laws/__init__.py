"""Control laws (the seam between the observed state and the command): the base
:class:`Law`, the paper's law (5), :class:`Efimov`, with its gains and formulas, and the
built-in alternatives :class:`Aicardi`, :class:`MoveToPoint` and :class:`TurnThenGo`
(``docs/laws.md``)."""

from .aicardi import Aicardi
from .base import Law, law_rules
from .efimov import Efimov, efimov_cause
from .gains import Gains
from .move_to_point import MoveToPoint
from .resolve import resolve_law
from .turn_then_go import TurnThenGo

__all__ = ["Aicardi", "Efimov", "Gains", "Law", "MoveToPoint", "TurnThenGo", "efimov_cause",
           "law_rules", "resolve_law"]
