"""``etnav simulate`` with the stage options (issue 11) and the self-triggered rule."""

from __future__ import annotations

import json
import math

import pytest

import etnav
from etnav.cli import main
from etnav.stages import Actuator, Observer, Sensor


def run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def test_stage_options_equal_the_python_api(capsys) -> None:
    code, out, err = run(["simulate", "--distance", "3", "--heading", "120", "--json",
                          "--noise-xy", "0.04", "--noise-theta", "0.02", "--p-drop", "0.1",
                          "--delay", "0.3", "--disturbance", "0.05,0.1", "--slip", "0.9",
                          "--observer", "ekf", "--seed", "7"], capsys)
    assert code == 0, err
    got = json.loads(out)
    ref = etnav.simulate(etnav.initial_pose(3.0, math.radians(120)), seed=7,
                         sensor=Sensor(noise_xy=0.04, noise_theta=0.02, p_drop=0.1),
                         actuator=Actuator(delay=0.3, disturbance=(0.05, 0.1), slip=0.9),
                         observer=Observer("ekf"))
    assert got["T"] == ref.T[0] and got["updates"] == ref.updates[0]
    assert got["reports"] == ref.reports[0] == ref.n_ticks[0]
    assert got["stages"]["observer"] == "ekf" and got["stages"]["actuator"]["slip"] == [0.9, 0.9]
    assert ref.u_applied_max is not None and got["u1_applied_max"] == ref.u_applied_max[0, 0]


def test_self_trigger_reports_one_state_per_command(capsys) -> None:
    code, out, err = run(["simulate", "--trigger", "self", "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)
    ev = etnav.simulate(etnav.initial_pose(2.0, math.radians(90)))
    assert got["trigger"] == "self" and got["updates"] == ev.updates[0]
    assert got["reports"] == got["updates"] < ev.n_ticks[0]


def test_stage_columns_in_a_cases_file(tmp_path, capsys) -> None:
    f = tmp_path / "c.csv"
    f.write_text("distance,heading,noise_xy,observer,slip,seed\n2,90,0.05,ekf,0.9;0.8,4\n"
                 "2,90,-1,,,\n")
    code, out, err = run(["simulate", "--cases", str(f)], capsys)
    rows = [json.loads(line) for line in out.splitlines()]
    assert code == 1 and "1 of 2 rows" in err
    ref = etnav.simulate(etnav.initial_pose(2.0, math.radians(90)), seed=4, observer="ekf",
                         sensor=Sensor(noise_xy=0.05), actuator=Actuator(slip=(0.9, 0.8)))
    assert rows[0]["T"] == ref.T[0]
    assert rows[1]["status"] == "invalid_input" and "noise_xy = -1.0" in rows[1]["message"]


@pytest.mark.parametrize("argv, text", [
    (["--noise-xy", "-1"], "--noise-xy = -1.0"),
    (["--noise-theta", "nan"], "--noise-theta = nan"),
    (["--p-drop", "1"], "--p-drop = 1.0"),
    (["--delay", "-0.1"], "--delay = -0.1"),
    (["--disturbance", "0.1,x"], "--disturbance = '0.1,x'"),
    (["--disturbance", "1,2,3"], "--disturbance = '1,2,3'"),
    (["--slip", "0"], "--slip[0] = 0.0"),
    (["--observer", "kalman"], "'predictor'"),
    (["--seed", "-3"], "--seed = -3"),
    (["--trigger", "continuous", "--noise-xy", "0.1"], "sampled trigger"),
])
def test_bad_stage_options_name_the_option_value_and_range(argv, text, capsys) -> None:
    code, _out, err = run(["simulate", *argv], capsys)
    assert code == 2 and text in err and "Traceback" not in err
