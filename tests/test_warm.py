"""The parallel first-use compile (etnav.engine.warm): the helper's plan is what a cold
compile of each engine asks for, results are the same bits with its cache, the engine
waits for a planned callee that the helper has not reported yet, and the helper runs only
where it can help and is always reaped."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import etnav
from etnav.engine import warm
from etnav.errors import ValidationError
from etnav.fleet import Mission, simulate_fleet

SRC = str(Path(warm.__file__).resolve().parents[2])

X0 = np.array([[2.0, 1.0, 0.5], [-1.5, 0.5, 2.0], [0.5, -2.0, -1.0]])
MISSIONS = "[Mission([[0.0, 0.0]]), Mission([[1.0, 1.0], [0.0, 0.0]]), Mission([[-1.0, 0.0]])]"

# run in a fresh process whose Numba cache holds only what the helper compiled: the
# engine compiles (no helper of its own), then reports, per planned callee, whether it
# came from the cache, and the run's results
_PROBE = textwrap.dedent("""
    import json, sys
    import numpy as np
    from etnav.engine import warm
    engine = sys.argv[1]
    if engine == "simulate":
        import etnav
        r = etnav.simulate(np.array({x0}))
        out = [r.T.tolist(), r.s.tolist(), r.updates.tolist()]
    else:
        from etnav.fleet import Mission, simulate_fleet
        fr = simulate_fleet(np.array({x0}), {missions})
        out = [fr.T.tolist(), fr.updates.tolist()]
    def stats(entries):
        res = []
        for module, name, args in entries:
            d = warm._dispatcher(module, name)
            sig = tuple(args)
            res.append([name, d.stats.cache_hits.get(sig, 0), d.stats.cache_misses.get(sig, 0),
                        sig in [tuple(s) for s in d.signatures]])
        return res
    print(json.dumps({{"plan": stats(warm.PLANS[engine]), "local": stats(warm.LOCAL[engine]),
                      "results": out}}))
