"""The fleet robustness study's avoidance axes (``avoidance``, ``margin``,
``sense_radius``): the cells are fresh runs with the filter they name, collisions fall
to 0 with the filter on, and bad values are one-line errors naming the option."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.errors import ValidationError
from etnav.fleet.scenario import load_scenario
from etnav.study.fleet_stages_sweep import (
    AVOID_AXES,
    AVOID_METRICS,
    FleetSweepSettings,
    cell_key,
    fleet_stage_sweep,
)
from etnav.world import SafetyFilter


@pytest.mark.parametrize(("kw", "field"), [
    (dict(avoidance=[1]), "avoidance[0]"), (dict(avoidance="on"), "avoidance"),
    (dict(margin=[-0.1]), "margin[0]"), (dict(margin=[float("nan")]), "margin[0]"),
    (dict(sense_radius=[0.0]), "sense_radius[0]"), (dict(margin=[0.1, 0.1]), "margin[1]"),
    (dict(avoidance=[True, True]), "avoidance[1]")])
def test_bad_axis_values_name_the_field(kw: dict, field: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValidationError) as e:
        FleetSweepSettings(**kw)
    assert e.value.field == field


def test_without_an_avoidance_axis_the_grid_and_keys_do_not_see_it() -> None:
    sc = load_scenario("swap16")
    s = FleetSweepSettings(noise_xy=(0.0, 0.02), reps=1)
    assert not s.avoiding and all(set(g) & set(AVOID_AXES) == set() for g in s.grid(sc))
    on = FleetSweepSettings(margin=(0.05, 0.1), reps=1)
    grid = on.grid(sc)
    assert [g["margin"] for g in grid] == [0.05, 0.1] and all(g["avoidance"] for g in grid)
    # off cells do not depend on the filter's settings: one key, computed once
    off = FleetSweepSettings(avoidance=(False,), margin=(0.05, 0.1), reps=1)
    _, trig, obs = off.methods(sc)[0]
    keys = {cell_key(sc, off, trig, obs, g) for g in off.grid(sc)}
    assert len(keys) == 1


def test_cells_are_fresh_runs_and_the_filter_removes_the_collisions(tmp_path: Path) -> None:
    sc = load_scenario("swap16")
    s = FleetSweepSettings(triggers=("scenario",), avoidance=(False, True),
                           sense_radius=(1.5,), reps=1)
    df = fleet_stage_sweep(sc, s, out=tmp_path / "rows.jsonl")
    assert list(df["avoidance"]) == [False, True] and set(AVOID_METRICS) <= set(df.columns)
    off, on = df.iloc[0], df.iloc[1]
    assert off["collisions"] > 0 and on["collisions"] == 0 and on["filter_active_share"] > 0
    # the on cell is the scenario run with that filter, recorded
    ref = sc.run(record=True, avoidance=SafetyFilter(sense_radius=1.5)).summary()
    assert on["messages"] == ref["messages"]
    assert on["collisions"] == ref["contacts"]["collisions"]
    assert on["min_gap_m"] == pytest.approx(ref["contacts"]["min_gap_m"], rel=1e-12)
    assert np.isclose(on["filter_active_share"], ref["avoidance"]["active_share"])
    # resumed: no new rows
    lines = (tmp_path / "rows.jsonl").read_text().splitlines()
    fleet_stage_sweep(sc, s, out=tmp_path / "rows.jsonl")
    assert (tmp_path / "rows.jsonl").read_text().splitlines() == lines


def test_cli_axes_and_bad_input(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "rob"
    res = runner.invoke(app, ["robustness", "swap16", "--avoidance", "off,on", "--reps", "1",
                              "--out", str(out), "--json", "-q"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(rows) == 4 and {r["avoidance"] for r in rows} == {False, True}
    assert all((r["collisions"] == 0) == r["avoidance"] for r in rows)
    assert (out / "swap16_robustness_stages_avoidance.png").exists()
    for args, word in ((["--avoidance", "maybe"], "--avoidance"),
                       (["--margin", "-1"], "--margin"),
                       (["--sense-radius", "0"], "--sense-radius")):
        r = runner.invoke(app, ["robustness", "swap16", *args, "--out", str(out), "-q"])
        line = r.output.strip()
        assert r.exit_code == 2 and "\n" not in line and word in line, r.output
    r = runner.invoke(app, ["robustness", "--avoidance", "on", "-q"])
    assert r.exit_code == 2 and "--avoidance" in r.output


def test_the_report_reruns_an_avoidance_study_from_its_table(tmp_path: Path) -> None:
    import shlex

    import pandas as pd

    from etnav.report.figures import figures
    from etnav.report.read import read_folder

    out = tmp_path / "o"
    r = CliRunner().invoke(app, ["robustness", "swap16", "--avoidance", "off,on", "--margin",
                                 "0.05", "--reps", "1", "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    figs = [g for g in figures(read_folder(out)) if "against" in g[0].lower()]
    assert [g[0].rsplit(" ", 1)[1] for g in figs] == ["avoidance"]
    (out / "swap16_robustness_stages_run.json").unlink()
    words = shlex.split(read_folder(out).reruns[-1][1])
    assert words[words.index("--avoidance") + 1] == "off,on"
    assert words[words.index("--margin") + 1] == "0.05"
    words[words.index("--out") + 1] = str(tmp_path / "fresh")
    r = CliRunner().invoke(app, words[1:])
    assert r.exit_code == 0, r.output
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "fresh" / "swap16_robustness_stages.parquet"),
        pd.read_parquet(out / "swap16_robustness_stages.parquet"))
