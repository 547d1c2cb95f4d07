"""Installed plugins (issue 25): laws and triggers of other distributions, declared as
entry points of the groups ``etnav.laws`` and ``etnav.triggers``, are found by the
registry (lazily, once per process, in a fixed order), reach the command line and
``etnav compare`` by name, and a broken one is reported by name without stopping the
others."""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
import textwrap
import warnings
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import etnav
from etnav import registry
from etnav.cli import app
from etnav.registry import PluginWarning

TESTS = Path(__file__).resolve().parent


@pytest.fixture
def fresh_registry(monkeypatch):
    """The registry as it is now, given back after the test; the installed plugins not
    read yet (``_entry_points`` is each test's to replace)."""
    laws, trigs = registry.laws(), registry.triggers()
    monkeypatch.setattr(registry, "_discovered", False)
    yield
    for table, old in ((registry._LAWS, laws), (registry._TRIGGERS, trigs)):
        table.clear()
        table.update(old)


def _ep(name: str, value: str, group: str = "etnav.laws") -> EntryPoint:
    return EntryPoint(name, value, group)


def _module(tmp_path: Path, monkeypatch, name: str, text: str) -> None:
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(text))
    monkeypatch.syspath_prepend(str(tmp_path))


# --- discovery from entry points, in process --------------------------------------------


def test_good_plugins_register_and_broken_ones_warn_by_name(fresh_registry, tmp_path,
                                                             monkeypatch):
    from toy_law import SatP
    from toy_trigger import EveryKth

    _module(tmp_path, monkeypatch, "needs_driver", "raise ImportError('no driver here')\n")
    _module(tmp_path, monkeypatch, "half_done", """
        from etnav.registry import register_law
        from toy_law import SatP
        register_law("half-done", SatP)
        raise RuntimeError("failed after registering")
    """)
    _module(tmp_path, monkeypatch, "takes_efimov", """
        from etnav.registry import register_law
        from toy_law import SatP
        register_law("efimov", SatP, replace=True)
    """)
    entries = [
        _ep("a-broken", "needs_driver:Law"),           # ImportError at import
        _ep("b-half", "half_done:SatP"),               # raises after registering a name
        _ep("efimov", "toy_law:SatP"),                 # a built-in's name
        _ep("c-replacer", "takes_efimov:SatP"),        # replaces a built-in when imported
        _ep("d-text", "toy_law:__doc__"),              # not callable
        _ep("e-wrong", "toy_law:SatP", "etnav.triggers"),  # a law in the triggers' group
        _ep("Caps", "toy_law:SatP"),                   # not a registered name
        _ep("satp-ep", "toy_law:SatP"),                # good: a class
        _ep("every-kth", "toy_trigger", "etnav.triggers"),  # good: a module registering it
        _ep("z-other", "toy_law:satp_py"),             # good: any callable (checked when built)
        _ep("satp-ep", "toy_trigger:EveryKth"),        # the same name again: taken
        _ep("ignored", "toy_law:SatP", "other.group"),
    ]
    efimov = registry.laws()["efimov"]
    with pytest.warns(PluginWarning) as got:
        done = registry.register_plugins(entries)
    assert done == ["satp-ep", "z-other", "every-kth"]  # laws, then triggers, by name
    assert registry.laws()["satp-ep"] is SatP and registry.triggers()["every-kth"] is EveryKth
    assert registry.laws()["efimov"] is efimov  # taken back from the replacing import
    assert "half-done" not in registry.laws() and "ignored" not in registry.laws()
    messages = [str(w.message) for w in got]
    expected = [  # name, entry point, error; laws by name, then triggers
        ("plugin law 'Caps' skipped", "'Caps = toy_law:SatP'", "not a registered name"),
        ("plugin law 'a-broken' skipped", "'a-broken = needs_driver:Law' (etnav.laws)",
         "ImportError: no driver here"),
        ("plugin law 'b-half' skipped", "half_done:SatP", "RuntimeError: failed after"),
        ("plugin law 'c-replacer' skipped", "takes_efimov:SatP",
         "importing it replaced the registered 'efimov'"),
        ("plugin law 'd-text' skipped", "toy_law:__doc__",
         "type str is not a class or callable"),
        ("plugin law 'efimov' skipped", "efimov = toy_law:SatP", "the built-in law Efimov"),
        ("plugin law 'satp-ep' skipped", "toy_trigger:EveryKth", "taken by SatP"),
        ("plugin trigger 'e-wrong' skipped", "(etnav.triggers)",
         "class SatP is not a subclass of etnav's Trigger"),
    ]
    assert len(messages) == len(expected)
    for message, parts in zip(messages, expected, strict=True):
        assert all(p in message for p in parts), (message, parts)
        assert "\n" not in message and "of an unknown distribution" in message
    # the order is the entry points', sorted: not the order they come in
    registry._LAWS.pop("satp-ep"), registry._LAWS.pop("z-other")
    with pytest.warns(PluginWarning) as again:
        assert registry.register_plugins(entries[::-1]) == done
    assert [str(w.message) for w in again] == messages


