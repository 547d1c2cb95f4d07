"""One vocabulary for the command line (docs/user-guide.md, "Command-line conventions"):
every option of every command is a word of :data:`etnav.cli._vocabulary.VOCABULARY`,
with the same meaning and kind of value wherever it appears; the options every command
has; the deprecated spellings still work, each with one warning."""

from __future__ import annotations

import json
import re
import typing
from pathlib import Path
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from etnav.cli import app
from etnav.cli._vocabulary import (
    ALL,
    ARGUMENTS,
    DEPRECATED,
    OUT,
    QUIET,
    SEED,
    VOCABULARY,
)
from etnav.cli.app import renamed

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "user-guide.md"


def _commands() -> dict[str, Any]:
    return dict(typer.main.get_command(app).commands)  # type: ignore[attr-defined]


def _kind(p: Any) -> str:
    """The kind of value an option takes, from Click's view of it."""
    if p.is_flag:
        return "flag"
    if p.multiple:
        return "list"
    if p.nargs == 2:
        return "pair"
    t = p.type_descriptor.annotation
    args = [a for a in typing.get_args(t) if a is not type(None)] or [t]
    base = args[0]
    if typing.get_origin(base) is tuple:
        return "pair"
    return {float: "number", int: "integer", str: "text", Path: "path"}[base]


def _longs(p: Any) -> list[str]:
    return [o for o in p.opts if o.startswith("--")]


def test_every_command_is_in_the_vocabulary_lists():
    assert set(_commands()) == set(ALL)


@pytest.mark.parametrize("name", ALL)
def test_every_option_is_a_word_with_its_meaning_and_kind(name):
    for p in _commands()[name].params:
        if p.param_type_name != "option":
            assert p.metavar in ARGUMENTS, f"{name}: argument {p.metavar or p.name}"
            assert ARGUMENTS[p.metavar] in (p.help or "").lower(), (name, p.help)
            continue
        for opt in _longs(p):
            assert opt in VOCABULARY, f"{name}: {opt} is not in the vocabulary"
            phrase, kinds = VOCABULARY[opt]
            assert _kind(p) in kinds, f"{name} {opt}: {_kind(p)}, not one of {kinds}"
            assert phrase in (p.help or "").lower(), f"{name} {opt}: {p.help!r} lacks {phrase!r}"


def test_the_same_name_has_one_kind_per_arity():
    # number vs list only where one command runs one case and another a sweep
    seen: dict[str, set[str]] = {}
    for cmd in _commands().values():
        for p in cmd.params:
            if p.param_type_name == "option":
                for opt in _longs(p):
                    seen.setdefault(opt, set()).add(_kind(p))
    for opt, kinds in seen.items():
        assert len(kinds) == 1 or kinds <= {"number", "list"} or kinds <= {"text", "list"}, (
            opt, kinds)
    # the one meaning of --delay, --secure and --timeout of the issue
    assert seen["--secure"] == {"flag"} and seen["--timeout"] == {"number"}
    assert "--wait" not in seen and "--tau" not in seen and "--headings" not in seen


@pytest.mark.parametrize("name", ALL)
def test_the_options_every_command_has(name):
    opts = {o for p in _commands()[name].params for o in getattr(p, "opts", [])}
    assert "--json" in opts
    assert ("-q" in opts and "--quiet" in opts) == (name in QUIET)
    assert ("--out" in opts) == (name in OUT)
    assert ("--seed" in opts) == (name in SEED)
    scenario = [p for p in _commands()[name].params if p.param_type_name == "argument"]
    if name in ("fleet", "live", "supervise", "robot", "robustness"):
        assert [p.metavar for p in scenario] == ["SCENARIO"]  # positional everywhere


def test_the_guide_lists_every_word():
    text = GUIDE.read_text()
    section = text[text.index("### Command-line conventions"):]
    for word in [*VOCABULARY, *ARGUMENTS]:
        assert re.search(rf"`{re.escape(word)}[` =\[]", section), word
    for old in {o for table in DEPRECATED.values() for o in table}:
        assert f"`{old}" in section, old


# --- deprecated spellings --------------------------------------------------------------


def test_renamed_rewrites_each_deprecated_spelling(capsys):
    assert renamed("robustness", ["--tau", "0.1", "--headings=10,20", "--distances", "1"]) == [
        "--delay", "0.1", "--heading=10,20", "--distance", "1"]
    err = capsys.readouterr().err.splitlines()
    assert err == ["warning: --tau is deprecated; use --delay",
                   "warning: --headings is deprecated; use --heading",
                   "warning: --distances is deprecated; use --distance"]
    assert renamed("robot", ["--scenario", "s.toml", "--wait", "5", "--name", "robot_0"]) == [
        "--timeout", "5", "--name", "robot_0", "s.toml"]
    assert renamed("simulate", ["--tau", "1"]) == ["--tau", "1"]  # per command
    assert renamed("robustness", ["--", "--tau"]) == ["--", "--tau"]


