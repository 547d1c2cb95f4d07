"""Validation helpers: return the cleaned value or raise a :class:`ValidationError`
that names the field, the value and the allowed range."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .errors import ValidationError

Number = float | np.ndarray

#: Largest position coordinate, m (``|x|``, ``|y|`` of a pose, a goal, a waypoint): float64
#: resolves 1.5e-8 m there, well below any target radius, and it is beyond any map frame
#: on Earth (UTM northings reach 1e7 m). Far beyond it a pose's distance to its goal is
#: lost to round-off (``1e308 - 2 == 1e308``).
MAX_COORD = 1e8


def real_array(field: str, value: Any, allowed: str, *, where: str = "") -> np.ndarray:
    """``value`` as a float64 array (any shape), or a :class:`ValidationError`: text, a
    complex number (NumPy would drop its imaginary part) or anything not a number."""
    if isinstance(value, str | bytes):
        raise ValidationError(field, value, allowed, where=where)
    try:
        raw = np.asarray(value)
        if raw.dtype.kind == "c" or (raw.dtype == object and any(
                isinstance(v, complex | np.complexfloating) for v in raw.ravel())):
            raise ValidationError(field, value, f"{allowed}: real, not complex",
                                  where=where)
        return np.array(raw, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ValidationError):
            raise
        raise ValidationError(field, value, allowed, where=where) from None


def finite_array(field: str, value: Any, allowed: str) -> np.ndarray:
    """``value`` as a float64 array of finite numbers, else a one-line ValidationError."""
    a = real_array(field, value, allowed)
    first_bad(field, a, ~np.isfinite(a), allowed)
    return a


def first_bad(field: str, a: np.ndarray, bad: np.ndarray, allowed: str) -> None:
    """Raise for the first true entry of ``bad``, naming its index (``field[2, 0]``)."""
    if not bad.any():
        return
    if a.ndim == 0:
        raise ValidationError(field, float(a), allowed)
    idx = np.unravel_index(int(np.argmax(bad)), bad.shape)
    raise ValidationError(f"{field}[{', '.join(map(str, idx))}]", float(a[idx]), allowed)


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is None and high is None:
        return "a finite number"
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    lb = "(" if (low_open or low is None) else "["
    rb = ")" if (high_open or high is None) else "]"
    return f"a finite number in {lb}{lo}, {hi}{rb}"


def _ok(v: float, low: float | None, high: float | None, low_open: bool, high_open: bool) -> bool:
    if not math.isfinite(v):
        return False
    if low is not None and (v <= low if low_open else v < low):
        return False
    return not (high is not None and (v >= high if high_open else v > high))


def check_real(
    field: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = True,
    high_open: bool = False,
    where: str = "",
    allow_array: bool = False,
) -> Number:
    """Check a real number (or, with ``allow_array``, a 1-D array of them).

    Returns a Python ``float`` for scalars and a read-only float64 array otherwise.
    """
    allowed = _range_text(low, high, low_open, high_open)
    if isinstance(value, bool) or isinstance(value, str | bytes):
        raise ValidationError(field, value, allowed, where=where)
    if np.ndim(value) == 0:
        v = float(real_array(field, value, allowed, where=where))
        if not _ok(v, low, high, low_open, high_open):
            raise ValidationError(field, value, allowed, where=where)
        return v
    if not allow_array:
        raise ValidationError(field, value, "a scalar: " + allowed, where=where)
    arr = real_array(field, value, "an array of numbers", where=where)
    if arr.ndim != 1:
        raise ValidationError(f"{field}.shape", arr.shape, "a scalar or a 1-D array", where=where)
    if arr.size == 0:
        raise ValidationError(field, value, "a scalar or a non-empty 1-D array", where=where)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(arr)
        if low is not None:
            bad |= (arr <= low) if low_open else (arr < low)
        if high is not None:
            bad |= (arr >= high) if high_open else (arr > high)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValidationError(f"{field}[{i}]", float(arr[i]), allowed, where=where)
    arr.setflags(write=False)
    return arr


def check_choice(field: str, value: Any, choices: tuple[str, ...], *, where: str = "") -> str:
    """Check that ``value`` is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ValidationError(field, value, "one of " + ", ".join(map(repr, choices)), where=where)
    return value


def same(a: Number, b: Number) -> bool:
    """Value equality for scalar-or-array fields."""
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def dataclass_eq(a: Any, b: Any) -> bool:
    """``__eq__`` of the frozen parameter objects: same type, every field :func:`same`."""
    if type(a) is not type(b):
        return NotImplemented
    return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


def states(x0: Any, *, what: str = "run", min_rows: int = 0) -> tuple[np.ndarray, bool]:
    """Initial states as an (N, 3) float64 array, and whether one (3,) state was given."""
    X = real_array("x0", x0, "an array of shape (3,) or (N, 3) of numbers")
    single = X.ndim == 1
    X = np.atleast_2d(X)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape[0] < min_rows:
        raise ValidationError("x0.shape", np.shape(x0),
                              f"(3,) or (N, 3): [x, y, theta] per {what}")
    return X, single


def per_run_value(name: str, v: Any, n: int, *, what: str = "runs") -> np.ndarray:
    """A scalar or (n,) value as a float64 array of shape () or (1,) or (n,), which
    broadcasts to (n,) (not a copy: for filling a column of a matrix)."""
    a = np.asarray(v, dtype=np.float64)
    if a.ndim > 1 or (a.ndim == 1 and a.shape[0] not in (1, n)):
        given = f"{a.shape[0]} values" if a.ndim == 1 else f"shape {a.shape}"
        raise ValidationError(f"{name}.shape", a.shape,
                              f"a scalar or ({n},) for {n} {what} (got {given})")
    return a


def per_run(name: str, v: Any, n: int, *, what: str = "runs") -> np.ndarray:
    """A scalar or (n,) value as a fresh, writable, C-contiguous (n,) float64 array.

    Always a copy: Numba types read-only arrays differently, and a mix would compile the
    engines twice.
    """
    out = np.empty(n)
    out[:] = per_run_value(name, v, n, what=what)
    return out


def check_flag(field: str, value: Any) -> bool:
    """``value`` as a bool; anything but True or False (NumPy's too) is an error."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise ValidationError(field, value, "True or False")
