"""Issue 8 (trust): the CLI rejects bad input with one line and exit 2; outputs are atomic."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import etnav
from etnav._atomic import atomic_path, atomic_write_bytes, atomic_write_text
from etnav.cli import main

# --------------------------------------------------------------------------- atomic output


def test_atomic_write_text_and_bytes(tmp_path: Path) -> None:
    target = tmp_path / "r.txt"
    atomic_write_text(target, "héllo\n")
    assert target.read_text(encoding="utf-8") == "héllo\n"
    atomic_write_bytes(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.txt"]


def test_atomic_path_temp_name_and_rename(tmp_path: Path) -> None:
    target = tmp_path / "x.csv"
    with atomic_path(target) as temp:
        assert temp.parent == tmp_path
        assert temp.name == f".x.csv.tmp-{os.getpid()}"
        temp.write_text("a")
        assert not target.exists()
    assert target.read_text() == "a"
    assert not temp.exists()


def test_atomic_path_failure_keeps_old_file_and_removes_temp(tmp_path: Path) -> None:
    target = tmp_path / "x.csv"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as temp:
        temp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv"]


# --------------------------------------------------------------------------- helpers

TWO = """
name = "two"
[trigger]
alpha = 0.5
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]
[[robots]]
pose = [0.0, 1.0, 0.0]
waypoints = [[1.0, 1.0]]
"""


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 0), out, err


def one_line(code: int, err: str, *needles: str) -> str:
    """Exit 2 and exactly one ``error: ...`` line on stderr holding every needle."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture
