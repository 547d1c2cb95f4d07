"""How the commands print numbers (one formatter for every table) and name the law."""

from __future__ import annotations

from typing import Any

__all__ = ["fmt", "with_controller"]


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


def with_controller(summary: dict[str, Any], controller: str) -> dict[str, Any]:
    """``summary`` with ``"controller"`` (the law's registered name) after ``"trigger"``
    (the JSON of ``etnav simulate`` and ``etnav fleet``)."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        out[k] = v
        if k == "trigger":
            out["controller"] = controller
    out.setdefault("controller", controller)
    return out
