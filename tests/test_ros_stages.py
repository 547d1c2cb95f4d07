"""The live link and a scenario's stage tables (``[sensor]``, ``[actuator]``,
``[observer]``): the live link does not model them, so ``etnav live``, ``etnav supervise``
and ``etnav robot`` refuse a scenario whose table is not the identity, naming the table,
before any process or session starts (a silent ignore would run another experiment than
the file describes). Identity tables still run. Also the robot command's choice of robots
(``--name`` repeated, ``--robots A:B``)."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.errors import ValidationError
from etnav.fleet import load_scenario
from etnav.ros.link import Endpoint
from etnav.ros.scenario import check_live_scenario, robot_lifetimes

runner = CliRunner()

BASE = """
name = "staged"
t_max = 30.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 1.0]]
[[robots]]
pose = [0.0, 3.0, 0.0]
waypoints = [[3.0, 3.0]]
"""

TABLES = {
    "sensor": "[sensor]\nnoise_xy = 0.02\n",
    "actuator": "[actuator]\nslip = [0.9, 1.0]\n",
    "observer": '[observer]\nkind = "ekf"\n',
}


def _write(tmp_path: Path, extra: str, name: str = "s.toml") -> str:
    p = tmp_path / name
    p.write_text(BASE + extra)
    return str(p)


@pytest.mark.parametrize("table", sorted(TABLES))
def test_a_stage_table_is_refused_by_every_live_command(tmp_path: Path, table: str) -> None:
    p = _write(tmp_path, TABLES[table])
    sc = load_scenario(p)
    assert not getattr(sc, table).is_identity  # the file does set the stage
    with pytest.raises(ValidationError, match=rf"\[{table}\].*live link does not model"):
        check_live_scenario(sc, "supervise")
    # port 1: nothing listens there; the refusal comes before any connection is tried
    from etnav.ros.supervisor import run_supervisor

    with pytest.raises(ValidationError, match=rf"supervise: \[{table}\]"):
        run_supervisor(sc, Endpoint(1), wait=0.1)
    for argv in (["supervise", p, "--port", "1", "--timeout", "0.1"],
                 ["robot", "--name", "robot_0", p, "--port", "1",
                  "--timeout", "0.1"],
                 ["robot", "--robots", "0:2", p, "--port", "1",
                  "--timeout", "0.1"],
                 ["live", p, "--timeout", "5"]):
        res = runner.invoke(app, argv)
        assert res.exit_code == 2, (argv, res.output)
        assert f"[{table}]" in res.output and "live link does not model" in res.output


def test_identity_tables_are_accepted(tmp_path: Path) -> None:
    # tables that spell out the identity are the stage-free run: nothing to refuse
    p = _write(tmp_path, "[sensor]\nnoise_xy = 0.0\n[actuator]\nslip = 1.0\n"
                         '[observer]\nkind = "none"\n')
    check_live_scenario(load_scenario(p), "live")


def test_robot_lifetimes() -> None:
    sc = load_scenario("warehouse20")
    life = robot_lifetimes(sc)
    assert life.shape == (20,)
    from etnav.simulate import default_t_max

    i = 7
    ref = 1.5 * float(default_t_max(sc.missions[i].length(sc.x0[i]),
                                    float(sc.limits.u1max))) + 5.0
    assert life[i] == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("argv, what", [
    ([], "--name"),
    (["--name", "robot_0", "--robots", "0:2"], "--name"),
    (["--robots", "1:1"], "--robots"),
    (["--robots", "0:3"], "--robots"),
    (["--robots", "a:b"], "--robots"),
    (["--name", "robot_0", "--name", "robot_9"], "--name = 'robot_9'"),
])
def test_robot_choice_errors(tmp_path: Path, argv: list[str], what: str) -> None:
    p = _write(tmp_path, "")
    res = runner.invoke(app, ["robot", p, "--port", "1", "--timeout", "0.1",
                              *argv])
    assert res.exit_code == 2, res.output
    assert what in res.output