def test_discovery_is_lazy_once_and_feeds_every_lookup(fresh_registry, monkeypatch):
    calls = []

    def fake() -> list[EntryPoint]:
        calls.append(1)
        return [_ep("satp-lazy", "toy_law:SatP"), _ep("kth-lazy", "toy_trigger:EveryKth",
                                                        "etnav.triggers")]

    monkeypatch.setattr(registry, "_entry_points", fake)
    assert registry.get_law("efimov").name == "efimov"  # a known name: nothing read
    assert registry.trigger_parameters("event")[0] == "alpha"
    assert calls == []
    # an unknown name reads the installed plugins, once
    assert registry.get_law("satp-lazy", kp=4.0).kp == 4.0
    assert registry.trigger_parameters("kth-lazy") == ("k", "rate_hz")
    assert "satp-lazy" in registry.laws() and "kth-lazy" in registry.triggers()
    with pytest.raises(etnav.ValidationError, match="satp-lazy"):  # listed among choices
        registry.get_law("no-such-law")
    assert calls == [1]


def test_listing_reads_the_plugins_and_unreadable_metadata_warns(fresh_registry, monkeypatch):
    def broken() -> list[EntryPoint]:
        raise OSError("metadata unreadable")

    monkeypatch.setattr(registry, "_entry_points", broken)
    with pytest.warns(PluginWarning, match="installed plugins not read: OSError: metadata"):
        assert "efimov" in registry.laws()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert "efimov" in registry.laws()  # once: no second try, no second warning


def test_import_etnav_reads_no_entry_points():
    code = ("import etnav; from etnav import registry; print(registry._discovered); "
            "registry.get_law('efimov'); print(registry._discovered); "
            "registry.laws(); print(registry._discovered)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False", "True"]


