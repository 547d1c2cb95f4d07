"""The conventions every ``etnav`` command follows, checked on each command's options
and ``--help`` (docs/user-guide.md, "Command-line conventions")."""

from __future__ import annotations

import re
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from etnav.cli import app
from etnav.cli._output import number_list
from etnav.errors import ValidationError

#: The short options, each with one meaning in every command that has it.
SHORT = {"-h": "--help", "-o": "--out", "-q": "--quiet", "-d": "--distance"}
COMMANDS = ("simulate", "fleet", "robustness", "tune", "reproduce", "report", "supervise",
            "robot", "live", "compare", "plan", "router")


def _commands() -> dict[str, Any]:
    return dict(typer.main.get_command(app).commands)  # type: ignore[attr-defined]


def _options(cmd: Any) -> list[Any]:
    # by kind, not by class: Typer may vendor its own click
    opts = [p for p in cmd.params if p.param_type_name == "option"]
    assert opts, cmd.name
    return opts


def test_every_command_is_walked():
    assert set(_commands()) == set(COMMANDS)


@pytest.mark.parametrize("name", COMMANDS)
def test_short_options_mean_the_same_everywhere(name):
    cmd = _commands()[name]
    for opt in _options(cmd):
        longs = [o for o in opt.opts + opt.secondary_opts if o.startswith("--")]
        for short in (o for o in opt.opts + opt.secondary_opts if not o.startswith("--")):
            assert short in SHORT, f"{name}: {short} is not one of the shared short options"
            assert SHORT[short] in longs, f"{name}: {short} is {longs}, not {SHORT[short]}"
        for short, long in SHORT.items():  # the long option always has its short one
            if long in opt.opts and long != "--help":
                assert short in opt.opts, f"{name}: {long} without {short}"
    # -h works as --help on every command
    res = CliRunner().invoke(app, [name, "-h"])
    assert res.exit_code == 0 and "Usage:" in res.output


@pytest.mark.parametrize("name", COMMANDS)
def test_defaults_are_shown_by_typer_not_written_in_the_help(name):
    cmd = _commands()[name]
    for opt in _options(cmd):
        if opt.name == "help":
            continue
        # one way to show a default: Typer's [default: ...] (show_default), never "(default
        # X)" written into the help text
        assert opt.show_default is not False, f"{name} {opt.opts}: default hidden"
        assert not re.search(r"\(default\b", opt.help or ""), f"{name} {opt.opts}: {opt.help}"
    text = CliRunner().invoke(app, [name, "--help"], env={"COLUMNS": "250"}).output
    shown = [o for o in _options(cmd) if isinstance(o.show_default, str)
             or (o.default not in (None, False) and not o.is_flag and not o.multiple)]
    assert text.count("[default:") >= len(shown), name


def test_simulate_help_shows_defaults_of_unset_options():
    text = CliRunner().invoke(app, ["simulate", "--help"], env={"COLUMNS": "250"}).output
    text = re.sub(r"\n {6,}", " ", text)  # an option's wrapped help lines joined
    # a default that is not the option's value (unset: None) reads "[default: (2)]"
    assert re.search(r"--k1\s.*\[default: \(2\)\]", text)
    assert re.search(r"--trigger\s.*\[default: \(event\)\]", text)
    assert re.search(r"--fps\s.*\[default: 10.0\]", text)


def test_list_options_take_repeats_and_comma_lists_alike():
    assert number_list("--x", ["0.5,2", "5"]) == [0.5, 2.0, 5.0]
    assert number_list("--x", ["0.5", "2", "5"]) == number_list("--x", ["0.5,2,5"])
    assert number_list("--x", None) is None
    with pytest.raises(ValidationError, match="--x"):
        number_list("--x", ["1,a"])


def test_tune_accepts_both_list_styles(monkeypatch):
    import etnav.cli.study as study

    seen = []

    def fake_settings(path, **changes):
        seen.append(changes)
        raise SystemExit(0)

    monkeypatch.setattr(study, "_settings", fake_settings)
    for argv in (["-d", "0.5,2", "-d", "5", "--heading", "10,20"],
                 ["-d", "0.5", "-d", "2", "-d", "5", "--heading", "10", "--heading", "20"]):
        CliRunner().invoke(app, ["tune", *argv])
    assert seen[0] == seen[1] == {"distances": [0.5, 2.0, 5.0], "headings_deg": [10.0, 20.0]}


@pytest.mark.parametrize("argv", [["simulate", "--fps", "5"],
                                  ["fleet", "warehouse20", "--fps", "5"]])
def test_an_option_that_does_not_apply_is_an_error(argv):
    res = CliRunner().invoke(app, argv)
    assert res.exit_code == 2
    assert "only with" in res.output
