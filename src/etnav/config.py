"""TOML configuration: load and save parameter objects so a run can be repeated.

Errors name the file, the table/field and what is allowed (:class:`ConfigError`).
Unknown keys are errors, not warnings.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import tomli_w

from .errors import ConfigError, ValidationError

__all__ = ["construct", "dump_toml", "from_table", "load_toml", "to_table"]

T = TypeVar("T")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file raises :class:`ConfigError`."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError("file", str(p), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("file", str(p), f"valid TOML ({exc})") from None


def dump_toml(data: dict[str, Any], path: str | Path) -> None:
    """Write ``data`` as TOML (NumPy scalars and arrays become plain numbers/lists)."""
    Path(path).write_text(tomli_w.dumps(_plain(data)))


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items() if x is not None}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def to_table(obj: Any) -> dict[str, Any]:
    """The fields of a parameter dataclass as a TOML-ready dict."""
    return _plain({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})


def from_table(cls: type[T], table: Any, *, where: str) -> T:
    """Build the dataclass ``cls`` from a TOML table, rejecting unknown keys.

    ``where`` names the origin (``"scenario.toml [gains]"``) in error messages.
    """
    if not isinstance(table, dict):
        raise ConfigError(where, table, "a table of key = value pairs")
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for key in table:
        if key not in names:
            raise ConfigError(f"{where}.{key}", table[key], "one of " + ", ".join(sorted(names)))
    return construct(cls, table, where=where)


def construct(cls: Any, kwargs: dict[str, Any], *, where: str) -> Any:
    """``cls(**kwargs)``, with a validation error re-raised as a :class:`ConfigError`
    that also names ``where`` (the file and table the values came from)."""
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValidationError as exc:
        raise ConfigError(exc.field, exc.value, exc.allowed, where=where) from None
    except TypeError as exc:
        raise ConfigError(where, kwargs, str(exc)) from None
