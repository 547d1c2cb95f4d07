"""Data out: the inputs of each run in ``to_pandas()``, the trajectory table, a waypoint
away from the origin (``goal=``, ``--goal``), and ``etnav simulate --out/--trajectory``."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import etnav
from etnav.cli import main
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.network import Link, Network
from etnav.fleet.simulate import simulate_fleet
from etnav.stages import Actuator, Sensor

#: The columns of 0.1.1's ``to_pandas()``, in order: kept first.
OLD = ["status", "message", "x0", "y0", "theta0", "T", "s", "m_s", "m_d", "m_h", "updates",
       "tf", "min_iet", "mean_iet", "x", "y", "theta"]


def run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return exc.value.code, out, err


def test_to_pandas_keeps_the_old_columns_and_adds_the_inputs():
    X = np.array([[-2.0, 0.0, 1.0], [-1.0, 1.0, -0.5]])
    res = etnav.simulate(X, gains=etnav.Gains(k1=np.array([2.0, 3.0]), k2=4.0, eta=1.0),
                         trigger=etnav.EventTriggered(alpha=0.5, gamma=2.0, rate_hz=10.0),
                         limits=etnav.Limits(u1max=0.4), eps=0.2, seed=7)
    df = res.to_pandas()
    assert list(df.columns[: len(OLD)]) == OLD
    assert df["controller"].tolist() == ["efimov"] * 2 and df["trigger"].tolist() == ["event"] * 2
    assert df["law_k1"].tolist() == [2.0, 3.0] and df["law_k2"].tolist() == [4.0, 4.0]
    assert df["law_eta"].tolist() == [1.0, 1.0]
    # the event trigger sets the law's weight of V: the law that ran has gamma 2
    assert df["law_gamma"].tolist() == [2.0, 2.0] and df["trigger_gamma"].tolist() == [2.0, 2.0]
    assert df["trigger_alpha"].tolist() == [0.5, 0.5]
    assert df["trigger_rate_hz"].tolist() == [10.0, 10.0]
    assert df["u1max"].tolist() == [0.4, 0.4] and df["u2max"].tolist() == [1.65, 1.65]
    assert df["eps"].tolist() == [0.2, 0.2] and df["stop"].tolist() == ["crossing"] * 2
    assert df["seed"].tolist() == [7, 7] and df["observer"].tolist() == ["none"] * 2
    assert df["goal_x"].tolist() == [0.0, 0.0]
    np.testing.assert_array_equal(df[["x0", "y0", "theta0"]].to_numpy(), X)


def test_to_pandas_names_another_trigger_and_the_stages():
    res = etnav.simulate([-2.0, 0.0, 0.5], trigger=etnav.Periodic(rate_hz=4.0),
                         sensor=Sensor(noise_xy=0.01, p_drop=0.1),
                         actuator=Actuator(slip=(0.9, 1.1), delay=0.05),
                         observer="ekf", seed=3)
    row = res.to_pandas().iloc[0]
    assert row["trigger"] == "periodic" and row["trigger_rate_hz"] == 4.0
    assert "trigger_alpha" not in row.index
    assert (row["noise_xy"], row["p_drop"], row["delay"]) == (0.01, 0.1, 0.05)
    assert (row["slip_u1"], row["slip_u2"], row["observer"], row["seed"]) == (0.9, 1.1, "ekf", 3)


def test_goal_translates_in_and_out():
    # values exact in binary, so that x0 + goal - goal is x0 bit for bit
    x0 = np.array([-2.0, 0.5, 1.25])
    goal = np.array([5.0, -3.0])
    ref = etnav.simulate(x0, record=True)
    got = etnav.simulate(x0 + np.append(goal, 0.0), goal=goal, record=True)
    for f in ("T", "s", "m_s", "m_d", "m_h", "updates", "tf"):
        np.testing.assert_array_equal(getattr(got, f), getattr(ref, f))
    np.testing.assert_array_equal(got.x0, [x0 + np.append(goal, 0.0)])
    np.testing.assert_allclose(got.final[:, :2], ref.final[:, :2] + goal, rtol=0, atol=1e-12)
    assert got.final[0, 2] == ref.final[0, 2]  # the heading is unchanged
    tr, tg = ref.trajectory(), got.trajectory()
    np.testing.assert_allclose(tg.X[:, :2], tr.X[:, :2] + goal, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tg.X[:, 2], tr.X[:, 2])
    df = got.to_pandas()
    assert (df["goal_x"][0], df["goal_y"][0]) == (5.0, -3.0)
    # the end is on the eps circle around the goal (world frame)
    assert math.hypot(*(got.final[0, :2] - goal)) == pytest.approx(0.1, abs=1e-9)


def test_goal_per_run_and_bad_goal():
    X = np.array([[1.0, 1.0, 0.0], [-4.0, 2.0, 0.0]])
    g = np.array([[3.0, 1.0], [-2.0, 2.0]])
    res = etnav.simulate(X, goal=g)
    np.testing.assert_allclose(np.hypot(*(res.final[:, :2] - g).T), 0.1, atol=1e-9)
    with pytest.raises(ValidationError, match="goal"):
        etnav.simulate(X, goal=[1.0, 2.0, 3.0])
    with pytest.raises(ValidationError, match="goal"):
        etnav.simulate(X, goal=[np.nan, 0.0])


def test_trajectory_table_is_the_ticks_and_dense():
    tr = etnav.simulate([-1.5, 0.5, 2.0], record=True).trajectory()
    df = tr.to_pandas(dt=0.05)
    tick, dense = df[df["kind"] == "tick"], df[df["kind"] == "dense"]
    np.testing.assert_array_equal(tick["t"], tr.t)
    np.testing.assert_array_equal(tick[["x", "y", "theta"]].to_numpy(), tr.X)
    np.testing.assert_array_equal(tick[["u1", "u2"]].to_numpy()[:-1], tr.U)
    assert tick["sent"].to_numpy()[:-1].tolist() == tr.sent.tolist()
    td, Xd = tr.dense(0.05)
    np.testing.assert_array_equal(dense["t"], td)
    np.testing.assert_array_equal(dense[["x", "y", "theta"]].to_numpy(), Xd)
    # the control of a dense row is the one held over its sample
    k = 3
    inside = (td >= tr.t[k]) & (td < tr.t[k + 1])
    assert inside.any()
    np.testing.assert_array_equal(dense[["u1", "u2"]].to_numpy()[inside],
                                  np.broadcast_to(tr.U[k], (inside.sum(), 2)))


@pytest.mark.filterwarnings("ignore::etnav.GainBoundWarning")  # k1 = 3 with the default eta
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_cli_cases_out_equals_python_api(tmp_path, capsys, suffix):
    cases = tmp_path / "cases.csv"
    cases.write_text("distance,heading,trigger,alpha,goal_x,goal_y\n2,90,event,0.5,1,2\n"
                     "3,45,periodic,,,\n-1,0,event,,,\n")
    out = tmp_path / f"rows{suffix}"
    code, _, err = run(["simulate", "--cases", str(cases), "--out", str(out), "--k1", "3"],
                       capsys)
    assert code == 1, err  # row 3 is invalid; the table is written anyway
    df = pd.read_csv(out) if suffix == ".csv" else pd.read_parquet(out)
    assert df["row"].tolist() == [1, 2, 3]
    assert df["status"].tolist() == ["converged", "converged", "invalid_input"]
    goal = np.array([1.0, 2.0])
    ref1 = etnav.simulate(etnav.initial_pose(2.0, math.pi / 2) + np.append(goal, 0.0), goal=goal,
                          gains=etnav.Gains(k1=3.0),
                          trigger=etnav.EventTriggered(alpha=0.5)).to_pandas()
    ref2 = etnav.simulate(etnav.initial_pose(3.0, math.radians(45)), gains=etnav.Gains(k1=3.0),
                          trigger=etnav.Periodic()).to_pandas()
    for i, ref in enumerate((ref1, ref2)):
        for c in ("T", "s", "m_d", "updates", "x", "y", "theta", "x0", "y0", "law_k1",
                  "trigger", "goal_x", "goal_y"):
            assert df[c][i] == ref[c][0], c
    assert math.isnan(df["T"][2]) and "row 3" in df["message"][2]


def test_cli_out_bad_suffix_is_an_error_before_any_run(tmp_path, capsys):
    code, out, err = run(["simulate", "--out", str(tmp_path / "rows.xlsx")], capsys)
    assert code == 2 and out == ""
    assert "--out" in err and ".parquet" in err


def test_cli_trajectory_and_goal_equal_python_api(tmp_path, capsys):
    path = tmp_path / "traj.parquet"
    code, _, err = run(["simulate", "--x", "4", "--y", "1", "--theta", "0.5", "--goal", "2",
                        "-1", "--trajectory", str(path), "--json"], capsys)
    assert code == 0, err
    got = pd.read_parquet(path)
    ref = etnav.simulate([4.0, 1.0, 0.5], goal=[2.0, -1.0], record=True).trajectory()
    pd.testing.assert_frame_equal(got, ref.to_pandas(), check_dtype=False)
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--cases", str(path), "--trajectory", str(tmp_path / "t.csv")])
    assert exc.value.code == 2


def test_fleet_to_pandas_carries_the_inputs():
    X0 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    fr = simulate_fleet(X0, [Mission([[2.0, 0.0]]), Mission([[1.0, 2.0], [0.0, 0.0]])],
                        gains=etnav.Gains(k1=2.5), trigger=etnav.EventTriggered(alpha=0.8),
                        network=Network(downlink=Link(loss=0.1)), seed=5)
    df = fr.to_pandas()
    assert df["controller"].tolist() == ["efimov"] * 2
    assert df["trigger"].tolist() == ["event"] * 2
    assert df["law_k1"].tolist() == [2.5, 2.5] and df["trigger_alpha"].tolist() == [0.8, 0.8]
    assert df["network_downlink_loss"].tolist() == [0.1, 0.1]
    assert df["network_uplink_loss"].tolist() == [0.0, 0.0]
    assert df["seed"].tolist() == [5, 5]
    assert df["waypoints"].tolist() == [1, 2]  # an existing column, kept
