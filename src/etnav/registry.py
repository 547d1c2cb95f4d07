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

Installed plugins add theirs through the entry-point groups of :data:`GROUPS`
(``etnav.laws``, ``etnav.triggers``; ``docs/laws.md``, "Plugins"): they are read once per
process, at the first listing (:func:`laws`, :func:`triggers`) or look-up of a name not
registered yet, never at ``import etnav``. A plugin that fails is skipped with a
:class:`PluginWarning` naming it (:func:`register_plugins`).
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
import threading
import types
import warnings
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from .errors import EtnavError, ValidationError

if TYPE_CHECKING:
    from importlib.metadata import EntryPoint

__all__ = ["GROUPS", "PluginWarning", "get_law", "get_trigger", "law_parameters", "laws",
           "register_law", "register_plugins", "register_trigger", "trigger_parameters",
           "triggers"]

_LAWS: dict[str, Callable[..., Any]] = {}
_TRIGGERS: dict[str, Callable[..., Any]] = {}
#: The class whatever a factory builds must be an instance of, by kind (``controller``:
#: :class:`etnav.laws.Law`, ``trigger``: :class:`etnav.Trigger`); set by the base modules,
#: which this module does not import.
BASES: dict[str, type] = {}
#: A registered name: lower case, digits, ``-`` and ``_``, starting with a letter (one
#: word on the command line, a bare key in TOML: ``move-to-point``, ``every_kth``).
NAME = re.compile(r"[a-z][a-z0-9_-]*")
#: The entry-point groups of installed plugins -> the kind they register: a distribution
#: declaring ``[project.entry-points."etnav.laws"] mylaw = "my_pkg.law:MyLaw"`` adds the
#: law ``mylaw`` (``docs/laws.md``, "Plugins").
GROUPS = {"etnav.laws": "law", "etnav.triggers": "trigger"}


class PluginWarning(UserWarning):
    """An installed plugin (an entry point of :data:`GROUPS`) was skipped: it failed to
    import, raised, is not a law or trigger, or takes a name already registered. The
    message names the distribution, the entry point and the error; the other plugins
    are registered all the same."""


_DISCOVERY = threading.RLock()
_discovered = False  # the entry points were read (once per process)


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


def _known(table: dict[str, Callable[..., Any]], name: str) -> bool:
    """Whether ``name`` is registered, reading the installed plugins first if not."""
    _builtins()
    if name not in table:
        _discover()
    return name in table


def _get(table: dict[str, Callable[..., Any]], kind: str, name: str, params: dict[str, Any]
         ) -> Any:
    if not _known(table, name):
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
    """Registered laws, name -> factory (a copy): the built-ins, those registered in this
    process and the installed plugins'."""
    _discover()
    return dict(_LAWS)


def triggers() -> dict[str, Callable[..., Any]]:
    """Registered triggers, name -> factory (a copy), as for :func:`laws`."""
    _discover()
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
    if not _known(_LAWS, name):
        raise ValidationError("controller", name, f"one of {', '.join(sorted(_LAWS))}")
    return _parameters(_LAWS[name])


def trigger_parameters(name: str) -> tuple[str, ...]:
    """Names of the parameters of the trigger registered as ``name`` (what
    :func:`get_trigger`, ``etnav simulate --tparam`` and a scenario's ``[trigger]`` take)."""
    if not _known(_TRIGGERS, name):
        raise ValidationError("trigger", name, f"one of {', '.join(sorted(_TRIGGERS))}")
    return _parameters(_TRIGGERS[name])


# -- installed plugins ------------------------------------------------------------------


def _discover() -> None:
    """Register the installed plugins, once per process (another thread waits for them;
    a plugin that lists the registry while it is imported sees what is registered so
    far)."""
    global _discovered
    _builtins()  # first: a plugin may not take a built-in's name
    with _DISCOVERY:
        if _discovered:
            return
        _discovered = True
        try:
            entries = _entry_points()
        except Exception as exc:  # unreadable metadata of some distribution
            warnings.warn(f"installed plugins not read: {_error(exc)}", PluginWarning,
                          stacklevel=3)
            return
        register_plugins(entries)


def _entry_points() -> list[EntryPoint]:
    """The entry points of :data:`GROUPS` of the installed distributions (importlib.metadata
    is imported here: it costs a scan of every installed distribution)."""
    from importlib.metadata import entry_points

    return [ep for group in GROUPS for ep in entry_points(group=group)]


def _origin(ep: EntryPoint) -> str:
    """``entry point 'NAME = VALUE' (group GROUP) of distribution DIST VERSION``."""
    dist = getattr(ep, "dist", None)
    where = (f"distribution {dist.name} {dist.version}" if dist is not None
             else "an unknown distribution")
    return f"entry point '{ep.name} = {ep.value}' ({ep.group}) of {where}"


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}".rstrip(": ")


