"""Parallel first-use compile: a helper process fills Numba's disk cache with the engines'
largest callees while this process compiles the engine around them.

Numba compiles one function at a time and holds the GIL while it does, so a cold start
uses one core. An engine's callees that are real calls (not inlined) are compiled on
their own and cached on their own (``cache=True``); when this process's type inference
reaches one that is already in the disk cache, it loads it (milliseconds) instead of
compiling it (seconds). :func:`start` launches ``python -m etnav.engine.warm ENGINE``,
which compiles :data:`PLANS` ``[ENGINE]`` into the cache, in order, and reports each one
done on its standard output. Then :func:`start` compiles :data:`LOCAL` ``[ENGINE]``
here (callees the engine reaches too early for the helper to have them ready), and the
engine compiles with the helper still at work: where its type inference reaches a
planned callee, it waits for the helper to report that callee done, then loads it.
Waiting is shorter than compiling the callee again here as long as the helper keeps
up: it started on the callee first, and the plan is in the order the engine asks for its
callees.

Nothing depends on who wins: a callee that is not in the cache yet is compiled here as
without the helper (the wait ends when the helper does, or after :data:`WAIT_S`), and a
cached callee is the same code (Numba links a cached function's LLVM bitcode as it
links one compiled in the same process), so results are the same bits either way
(``tests/test_warm.py``). The helper is used only where the cache is usable, neither the
engine's code nor all of the helper's callees are cached yet, more than one core is
available to this process and ``ETNAV_PREWARM`` is not ``0``. Figures:
``benchmarks/cold_compile.py`` (``docs/performance.md``, "Cold start").
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from importlib import import_module
from pathlib import Path
from typing import IO, Any

from numba.core import types

from .._validate import check_choice
from .jit import CACHE, is_cached

__all__ = ["LOCAL", "PLANS", "WAIT_S", "Warmup", "compile_entries", "enabled", "start",
           "warming"]

_F = types.float64
_I = types.int64


def _a(dtype: Any, ndim: int) -> types.Array:
    return types.Array(dtype, ndim, "C")


#: (module, function, argument types) of a callee, as the engine's type inference asks
#: for it (``tests/test_warm.py`` checks that a cold compile finds each one cached).
Entry = tuple[str, str, tuple[Any, ...]]

_HEADING: Entry = ("etnav.engine.heading", "sample_heading", (_F,) * 11)
_QUINTIC: Entry = ("etnav.engine.heading", "_quintic_abs_integral", (_F,) * 6)
_NEAR: Entry = ("etnav.engine.heading", "near_heading", (_F,) * 11)
_QUAD: Entry = ("etnav.engine.heading", "abs_quad_integral", (_F,) * 4)
_ROOT: Entry = ("etnav.engine.heading", "_quintic_root", (_F,) * 10)
_ENTRY: Entry = ("etnav.engine.arcs", "first_entry", (_F,) * 8)
_CONTROL: Entry = ("etnav.engine.step", "control", (_F,) * 9)
_LYAP_W: Entry = ("etnav.engine.step", "lyap_W", (_F,) * 7)
_WRAP: Entry = ("etnav.engine.arcs", "wrap", (_F,))
_CHANNEL: Entry = ("etnav.engine.fleet_channel", "channel_tick", (
    _I, _I, _F, _I, _I, _I, _a(types.int8, 2), _a(_F, 2), _a(_I, 2), _a(_F, 2), _a(_I, 2),
    _a(_I, 1), _a(_I, 2), _a(_I, 2), _a(_F, 1), _a(_F, 2), _a(_I, 2), _a(_F, 3), _a(_I, 3),
    _a(_I, 1)))

#: What the helper compiles, per engine (``"simulate"``: the single-robot engine,
#: :mod:`etnav.engine.kernel`; ``"fleet"``: :mod:`etnav.engine.fleet_kernel`), in the
#: order the engine asks for them. The single-robot engine: ``sample_heading`` and its two
#: largest callees (the helper has it ready about when the engine, after :data:`LOCAL`
#: and its own inlining, asks for it: ``docs/performance.md``, "Cold start"); the fleet
#: engine reaches its callees after 10 s or more.
PLANS: dict[str, tuple[Entry, ...]] = {
    "simulate": (_QUINTIC, _NEAR, _HEADING),
    "fleet": (_HEADING, _ENTRY,
              ("etnav.engine.fleet_network", "_ge_step", (_I, _F, _I, _F, _F, _F)),
              ("etnav.engine.fleet_network", "_lost", (_F, _I, _F, _F, _F)), _CONTROL, _LYAP_W,
              _CHANNEL),
}
#: Compiled here, before the engine, while the helper works: the single-robot engine's
#: other callees (the helper would not have them in time), and two of
#: ``sample_heading``'s, which then reaches the helper through the cache.
LOCAL: dict[str, tuple[Entry, ...]] = {"simulate": (_ROOT, _ENTRY, _CONTROL, _LYAP_W, _WRAP,
                                                     _QUAD),
                                        "fleet": ()}
#: The longest wait, s, for the helper to report a planned callee before this process
#: compiles it itself (the wait also ends as soon as the helper ends).
WAIT_S = 60.0
#: The engine whose cached code means there is nothing to warm.
_ENGINE = {"simulate": ("etnav.engine.kernel", "run_range"),
           "fleet": ("etnav.engine.fleet_kernel", "advance_serial")}


def _dispatcher(module: str, name: str) -> Any:
    return getattr(import_module(module), name)


def compile_entries(entries: Sequence[Entry]) -> None:
    """Compile each ``(module, function, argument types)`` (or load it from the disk
    cache, where Numba has it)."""
    for module, name, args in entries:
        _dispatcher(module, name).compile(args)


def enabled(engine: str, kernel: Any = None) -> bool:
    """Whether :func:`start` would launch the helper for ``engine``: the disk cache is
    usable, neither the engine nor all of the helper's callees are in it, this process
    may use more than one core and ``ETNAV_PREWARM`` is not ``"0"`` (any other value
    than ``"0"`` or ``"1"`` is an error). ``kernel`` is the engine's compiled loop that
    will run (default: the one of :data:`_ENGINE`; the fleet has a serial and a parallel
    one)."""
    flag = os.environ.get("ETNAV_PREWARM", "1")
    check_choice("ETNAV_PREWARM", flag, ("0", "1"), where="environment")
    if kernel is None:
        kernel = _dispatcher(*_ENGINE[engine])
    if flag == "0" or not CACHE or is_cached(kernel):
        return False
    # a user's law or trigger runs an uncached engine, whose index never appears: once the
    # helper's callees are cached there is nothing left for it to do
    if all(is_cached(_dispatcher(m, f)) for m, f, _ in PLANS[engine]):
        return False
    return _cores() >= 2


def _child_env() -> dict[str, str]:
    """The helper's environment: this one, with the folder holding this very ``etnav``
    first on ``PYTHONPATH`` unless it is a site-packages folder (the helper finds an
    installed ``etnav`` as this process did; a site-packages folder on ``PYTHONPATH``
    would come before the standard library)."""
    import site

    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    sites = [*getattr(site, "getsitepackages", list)(), site.getusersitepackages()]
    if root not in {os.path.realpath(p) for p in sites}:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def _cores() -> int:
    """Cores this process may run on (all of the machine's where the OS cannot say)."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity is not None else (os.cpu_count() or 1)


class _AwaitHelper:
    """A planned callee's disk cache, as this process sees it while the helper works:
    its first lookup waits for the helper to report that callee done (``done``), then
    reads the cache as Numba's own does. Everything else is the wrapped cache's."""

    def __init__(self, cache: Any, done: threading.Event) -> None:
        self._cache = cache
        self._done = done

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        self._done.wait(WAIT_S)
        return self._cache.load_overload(sig, target_context)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._cache, name)


