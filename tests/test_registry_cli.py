"""Issue 9, item 5: one registry for laws and triggers, used alike by Python, the CLI
(``--controller``, ``--param``, ``--trigger``, ``--tparam``, ``--cases`` columns), the
TOML scenarios (``[controller]``, ``[trigger] kind``) and the study's ``run_chunk``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from toy_law import SatP
from toy_trigger import EveryKth
from typer.testing import CliRunner

import etnav
from etnav import registry
from etnav.cli import app, main
from etnav.errors import ConfigError
from etnav.fleet.scenario import load_scenario, parse_scenario
from etnav.laws import Efimov
from etnav.study.chunk import run_chunk
from etnav.study.settings import SweepSettings

X0 = etnav.initial_pose(2.0, math.radians(120))
POSE = ["--distance", "2", "--heading", "120"]


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 0), out, err


def one_line(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.fixture
def no_compute(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail if the command starts computing: the bad option must be reported first."""
    import etnav.cli.simulate

    def boom(*_a: object, **_k: object) -> None:
        raise AssertionError("computed before the bad argument was reported")

    monkeypatch.setattr(etnav.cli.simulate, "simulate", boom)


# --------------------------------------------------------------------------- registry names


def test_parameter_names_of_the_registered_kinds() -> None:
    assert registry.law_parameters("efimov") == ("k1", "k2", "eta", "gamma")
    assert registry.law_parameters("satp") == ("kp", "kh")
    assert registry.trigger_parameters("event") == ("alpha", "gamma", "rate_hz", "tie")
    assert registry.trigger_parameters("periodic") == ("rate_hz",)
    assert registry.trigger_parameters("continuous") == ()
    assert registry.trigger_parameters("every-kth") == ("k", "rate_hz")
    with pytest.raises(etnav.ValidationError, match="efimov"):
        registry.law_parameters("nope")


def test_user_law_and_trigger_by_name_in_simulate() -> None:
    by_obj = etnav.simulate(X0, controller=SatP(kp=1.5, kh=2.0), trigger=EveryKth(k=2.0))
    by_name = etnav.simulate(X0, controller="satp", trigger="every-kth")
    ref = etnav.simulate(X0, controller=SatP(), trigger=EveryKth())
    assert by_name.controller == "satp" and by_name.trigger == "every-kth"
    assert by_name.T[0] == ref.T[0] and by_name.updates[0] == ref.updates[0]
    assert by_obj.T[0] != ref.T[0]  # the parameters matter
    assert etnav.simulate(X0).controller == "efimov"


# --------------------------------------------------------------------------- CLI success


def test_param_and_tparam_equal_the_old_options_and_python(capsys) -> None:
    code, old, err = run(["simulate", *POSE, "--json", "--k1", "5", "--k2", "3", "--eta",
                          "0.85", "--alpha", "0.5"], capsys)
    assert code == 0, err
    code, new, err = run(["simulate", *POSE, "--json", "--controller", "efimov",
                          "--param", "k1=5,k2=3", "--param", "eta=0.85",
                          "--tparam", "alpha=0.5"], capsys)
    assert code == 0, err
    assert json.loads(old) == json.loads(new)
    got = json.loads(new)
    assert got["controller"] == "efimov" and got["trigger"] == "event"
    assert list(got)[:5] == ["converged", "status", "message", "trigger", "controller"]
    ref = etnav.simulate(X0, gains=etnav.Gains(5, 3, 0.85),
                         trigger=etnav.EventTriggered(alpha=0.5))
    assert got["T"] == ref.T[0] and got["updates"] == ref.updates[0]


def test_tparam_rate_hz_and_law_gamma(capsys) -> None:
    code, out, err = run(["simulate", *POSE, "--json", "--trigger", "periodic",
                          "--tparam", "rate_hz=2", "--param", "gamma=3"], capsys)
    assert code == 0, err
    ref = etnav.simulate(X0, controller=Efimov(gamma=3.0), trigger=etnav.Periodic(2.0))
    got = json.loads(out)
    assert got["updates"] == ref.updates[0] and got["T"] == ref.T[0]
    assert got["updates"] < etnav.simulate(X0, trigger=etnav.Periodic()).updates[0]