""").format(x0=X0.tolist(), missions=MISSIONS)


def _env(cache: Path) -> dict[str, str]:
    return {**os.environ, "NUMBA_CACHE_DIR": str(cache), "ETNAV_PREWARM": "0",
            "PYTHONPATH": SRC}


@pytest.mark.parametrize("engine", ["simulate", "fleet"])
def test_a_cold_compile_finds_every_planned_callee_in_the_helpers_cache(engine, tmp_path):
    if not warm.CACHE:
        pytest.skip("Numba's disk cache is not writable here")  # then there is no helper
    env = _env(tmp_path / "cache")
    # the helper, as start() launches it, alone (no race: it finishes first)
    subprocess.run([sys.executable, "-m", "etnav.engine.warm", engine], env=env, check=True)
    out = subprocess.run([sys.executable, "-c", _PROBE, engine], env=env, check=True,
                         capture_output=True, text=True).stdout
    rep = json.loads(out.strip().splitlines()[-1])
    asked = 0
    for name, hits, misses, loaded in rep["plan"]:
        # the engine compiled none of them itself: each one it asked for came from the
        # cache (one hit), the others are callees of one that did (their code came with it)
        assert misses == 0, name
        assert (hits, loaded) in ((1, True), (0, False)), name
        asked += hits
    assert asked >= 1 and rep["plan"][-1][1:] == [1, 0, True]  # the last one is asked for
    for name, _hits, misses, _loaded in rep["local"]:
        assert misses <= 1, name  # LOCAL: compiled by the engine too, or a callee of it
    # same bits as this process's runs (its cache was filled without the helper or with
    # it, whichever came first)
    if engine == "simulate":
        r = etnav.simulate(X0)
        assert rep["results"] == [r.T.tolist(), r.s.tolist(), r.updates.tolist()]
    else:
        ms = eval(MISSIONS, {"Mission": Mission})
        fr = simulate_fleet(X0, ms)
        assert rep["results"] == [fr.T.tolist(), fr.updates.tolist()]


@pytest.mark.parametrize("engine", ["simulate", "fleet"])
def test_each_planned_callee_has_the_types_its_caller_asks_for(engine, tmp_path):
    """What a cold start compiles, in its order but in one fresh process: LOCAL, the
    helper's plan, then the engine. Every planned function is compiled once, with its
    planned types (a mistyped entry would be compiled again, with the types that a later
    entry's or the engine's type inference asks for)."""
    if not warm.CACHE:
        pytest.skip("Numba's disk cache is not writable here")
    probe = textwrap.dedent("""
        import json, sys
        import numpy as np
        from etnav.engine import warm
        engine = sys.argv[1]
        entries = [*warm.LOCAL[engine], *warm.PLANS[engine]]
        warm.compile_entries(entries)
        if engine == "simulate":
            import etnav
            etnav.simulate(np.array({x0}))
        else:
            from etnav.fleet import Mission, simulate_fleet
            simulate_fleet(np.array({x0}), {missions})
        print(json.dumps([[name, [list(map(str, s)) for s in warm._dispatcher(m, name).signatures],
                           list(map(str, args))] for m, name, args in entries]))
    """).format(x0=X0.tolist(), missions=MISSIONS)
    out = subprocess.run([sys.executable, "-c", probe, engine], env=_env(tmp_path / "cache"),
                         check=True, capture_output=True, text=True).stdout
    for name, sigs, planned in json.loads(out.strip().splitlines()[-1]):
        assert sigs == [planned], name


def test_a_planned_callee_waits_for_the_helper_then_reads_the_cache():
    calls = []

    class Cache:
        marker = "the wrapped cache's"

        def load_overload(self, sig, target_context):
            calls.append((sig, target_context, time.perf_counter()))
            return "loaded"

    done = threading.Event()
    waiting = warm._AwaitHelper(Cache(), done)
    assert waiting.marker == "the wrapped cache's"  # everything else is the cache's own
    t0 = time.perf_counter()
    threading.Timer(0.3, done.set).start()
    assert waiting.load_overload("sig", "ctx") == "loaded"
    assert calls[0][:2] == ("sig", "ctx") and calls[0][2] - t0 >= 0.25  # after the report


def test_the_helper_reports_are_followed_and_its_end_releases_every_wait():
    import io

    done = [threading.Event() for _ in range(3)]
    warm._follow(io.BytesIO(b"1\nnot a number\n7\n"), done[:])  # junk lines are ignored
    assert all(d.is_set() for d in done)  # the end of its output sets all
    done = [threading.Event() for _ in range(3)]
    r, w = os.pipe()
    t = threading.Thread(target=warm._follow, args=(os.fdopen(r, "rb"), done))
    t.start()
    os.write(w, b"1\n")
    assert done[1].wait(5) and not done[0].is_set() and not done[2].is_set()
    os.close(w)
    t.join(5)
    assert all(d.is_set() for d in done)


def test_enabled_only_where_it_can_help(monkeypatch):
    monkeypatch.setattr(warm, "CACHE", True)
    monkeypatch.setattr(warm, "is_cached", lambda d: False)
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    monkeypatch.delenv("ETNAV_PREWARM", raising=False)
    assert warm.enabled("simulate") and warm.enabled("fleet")
    monkeypatch.setenv("ETNAV_PREWARM", "0")
    assert not warm.enabled("simulate")
    monkeypatch.setenv("ETNAV_PREWARM", "1")
    assert warm.enabled("simulate")
    monkeypatch.setattr(warm, "_cores", lambda: 1)
    assert not warm.enabled("simulate")  # one core: the helper would only compete
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    monkeypatch.setattr(warm, "is_cached", lambda d: True)
    assert not warm.enabled("fleet")  # the engine is cached: nothing to compile
    engines = {warm._dispatcher(*warm._ENGINE[e]) for e in warm._ENGINE}
    monkeypatch.setattr(warm, "is_cached", lambda d: d not in engines)
    # an uncached engine (a user's rule) whose callees are all cached: nothing to do
    assert not warm.enabled("simulate") and not warm.enabled("fleet")
    heading = warm._dispatcher(*warm._HEADING[:2])  # in both plans
    assert all(warm._HEADING in warm.PLANS[e] for e in warm.PLANS)
    monkeypatch.setattr(warm, "is_cached", lambda d: d not in engines and d is not heading)
    assert warm.enabled("simulate") and warm.enabled("fleet")
    monkeypatch.setattr(warm, "is_cached", lambda d: False)
    monkeypatch.setattr(warm, "CACHE", False)
    assert not warm.enabled("fleet")  # no disk cache: the helper's work could not be shared


@pytest.mark.parametrize("bad", ["yes", "", "2", " 1"])
def test_a_bad_prewarm_setting_names_the_variable(monkeypatch, bad):
    monkeypatch.setenv("ETNAV_PREWARM", bad)
    with pytest.raises(ValidationError, match="ETNAV_PREWARM") as ei:
        warm.enabled("simulate")
    assert "'0'" in str(ei.value) and "'1'" in str(ei.value)


def test_start_launches_a_helper_that_is_reaped(monkeypatch):
    monkeypatch.setattr(warm, "enabled", lambda engine, kernel=None: True)
    done = []
    monkeypatch.setattr(warm, "compile_entries", lambda entries: done.append(entries))
    planned = [warm._dispatcher(m, f) for m, f, _ in warm.PLANS["simulate"]]
    own = [d._cache for d in planned]
    helper = warm.start("simulate")
    assert helper is not None and done == [warm.LOCAL["simulate"]]
    with helper:
        assert helper.proc.args[-3:] == ["-m", "etnav.engine.warm", "simulate"]
        # while it runs, the planned callees' caches wait for its reports
        assert all(isinstance(d._cache, warm._AwaitHelper) for d in planned)
    assert helper.proc.returncode is not None  # stopped or finished, and reaped
    assert [d._cache for d in planned] == own  # their own caches back
    assert all(d.is_set() for d in helper.done)  # nothing is left waiting
    monkeypatch.setattr(warm.sys, "executable", "/nonexistent/python")
    done.clear()
    assert warm.start("simulate") is None and done == []  # no helper: compile alone
    monkeypatch.setattr(warm, "enabled", lambda engine, kernel=None: False)
    assert warm.start("fleet") is None
    with pytest.raises(ValueError, match="engine"):
        warm.start("reproduce")


def test_the_helper_refuses_an_unknown_engine():
    r = subprocess.run([sys.executable, "-m", "etnav.engine.warm", "reproduce"],
                       env={**os.environ, "PYTHONPATH": SRC}, capture_output=True, text=True)
    assert r.returncode == 2 and "usage: python -m etnav.engine.warm" in r.stderr


def test_the_compile_notice_says_when_a_helper_runs(monkeypatch, capsys):
    from etnav.cli import _compile
    from etnav.engine import jit

    monkeypatch.setattr(jit, "is_cached", lambda d: False)
    for on in (True, False):
        monkeypatch.setattr(warm, "enabled", lambda engine, kernel=None, on=on: on)
        assert _compile.compile_notice("fleet") is True
        err = capsys.readouterr().err
        assert "compiling the fleet engine" in err
        assert ("with a helper process on another core" in err) is on


def test_the_helper_imports_this_etnav_without_a_site_folder_on_its_path(monkeypatch):
    import site

    root = os.path.realpath(SRC)
    env = warm._child_env()
    assert env["PYTHONPATH"].split(os.pathsep)[0] == root  # a source tree: put first
    monkeypatch.setattr(site, "getsitepackages", lambda: [SRC])  # as if installed
    monkeypatch.delenv("PYTHONPATH", raising=False)
    assert "PYTHONPATH" not in warm._child_env()


def test_the_fleet_notice_follows_the_loop_its_size_runs(monkeypatch, capsys):
    from etnav.cli import _compile
    from etnav.engine import fleet_kernel as K
    from etnav.engine import jit

    monkeypatch.setattr(warm, "enabled", lambda engine, kernel=None: False)
    monkeypatch.setattr(jit, "is_cached", lambda d: d is K.advance_serial)
    assert _compile.compile_notice("fleet", robots=20) is False  # serial loop: cached
    assert _compile.compile_notice("fleet", robots=K.SERIAL_MAX + 1) is True
    err = capsys.readouterr().err
    assert "compiling the fleet engine" in err
    assert f"about {_compile._PARALLEL_FLEET_S} s" in err  # the parallel loop's duration
    monkeypatch.setattr(jit, "is_cached", lambda d: False)
    assert _compile.compile_notice("fleet", robots=20) is True
    assert f"about {_compile._ENGINES['fleet'][3]} s" in capsys.readouterr().err
