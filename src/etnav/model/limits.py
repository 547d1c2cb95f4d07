"""The robot's velocity bounds of (1): :class:`Limits`, a frozen, validated parameter
object (numeric fields: a scalar or one value per run of a batch)."""

from __future__ import annotations

from dataclasses import dataclass

from .._validate import Number, check_real, dataclass_eq

__all__ = ["Limits"]


@dataclass(frozen=True, eq=False)
class Limits:
    """Velocity bounds of (1).

    Parameters
    ----------
    u1max : float, default 0.5
        Largest linear speed ``|u1|``, m/s (> 0). The paper's value.
    u2max : float, default 1.65
        Largest turn rate ``|u2|``, rad/s (> 0). Not given by the paper; 1.65 reproduces
        Table I (see the docs, "Reading the paper").
    """

    u1max: Number = 0.5
    u2max: Number = 1.65

    def __post_init__(self) -> None:
        for name in ("u1max", "u2max"):
            v = check_real(name, getattr(self, name), low=0.0, where="Limits", allow_array=True)
            object.__setattr__(self, name, v)

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]