def test_secure_folder_is_read_as_secure_dir(tmp_path, capsys):
    got = renamed("supervise", ["sc.toml", "--secure", str(tmp_path)])
    assert got == ["sc.toml", "--secure", "--secure-dir", str(tmp_path)]
    assert "warning: --secure DIR is deprecated; use --secure --secure-dir DIR" in (
        capsys.readouterr().err)
    # a flag before the scenario (not a folder) is the new spelling: left alone
    assert renamed("supervise", ["--secure", "sc.toml"]) == ["--secure", "sc.toml"]
    assert capsys.readouterr().err == ""


def _single(tmp_path: Path, *argv: str) -> Any:
    return CliRunner().invoke(app, ["robustness", "--method", "efimov/periodic/none",
                                    "--reps", "1", "-d", "1", "--out", str(tmp_path), "--json",
                                    "-q", *argv])


def test_tau_and_headings_still_work_with_a_warning(tmp_path):
    new = _single(tmp_path / "a", "--delay", "0,0.2", "--heading", "60")
    old = _single(tmp_path / "b", "--tau", "0,0.2", "--headings", "60")
    assert new.exit_code == 0 and old.exit_code == 0, (new.output, old.output)
    assert "deprecated" not in new.stderr
    assert old.stderr.count("warning: --tau is deprecated; use --delay") == 1
    assert old.stderr.count("warning: --headings is deprecated; use --heading") == 1
    a, b = json.loads(new.stdout), json.loads(old.stdout)
    assert [r["delay"] for r in a] == [r["delay"] for r in b] == [0.0, 0.2]
    assert [r["T"] for r in a] == [r["T"] for r in b]


def test_pairs_are_u1_comma_u2_and_colon_pairs_warn(tmp_path):
    new = _single(tmp_path / "a", "--disturbance", "0.02,0.05", "--disturbance", "0")
    old = _single(tmp_path / "b", "--disturbance", "0.02:0.05,0")
    assert new.exit_code == 0 and old.exit_code == 0, (new.output, old.output)
    assert "warning: --disturbance u1:u2 is deprecated" in old.stderr
    assert "deprecated" not in new.stderr
    a, b = json.loads(new.stdout), json.loads(old.stdout)
    assert [r["disturbance"] for r in a] == [r["disturbance"] for r in b] == [[0.02, 0.05],
                                                                               [0.0, 0.0]]
    bad = _single(tmp_path / "c", "--disturbance", "1,2,3")
    assert bad.exit_code == 2 and "error: --disturbance = '1,2,3'" in bad.output


def test_net_delay_is_the_fleet_study_network_delay():
    res = CliRunner().invoke(app, ["robustness", "--single", "--net-delay", "0.1"])
    assert res.exit_code == 2
    assert "error: --net-delay = '0.1' is not allowed without a SCENARIO" in res.output


@pytest.mark.parametrize("argv,old", [
    (["robot", "--scenario", "warehouse20", "--name", "robot_0", "--port", "1",
      "--timeout", "0"], "--scenario"),
    (["robot", "warehouse20", "--name", "robot_0", "--port", "1", "--wait", "0"], "--wait"),
    (["supervise", "warehouse20", "--port", "1", "--wait", "0"], "--wait")])
def test_live_link_aliases_reach_the_same_checks(argv, old):
    # the value check of --timeout is reached through the old spelling too (no network)
    res = CliRunner().invoke(app, argv)
    assert res.exit_code == 2, res.output
    assert f"warning: {old} is deprecated" in res.stderr
    assert "error: --timeout = 0" in res.stderr


def test_secure_without_a_folder_is_an_error_on_supervise():
    res = CliRunner().invoke(app, ["supervise", "warehouse20", "--secure", "--port", "1"])
    assert res.exit_code == 2 and "error: --secure" in res.stderr and "--secure-dir" in res.stderr


def test_harmless_no_animation_without_out_is_a_note():
    from etnav.cli import fleet as fleet_cli

    # only the flag handling: the scenario is refused right after it (no run)
    res = CliRunner().invoke(app, ["fleet", "warehouse20", "--no-compare", "--no-animation",
                                   "--fps", "5"])
    assert "note: --no-animation does nothing without --out" in res.stderr
    assert "--fps only with --mp4" in res.stderr  # the real mistake is still refused
    assert fleet_cli.fleet is not None


def test_errors_name_the_option_with_its_dashes():
    for argv, head in ((["--heading", "200"], "error: --heading = 200.0"),
                       (["--k1", "-1"], "error: --k1 = -1.0"),
                       (["--eps", "0"], "error: --eps = 0.0"),
                       (["--u1max", "-1"], "error: --u1max = -1.0")):
        res = CliRunner().invoke(app, ["simulate", *argv])
        assert res.exit_code == 2 and res.stderr.startswith(head), res.stderr


def test_report_names_its_argument_folder_in_help_and_errors(tmp_path):
    assert "FOLDER" in CliRunner().invoke(app, ["report", "--help"]).stdout
    res = CliRunner().invoke(app, ["report", str(tmp_path / "none")])
    assert res.exit_code == 2 and res.stderr.startswith("error: FOLDER = ")