def test_warning_lines_show_plugin_warnings_as_one_line(capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        shown = []
        warnings.showwarning = lambda *a, **k: shown.append(str(a[0]))
        registry.warning_lines()
        registry.warning_lines()  # idempotent: not wrapped twice
        warnings.warn("plugin law 'x' skipped: because", PluginWarning, stacklevel=1)
        warnings.warn("another warning", UserWarning, stacklevel=1)
    assert capsys.readouterr().err == "warning: plugin law 'x' skipped: because\n"
    assert shown == ["another warning"]


def test_cli_and_compare_resolve_plugin_names(fresh_registry, monkeypatch):
    from etnav.study.compare_run import plan_compare
    from etnav.study.compare_settings import CompareSettings

    monkeypatch.setattr(registry, "_entry_points",
                        lambda: [_ep("satp-cli", "toy_law:SatP")])
    res = CliRunner().invoke(app, ["simulate", "--controller", "no-such-law"])
    assert res.exit_code == 2
    assert "'satp-cli'" in res.output and "'efimov'" in res.output  # the choices
    # `etnav compare`: a settings file's law kind is looked up in the same registry
    monkeypatch.setattr(registry, "_discovered", False)
    s = CompareSettings.from_dict({
        "laws": {"mine": {"kind": "satp-cli", "kp": [1.0, 3.0]}},
        "triggers": {"periodic": {"kind": "periodic", "rate_hz": [5.0]}},
        "conditions": {"distances": [2.0], "headings_deg": [90.0]}})
    plan = plan_compare(s)
    assert [plan.pair_names(c) for c in range(len(plan.pairs))] == [("mine", "periodic")]
    assert not plan.notes


# --- an installed distribution, in a virtual environment of its own ---------------------

def _package(root: Path, name: str, entry_points: str, modules: dict[str, str]) -> Path:
    """A plugin distribution as its author writes it: modules and a pyproject.toml built
    by setuptools (the test extras' setuptools >= 70.1 builds wheels without ``wheel``)."""
    root.mkdir()
    for module, text in modules.items():
        (root / f"{module}.py").write_text(text)
    (root / "pyproject.toml").write_text(textwrap.dedent(f"""\
        [build-system]
        requires = ["setuptools>=70.1"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "{name}"
        version = "0.1"
        """) + entry_points + f"\n[tool.setuptools]\npy-modules = {sorted(modules)!r}\n")
    return root


def test_pip_installed_plugins_reach_the_command_line(tmp_path):
    from toy_law import SatP
    from toy_trigger import EveryKth

    # the law as a class (its module does not register it: the entry point does, under
    # the class's `name`), the trigger as a module that registers itself
    # (tests/toy_trigger.py as it is)
    law = (TESTS / "toy_law.py").read_text()
    assert 'register_law("satp", SatP)\n' in law
    good = _package(tmp_path / "good", "etnav-demo-plugin", textwrap.dedent("""\
        [project.entry-points."etnav.laws"]
        satp = "demo_law:SatP"

        [project.entry-points."etnav.triggers"]
        every-kth = "demo_trigger"
        """), {"demo_law": law.replace('register_law("satp", SatP)\n', ""),
               "demo_trigger": (TESTS / "toy_trigger.py").read_text()})
    broken = _package(tmp_path / "broken", "etnav-broken-plugin", textwrap.dedent("""\
        [project.entry-points."etnav.laws"]
        broken-law = "broken_law:Law"
        """), {"broken_law": "raise ImportError('needs a driver that is not installed')\n"})
    # A venv made from this one's interpreter sees the base Python's site-packages with
    # --system-site-packages, not this venv's: a .pth file adds them (etnav, its
    # dependencies, pip), after the new venv's own
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    python = str(venv / "bin" / "python")
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "etnav-dev.pth").write_text(
        f"import site; site.addsitedir({sysconfig.get_path('purelib')!r})\n")
    subprocess.run([python, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--no-build-isolation", str(good), str(broken)], check=True, timeout=300)
    assert (Path(site) / "demo_law.py").is_file()

    def etnav_cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([python, "-m", "etnav", *args], capture_output=True, text=True,
                              timeout=420, cwd=tmp_path)

    # the choices list the plugin's names; the broken plugin is one line naming it
    res = etnav_cli("simulate", "--controller", "no-such-law")
    assert res.returncode == 2
    warning, error = res.stderr.splitlines()
    assert warning == ("warning: plugin law 'broken-law' skipped: entry point 'broken-law = "
                       "broken_law:Law' (etnav.laws) of distribution etnav-broken-plugin 0.1: "
                       "ImportError: needs a driver that is not installed")
    assert error.startswith("error: --controller = 'no-such-law'") and "'satp'" in error
    # a run of the plugin's law with the plugin's trigger: the toy rules' result, bit for bit
    res = etnav_cli("simulate", "--controller", "satp", "--trigger", "every-kth",
                    "--json")
    assert res.returncode == 0, res.stderr
    assert res.stderr.splitlines() == [warning]  # the good plugins ran all the same
    got = json.loads(res.stdout)
    x0 = etnav.initial_pose(2.0, np.deg2rad(90.0))  # the command's default pose
    want = etnav.simulate(x0, controller=SatP(), trigger=EveryKth()).summary()
    assert (got["controller"], got["trigger"]) == ("satp", "every-kth")
    assert {k: got[k] for k in want} == want
    assert got["mean_iet"] == pytest.approx(3 / EveryKth().rate_hz)  # every 3rd tick
    assert got["T"] != etnav.simulate(x0).summary()["T"]  # not efimov's
