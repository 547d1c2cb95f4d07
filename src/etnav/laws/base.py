"""Control laws: the seam between the observed state and the command ``(u1, u2)``.

A law is a frozen, validated parameter object (a dataclass subclass of :class:`Law`)
with

* ``control``: a compiled rule ``(lp, x, y, th, c, s, e, r2, u1max, u2max) -> (u1, u2)``
  (``numba.njit``), where ``lp`` is the run's row of :meth:`Law.params` (see
  :mod:`etnav.engine.step` for the arguments);
* ``lyap_W``: where the law has a Lyapunov function ``V``, the compiled derivative
  ``(lp, x, y, th, c, s, e, r2, u1, u2) -> W`` of ``V`` under the command ``(u1, u2)``
  (the event trigger (9) needs it); ``None`` otherwise;
* ``own_V``: whether that ``V`` is the law's own (proven to decrease under it). The
  built-in laws without one (``move-to-point``, ``turn-then-go``) borrow the paper's
  ``V = x^2 + y^2 + gamma e^2`` (``gamma`` in their parameters, 1 by default, set by the
  event trigger's ``gamma`` as for (5)) and its ``W`` (3), with ``own_V = False``: the
  (9)-family then runs with them, on a ``V`` that the law does not promise to decrease;
* NumPy reference mirrors :meth:`Law.mirror` (and :meth:`Law.V`, :meth:`Law.W`), which the
  tests compare with the compiled rules.

The paper's law (5) is :class:`Efimov` (registered as ``"efimov"``, the default of
:func:`etnav.simulate`): its parameters are the :class:`~etnav.Gains` and the weight
``gamma`` of its ``V = x^2 + y^2 + gamma e^2``; the bounds (7)-(8) are its checks.
Built-in laws run in the cached engine by their ``law_id`` (their ``W``, own or the
paper's, comes from :func:`etnav.engine.step.builtin_W`); a user law (``law_id = -1``)
runs at compiled speed through the uncached engine (compiled once per process), and one
without ``lyap_W`` gets a NaN stub for ``W``: only triggers that ignore ``W`` run with it
(a user law may borrow the paper's ``W`` by setting ``lyap_W`` to a rule that calls
:func:`etnav.engine.law_rules.paper_W`, and ``own_V = False``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import registry
from .._validate import Number
from ..errors import ValidationError
from ..model.limits import Limits

__all__ = ["Law", "at_row", "law_rules"]

F = NDArray[np.float64]


@nb.njit(cache=False, nogil=True, error_model="numpy")
def _no_W(lp, x, y, th, c, s, e, r2, u1, u2):  # pragma: no cover - compiled
    """``W`` of a law without a Lyapunov function (only triggers that ignore it run)."""
    return np.nan


class Law:
    """Base of control laws (see the module doc). Subclasses are frozen dataclasses."""

    name: ClassVar[str] = "law"
    #: Built-in id (:mod:`etnav.engine.step`); ``-1``: a user law, compiled rules as arguments.
    law_id: ClassVar[int] = -1
    control: ClassVar[Any] = None
    lyap_W: ClassVar[Any] = None
    #: Whether ``V``/``W`` are the law's own Lyapunov function (False: the paper's,
    #: borrowed so that the (9)-family runs; see the module doc).
    own_V: ClassVar[bool] = True
    #: Names of the values :meth:`params` returns, for error messages.
    param_names: ClassVar[tuple[str, ...]] = ()

    def params(self) -> tuple[Number, ...]:
        """The row ``lp`` passed to the compiled rules (scalars or per-run arrays)."""
        return ()

    @property
    def has_W(self) -> bool:
        """Whether the law has a Lyapunov derivative ``W`` (the event trigger needs it)."""
        return type(self).lyap_W is not None

    def approach_gain(self) -> Number:
        """Rate (1/s per m/s of ``u1max``) at which the law closes in on the waypoint,
        for the default time cap and stall window of :func:`etnav.simulate` (``k1`` for
        (5)); 1 unless a law says otherwise."""
        return 1.0

    def with_v_weight(self, gamma: Number) -> Law:
        """This law with the weight ``gamma`` of its ``V`` replaced (laws without one:
        unchanged). :class:`~etnav.EventTriggered` sets it (see there)."""
        return self

    def v_weight(self) -> Number:
        """Weight of the heading term of ``V`` (scalar or per run), for the trajectory's
        plots (1 when none)."""
        return 1.0

    def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> str | None:
        """Why run ``row`` may fail to converge with these settings, in words, or None."""
        return None

    def warn(self, limits: Limits, u1max: F, u2max: F) -> None:
        """Warn about parameters that void the law's guarantees (default: nothing)."""

    # NumPy reference mirrors (batch-first, see etnav.laws.efimov_math)
    def mirror(self, X: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
        """The command ``(..., 2)`` for states ``X`` ``(..., 3)``, in NumPy."""
        raise NotImplementedError(f"{type(self).__name__} has no NumPy mirror")

    def V(self, X: ArrayLike) -> F:
        """Lyapunov function ``V(X)``, in NumPy."""
        raise NotImplementedError(f"{type(self).__name__} has no Lyapunov function")

    def W(self, X: ArrayLike, U: ArrayLike) -> F:
        """Derivative of ``V`` along the motion under ``U``, in NumPy."""
        raise NotImplementedError(f"{type(self).__name__} has no Lyapunov function")

    @classmethod
    def from_params(cls, **params: Any) -> Law:
        """Build from parameters by name (the registry's constructor)."""
        return cls(**params)


def at_row(v: Number, row: int) -> float:
    """Run ``row``'s value of a scalar-or-per-run parameter (for :meth:`Law.likely_cause`)."""
    a = np.asarray(v, dtype=np.float64)
    return float(a if a.ndim == 0 else a[row])


def law_rules(law: Law) -> tuple[Any, Any, int]:
    """``(law_u, law_w, law_id)`` for the engines: ``None, None, id`` for a built-in law
    (its ``W``, own or the paper's, is dispatched by id), the compiled rules (``W``: a NaN
    stub when the law has none) and ``-1`` otherwise."""
    if law.law_id >= 0:
        return None, None, law.law_id
    cls = type(law)
    if cls.control is None:
        raise ValidationError("controller", law, "a law with a compiled control rule")
    return cls.control, cls.lyap_W if cls.lyap_W is not None else _no_W, -1


registry.BASES["controller"] = Law  # what a registered law's factory must build
