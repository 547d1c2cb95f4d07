"""Control laws (the seam between the observed state and the command): the base
:class:`Law` and the paper's law (5), :class:`Efimov`, with its gains and formulas."""

from .base import Law, law_rules
from .efimov import Efimov, efimov_cause
from .gains import Gains
from .resolve import resolve_law

__all__ = ["Efimov", "Gains", "Law", "efimov_cause", "law_rules", "resolve_law"]