def test_user_law_and_trigger_from_the_cli_in_process() -> None:
    r = CliRunner().invoke(app, ["simulate", *POSE, "--json", "--controller", "satp",
                                 "--param", "kp=1.5,kh=2", "--trigger", "every-kth",
                                 "--tparam", "k=2", "--rate", "4"])
    assert r.exit_code == 0, r.output
    got = json.loads(r.stdout)
    ref = etnav.simulate(X0, controller=SatP(kp=1.5, kh=2.0),
                         trigger=EveryKth(k=2.0, rate_hz=4.0))
    assert got["controller"] == "satp" and got["trigger"] == "every-kth"
    assert got["T"] == ref.T[0] and got["updates"] == ref.updates[0]
    assert got["warnings"] == []
    table = CliRunner().invoke(app, ["simulate", *POSE, "--controller", "satp"])
    assert table.exit_code == 0 and "controller satp" in table.stdout and "kp = 2" in table.stdout


# --------------------------------------------------------------------------- CLI errors


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--controller", "nope"], ["--controller = 'nope'", "'efimov'", "'satp'"]),
        (["--param", "kx=1"], ["--param kx", "controller 'efimov'", "k1, k2, eta, gamma"]),
        (["--controller", "satp", "--param", "k1=1"], ["--param k1", "'satp'", "kp, kh"]),
        (["--param", "k1"], ["--param = 'k1'", "NAME=VALUE"]),
        (["--param", "k1=x"], ["--param k1 = 'x'", "a number"]),
        (["--param", "k1=1,k1=2"], ["--param", "k1 is given twice"]),
        (["--k1", "2", "--param", "k1=3"], ["--param k1", "one value for k1"]),
        (["--controller", "satp", "--k1", "2"], ["--k1 = 2.0", "--controller efimov",
                                                 "--controller is satp"]),
        (["--controller", "satp", "--strict"], ["--strict", "--controller efimov"]),
        (["--trigger", "nope"], ["--trigger = 'nope'", "'every-kth'"]),
        (["--trigger", "periodic", "--tparam", "alpha=0.5"],
         ["--tparam alpha", "trigger 'periodic'", "rate_hz"]),
        (["--trigger", "continuous", "--tparam", "rate_hz=5"],
         ["--tparam rate_hz", "'continuous'", "it has none"]),
        (["--trigger", "every-kth", "--alpha", "0.5"],
         ["--alpha = 0.5", "--trigger event", "--trigger is every-kth"]),
        (["--alpha", "0.5", "--tparam", "alpha=0.6"], ["--tparam alpha", "one value"]),
        (["--param", "gamma=2"], ["--param gamma", "event trigger", "--gamma"]),
        (["--cases", "x.csv", "--param", "zz=1"], ["--param zz", "efimov: k1, k2, eta",
                                                   "satp: kp, kh"]),
        (["--tparam", "k=2"], ["--tparam k", "trigger 'event'", "alpha, gamma, rate_hz"]),
        (["--tparam", "alpha=2"], ["alpha = 2.0", "(0, 1]"]),
    ],
)
def test_simulate_registry_errors_one_line_exit_2(argv, needles, capsys, no_compute) -> None:
    code, out, err = run(["simulate", *argv], capsys)
    one_line(code, err, *needles)
    assert out == ""


# --------------------------------------------------------------------------- --cases columns


@pytest.mark.filterwarnings("ignore::etnav.errors.GainBoundWarning")
def test_cases_controller_trigger_and_parameter_columns(tmp_path: Path, capsys) -> None:
    f = tmp_path / "runs.csv"
    f.write_text("distance,heading,controller,trigger,k1,kp,k,alpha\n"
                 "2,120,efimov,event,5,,,0.5\n"
                 "2,120,satp,every-kth,,1.5,2,\n"
                 "2,120,satp,event,,,,0.5\n"
                 "2,120,satp,periodic,3,,,\n"      # k1 is not satp's
                 "2,120,efimov,periodic,,,2,\n")   # k is not periodic's nor efimov's
    code, out, err = run(["simulate", "--cases", str(f)], capsys)
    assert code == 1
    rows = [json.loads(line) for line in out.splitlines()]
    ref0 = etnav.simulate(X0, gains=etnav.Gains(k1=5.0), trigger=etnav.EventTriggered(0.5))
    assert rows[0]["controller"] == "efimov" and rows[0]["T"] == ref0.T[0]
    ref1 = etnav.simulate(X0, controller=SatP(kp=1.5), trigger=EveryKth(k=2.0))
    assert rows[1]["controller"] == "satp" and rows[1]["trigger"] == "every-kth"
    assert rows[1]["T"] == ref1.T[0] and rows[1]["updates"] == ref1.updates[0]
    ref2 = etnav.simulate(X0, controller=SatP(), trigger=etnav.EventTriggered(0.5))
    assert rows[2]["T"] == ref2.T[0]
    assert rows[3]["status"] == "invalid_input"
    assert "k1 only with controller efimov" in rows[3]["message"]
    assert "this row's controller is satp" in rows[3]["message"]
    assert rows[4]["status"] == "invalid_input" and "'k'" in rows[4]["message"]
    assert "error: 2 of 5 rows" in err