def _follow(stream: IO[bytes], done: Sequence[threading.Event]) -> None:
    """Set ``done[i]`` as the helper reports entry ``i`` compiled, and all of them when
    it ends (a crashed or stopped helper: nothing more to wait for)."""
    try:
        for line in stream:
            with contextlib.suppress(ValueError, IndexError):
                done[int(line)].set()
    finally:
        for d in done:
            d.set()


class Warmup:
    """The helper process of one cold start (see :func:`start`): while it runs, the
    planned callees' caches wait for it (:class:`_AwaitHelper`)."""

    def __init__(self, proc: subprocess.Popen[bytes], entries: Sequence[Entry] = ()) -> None:
        self.proc = proc
        self.done = [threading.Event() for _ in entries]
        self._swapped: list[tuple[Any, Any]] = []
        self._reader: threading.Thread | None = None
        if proc.stdout is not None:
            self._reader = threading.Thread(target=_follow, args=(proc.stdout, self.done),
                                            name="etnav-warm", daemon=True)
            self._reader.start()
            for (module, name, _), done in zip(entries, self.done, strict=True):
                d = _dispatcher(module, name)
                cache = getattr(d, "_cache", None)
                if cache is not None and hasattr(cache, "load_overload"):
                    self._swapped.append((d, cache))
                    d._cache = _AwaitHelper(cache, done)

    def close(self) -> None:
        """Give the planned callees their own caches back, stop the helper if it is
        still running (its remaining work is of no use once the engine is compiled) and
        reap it."""
        for d, cache in self._swapped:
            d._cache = cache
        self._swapped.clear()
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - a helper ignoring SIGTERM
            self.proc.kill()
            self.proc.wait()
        if self._reader is not None:
            self._reader.join(timeout=10)
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    def __enter__(self) -> Warmup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start(engine: str, kernel: Any = None) -> Warmup | None:
    """Launch the helper for ``engine`` (``"simulate"`` or ``"fleet"``) when
    :func:`enabled` (for ``kernel``, see there), then compile :data:`LOCAL` ``[engine]``
    here. Returns the helper (close it once the engine has compiled) or ``None``."""
    if engine not in PLANS:
        raise ValueError(f"engine must be one of {sorted(PLANS)}, got {engine!r}")
    if not enabled(engine, kernel):
        return None
    try:
        proc = subprocess.Popen([sys.executable, "-m", "etnav.engine.warm", engine],
                                env=_child_env(), stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    except OSError:  # no interpreter to run (an embedded or frozen Python): compile alone
        return None
    helper = Warmup(proc, PLANS[engine])
    try:
        compile_entries(LOCAL[engine])
    except BaseException:
        helper.close()
        raise
    return helper


@contextlib.contextmanager
def warming(engine: str, kernel: Any = None) -> Iterator[None]:
    """Run the block (the engine's first call) with the helper of :func:`start`, if
    any, and stop the helper when the block ends."""
    helper = start(engine, kernel)
    try:
        yield
    finally:
        if helper is not None:
            helper.close()


def main(argv: Sequence[str]) -> int:
    """``python -m etnav.engine.warm ENGINE``: compile :data:`PLANS` ``[ENGINE]``."""
    if len(argv) != 1 or argv[0] not in PLANS:
        print(f"usage: python -m etnav.engine.warm {{{','.join(PLANS)}}}", file=sys.stderr)
        return 2
    # the plans are scalar code: Numba's probe for BLAS at its first compile (an import of
    # scipy.linalg, 0.2 s of this helper's start) is of no use here
    sys.modules.setdefault("scipy.linalg", None)  # type: ignore[arg-type]
    for i, entry in enumerate(PLANS[argv[0]]):
        compile_entries((entry,))
        print(i, flush=True)  # the engine may load it now (see _follow)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
