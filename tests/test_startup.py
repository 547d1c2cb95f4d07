"""Cold start: ``import etnav`` loads no engine, the registry lists the built-ins on
demand, and the first-run compile notice follows Numba's disk cache."""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap

import pytest

from etnav.cli import _compile
from etnav.engine import jit


def _fresh(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip()


def test_import_etnav_loads_no_engine_and_no_scipy():
    heavy = ("numba", "scipy", "pandas", "etnav.engine", "etnav.simulate", "etnav.laws")
    code = f"import sys, etnav; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    assert _fresh(code) == "[]"


def test_etnav_help_loads_no_engine():
    code = ("import sys\nfrom etnav.cli import app\nfrom typer.testing import CliRunner\n"
            "r = CliRunner().invoke(app, ['simulate', '--help'])\nassert r.exit_code == 0\n"
            "print(sorted(m for m in ('numba', 'scipy', 'pandas', 'etnav.engine') "
            "if m in sys.modules))")
    assert _fresh(code) == "[]"


def test_etnav_help_is_plain_click_without_numpy_or_rich():
    # the 0.3 s budget of `etnav --help`: no NumPy, no Rich formatter (rich.traceback,
    # rich.markdown), no importlib.metadata (docs/performance.md, "Cold start")
    code = ("import runpy, sys\nsys.argv = ['etnav', '--help']\ntry:\n"
            "    runpy.run_module('etnav', run_name='__main__')\nexcept SystemExit:\n"
            "    pass\nheavy = ('numpy', 'rich.traceback', 'rich.markdown', "
            "'importlib.metadata')\n"
            "print('LOADED', sorted(m for m in heavy if m in sys.modules))")
    out = _fresh(code)
    assert "Usage:" in out and "simulate" in out
    assert out.splitlines()[-1] == "LOADED []"


def test_registry_lists_the_builtins_without_the_package_imported():
    code = ("from etnav import registry; print('efimov' in registry.laws(), "
            "{'continuous', 'periodic', 'event', 'self'} <= set(registry.triggers()))")
    assert _fresh(code) == "True True"


def test_lazy_names_are_the_objects_of_their_modules():
    import etnav

    assert etnav.simulate is importlib.import_module("etnav.simulate").simulate
    assert etnav.Gains is importlib.import_module("etnav.laws").Gains
    assert etnav.fleet is importlib.import_module("etnav.fleet")
    # importing the submodule etnav.simulate keeps the attribute the function
    code = ("import etnav.simulate, etnav; "
            "print(callable(etnav.simulate), type(etnav.simulate).__name__)")
    assert _fresh(code) == "True function"


def test_is_cached_follows_the_index_file(tmp_path, monkeypatch):
    if not jit.CACHE:
        pytest.skip("Numba's disk cache is not writable here")  # then every run compiles
    (tmp_path / "tiny_cached.py").write_text(textwrap.dedent("""
        import numba as nb

        @nb.njit(cache=True)
        def add_one(x):
            return x + 1
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("tiny_cached")
    assert jit.is_cached(mod.add_one) is False
    assert mod.add_one(1) == 2
    assert jit.is_cached(mod.add_one) is True
    assert jit.is_cached(len) is False  # not a Numba function


def test_compile_notice_says_so_only_when_not_cached(monkeypatch, capsys):
    monkeypatch.setattr(_compile, "_ENGINES", {"x": ("etnav.engine.jit", "CACHE", "X", 7)})
    import etnav.engine.jit as j

    monkeypatch.setattr(j, "is_cached", lambda d: False)
    assert _compile.compile_notice("x") is True
    err = capsys.readouterr().err
    assert "compiling X" in err and "about 7 s" in err
    monkeypatch.setattr(j, "is_cached", lambda d: True)
    assert _compile.compile_notice("x") is False
    assert capsys.readouterr().err == ""
