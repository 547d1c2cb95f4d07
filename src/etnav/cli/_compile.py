"""The notice of an engine's first use after install: Numba compiles the engine then."""

from __future__ import annotations

import contextlib
import types
from collections.abc import Iterator
from typing import Any

import typer

__all__ = ["compile_notice", "compile_timer"]

#: The single-robot engine's specialisations, by (the paper's method, with stages), s:
#: cold minus warm first run of ``benchmarks/cold_compile.py --warm`` (``simulate``,
#: ``rules``, ``staged``; docs/performance.md, "Cold start"), rounded.
_SIMULATE_S = {(True, False): 3, (False, False): 5, (True, True): 18, (False, True): 18}
#: What a cold start compiles and roughly how long it takes, s: cold minus warm first
#: run of ``benchmarks/startup.py`` on a shared 2-core machine (docs/performance.md,
#: "Cold start"), rounded; a fast desktop takes less. ``simulate``: the paper's method.
_ENGINES = {
    "simulate": ("etnav.engine.kernel", "run_range", "the single-robot engine",
                 _SIMULATE_S[True, False]),
    "fleet": ("etnav.engine.fleet_kernel", "advance", "the fleet engine", 15),
}
#: The same for the fleet's parallel loop (more than ``SERIAL_MAX`` robots), whose
#: parallel lowering takes longer: cold minus warm ``etnav fleet scale1000``, 18 s.
_PARALLEL_FLEET_S = 20


def compiled_for(paper: bool, staged: bool) -> bool:
    """Whether Numba's disk cache holds the batch engine's loop
    (:data:`etnav.engine.kernel.run_range`) for the paper's method (``paper``, see
    :func:`etnav.engine.kernel.paper_method`) or for the other built-in rules, with the
    stages (``staged``) or without, and without the onboard filter: the specialisation a
    run needs (an index entry with those ``law_id``, ``sp`` and ``avd`` types). False
    without a disk cache or with a stale index."""
    import inspect

    from numba.core import types

    from ..engine import jit
    from ..engine.kernel import _run_range, run_range

    if not jit.is_cached(run_range):
        return False
    names = list(inspect.signature(_run_range).parameters)
    i_law, i_sp, i_avd = names.index("law_id"), names.index("sp"), names.index("avd")
    for key in run_range._cache._cache_file._load_index():
        sig = key[0]
        if (isinstance(sig[i_law], types.NoneType) == paper
                and (not isinstance(sig[i_sp], types.NoneType)) == staged
                and isinstance(sig[i_avd], types.NoneType)):
            return True
    return False


def compile_notice(engine: str, robots: int | None = None, *, paper: bool | None = None,
                   staged: bool = False) -> bool:
    """Say on stderr that this run compiles ``engine`` (``"simulate"`` or ``"fleet"``)
    and roughly how long that takes, when Numba's disk cache has no code for it yet
    (the first run after install, or a fresh ``NUMBA_CACHE_DIR``). ``robots``: the
    fleet's size, which picks its serial or parallel loop. ``paper``, ``staged``: for
    ``"simulate"``, whether the run is the paper's method and has stages, which pick
    the engine's specialisation (:func:`compiled_for`; ``None``:
    any). Returns whether it said so."""
    import importlib

    from ..engine import warm
    from ..engine.jit import CACHE, is_cached

    module, name, what, seconds = _ENGINES[engine]
    kernel = getattr(importlib.import_module(module), name)
    if engine == "fleet" and robots is not None:
        from ..engine.fleet_kernel import SERIAL_MAX, kernel_for

        kernel = kernel_for(robots, True)
        if robots > SERIAL_MAX:
            seconds = _PARALLEL_FLEET_S
    if engine == "simulate" and paper is not None:
        if compiled_for(paper, staged):
            return False
        seconds = _SIMULATE_S[paper, staged]
        what += ("" if paper else " for this law and trigger") + (" with stages" if staged else "")
    elif is_cached(kernel):
        return False
    where = ("this run only: Numba cannot write its cache" if not CACHE else
             "once: later runs load it from Numba's cache")
    helper = (", with a helper process on another core"
              if engine in warm.PLANS and warm.enabled(engine, kernel) else "")
    typer.echo(f"etnav: compiling {what} (first use after install; about {seconds} s"
               f"{helper}, {where})", err=True)
    return True


@contextlib.contextmanager
def compile_timer() -> Iterator[Any]:
    """Measure the time Numba spends compiling (or loading from its cache) inside the
    block: yields an object whose ``seconds`` is set on exit (0 when nothing compiled);
    nested compilations count once (Numba's ``TimingListener``)."""
    from numba.core import event

    box = types.SimpleNamespace(seconds=0.0)
    listener = event.TimingListener()
    with event.install_listener("numba:compile", listener):
        yield box
    box.seconds = float(listener.duration) if listener.done else 0.0
