"""Every cached compiled function has a disk-cache entry of its own.

Numba's disk cache finds a function by its module, qualified name, first line and
bytecode, not by its compile options: two cached dispatchers of one Python function (the
fleet's parallel and serial loops were) share one entry, and whichever compiles first is
loaded for both, so a fleet of 1,000 robots ran the serial loop on every core.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from collections import defaultdict

from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

import etnav
from etnav.engine import fleet_kernel as K


def _cached_dispatchers() -> dict[tuple[str, str, int], set[str]]:
    names = [m.name for m in pkgutil.walk_packages(etnav.__path__, "etnav.")
             if m.name.startswith("etnav.engine.")]
    by_key: dict[tuple[str, str, int], dict[int, str]] = defaultdict(dict)
    for name in names:
        importlib.import_module(name)
        for attr, value in vars(sys.modules[name]).items():
            if isinstance(value, CPUDispatcher) and not isinstance(value._cache, NullCache):
                f = value.py_func
                key = (f.__module__, f.__qualname__, f.__code__.co_firstlineno)
                by_key[key].setdefault(id(value), f"{name}.{attr}")
    return {k: set(v.values()) for k, v in by_key.items()}


def test_no_two_cached_dispatchers_share_a_cache_entry():
    shared = {k: v for k, v in _cached_dispatchers().items() if len(v) > 1}
    assert not shared, shared


def test_the_fleet_loops_have_cache_files_of_their_own():
    if isinstance(K.advance._cache, NullCache):  # pragma: no cover - no disk cache here
        return
    assert (K.advance._cache._cache_file._index_name
            != K.advance_serial._cache._cache_file._index_name)
