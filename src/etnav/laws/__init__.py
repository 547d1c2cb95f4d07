"""Control laws (the seam between the observed state and the command): the base
:class:`Law` and the paper's law (5), :class:`Efimov`, with its gains and formulas."""

from .base import Efimov, Law, law_rules, resolve_law
from .gains import Gains

__all__ = ["Efimov", "Gains", "Law", "law_rules", "resolve_law"]