@pytest.mark.filterwarnings("ignore::etnav.errors.GainBoundWarning")
def test_cases_command_line_param_is_a_default_where_it_applies(tmp_path, capsys) -> None:
    f = tmp_path / "runs.csv"
    f.write_text("distance,heading,controller,kp\n2,120,efimov,\n2,120,satp,\n2,120,satp,1\n")
    code, out, err = run(["simulate", "--cases", str(f), "--param", "kp=1.5,k1=5"], capsys)
    assert code == 0, err
    rows = [json.loads(line) for line in out.splitlines()]
    assert rows[0]["T"] == etnav.simulate(X0, gains=etnav.Gains(k1=5.0)).T[0]
    assert rows[1]["T"] == etnav.simulate(X0, controller=SatP(kp=1.5)).T[0]
    assert rows[2]["T"] == etnav.simulate(X0, controller=SatP(kp=1.0)).T[0]  # row wins


def test_cases_unknown_column_is_still_an_error(tmp_path, capsys) -> None:
    f = tmp_path / "runs.csv"
    f.write_text("distance,heading,colour\n2,90,red\n")
    code, out, err = run(["simulate", "--cases", str(f)], capsys)
    one_line(code, err, "column 'colour'", "controller", "kp", "k")
    assert out == ""


# --------------------------------------------------------------------------- TOML scenarios

TOML = """
name = "two"
seed = 1
{law}
[trigger]
{trig}
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[3.0, 0.0], [3.0, 3.0]]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[2.0, 2.0]]
"""
EVENT = 'kind = "event"\nalpha = 0.5'


def timeless(summary: dict) -> dict:
    """A fleet summary without its wall-clock figures."""
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "realtime_factor")}


def scenario(law: str = "", trig: str = EVENT) -> etnav.fleet.scenario.Scenario:
    return parse_scenario(__import__("tomllib").loads(TOML.format(law=law, trig=trig)),
                          where="two.toml")


def test_controller_table_equals_gains_table() -> None:
    a = scenario('[gains]\nk1 = 3.0\nk2 = 2.0\neta = 0.5')
    b = scenario('[controller]\nkind = "efimov"\nk1 = 3.0\nk2 = 2.0\neta = 0.5')
    assert isinstance(b.controller, Efimov) and b.gains == etnav.Gains(3.0, 2.0, 0.5)
    periodic = scenario('[controller]\ngamma = 2.0', 'kind = "periodic"')  # V's weight kept
    assert periodic.controller.gamma == 2.0 and periodic.trigger == etnav.Periodic()
    ra, rb = timeless(a.run().summary()), timeless(b.run().summary())
    assert ra == rb and ra["completed"] == 2


def test_controller_table_user_law_and_registered_trigger_kind() -> None:
    sc = scenario('[controller]\nkind = "satp"\nkp = [1.5, 2.5]',
                  'kind = "every-kth"\nk = 2.0\nrate_hz = 5.0')
    assert isinstance(sc.controller, SatP) and list(sc.controller.kp) == [1.5, 2.5]
    assert isinstance(sc.trigger, EveryKth) and sc.trigger.k == 2.0
    r = sc.run()
    ref = etnav.simulate_fleet(sc.x0, sc.missions, controller=sc.controller,
                               trigger=sc.trigger, seed=sc.seed)
    assert timeless(r.summary()) == timeless(ref.summary()) and r.completed.all()


@pytest.mark.parametrize(
    ("law", "trig", "needles"),
    [
        ('[gains]\nk1 = 3.0\n[controller]\nkind = "efimov"', EVENT,
         ["gains", "no [gains] table with [controller]"]),
        ('[controller]\nkind = "nope"', EVENT, ["controller.kind", "'efimov'", "'aicardi'",
                                                   "'move-to-point'", "'turn-then-go'", "'satp'"]),
        ('[controller]\nkind = "satp"\nk1 = 2.0', EVENT, ["controller.k1", "one of", "kp"]),
        ('[controller]\nkind = "efimov"\nk1 = -1.0', EVENT, ["controller", "k1 = -1.0"]),
        ('[controller]\nkind = "satp"\nkp = [1.0, 2.0, 3.0]', EVENT,
         ["controller.kp", "2 robots"]),
        ('[controller]\nkind = "efimov"\ngamma = 2.0', EVENT,
         ["controller.gamma", "kind = 'event'", "trigger.gamma"]),
        ("", 'kind = "continuous"', ["trigger.kind", "'periodic' or 'event'"]),
        ("", 'kind = "every-kth"\nalpha = 0.5', ["trigger.alpha", "kind = 'every-kth'",
                                                 "k, rate_hz"]),
    ],
)
def test_bad_controller_and_trigger_tables(law, trig, needles) -> None:
    with pytest.raises(ConfigError) as ei:
        scenario(law, trig)
    msg = str(ei.value)
    assert "two.toml" in msg and "\n" not in msg
    for n in needles:
        assert n in msg, (n, msg)


