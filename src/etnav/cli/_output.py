"""How the commands print numbers (one formatter for every table)."""

from __future__ import annotations

from typing import Any

__all__ = ["fmt"]


def fmt(value: Any, spec: str = ".4g", *, unit: str = "", missing: str = "-") -> str:
    """A table cell: floats with ``spec`` (and ``unit``), ``missing`` for ``None``, other
    values as ``str`` (counts are printed whole).

    ``etnav fleet`` prints ``fmt(v)`` (``0.1235``, ``-``), ``etnav simulate`` prints
    ``fmt(v, ".4f", unit=" Hz", missing="n/a")``.
    """
    if value is None:
        return missing
    if isinstance(value, float):
        return f"{value:{spec}}{unit}"
    return f"{value}{unit}"
