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

from ._atomic import atomic_write_text
from .errors import ConfigError, ValidationError

__all__ = ["construct", "decode_utf8", "dump_toml", "from_table", "load_toml", "to_table"]

T = TypeVar("T")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; a missing, unreadable or malformed file raises :class:`ConfigError`.

    TOML is UTF-8 by definition: a file in another encoding (latin-1, UTF-16) or a
    binary file is reported as such, with the offset of the first bad byte.
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError("file", str(p), "a TOML file, not a folder")
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError("file", str(p), "an existing TOML file") from None
    except OSError as exc:
        raise ConfigError("file", str(p), f"a readable TOML file ({exc.strerror})") from None
    text = decode_utf8(raw, str(p), "TOML")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("file", str(p), f"valid TOML ({exc})") from None


def decode_utf8(raw: bytes, name: str, kind: str, *, field: str = "file") -> str:
    """Decode a text file's bytes as UTF-8 (a leading byte-order mark is accepted).

    Parameters
    ----------
    raw
        The file's content.
    name
        The file name, for the message.
    kind
        What the file should be (``"TOML"``, ``"CSV"``), for the message.
    field
        The field the message names (``"file"``, ``"--cases"``).

    Raises
    ------
    ConfigError
        The bytes are not UTF-8 text (another encoding, or a binary file).
    """
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ConfigError(field, name, f"a UTF-8 {kind} file (this one is UTF-16)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(field, name, f"a UTF-8 {kind} file (byte 0x{raw[exc.start]:02x} at "
                          f"offset {exc.start} is not UTF-8: another encoding, or not text)"
                          ) from None
    if "\x00" in text:
        raise ConfigError(field, name, f"a UTF-8 {kind} file (it holds NUL bytes: not text)")
    return text


def dump_toml(data: dict[str, Any], path: str | Path) -> None:
    """Write ``data`` as UTF-8 TOML (NumPy scalars and arrays become plain numbers/lists).

    The file is written atomically: a killed run leaves the old file or none, never half.
    """
    atomic_write_text(path, tomli_w.dumps(_plain(data)))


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