def no_compute(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if any command starts computing (outputs must be checked first)."""
    import etnav.cli.simulate
    import etnav.fleet.scenario
    import etnav.study.sweep

    def boom(*_a: object, **_k: object) -> None:
        raise AssertionError("computed before the bad argument was reported")

    monkeypatch.setattr(etnav.cli.simulate, "simulate", boom)
    monkeypatch.setattr(etnav.fleet.scenario.Scenario, "run", boom)
    monkeypatch.setattr(etnav.study.sweep, "sweep", boom)


# --------------------------------------------------------------------------- simulate --plot


@pytest.mark.parametrize(
    ("plot", "needles"),
    [
        ("/nonexistent/dir/x.png", ["--plot", "/nonexistent/dir", "does not exist"]),
        ("x.unknownext", ["--plot", "x.unknownext", ".png", ".svg"]),
        ("", ["--plot = ''", ".png"]),
        ("afile/x.png", ["--plot", "afile is not a folder"]),
    ],
)
def test_simulate_bad_plot_path_checked_before_the_run(plot, needles, tmp_path, monkeypatch,
                                                       capsys, no_compute):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    code, out, err = run(["simulate", "--plot", plot], capsys)
    one_line(code, err, *needles)
    assert out == ""  # nothing printed as if it had run


def test_simulate_plot_folder_and_unwritable(tmp_path, monkeypatch, capsys, no_compute):
    (tmp_path / "d.png").mkdir()
    code, _, err = run(["simulate", "--plot", str(tmp_path / "d.png")], capsys)
    one_line(code, err, "--plot", "not a folder")
    if Path("/proc").is_dir():  # a place where nobody, root included, can create a file
        code, _, err = run(["simulate", "--plot", "/proc/x.png"], capsys)
        one_line(code, err, "--plot", "writable")


def test_simulate_plot_with_cases_is_an_error(tmp_path, capsys, no_compute):
    f = tmp_path / "c.csv"
    f.write_text("distance,heading\n1,45\n")
    code, _, err = run(["simulate", "--cases", str(f), "--plot", str(tmp_path / "p.png")],
                       capsys)
    one_line(code, err, "--plot", "--cases")


def test_simulate_plot_upper_case_extension_written_atomically(tmp_path, capsys):
    png = tmp_path / "run.PNG"
    code, _, err = run(["simulate", "--distance", "1", "--plot", str(png)], capsys)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.PNG"]


# --------------------------------------------------------------------------- simulate options


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--trigger", "periodic", "--alpha", "0.5"], ["--alpha = 0.5", "event", "periodic"]),
        (["--trigger", "periodic", "--gamma", "2"], ["--gamma = 2.0", "event", "periodic"]),
        (["--trigger", "continuous", "--alpha", "0.5"], ["--alpha = 0.5", "continuous"]),
        (["--trigger", "continuous", "--rate", "-1"], ["--rate = -1.0", "periodic or event",
                                                       "continuous"]),
        (["--trigger", "continuous", "--rate", "5"], ["--rate = 5.0", "continuous"]),
    ],
)
def test_simulate_option_for_another_trigger_is_an_error(argv, needles, capsys, no_compute):
    code, _, err = run(["simulate", *argv], capsys)
    one_line(code, err, *needles)


# --------------------------------------------------------------------------- simulate --cases

CSV_OK = b"distance,heading\n1,45\n"


@pytest.mark.parametrize(
    ("content", "needles"),
    [
        (CSV_OK.decode().replace("\n", ";\n").encode("latin-1") + "é".encode("latin-1"),
         ["UTF-8", "0xe9"]),
        (CSV_OK.decode().encode("utf-16"), ["UTF-8", "UTF-16"]),
        (bytes(range(256)), ["UTF-8", "not text"]),
        (b"distance,heading\n\x00\x00,1\n", ["UTF-8", "NUL"]),
        (b"distance,heading\n1,45,7\n", ["line 2", "cells = 3", "2, one per header column"]),
        (b"distance,heading\n1,45\n2\n", ["line 3", "cells = 1"]),
        (b"distance,heading,distance\n1,45,2\n", ["column 'distance'", "once", "2 times"]),
        (b"distance,heading\n", ["rows = 0", "at least one row"]),
        (b"distance,heading\n\n\n", ["rows = 0"]),
        (b"heading\n45\n", ["columns = 'heading'", "'distance' is missing", "--distance"]),
        (b"x,y\n1,1\n", ["'theta' is missing"]),
        (b"distance,heading,x\n1,45,1\n", ["columns", "not both"]),
        (b'distance,heading\n"1,45\n', ["CSV", "line"]),
    ],
    ids=["latin1", "utf16", "binary", "nul", "extra-cell", "short-row", "duplicate",
         "header-only", "blank-rows", "missing-distance", "missing-theta", "both-poses",
         "unterminated-quote"],
)
def test_malformed_cases_file_exit_2_runs_nothing(content, needles, tmp_path, capsys,
                                                  no_compute):
    f = tmp_path / "cases.csv"
    f.write_bytes(content)
    code, out, err = run(["simulate", "--cases", str(f)], capsys)
    one_line(code, err, *needles)
    assert out == ""


def test_cases_utf8_bom_is_accepted(tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_bytes(b"\xef\xbb\xbf" + CSV_OK)
    code, out, err = run(["simulate", "--cases", str(f)], capsys)
    assert code == 0, err
    (row,) = [json.loads(s) for s in out.strip().splitlines()]
    assert row["row"] == 1 and row["converged"] is True


def test_cases_pose_column_may_come_from_the_command_line(tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_text("heading\n45\n135\n")
    code, out, err = run(["simulate", "--cases", str(f), "--distance", "1.5"], capsys)
    assert code == 0, err
    rows = [json.loads(s) for s in out.strip().splitlines()]
    assert len(rows) == 2 and all(r["converged"] for r in rows)
    assert rows[0]["s"] != rows[1]["s"]


def test_cases_bad_rows_are_reported_and_the_others_run(tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_text("distance,heading,trigger,alpha,rate\n"
                 "1,45,periodic,0.5,\n"     # alpha for periodic
                 "1,45,continuous,,-1\n"    # rate for continuous
                 "1,,event,,\n"             # required heading empty
                 "1,45,event,0.5,\n")       # fine
    code, out, err = run(["simulate", "--cases", str(f), "--alpha", "0.7"], capsys)
    rows = [json.loads(s) for s in out.strip().splitlines()]
    assert code == 1 and "3 of 4 rows" in err
    assert [r["status"] for r in rows[:3]] == ["invalid_input"] * 3
    assert "alpha = 0.5" in rows[0]["message"] and "periodic" in rows[0]["message"]
    assert "rate = -1.0" in rows[1]["message"] and "continuous" in rows[1]["message"]
    assert "heading" in rows[2]["message"] and "empty" in rows[2]["message"]
    assert rows[3]["converged"] is True


def test_cases_command_line_alpha_is_a_default_for_event_rows_only(tmp_path, capsys):
    """--alpha with rows of several triggers: it applies where it means something."""
    f = tmp_path / "cases.csv"
    f.write_text("distance,heading,trigger\n1,45,periodic\n1,45,event\n")
    code, out, err = run(["simulate", "--cases", str(f), "--alpha", "0.5"], capsys)
    assert code == 0, err
    rows = [json.loads(s) for s in out.strip().splitlines()]
    assert [r["trigger"] for r in rows] == ["periodic", "event"]


# --------------------------------------------------------------------------- TOML settings


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ('name = "caf\u00e9"\n'.encode("latin-1"), "0xe9"),
        ('name = "two"\n'.encode("utf-16"), "UTF-16"),
        (b"\x00\x01\x02\xff", "UTF-8"),
    ],
    ids=["latin1", "utf16", "binary"],
)
@pytest.mark.parametrize("command", ["fleet", "tune"])
def test_non_utf8_toml_is_one_line(command, content, needle, tmp_path, capsys, no_compute):
    f = tmp_path / "s.toml"
    f.write_bytes(content)
    argv = ["fleet", str(f)] if command == "fleet" else ["tune", "--settings", str(f)]
    code, _, err = run(argv, capsys)
    one_line(code, err, str(f), "UTF-8", needle)


def test_toml_with_utf8_bom_loads(tmp_path):
    from etnav.config import load_toml

    f = tmp_path / "s.toml"
    f.write_bytes(b'\xef\xbb\xbfname = "caf\xc3\xa9"\n')
    assert load_toml(f) == {"name": "café"}


def test_toml_folder_is_one_line(tmp_path, capsys, no_compute):
    code, _, err = run(["tune", "--settings", str(tmp_path)], capsys)
    one_line(code, err, str(tmp_path), "not a folder")


# --------------------------------------------------------------------------- scenarios


def test_per_robot_list_must_match_the_robot_count(tmp_path, capsys, no_compute):
    f = tmp_path / "two.toml"
    f.write_text(TWO.replace("alpha = 0.5", "alpha = [0.5, 0.6, 0.7]"))
    code, _, err = run(["fleet", str(f)], capsys)
    one_line(code, err, "trigger.alpha", "[0.5, 0.6, 0.7]", "2 robots", "has 3")
    f.write_text(TWO + "[gains]\nk1 = [2.0]\n")
    code, _, err = run(["fleet", str(f)], capsys)
    one_line(code, err, "gains.k1", "2 robots", "has 1")


def test_per_robot_list_of_the_right_length_loads(tmp_path):
    from etnav.fleet.scenario import load_scenario

    f = tmp_path / "two.toml"
    f.write_text(TWO.replace("alpha = 0.5", "alpha = [0.5, 0.6]"))
    sc = load_scenario(f)
    assert list(sc.trigger.alpha) == [0.5, 0.6]


def test_outage_for_a_missing_robot_is_an_error(tmp_path, capsys, no_compute):
    from etnav.fleet.scenario import load_scenario

    f = tmp_path / "two.toml"
    f.write_text(TWO + "[network]\noutages = [[2, 0.0, 1.0]]\n")
    code, _, err = run(["fleet", str(f)], capsys)
    one_line(code, err, "network.outages[0].robot = 2", "0..1")
    for ok in (-1, 1):
        f.write_text(TWO + f"[network]\noutages = [[{ok}, 0.0, 1.0]]\n")
        assert load_scenario(f).network.outages[0][0] == ok


def test_builtin_name_wins_over_a_folder_of_that_name(tmp_path, monkeypatch, capsys):
    from etnav.fleet.scenario import load_scenario

    monkeypatch.chdir(tmp_path)
    (tmp_path / "warehouse20").mkdir()
    sc = load_scenario("warehouse20")
    assert sc.n_robots == 20 and sc.source.endswith("warehouse20.toml")
    # the CLI gets past the name (a later check fails, before anything runs)
    code, _, err = run(["fleet", "warehouse20", "--seed", "-1"], capsys)
    one_line(code, err, "--seed = -1")


def test_a_folder_is_not_a_scenario(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine").mkdir()
    code, _, err = run(["fleet", "mine"], capsys)
    one_line(code, err, "scenario = 'mine'", "folder", "warehouse20")
    code, _, err = run(["fleet", "missing.toml"], capsys)
    one_line(code, err, "scenario = 'missing.toml'", "no such file")


# --------------------------------------------------------------------------- --out checked first


@pytest.mark.parametrize(
    ("out", "needles"),
    [
        ("afile", ["--out = 'afile'", "existing file"]),
        ("afile/sub", ["--out = 'afile/sub'", "is a file"]),
        ("", ["--out = ''", "folder name"]),
        ("taken", ["--out = 'taken'", "two_summary.json", "is a folder"]),
    ],
)
def test_fleet_bad_out_checked_before_the_run(out, needles, tmp_path, monkeypatch, capsys,
                                              no_compute):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "two.toml").write_text(TWO)
    (tmp_path / "afile").write_text("keep")
    (tmp_path / "taken" / "two_summary.json").mkdir(parents=True)
    code, out_, err = run(["fleet", "two.toml", "--out", out, "--quiet"], capsys)
    one_line(code, err, *needles)
    assert out_ == ""
    assert (tmp_path / "afile").read_text() == "keep"


def test_fleet_unwritable_out(tmp_path, capsys, no_compute):
    if not Path("/proc").is_dir():
        pytest.skip("needs /proc: a place where nobody, root included, can create a file")
    (tmp_path / "two.toml").write_text(TWO)
    code, _, err = run(["fleet", str(tmp_path / "two.toml"), "--out", "/proc/etnav-out"], capsys)
    one_line(code, err, "--out", "writable")


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--out", "/nonexistent/x.csv"], ["--out = '/nonexistent/x.csv'", "does not exist"]),
        (["--out", "x.txt"], ["--out = 'x.txt'", ".parquet", ".csv"]),
        (["--out", ""], ["--out = ''"]),
        (["--out", "afile/x.csv"], ["afile is not a folder"]),
        (["--store", "afile"], ["--store = 'afile'", "existing file"]),
        (["--store", ""], ["--store = ''", "folder name"]),
    ],
)
def test_tune_bad_out_checked_before_the_sweep(argv, needles, tmp_path, monkeypatch, capsys,
                                               no_compute):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    code, _, err = run(["tune", "-d", "1", "--heading", "45", *argv], capsys)
    one_line(code, err, *needles)


# --------------------------------------------------------------------------- fleet outputs atomic


def _fleet_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    f = tmp_path / "two.toml"
    f.write_text(TWO)
    out = tmp_path / "out"
    code, _, err = run(["fleet", str(f), "--out", str(out), "--quiet", "--no-animation"],
                       capsys)
    assert code == 0, err
    return out


def test_fleet_outputs_are_renamed_into_place(tmp_path, monkeypatch, capsys):
    import etnav._atomic

    moved_paths: list[tuple[Path, Path]] = []
    real = os.replace

    def spy(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        moved_paths.append((Path(src), Path(dst)))
        real(src, dst)

    # os.replace is patched process-wide: Numba's cache writes (cold cache, as in CI)
    # go through it too, so keep only the moves into the output folder
    monkeypatch.setattr(etnav._atomic.os, "replace", spy)
    out = _fleet_out(tmp_path, capsys)
    moved = [(s.name, d.name) for s, d in moved_paths if d.parent == out]
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted(["two_event_robots.parquet", "two_event_legs.parquet",
                              "two_periodic_robots.parquet", "two_periodic_legs.parquet",
                              "two_summary.json", "two_paths.png", "two_channel.png",
                              # for etnav report: the tick poses, the scenario, the manifest
                              "two_event_ticks.parquet", "two_scenario.toml",
                              "manifest.json"])
    assert sorted(d for _, d in moved) == written
    assert all(s == f".{d}.tmp-{os.getpid()}" for s, d in moved)
    assert (out / "two_paths.png").read_bytes()[:4] == b"\x89PNG"


def test_fleet_killed_while_writing_leaves_no_truncated_file(tmp_path, monkeypatch, capsys):
    import pandas as pd

    def half(self: pd.DataFrame, path: str | os.PathLike[str], *a: object, **k: object) -> None:
        Path(path).write_bytes(b"PAR1 half a file")
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_parquet", half)
    f = tmp_path / "two.toml"
    f.write_text(TWO)
    out = tmp_path / "out"
    code, _, err = run(["fleet", str(f), "--out", str(out), "--quiet", "--no-animation"],
                       capsys)
    assert code == 130 and err.strip().splitlines() == ["error: interrupted"]
    assert list(out.iterdir()) == []  # 0.1.1 left a 16-byte "result" file


# --------------------------------------------------------------------------- NUMBA_NUM_THREADS


@pytest.mark.parametrize("value", ["0", "-2", "abc"])
def test_bad_numba_num_threads_is_one_line_exit_2(value):
    env = {**os.environ, "NUMBA_NUM_THREADS": value,
           "PYTHONPATH": str(Path(etnav.__file__).parents[1])}
    for cmd in (["-m", "etnav", "simulate", "--json"],
                # the console script: argv[0] is the installed `etnav`
                ["-c", "import sys; sys.argv[0] = '/x/bin/etnav'; "
                       "from etnav.cli import main; main(['simulate', '--json'])"]):
        p = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, env=env,
                           timeout=120)
        line = one_line(p.returncode, p.stderr, f"NUMBA_NUM_THREADS = {value!r}", ">= 1",
                        f"{os.cpu_count()} CPU cores")
        assert line and p.stdout == ""


def test_bad_numba_num_threads_in_python_is_a_config_error():
    env = {**os.environ, "NUMBA_NUM_THREADS": "0",
           "PYTHONPATH": str(Path(etnav.__file__).parents[1])}
    p = subprocess.run([sys.executable, "-c", "import etnav"], capture_output=True, text=True,
                       env=env, timeout=120)
    assert p.returncode == 1
    assert p.stderr.strip().splitlines()[-1].startswith(
        "etnav.errors.ConfigError: NUMBA_NUM_THREADS = '0' is not allowed")


def test_numba_threads_check_values():
    from etnav._env import numba_threads_error

    assert numba_threads_error({}) is None
    assert numba_threads_error({"NUMBA_NUM_THREADS": "1"}) is None
    assert numba_threads_error({"NUMBA_NUM_THREADS": " 3 "}) is None  # as Numba reads it
    err = numba_threads_error({"NUMBA_NUM_THREADS": "1.5"})
    assert err is not None and err.field == "NUMBA_NUM_THREADS" and err.value == "1.5"


def test_an_error_after_a_lost_ctrl_c_is_reported_as_the_interrupt(monkeypatch, capsys):
    """A Ctrl-C that lands in one of llvmlite's ctypes callbacks during a compile is
    swallowed there ("Exception ignored"), and Numba then fails to save the function
    ("no compiled object yet"): the command reports the interrupt, not that error. An
    error without a Ctrl-C is not hidden, and Python's own SIGINT handler is back."""
    import signal

    from etnav.cli import simulate as cli_sim

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        pytest.skip("SIGINT is not Python's default handler in this test process")

    def lost(*a: object, **k: object) -> None:
        try:
            signal.raise_signal(signal.SIGINT)  # a Ctrl-C inside a C callback ...
        except KeyboardInterrupt:
            pass  # ... which swallows it, as ctypes does
        raise RuntimeError("no compiled object yet for <Library 'abs_quad_integral'>")

    monkeypatch.setattr(cli_sim, "simulate", lost)
    code, _, err = run(["simulate", "--json"], capsys)
    assert code == 130 and err.strip().splitlines()[-1] == "error: interrupted"
    assert "Traceback" not in err

    def fails(*a: object, **k: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(cli_sim, "simulate", fails)
    with pytest.raises(RuntimeError, match="boom"):
        main(["simulate", "--json"])
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
