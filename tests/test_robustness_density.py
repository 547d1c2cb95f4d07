"""The fleet robustness study's robot density axis (``fleet_size``): a cell is the
scenario's first n robots, checked against a scenario written out with only those
robots; all the robots is the cell without the axis; bad values are one-line errors."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.errors import ValidationError
from etnav.fleet.scenario import load_scenario, parse_scenario
from etnav.study.fleet_axes import first_robots
from etnav.study.fleet_stages_sweep import FleetSweepSettings, cell_key, fleet_stage_sweep

SWAP16 = Path(__file__).resolve().parents[1] / "src/etnav/fleet/scenarios/swap16.toml"


def _cut(n: int, **top: object) -> object:
    """swap16 as a scenario file with only its first ``n`` robots (and ``top`` keys)."""
    data = tomllib.loads(SWAP16.read_text())
    data["robots"] = data["robots"][:n]
    data.update(top)
    return parse_scenario(data)


@pytest.mark.parametrize(("values", "field"), [
    ([0], "fleet_size[0]"), ([2.5], "fleet_size[0]"), ([True], "fleet_size[0]"),
    ([4, 4], "fleet_size[1]"), ("4", "fleet_size"), ([], "fleet_size")])
def test_bad_sizes_name_the_field(values: object, field: str) -> None:
    with pytest.raises(ValidationError) as e:
        FleetSweepSettings(fleet_size=values)  # type: ignore[arg-type]
    assert e.value.field == field


def test_more_robots_than_the_scenario_has() -> None:
    sc = load_scenario("swap16")
    with pytest.raises(ValidationError, match=r"fleet_size\[1\] = 17.*\[1, 16\]"):
        FleetSweepSettings(fleet_size=(4, 17)).grid(sc)
    with pytest.raises(ValidationError, match="fleet_size"):
        first_robots(sc, 0)


def test_first_robots_is_the_scenario_written_with_them() -> None:
    sc = load_scenario("swap16")
    assert first_robots(sc, 16) is sc
    for n in (1, 5):
        sub, ref = first_robots(sc, n), _cut(n)
        assert sub.n_robots == n and sub.world is not None and ref.world is not None
        np.testing.assert_array_equal(sub.x0, ref.x0)
        np.testing.assert_array_equal(sub.world.footprint, ref.world.footprint)
        a, b = sub.run().summary(), ref.run().summary()
        for k in ("completed", "time_s", "messages", "updates", "robots"):
            assert a[k] == b[k], k


def test_per_robot_parameters_are_cut_too() -> None:
    k1 = [1.0 + 0.1 * i for i in range(16)]
    full = _cut(16, gains={"k1": k1, "k2": 1.5, "eta": 0.25}, t_max=60.0)
    sub = first_robots(full, 3)
    np.testing.assert_array_equal(np.asarray(sub.gains.k1), k1[:3])
    ref = _cut(3, gains={"k1": k1[:3], "k2": 1.5, "eta": 0.25}, t_max=60.0)
    a, b = sub.run().summary(), ref.run().summary()
    assert a["time_s"] == b["time_s"] and a["messages"] == b["messages"]


def test_cells_and_keys(tmp_path: Path) -> None:
    sc = load_scenario("swap16")
    s = FleetSweepSettings(triggers=("scenario",), fleet_size=(4, 16), reps=1)
    df = fleet_stage_sweep(sc, s, out=tmp_path / "rows.jsonl")
    assert df["fleet_size"].tolist() == [4, 16] and df["robots"].tolist() == [4, 16]
    # the cell of 4 robots is a run of the scenario written with them
    ref = _cut(4).run().summary()
    row = df.iloc[0]
    assert row["time_s"] == ref["time_s"] and row["messages"] == ref["messages"]
    # all the robots: the cell (and key) of the study without the axis
    plain = FleetSweepSettings(triggers=("scenario",), reps=1)
    (_, trig, obs, axes), = plain.cells(sc)
    assert df.iloc[1]["key"] == cell_key(sc, plain, trig, obs, axes)
    # the rows are kept: a rerun with another size computes only that one
    rows = [json.loads(x) for x in (tmp_path / "rows.jsonl").read_text().splitlines()]
    assert len(rows) == 2
    df2 = fleet_stage_sweep(sc, s.replace(fleet_size=(4, 8, 16)), out=tmp_path / "rows.jsonl")
    assert df2["robots"].tolist() == [4, 8, 16]
    assert len((tmp_path / "rows.jsonl").read_text().splitlines()) == 3
    assert df2.iloc[0]["time_s"] == row["time_s"]


def test_cli(tmp_path: Path) -> None:
    r = CliRunner().invoke(app, ["robustness", "swap16", "--fleet-size", "2,4", "--reps", "1",
                                 "--out", str(tmp_path / "o"), "-q", "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)
    assert [x["fleet_size"] for x in rows] == [2, 4, 2, 4]  # periodic, then event
    assert (tmp_path / "o" / "swap16_robustness_stages_fleet_size.png").is_file()
    for bad, text in (("0", "--fleet-size = '0' is not allowed; expected an integer >= 1"),
                      ("4,40", "--fleet-size = 40 is not allowed; expected an integer in "
                               "[1, 16]")):
        r = CliRunner().invoke(app, ["robustness", "swap16", "--fleet-size", bad,
                                     "--out", str(tmp_path / "x")])
        assert r.exit_code == 2 and text in r.output, r.output
        assert not (tmp_path / "x").exists()


def test_the_report_draws_the_density_axis_and_reruns_it(tmp_path: Path) -> None:
    import shlex

    import pandas as pd

    from etnav.report.figures import figures
    from etnav.report.read import read_folder

    out = tmp_path / "o"
    r = CliRunner().invoke(app, ["robustness", "swap16", "--fleet-size", "2,4", "--reps", "1",
                                 "--out", str(out), "-q"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    figs = [g for g in figures(read_folder(out)) if "against" in g[0].lower()]
    assert [g[0].rsplit(" ", 1)[1] for g in figs] == ["fleet_size"]
    xs = {tuple(t.x) for t in figs[0][2].data if t.x is not None and len(t.x)}
    assert (2.0, 4.0) in xs
    # without its run file, the folder's command is rebuilt from the table: the same table
    (out / "swap16_robustness_stages_run.json").unlink()
    _, cmd, _ = read_folder(out).reruns[-1]
    words = shlex.split(cmd)
    assert words[words.index("--fleet-size") + 1] == "2,4"
    fresh = tmp_path / "fresh"
    words[words.index("--out") + 1] = str(fresh)
    r = CliRunner().invoke(app, words[1:])
    assert r.exit_code == 0, r.output
    pd.testing.assert_frame_equal(pd.read_parquet(fresh / "swap16_robustness_stages.parquet"),
                                  pd.read_parquet(out / "swap16_robustness_stages.parquet"))
