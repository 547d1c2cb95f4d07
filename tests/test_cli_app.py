"""What the commands share (etnav.cli.app, etnav.cli._output, etnav._progress): the
console script's target, user errors turned into one line where commands are
registered, the one number formatter and the one progress bar."""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

from typer.testing import CliRunner

import etnav.cli
from etnav._progress import on_terminal, progress_bar
from etnav.cli._output import fmt
from etnav.cli.app import main

ROOT = Path(__file__).resolve().parents[1]


def test_console_script_is_cli_main() -> None:
    target = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["etnav"]
    module, _, name = target.partition(":")
    assert getattr(importlib.import_module(module), name) is main
    names = {c.name or c.callback.__name__ for c in etnav.cli.app.registered_commands}
    assert names == {"simulate", "fleet", "robustness", "tune", "reproduce", "report",
                     "supervise", "robot", "live", "compare", "plan",
                     "router"}


def test_an_etnav_error_is_one_line_exit_2_under_the_test_runner_too(tmp_path) -> None:
    # a ConfigError from a --cases file: caught where the command is registered
    # (etnav.cli.app.command), so the Typer app itself answers, not only main
    bad = tmp_path / "cases.csv"
    bad.write_text("distance,nosuch\n1,2\n")
    res = CliRunner().invoke(etnav.cli.app, ["simulate", "--cases", str(bad)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "nosuch" in lines[0]
    assert res.exception is None or isinstance(res.exception, SystemExit)


def test_an_os_error_is_one_line_exit_2_in_every_command(monkeypatch) -> None:
    # 0.1.1 caught OSError in tune and reproduce only: simulate printed a traceback
    import etnav.cli.simulate
    import etnav.study.sweep

    def disk_full(*_a: object, **_k: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(etnav.study.sweep, "sweep", disk_full)
    monkeypatch.setattr(etnav.cli.simulate, "simulate", disk_full)
    for args in (["tune", "-d", "1", "--heading", "45"], ["simulate", "--json"]):
        res = CliRunner().invoke(etnav.cli.app, args)
        assert res.exit_code == 2, (args, res.exception)
        assert res.stderr.strip() == "error: OSError: [Errno 28] No space left on device"


def test_fmt_prints_both_tables_as_0_1_1_did() -> None:
    # etnav fleet's cells
    assert fmt(None) == "-"
    assert fmt(0.123456) == "0.1235"
    assert fmt(123456.0) == "1.235e+05"
    assert fmt(20) == "20"  # counts whole
    assert fmt("event") == "event"
    # etnav simulate's cells
    assert fmt(None, ".4f", missing="n/a") == "n/a"
    assert fmt(0.88523, ".4f", missing="n/a") == "0.8852"
    assert fmt(2.15851, ".4f", unit=" Hz", missing="n/a") == "2.1585 Hz"


def test_progress_bar_on_stderr_and_off_when_asked() -> None:
    bar = progress_bar(True)
    assert bar.console.stderr and not bar.disable
    assert progress_bar(False).disable
    counted = progress_bar(True, counts=True)
    with counted:
        task = counted.add_task("chunks", total=3)
        counted.advance(task)
    assert counted.tasks[0].completed == 1
    assert on_terminal(False) is False  # quiet wins everywhere


def test_version_and_short_help() -> None:
    import subprocess
    import sys

    import etnav

    run = [sys.executable, "-m", "etnav"]
    out = subprocess.run([*run, "--version"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == f"etnav {etnav.__version__}"
    long = subprocess.run([*run, "--help"], capture_output=True, text=True, timeout=120)
    short = subprocess.run([*run, "-h"], capture_output=True, text=True, timeout=120)
    assert short.returncode == 0 and short.stdout == long.stdout and "Commands" in short.stdout
    sub = subprocess.run([*run, "simulate", "-h"], capture_output=True, text=True, timeout=120)
    assert sub.returncode == 0 and "--controller" in sub.stdout
