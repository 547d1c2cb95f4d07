"""``etnav simulate``: output formats, batches from CSV, and one-line errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import etnav
from etnav.cli import main

REQUIRED = {"converged", "T", "s", "m_s", "m_d", "m_h", "updates", "tf", "x", "y", "theta"}


def run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def test_json_matches_python_api(capsys):
    code, out, err = run(["simulate", "--distance", "2", "--heading", "45", "--json",
                          "--k1", "4", "--k2", "3", "--eta", "1", "--alpha", "0.7"], capsys)
    assert code == 0, err
    got = json.loads(out)
    assert REQUIRED <= set(got)
    ref = etnav.simulate(etnav.initial_pose(2.0, math.radians(45)),
                         gains=etnav.Gains(4, 3, 1), trigger=etnav.EventTriggered(alpha=0.7))
    assert got["converged"] is True
    assert got["T"] == ref.T[0] and got["updates"] == ref.updates[0]
    assert math.hypot(got["x"], got["y"]) == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize("trigger", ["continuous", "periodic", "event"])
def test_each_trigger_runs_and_prints_a_table(trigger, capsys):
    code, out, err = run(["simulate", "--trigger", trigger, "--distance", "1"], capsys)
    assert code == 0, err
    assert "m_s (speed)" in out and trigger in out


def test_pose_options(capsys):
    code, out, _ = run(["simulate", "--x", "1", "--y", "-1", "--theta", "0.3", "--json",
                        "--trigger", "periodic"], capsys)
    assert code == 0
    ref = etnav.simulate([1.0, -1.0, 0.3], trigger=etnav.Periodic())
    assert json.loads(out)["s"] == ref.s[0]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--alpha", "0"], "alpha = 0.0"),
        (["--alpha", "1.5"], "(0, 1]"),
        (["--eps", "-1"], "eps = -1.0"),
        (["--eps", "nan"], "eps = nan"),
        (["--rate", "0"], "--rate = 0.0"),
        (["--k1", "inf"], "k1 = inf"),
        (["--u2max", "-2"], "u2max = -2.0"),
        (["--gamma", "0"], "gamma = 0.0"),
        (["--x", "nan", "--y", "0"], "x0 = [nan"),
        (["--trigger", "sometimes"], "trigger"),
        (["--stop", "never"], "stop"),
        (["--no-such-option", "1"], "No such option"),
        (["--heading", "400"], "--heading = 400.0"),
        (["--distance", "2", "--x", "1"], "not both"),
        (["--k2", "0.1", "--strict"], "condition (8)"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    code, _out, err = run(["simulate", *argv], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert needle in lines[0]
    assert "Traceback" not in err


def test_gain_violation_warns_but_runs(capsys):
    code, out, _ = run(["simulate", "--k2", "0.1", "--json"], capsys)
    assert code == 0
    got = json.loads(out)
    assert any("condition (8)" in w for w in got["warnings"])


def test_cases_file_runs_in_order_and_reports_bad_rows(tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_text(
        "distance,heading,k1,trigger,alpha\n"
        "0.5,5,6,periodic,\n"
        "2,175,,event,0.5\n"
        "2,90,,event,7\n"  # bad alpha
        "5,45,3,continuous,\n"
    )
    code, out, err = run(["simulate", "--cases", str(f)], capsys)
    lines = [json.loads(s) for s in out.strip().splitlines()]
    assert code == 1 and "1 of 4 rows" in err
    assert [r["row"] for r in lines] == [1, 2, 3, 4]
    assert lines[2]["status"] == "invalid_input" and "alpha = 7.0" in lines[2]["message"]
    for r in (lines[0], lines[1], lines[3]):
        assert r["converged"] is True
    ref = etnav.simulate(etnav.initial_pose(2.0, math.radians(175)),
                         trigger=etnav.EventTriggered(alpha=0.5))
    assert lines[1]["T"] == ref.T[0]
    assert lines[0]["trigger"] == "periodic" and lines[3]["trigger"] == "continuous"


def test_cases_unknown_column_is_an_error(tmp_path, capsys):
    f = tmp_path / "cases.csv"
    f.write_text("distance,speed\n1,2\n")
    code, _, err = run(["simulate", "--cases", str(f)], capsys)
    assert code == 2 and "speed" in err and len(err.strip().splitlines()) == 1


def test_plot_is_written(tmp_path, capsys):
    png = tmp_path / "run.png"
    code, _, err = run(["simulate", "--heading", "120", "--plot", str(png)], capsys)
    assert code == 0, err
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_console_script_entry_point():
    """The installed script, not just the function: exit code and one-line error."""
    p = subprocess.run([sys.executable, "-m", "etnav", "simulate", "--alpha", "-1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "error: --alpha = -1.0 is not allowed; expected a finite number in (0, 1]"
    ]
    p = subprocess.run([sys.executable, "-m", "etnav", "simulate", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and json.loads(p.stdout)["converged"] is True
    assert np.isfinite(json.loads(p.stdout)["T"])
