"""The engines' inliner (etnav.engine.inliner) gives the same machine code as Numba's
own: the assembly of both engines' loops compiled both ways is the same, instruction for
instruction, once the unique id that numbers compiles in a process is set aside."""

from __future__ import annotations

import ast
import copy
import hashlib
import inspect
import math
import re
import textwrap

import numba as nb
import numpy as np
import pytest
from numba.core import inline_closurecall, untyped_passes
from numba.core.compiler import run_frontend

import etnav
from etnav.engine import fleet_kernel, inliner, jit, kernel
from etnav.fleet import simulate_fleet
from etnav.fleet.scenario import load_scenario


def _canonical(asm: str) -> str:
    """Assembly with what depends on what else this process compiled set aside: Numba's
    per-compile unique id in the mangled names (``B3v57B``: its digits change the
    length of the symbol names, and so of the string constants that hold them)."""
    s = re.sub(r"B\d+v\d+B", "BvB", asm)
    return re.sub(r'(\t\.size\t"\.const\.[^"]*"), \d+', r"\1, N", s)


def _signature(disp):
    """The (first) signature of ``disp`` compiled here, or else the one in its disk
    cache's index: an engine loaded from the cache does not load the callees that it
    inlined at the LLVM level, such as ``robot_ticks``."""
    if disp.signatures:
        return disp.signatures[0]
    return next(iter(disp._cache._cache_file._load_index()))[0]


def _both_ways(pyfunc, sig, **options):
    ours = nb.njit(pipeline_class=inliner.Compiler, **options)(pyfunc)
    numba_s = nb.njit(**options)(pyfunc)
    ours.compile(sig)
    numba_s.compile(sig)
    return ours, numba_s


# -- a small case: nested inlined callees, each with several blocks -----------------------
@nb.njit(inline="always")
def _clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@nb.njit(inline="always")
def _step(x, a):
    y = 0.0
    for k in range(3):
        if x > k:
            y += _clip(x * a, -1.0, 1.0)
        else:
            y -= _clip(x - a, -2.0, 2.0)
    return y, math.sin(y)


def _toy(xs, a):
    out = 0.0
    for x in xs:
        y, s = _step(x, a)
        z, _ = _step(s, y)
        out += y + z
    return out


def test_a_small_case_compiles_to_the_same_code_and_values():
    sig = (nb.float64[::1], nb.float64)
    ours, numba_s = _both_ways(_toy, sig)
    assert _canonical(ours.inspect_asm(sig)) == _canonical(numba_s.inspect_asm(sig))
    xs = np.linspace(-3.0, 3.0, 101)
    assert ours(xs, 0.7) == numba_s(xs, 0.7) == _toy(xs, 0.7)  # and the pure Python
    md = ours.overloads[ours.signatures[0]].metadata
    assert any("etnav_inline_inlinables" in p for p in md["pipeline_times"]["nopython"])


def test_the_copy_shares_one_scope_with_the_same_variables():
    func_ir = run_frontend(_toy)
    ours = inliner._copy_ir(func_ir)
    scopes = {id(b.scope) for b in ours.blocks.values()}
    assert len(scopes) == 1 and id(func_ir.blocks[0].scope) not in scopes
    # Numba's copy: one scope per block, each equal to ours
    for label, block in func_ir.blocks.items():
        theirs = copy.deepcopy(block)
        assert theirs.scope == ours.blocks[label].scope
        assert [str(i) for i in theirs.body] == [str(i) for i in ours.blocks[label].body]


def test_the_single_robot_engine_compiles_to_the_same_code():
    etnav.simulate((2.0, 1.0, 0.5))  # the default specialisation (from the cache or here)
    sig = kernel.run_range.signatures[0]
    ours, numba_s = _both_ways(kernel._run_range, sig, nogil=True, error_model="numpy")
    a, b = _canonical(ours.inspect_asm(sig)), _canonical(numba_s.inspect_asm(sig))
    assert len(a) > 100_000  # the whole loop, with its inlined rules
    assert a == b


def test_the_fleet_engine_compiles_to_the_same_code():
    sc = load_scenario("warehouse20")
    simulate_fleet(sc.x0[:2], sc.missions[:2], limits=sc.limits, gains=sc.gains,
                   trigger=sc.trigger, network=sc.network, eps=sc.eps, t_max=5.0, seed=1)
    sig = _signature(fleet_kernel.robot_ticks)
    ours, numba_s = _both_ways(fleet_kernel._robot_ticks, sig, nogil=True,
                               error_model="numpy")
    a, b = _canonical(ours.inspect_asm(sig)), _canonical(numba_s.inspect_asm(sig))
    assert len(a) > 100_000
    assert a == b


def test_the_engines_loops_use_it():
    assert jit.PIPELINE is inliner.pipeline_class()
    for d in (kernel.run_range, kernel.run_range_uncached, fleet_kernel.robot_ticks,
              fleet_kernel.advance, fleet_kernel.advance_serial,
              fleet_kernel.advance_uncached, fleet_kernel.advance_serial_uncached):
        expected = jit.PIPELINE or nb.core.compiler.Compiler
        assert d._compiler.pipeline_class is expected


@pytest.mark.parametrize(("version", "used"), [
    ("0.58.1", False), ("0.59.0", True), ("0.68.1", True), ("0.69.0", False),
    ("1.0.0", False),
])
def test_only_the_checked_numba_versions_use_it(monkeypatch, version, used):
    monkeypatch.setattr(inliner.numba, "__version__", version)
    assert (inliner.pipeline_class() is inliner.Compiler) is used


def _digest(obj) -> str:
    """SHA-256 of the syntax tree of ``obj``'s source (comments and layout aside)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(obj)))
    return hashlib.sha256(ast.dump(tree).encode()).hexdigest()


#: Numba's code that :mod:`etnav.engine.inliner` follows.
FOLLOWED = {
    "inline_ir": inline_closurecall.InlineWorker.inline_ir,
    "run_pass": untyped_passes.InlineInlinables.run_pass,
    "_do_work": untyped_passes.InlineInlinables._do_work,
    "run_untyped_passes": inline_closurecall.InlineWorker.run_untyped_passes,
}


#: ``_digest`` of each, the same in Numba 0.59.1, 0.61.2, 0.65.0 and 0.68.1.
DIGESTS = {
    "inline_ir": "5852bd26e8ba88a9364980d795615136ab14a841294898cec3503e32f8c6dc99",
    "run_pass": "49bb463ece0fe6ae8481679522e7588a3772b9c7935d423d7a57df919a647d64",
    "_do_work": "50c9be373e6c80f16918229454f468991c99a4d4f75bfb57f0bc5d092f2b6aaa",
    "run_untyped_passes": "305fd7446490b78364c7bf8f4cae4cc5f8784e2d037f4c2177c0241d128f4b5a",
}


def test_the_followed_numba_code_is_unchanged():
    """Where this Numba is one of the supported versions, the code that the inliner
    follows is as it was (a changed Numba must be checked, and SUPPORTED moved)."""
    if inliner.pipeline_class() is None:
        lo, hi = inliner.SUPPORTED
        assert not lo <= inliner._version() <= hi
        return
    got = {k: _digest(f) for k, f in FOLLOWED.items()}
    assert got == DIGESTS