def register_plugins(entries: Iterable[EntryPoint]) -> list[str]:
    """Register plugins from entry points of :data:`GROUPS` (what installed distributions
    declare; read once per process by :func:`laws`, :func:`triggers` and a look-up of an
    unknown name).

    An entry point's name is the registered name; its object, loaded, is the factory
    registered under it (a :class:`etnav.laws.Law` or :class:`etnav.Trigger` class, or
    a callable that builds one from keyword parameters), or a module that registers the
    name itself when imported (:func:`register_law`, as ``tests/toy_law.py`` does).
    Entry points are taken in a fixed order (group, name, distribution, value), whatever
    the order of ``sys.path``.

    Parameters
    ----------
    entries
        Entry points (:class:`importlib.metadata.EntryPoint`); others than those of
        :data:`GROUPS` are ignored.

    Returns
    -------
    list of str
        The names registered, in that order.

    Warns
    -----
    PluginWarning
        One per entry point skipped (an import error, an exception, an object that is
        not a law, a trigger or a factory, a name already registered, a built-in's
        included), naming its distribution, the entry point and the error. What a
        skipped plugin registered while it was imported is taken back.
    """
    _builtins()
    order = list(GROUPS)
    chosen = sorted((ep for ep in entries if ep.group in GROUPS),
                    key=lambda ep: (order.index(ep.group), ep.name, _origin(ep), ep.value))
    done: list[str] = []
    problems: list[str] = []
    for ep in chosen:
        kind = GROUPS[ep.group]
        before = dict(_LAWS), dict(_TRIGGERS)
        imported = ep.module in sys.modules
        try:
            problem, undo = _load(kind, ep, before)
        except Exception as exc:  # the plugin's import or its registration raised
            problem, undo = _error(exc), True
        if problem is None:
            done.append(ep.name)
            continue
        if undo:  # a skipped plugin leaves no names, nor a module to import again
            for table, old in zip((_LAWS, _TRIGGERS), before, strict=True):
                table.clear()
                table.update(old)
            if not imported:
                sys.modules.pop(ep.module, None)
        problems.append(f"plugin {kind} {ep.name!r} skipped: {_origin(ep)}: {problem}")
    for message in problems:  # after the loop: with -W error the first one raises
        warnings.warn(message, PluginWarning, stacklevel=2)
    return done


def _load(kind: str, ep: EntryPoint, before: tuple[dict[str, Any], dict[str, Any]]
          ) -> tuple[str | None, bool]:
    """Register one plugin: the problem in words (or None), and whether to take back what
    its import registered (a replaced name; what a module that imported registered
    otherwise stays, as its own ``register_law`` calls)."""
    name = ep.name
    if not NAME.fullmatch(name):
        return ("its name is not a registered name (a letter, then lower-case letters, "
                "digits, '-' or '_')"), False
    table, old = (_LAWS, before[0]) if kind == "law" else (_TRIGGERS, before[1])
    taken = old.get(name)
    if taken is not None and _builtin(taken):  # not even imported
        return f"the name is the built-in {kind} {_factory_name(taken)}", False
    obj = ep.load()
    for table_now, table_before in zip((_LAWS, _TRIGGERS), before, strict=True):
        changed = [n for n in table_before if table_now.get(n) is not table_before[n]]
        if changed:
            return f"importing it replaced the registered {', '.join(map(repr, changed))}", True
    if isinstance(obj, types.ModuleType):  # a module that registers the name itself
        mine = taken is None or getattr(taken, "__module__", None) == obj.__name__
        if name in table and mine:
            return None, False
        return f"module {obj.__name__} did not register the {kind} {name!r}", False
    if taken is not None and taken is not obj:
        return f"the name is taken by {_factory_name(taken)}", False
    if not callable(obj):
        return (f"an object of type {type(obj).__name__} is not a class or callable that "
                f"builds a {kind}"), False
    base = BASES.get("controller" if kind == "law" else "trigger")
    if isinstance(obj, type) and base is not None and not issubclass(obj, base):
        return (f"class {_factory_name(obj)} is not a subclass of etnav's "
                f"{base.__name__}"), False
    _register(table, kind, name, obj, replace=False)
    return None, False


def _builtin(factory: Callable[..., Any]) -> bool:
    return str(getattr(factory, "__module__", "")).startswith("etnav.")


def warning_lines() -> None:
    """Show :class:`PluginWarning` as one line ``warning: MESSAGE`` on stderr from now on
    (the command line's form; other warnings are shown as before). Idempotent."""
    show = warnings.showwarning
    if getattr(show, "__name__", "") == "_plugin_line":
        return

    def _plugin_line(message: Warning | str, category: type[Warning], filename: str,
                     lineno: int, file: Any = None, line: str | None = None) -> None:
        if issubclass(category, PluginWarning):
            print(f"warning: {message}", file=sys.stderr if file is None else file)
        else:
            show(message, category, filename, lineno, file, line)

    warnings.showwarning = _plugin_line