@pytest.mark.parametrize("name", ["warehouse20", "scale1000"])
def test_shipped_scenarios_build_the_same_objects(name: str) -> None:
    """The shipped files load as before ([gains], [trigger] by kind): same gains and
    trigger objects as the classes give, the efimov law, so the same results."""
    sc = load_scenario(name)
    data = __import__("tomllib").loads(Path(sc.source).read_text())
    t = dict(data["trigger"])
    cls = {"event": etnav.EventTriggered, "periodic": etnav.Periodic}[t.pop("kind")]
    assert sc.controller is None and sc.trigger == cls(**t)
    assert sc.gains == etnav.Gains(**data.get("gains", {}))


def test_fleet_cli_json_names_the_controller(capsys, tmp_path) -> None:
    f = tmp_path / "two.toml"
    # the toy law with the toy trigger: the fleet kernel compiled for them once per process
    f.write_text(TOML.format(law='[controller]\nkind = "satp"', trig='kind = "every-kth"'))
    code, out, err = run(["fleet", str(f), "--json", "--quiet", "--no-compare"], capsys)
    assert code == 0, err
    got = json.loads(out)
    assert got["controller"] == "satp" and got["trigger"] == "every-kth"
    g = tmp_path / "plain.toml"
    g.write_text(TOML.format(law="", trig=EVENT))
    code, out, err = run(["fleet", str(g), "--json", "--quiet", "--no-compare"], capsys)
    assert code == 0, err
    assert json.loads(out)["controller"] == "efimov"


# --------------------------------------------------------------------------- run_chunk

SMALL = SweepSettings(distances=(2.0,), headings_deg=(95.0,), k1=(2.0, 4.0),
                      k2_ratio=(1.0, 2.0), eta_ratio=(1.0, 1.5), alpha=(0.5, 1.0),
                      gamma=(1.0, 10.0))


def test_run_chunk_through_the_registry_gives_the_classes_bits(monkeypatch) -> None:
    gains_df, event_df = run_chunk(SMALL, 0)
    # the same runs built from the classes, as run_chunk did before the registry
    k1, _, _, gains = SMALL.gain_grid()
    n = k1.size
    x0 = etnav.initial_pose(np.full(n, 2.0), np.full(n, np.deg2rad(95.0)))
    per = etnav.simulate(x0, gains=gains, limits=SMALL.limits,
                         trigger=etnav.Periodic(SMALL.rate_hz), eps=SMALL.eps,
                         stop=SMALL.stop)
    for col in ("T", "s", "m_s", "m_d", "m_h", "updates", "tf"):
        np.testing.assert_array_equal(gains_df[col].to_numpy(), getattr(per, col))
    idx = event_df["gain_run"].to_numpy()
    assert idx.size > 0
    g = etnav.Gains(np.asarray(gains.k1)[idx], np.asarray(gains.k2)[idx],
                    np.asarray(gains.eta)[idx])
    et = etnav.simulate(x0[idx], gains=g, limits=SMALL.limits,
                        trigger=etnav.EventTriggered(alpha=event_df["alpha"].to_numpy(),
                                                     gamma=event_df["gamma"].to_numpy(),
                                                     rate_hz=SMALL.rate_hz),
                        eps=SMALL.eps, stop=SMALL.stop)
    for col in ("T", "s", "m_h", "updates", "tf"):
        np.testing.assert_array_equal(event_df[col].to_numpy(), getattr(et, col))

    # and it does look the names up: a replaced "periodic" is what runs
    built = []

    def periodic(**kw):
        built.append(kw)
        return etnav.Periodic(**kw)

    monkeypatch.setitem(registry._TRIGGERS, "periodic", periodic)
    again, _ = run_chunk(SMALL, 0)
    assert built == [{"rate_hz": SMALL.rate_hz}]
    pd.testing.assert_frame_equal(again, gains_df, check_exact=True)
