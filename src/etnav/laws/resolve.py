"""Which law a front door runs: :func:`resolve_law` of its ``controller`` and 0.1.1's
``gains`` arguments."""

from __future__ import annotations

import dataclasses
from typing import Any

from ..errors import ValidationError
from ..registry import get_law
from .base import Law
from .efimov import Efimov
from .gains import Gains

__all__ = ["resolve_law"]


def resolve_law(controller: Any, gains: Gains | None, where: str = "simulate") -> Law:
    """The law to run: ``controller`` (a :class:`Law` or a registered name; default the
    paper's law) and ``gains`` (0.1.1's argument: the :class:`Efimov` law with those
    gains). Gains with another law are an error."""
    if controller is None:
        controller = "efimov"
    if isinstance(controller, str):
        controller = get_law(controller) if gains is None or controller != "efimov" \
            else Efimov(gains=_gains(gains, where))
    if not isinstance(controller, Law):
        raise ValidationError("controller", controller,
                              "an etnav law (Efimov(), ...) or a registered name", where=where)
    if gains is not None:
        if not isinstance(controller, Efimov):
            raise ValidationError("gains", gains, f"None with controller={controller.name!r} "
                                  "(gains are the efimov law's parameters)", where=where)
        if controller.gains is not gains:
            controller = dataclasses.replace(controller, gains=_gains(gains, where))
    return controller


def _gains(gains: Any, where: str) -> Gains:
    if not isinstance(gains, Gains):
        raise ValidationError("gains", gains, "an etnav.Gains", where=where)
    return gains
