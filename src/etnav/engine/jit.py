"""Numba compilation options shared by every compiled module.

``CACHE`` is whether Numba's on-disk cache can be used. Numba looks for a writable
``__pycache__`` beside the sources, then for the user-wide cache folder
(``NUMBA_CACHE_DIR`` or ``~/.cache``); on a read-only install with neither it refuses to
decorate a ``cache=True`` function at all, which would make ``import etnav`` fail. We
probe once, at import, and fall back to compiling in memory with one warning: every run
then pays the compile time, but nothing breaks.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numba as nb
from numba.core import cgutils, types
from numba.extending import intrinsic

from .inliner import pipeline_class

__all__ = ["CACHE", "LEAF", "LOOP", "PIPELINE", "borrowed", "is_cached"]


def _probe() -> int:  # pragma: no cover - compiled only if caching works
    return 0


def _cache_available() -> bool:
    try:
        nb.njit(cache=True)(_probe)
    except RuntimeError as exc:  # "cannot cache function ...: no locator available"
        warnings.warn(
            f"etnav: Numba cannot write its cache ({exc}); compiling in memory on every "
            "import instead. Set NUMBA_CACHE_DIR to a writable folder to keep compiled "
            "kernels between runs.",
            RuntimeWarning,
            stacklevel=2,
        )
        return False
    return True


#: True where Numba's disk cache is usable (see the module docstring).
CACHE: bool = _cache_available()

#: The compiler of the engines' loops: Numba's pipeline with a linear-time inliner
#: (:mod:`etnav.engine.inliner`), or ``None`` (Numba's own) on Numba versions it was not
#: checked against. The machine code is the same either way.
PIPELINE = pipeline_class()
#: The options of the engines' compiled loops (with ``cache=CACHE`` where they are cached).
#: ``no_cfunc_wrapper``: Numba compiles a C-callable wrapper of every function unless told
#: not to; nothing calls these through a C pointer, and for a loop with 40 arguments the
#: wrapper is a measurable part of the first-use compile (docs/performance.md).
LOOP: dict[str, Any] = {"nogil": True, "error_model": "numpy", "pipeline_class": PIPELINE,
                        "no_cfunc_wrapper": True}
#: The options of the engines' compiled callees that stay real calls (not inlined): cached,
#: without the C-callable wrapper (as :data:`LOOP`).
LEAF: dict[str, Any] = {"cache": CACHE, "nogil": True, "error_model": "numpy",
                        "no_cfunc_wrapper": True}


def is_cached(dispatcher: object) -> bool:
    """Whether Numba's disk cache holds compiled code of ``dispatcher`` (a
    ``cache=True`` function): its index file (``<module>.<function>-<line>.pyXY.nbi``,
    in ``__pycache__`` beside the source or under ``NUMBA_CACHE_DIR``) exists. False
    without a disk cache. An index does not promise every specialisation (a new type
    signature still compiles), so callers use it to warn, never to decide results."""
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return CACHE and isinstance(path, str) and os.path.exists(path)


@intrinsic
def borrowed(typingctx, arr):  # type: ignore[no-untyped-def]
    """A view of the array ``arr`` that holds no reference of its own (a null meminfo),
    as the arrays of a ``prange`` body are. Creating, passing and dropping an array with
    a meminfo updates its reference count atomically; in a tick loop that passes a run's
    parameter rows to the inlined rules every tick this cost the engine ~10 %. Only for
    views that the caller's arrays outlive (the run's rows inside the engines' loops).
    Anything that is not an array is returned as it is."""
    sig = arr(arr)
    if not isinstance(arr, types.Array):  # anything else passes through
        return sig, lambda context, builder, signature, args: args[0]

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        src = context.make_array(signature.args[0])(context, builder, value=args[0])
        dst = context.make_array(signature.return_type)(context, builder)
        for name in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(dst, name, getattr(src, name))
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        return dst._getvalue()

    return sig, codegen
