"""One registry of control laws and triggers by name.

Python (``simulate(controller="efimov", trigger="event")``), :func:`etnav.triggers.make_trigger`
and, next, the command line and the TOML scenarios look laws and triggers up here. A
name maps to a class (or any callable) that builds the object from keyword parameters:

>>> from etnav import registry
>>> registry.get_law("efimov", k1=3.0).params()[0]
3.0
>>> {"continuous", "periodic", "event", "self"} <= set(registry.triggers())
True

Adding a law or a trigger is one file plus one line, ``register_law("name", MyLaw)`` or
``register_trigger("name", MyTrigger)`` (see ``docs/developer.md``). The built-ins
register themselves when :mod:`etnav.laws` and :mod:`etnav.triggers` are imported; every
function here imports those two first (:func:`_builtins`), so the built-ins are listed
however lazily ``etnav`` was imported. This module imports nothing of etnav at its top
but its errors (the two packages by name, at run time), so that they can use it without
an import loop.
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from collections.abc import Callable
from typing import Any

from .errors import EtnavError, ValidationError

__all__ = ["get_law", "get_trigger", "law_parameters", "laws", "register_law",
           "register_trigger", "trigger_parameters", "triggers"]

_LAWS: dict[str, Callable[..., Any]] = {}
_TRIGGERS: dict[str, Callable[..., Any]] = {}
#: The class whatever a factory builds must be an instance of, by kind (``controller``:
#: :class:`etnav.laws.Law`, ``trigger``: :class:`etnav.Trigger`); set by the base modules,
#: which this module does not import.
BASES: dict[str, type] = {}
#: A registered name: lower case, digits, ``-`` and ``_``, starting with a letter (one
#: word on the command line, a bare key in TOML: ``move-to-point``, ``every_kth``).
NAME = re.compile(r"[a-z][a-z0-9_-]*")


def _builtins() -> None:
    """Import the packages whose modules register the built-in laws and triggers (a
    package being imported is in ``sys.modules`` already: no recursion)."""
    for module in ("etnav.laws", "etnav.triggers"):
        if module not in sys.modules:
            importlib.import_module(module)


def _register(table: dict[str, Callable[..., Any]], kind: str, name: str,
              factory: Callable[..., Any], replace: bool) -> None:
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ValidationError(f"{kind} name", name, "a lower-case name: a letter, then letters, "
                              "digits, '-' or '_' (like 'move-to-point')")
    if not callable(factory):
        raise ValidationError(f"{kind} {name!r}", factory, "a class or callable")
    if name in table and table[name] is not factory and not replace:
        raise ValidationError(f"{kind} name", name,
                              f"a name not yet registered (pass replace=True to replace "
                              f"{table[name]!r})")
    table[name] = factory


def register_law(name: str, factory: Callable[..., Any], *, replace: bool = False) -> None:
    """Register a control law: ``factory(**params)`` builds it (usually its class).

    ``name`` is lower case: a letter, then letters, digits, ``-`` or ``_`` (:data:`NAME`).
    Registering the same factory again is a no-op; another factory under a taken name is
    a :class:`ValidationError` unless ``replace``. What the factory builds is checked
    when it is built (:func:`get_law`): an :class:`etnav.laws.Law`, or a
    :class:`ValidationError` naming the law (as is an exception inside the factory)."""
    _builtins()
    _register(_LAWS, "law", name, factory, replace)


def register_trigger(name: str, factory: Callable[..., Any], *, replace: bool = False) -> None:
    """Register a trigger: ``factory(**params)`` builds it (usually its class); the name
    and the factory as for :func:`register_law` (it builds an :class:`etnav.Trigger`)."""
    _builtins()
    _register(_TRIGGERS, "trigger", name, factory, replace)


def _get(table: dict[str, Callable[..., Any]], kind: str, name: str, params: dict[str, Any]
         ) -> Any:
    _builtins()
    if name not in table:
        raise ValidationError(kind, name, f"one of {', '.join(sorted(table))}")
    factory = table[name]
    build = getattr(factory, "from_params", factory)
    try:
        obj = build(**params)
    except EtnavError:  # a bad parameter value: the law's own message names the field
        raise
    except Exception as exc:
        if isinstance(exc, TypeError) and not _binds(factory, build, params):  # a bad name
            raise ValidationError(f"{kind} {name!r} parameters", sorted(params),
                                  str(exc)) from None
        raise ValidationError(f"{kind} {name!r}", _factory_name(factory),
                              f"a factory that builds it (it raised {type(exc).__name__}: "
                              f"{exc})") from exc
    base = BASES.get(kind)
    if base is not None and not isinstance(obj, base):
        raise ValidationError(f"{kind} {name!r}", _factory_name(factory),
                              f"a factory that returns an etnav {base.__name__} (it returned "
                              f"{obj!r} of type {type(obj).__name__})")
    return obj


def _binds(factory: Callable[..., Any], build: Callable[..., Any], params: dict[str, Any]
           ) -> bool:
    """Whether ``params`` are the factory's parameters by name and fit ``build``'s
    signature (a TypeError otherwise comes from inside the factory)."""
    known = _parameters(factory)
    if known and not set(params) <= set(known):
        return False
    try:
        inspect.signature(build).bind(**params)
    except TypeError:
        return False
    except ValueError:  # a builtin without a signature
        return True
    return True


def _factory_name(factory: Callable[..., Any]) -> str:
    return getattr(factory, "__qualname__", None) or repr(factory)


def get_law(name: str, **params: Any) -> Any:
    """The law registered as ``name``, built with ``params`` (by name)."""
    return _get(_LAWS, "controller", name, params)


def get_trigger(name: str, **params: Any) -> Any:
    """The trigger registered as ``name``, built with ``params`` (by name)."""
    return _get(_TRIGGERS, "trigger", name, params)


def laws() -> dict[str, Callable[..., Any]]:
    """Registered laws, name -> factory (a copy)."""
    _builtins()
    return dict(_LAWS)


def triggers() -> dict[str, Callable[..., Any]]:
    """Registered triggers, name -> factory (a copy)."""
    _builtins()
    return dict(_TRIGGERS)


def _parameters(factory: Callable[..., Any]) -> tuple[str, ...]:
    """The parameter names ``factory`` is built from, in order.

    The names its builder (``from_params`` where the class defines its own, else the
    factory, a dataclass's ``__init__``) takes by keyword; a builder that takes only
    ``**params`` (:meth:`etnav.laws.Efimov.from_params`) names them in ``param_names``.
    A factory with a ``parameter_names()`` method names them itself (a wrapper whose
    parameters are those of the trigger it wraps: :class:`etnav.triggers.Deadband`).
    """
    hook = getattr(factory, "parameter_names", None)
    if callable(hook):
        return tuple(hook())
    own = "from_params" in getattr(factory, "__dict__", {})
    build = factory.from_params if own else factory  # type: ignore[attr-defined]
    try:
        sig = inspect.signature(build)
    except (TypeError, ValueError):  # a builtin without a signature
        return tuple(getattr(factory, "param_names", ()))
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    names = [p.name for p in sig.parameters.values() if p.kind in kinds]
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()):
        names += [n for n in getattr(factory, "param_names", ()) if n not in names]
    return tuple(names)


def law_parameters(name: str) -> tuple[str, ...]:
    """Names of the parameters of the law registered as ``name`` (what
    :func:`get_law`, ``etnav simulate --param`` and a scenario's ``[controller]`` take)."""
    _builtins()
    if name not in _LAWS:
        raise ValidationError("controller", name, f"one of {', '.join(sorted(_LAWS))}")
    return _parameters(_LAWS[name])


def trigger_parameters(name: str) -> tuple[str, ...]:
    """Names of the parameters of the trigger registered as ``name`` (what
    :func:`get_trigger`, ``etnav simulate --tparam`` and a scenario's ``[trigger]`` take)."""
    _builtins()
    if name not in _TRIGGERS:
        raise ValidationError("trigger", name, f"one of {', '.join(sorted(_TRIGGERS))}")
    return _parameters(_TRIGGERS[name])
