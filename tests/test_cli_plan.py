"""``etnav plan``: the waypoints it prints are the planner's, the figure is written, and
bad input is one line with exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from etnav.cli import app
from etnav.world import load_map, plan_path


def _run(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(app, ["plan", *args])
    return res.exit_code, res.output


def test_json_is_the_planners_plan() -> None:
    code, out = _run("warehouse", "--start", "0", "0", "--goal", "17", "10", "--json")
    assert code == 0, out
    got = json.loads(out)
    ref = plan_path(load_map("warehouse"), [0.0, 0.0], [17.0, 10.0])
    assert np.array_equal(np.array(got["waypoints"]), ref.waypoints)
    assert got["length_m"] == ref.length and got["corridor_m"] == 0.2
    assert got["waypoints"][-1] == [17.0, 10.0]


def test_text_output_and_figure(tmp_path: Path) -> None:
    fig = tmp_path / "plan.png"
    code, out = _run("warehouse", "--start", "0", "0", "--goal", "17", "10", "--plot",
                     str(fig), "--radius", "0.3", "--corridor", "0.1")
    assert code == 0, out
    assert "radius 0.3 m, corridor 0.1 m" in out and f"figure written to {fig}" in out
    with Image.open(fig) as im:
        assert im.size[0] > 600 and im.size[1] > 400


@pytest.mark.parametrize("args, words", [
    (["--start", "6", "3", "--goal", "17", "10"], ["start = [6.0, 3.0]", "radius = 0.25"]),
    (["--start", "0", "0", "--goal", "40", "10"], ["goal = [40.0, 10.0]", "on the map"]),
    (["--start", "0", "0", "--goal", "4", "4", "--radius", "0"], ["radius = 0.0"]),
    (["--start", "0", "0", "--goal", "4", "4", "--radius", "nan"], ["radius = nan"]),
    (["--start", "0", "0", "--goal", "4", "4", "--corridor", "-1"], ["corridor = -1"]),
    (["--start", "0", "nan", "--goal", "4", "4"], ["--start"]),
    (["--start", "0", "0", "--goal", "4", "4", "--plot", "x.txt"], ["--plot", ".png"]),
])
def test_bad_input_is_one_line_exit_2(args: list[str], words: list[str]) -> None:
    code, out = _run("warehouse", *args)
    assert code == 2, out
    line = out.strip()
    assert line.startswith("error:") and "\n" not in line, out
    for w in words:
        assert w in line, (w, line)


def test_bad_map_files(tmp_path: Path) -> None:
    code, out = _run(str(tmp_path / "none.yaml"), "--start", "0", "0", "--goal", "1", "1")
    assert code == 2 and "map" in out and "warehouse" in out  # names the built-ins
    (tmp_path / "bad.yaml").write_text("image: m.pgm\nresolution: -0.1\norigin: [0, 0, 0]\n")
    Image.fromarray(np.full((4, 4), 254, np.uint8)).save(tmp_path / "m.pgm")
    code, out = _run(str(tmp_path / "bad.yaml"), "--start", "0", "0", "--goal", "1", "1")
    assert code == 2 and "resolution = -0.1" in out, out
