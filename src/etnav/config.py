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

__all__ = ["compact_toml", "construct", "decode_utf8", "dump_toml", "from_table", "load_toml",
           "to_table"]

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
    atomic_write_text(path, compact_toml(tomli_w.dumps(_plain(data))))


#: Longest line :func:`compact_toml` writes an array on (tomli_w's own inline limit).
TOML_WIDTH = 100


def compact_toml(text: str, width: int = TOML_WIDTH) -> str:
    """TOML text as tomli_w writes it (every array one item a line: 29 lines for a grid
    of 29 gains) with its arrays inline where the line fits in ``width`` characters, and
    a longer array of scalars several values a line.

    Works on tomli_w's layout, where every item of an array is one line; the result is
    parsed back and must hold the same data, else ``text`` is returned as it is (so a
    hand-written file with comments, or one that is no TOML, is shown unchanged).
    """
    out: list[str] = []
    stack: list[list[Any]] = []  # per open array: [its first line in out, inline-able]
    for line in text.split("\n"):
        s = line.strip()
        if not (stack and s.startswith("]")):
            out.append(line)
        else:  # the innermost open array closes here
            start, ok = stack.pop()
            items = [x.strip().removesuffix(",") for x in out[start + 1:]]
            one = out[start] + ", ".join(items) + s
            scalars = not any(i.startswith(("[", "{")) for i in items)
            if ok and len(one) <= width:  # items: one-line values (inner arrays inlined)
                out[start:] = [one]
            else:
                if ok and scalars and items:  # several values a line
                    pad = out[start + 1][:len(out[start + 1]) - len(out[start + 1].lstrip())]
                    rows = [pad + items[0] + ","]
                    for i in items[1:]:
                        if len(rows[-1]) + 1 + len(i) + 1 <= width:
                            rows[-1] += f" {i},"
                        else:
                            rows.append(f"{pad}{i},")
                    out[start + 1:] = rows
                out.append(line)
                if stack:  # an array that spans lines is not inline inside another
                    stack[-1][1] = False
        if out[-1].rstrip().endswith("["):  # a line ending so opens an array
            stack.append([len(out) - 1, True])
    new = "\n".join(out)
    try:
        same = tomli_w.dumps(tomllib.loads(new)) == tomli_w.dumps(tomllib.loads(text))
    except (tomllib.TOMLDecodeError, TypeError, ValueError):
        return text
    return new if same else text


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
