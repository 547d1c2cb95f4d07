"""``etnav fleet`` and ``etnav robustness`` end to end (small scenarios)."""

import json

import pandas as pd
from scenarios import TINY
from typer.testing import CliRunner

from etnav.cli import app
from etnav.fleet.scenario import load_scenario

runner = CliRunner()



def test_fleet_json_summary(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    res = runner.invoke(app, ["fleet", str(p), "--json", "--quiet"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    for k in ("robots", "completed", "time_s", "messages", "messages_per_robot_s",
              "saved_vs_periodic"):
        assert k in s
    assert s["robots"] == 2 and s["completed"] == 2
    assert s["saved_vs_periodic"] == 1 - s["messages"] / s["periodic_messages"]


def test_fleet_builtin_writes_results(tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["fleet", "warehouse20", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "missions completed" in res.stdout
    robots = pd.read_parquet(out / "warehouse20_event_robots.parquet")
    legs = pd.read_parquet(out / "warehouse20_event_legs.parquet")
    sc = load_scenario("warehouse20")
    assert len(robots) == 20 and len(legs) == sum(len(m.waypoints) for m in sc.missions)
    # the shipped world scenario runs with avoidance: every mission ends, nobody touches
    assert (robots["status"] == "completed").all()
    assert (robots["collisions"] == 0).all() and (robots["filter_active_s"] > 0).any()
    assert (out / "warehouse20.gif").stat().st_size > 0
    assert (out / "warehouse20_paths.png").exists()


def test_fleet_bad_file_one_line_exit_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(TINY.replace("alpha = 0.5", "alpha = 2"))
    res = runner.invoke(app, ["fleet", str(p), "--quiet"])
    assert res.exit_code == 2
    err = res.stderr.strip()
    assert err.count("\n") == 0 and str(p) in err and "alpha" in err
    res = runner.invoke(app, ["fleet", "nope", "--quiet"])
    assert res.exit_code == 2 and "built-in scenario" in res.stderr


def test_robustness_resumes(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    out = tmp_path / "rob"
    args = ["robustness", str(p), "--loss", "0,0.3", "--net-delay", "0,0.1", "--out", str(out),
            "--quiet", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(rows) == 8 and {r["trigger"] for r in rows} == {"periodic", "event"}
    lines = (out / "tiny_robustness.jsonl").read_text().splitlines()
    assert len(lines) == 8
    # a second run reuses every cell (no new lines) and gives the same rows
    res2 = runner.invoke(app, args)
    assert (out / "tiny_robustness.jsonl").read_text().splitlines() == lines
    assert json.loads(res2.stdout.strip().splitlines()[-1]) == rows
    assert (out / "tiny_robustness.png").exists()
