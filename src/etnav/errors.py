"""Exceptions and warnings raised by etnav.

Every error about a user-supplied value names the field, the value and the allowed
range, and subclasses a built-in exception so that ``except ValueError`` still works.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "EtnavError",
    "GainBoundError",
    "GainBoundWarning",
    "ValidationError",
]


class EtnavError(Exception):
    """Base class of every etnav exception."""


class ValidationError(EtnavError, ValueError):
    """A user-supplied value is outside its allowed range.

    Parameters
    ----------
    field
        Name of the offending argument or field (``"alpha"``, ``"x0[3, 1]"``...).
    value
        The value that was given.
    allowed
        Human-readable allowed range, e.g. ``"(0, 1]"`` or ``"finite"``.
    """

    def __init__(self, field: str, value: object, allowed: str, *, where: str = "") -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(
            f"{prefix}{field} = {_brief(value)} is not allowed; expected {_one_line(allowed)}"
        )


class ConfigError(ValidationError):
    """A configuration file (TOML, CSV) is malformed or holds an invalid value."""


class GainBoundError(ValidationError):
    """Gains violate the stability conditions (7) or (8) and ``strict=True`` was asked.

    The message names the condition, both sides of the inequality and the margin.
    """

    def __init__(self, field: str, value: object, message: str) -> None:
        self.field = field
        self.value = value
        self.allowed = message
        self.where = "Gains.check"
        Exception.__init__(self, message)


class GainBoundWarning(UserWarning):
    """Gains violate (7) or (8): convergence is no longer guaranteed by Theorem 1."""


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _brief(value: object, limit: int = 200) -> str:
    """``repr(value)`` on one line: an array (anything with a shape) of more than 6
    elements is summarised by its shape and first values; any other repr that spans
    lines is joined into one and cut at about ``limit`` characters (a string's repr is
    one line already and is kept whole)."""
    if isinstance(value, str | bytes):
        return repr(value)
    shape = getattr(value, "shape", None)
    size = getattr(value, "size", None)
    if isinstance(shape, tuple) and isinstance(size, int) and size > 6:
        try:
            head = ", ".join(f"{v:.6g}" for v in value.ravel()[:3])  # type: ignore[attr-defined]
        except (TypeError, ValueError, AttributeError):
            head = "..."
        return f"array of shape {shape} [{head}, ...]"
    text = repr(value)
    if "\n" not in text:
        return text
    text = _one_line(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."
