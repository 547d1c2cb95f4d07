"""Inputs that crashed, hung or succeeded wrongly (issue 24, sections 4 and 5): each is
refused with a message naming the field, or takes its documented default."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import etnav
from etnav import registry
from etnav.cli import main
from etnav.errors import ConfigError, ValidationError
from etnav.fleet import Mission
from etnav.fleet.simulate import MAX_FLEET_SEED
from etnav.laws import TurnThenGo
from etnav.simulate import MAX_TICKS
from etnav.stages import MAX_SEED
from etnav.study.compare_run import plan_compare
from etnav.study.compare_settings import DEFAULT_LAWS, CompareSettings
from etnav.study.settings import SweepSettings
from etnav.triggers.base import MAX_RATE_HZ

#: Two robots, one waypoint each, on a perfect network: a fleet run of a second.
FLEET = """
name = "two"
t_max = 20.0
[trigger]
kind = "periodic"
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]
[[robots]]
pose = [0.0, 1.0, 0.0]
waypoints = [[1.0, 1.0]]
"""


@pytest.fixture
def no_compute(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if ``etnav simulate`` starts a run (the input must be refused first)."""
    import etnav.cli.simulate

    def boom(*_a: object, **_k: object) -> None:
        raise AssertionError("computed before the bad argument was reported")

    monkeypatch.setattr(etnav.cli.simulate, "simulate", boom)


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 0), out, err


def one_line(code: int, err: str, *needles: str) -> str:
    """Exit 2 and one ``error: ...`` line holding every needle."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# --- compare settings: a missing key takes its default -------------------------------


@pytest.mark.parametrize("given", [{"k1": [2.0]}, {"k2_ratio": [1.5]}, {"eta_ratio": [1.0]}])
def test_a_partial_efimov_grid_takes_the_default_grid_of_the_rest(given):
    """0.2: only ``k1`` was ``KeyError: 'k2_ratio'`` (only ``k2_ratio``: ``'k1'``)."""
    s = CompareSettings.from_dict({"laws": {"efimov": dict(given)}})
    full = {k: list(v) for k, v in DEFAULT_LAWS[0].grid}
    explicit = CompareSettings.from_dict({"laws": {"efimov": {**full, **given}}})
    assert s == explicit and s.digest() == explicit.digest()
    assert s.laws[0].params == ("k1", "k2_ratio", "eta_ratio")
    plan = plan_compare(s.replace(triggers=s.triggers[:1]))  # builds every grid point's law
    assert plan.pairs
    # a table with nothing but the kind is the default grid itself
    assert CompareSettings.from_dict({"laws": {"efimov": {}}}).laws == DEFAULT_LAWS[:1]


def test_an_efimov_grid_of_k2_is_refused_not_overwritten():
    with pytest.raises(ConfigError, match=r"\[laws.efimov\].k2 = .*k2_ratio"):
        CompareSettings.from_dict({"laws": {"efimov": {"k1": [2.0], "k2": [1.5]}}})


def test_a_partial_priority_takes_its_default_weights():
    """0.2: ``[priorities.speed] w_s = 0.5`` was ``w_d = None is not allowed``."""
    s = SweepSettings.from_dict({"priorities": {"speed": {"w_s": 0.5}}})
    assert (s.priorities[0].w_s, s.priorities[0].w_d, s.priorities[0].w_h) == (0.5, 0.3, 0.3)
    c = CompareSettings.from_dict({"priorities": {"distance": {"w_h": 0.5},
                                                  "mine": {"w_s": 1.0}}})
    d, mine = c.priorities
    assert (d.w_s, d.w_d, d.w_h, d.w_c) == (0.2, 0.65, 0.5, 0.05)  # compare's w_c default
    assert (mine.w_s, mine.w_d, mine.w_h, mine.w_c) == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match=r"w_s \+ w_d \+ w_h = 0.0 .*missing w_s, w_d, w_h"):
        SweepSettings.from_dict({"priorities": {"mine": {"w_c": 1.0}}})


# --- --bag into a folder that cannot be written -------------------------------------


@pytest.mark.skipif(not __import__("os").path.isdir("/proc/self"), reason="needs Linux /proc")
@pytest.mark.parametrize("cmd", ["simulate", "fleet"])
def test_bag_in_an_unwritable_folder_is_one_line_before_the_run(cmd, tmp_path, capsys,
                                                               monkeypatch):
    """0.2: ``error: PermissionError: ...`` (simulate) and ``--out = None could not be
    written`` (fleet), after the run. /proc refuses new files even to root."""
    import etnav.cli.fleet as fleet_cli
    import etnav.cli.simulate as sim_cli

    def no_run(*a, **k):
        raise AssertionError("ran")

    monkeypatch.setattr(sim_cli, "simulate", no_run)
    monkeypatch.setattr(fleet_cli, "compile_notice", no_run)
    p = tmp_path / "two.toml"
    p.write_text(FLEET)
    argv = ["simulate"] if cmd == "simulate" else ["fleet", str(p), "--quiet", "--no-compare"]
    code, _, err = run([*argv, "--bag", "/proc/etnav-bag"], capsys)
    one_line(code, err, "--bag = '/proc/etnav-bag' could not be written: cannot create a "
             "file in /proc")


@pytest.mark.parametrize("cmd", ["simulate", "fleet"])
def test_a_bag_write_that_fails_names_the_option(cmd, tmp_path, capsys, monkeypatch):
    """The write itself failing (a full disk, a permission taken away during the run)."""
    import etnav.ros.bag as bag

    def denied(path, *a, **k):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(bag, "write_run_bag" if cmd == "simulate" else "write_fleet_bag",
                        denied)
    p = tmp_path / "two.toml"
    p.write_text(FLEET)
    target = str(tmp_path / "bag")
    argv = (["simulate", "--json"] if cmd == "simulate"
            else ["fleet", str(p), "--quiet", "--no-compare", "--json"])
    code, _, err = run([*argv, "--bag", target], capsys)
    line = one_line(code, err, f"--bag = {target!r} could not be written: ",
                    "Permission denied")
    assert "None" not in line and "PermissionError" not in line


# --- rate and samples -----------------------------------------------------------------


def test_the_rate_and_the_samples_of_a_run_are_bounded(capsys, no_compute):
    """0.2: ``--rate 1e9`` ran for minutes."""
    assert MAX_RATE_HZ == 1e4 and MAX_TICKS == 10**9
    etnav.Periodic(rate_hz=MAX_RATE_HZ)  # the bound itself is allowed
    for make in (etnav.Periodic, etnav.EventTriggered, etnav.triggers.Relative,
                 etnav.triggers.Dynamic):
        with pytest.raises(ValidationError, match=r"rate_hz = 10000.1 .*\(0, 10000\]"):
            make(rate_hz=10000.1)
    code, _, err = run(["simulate", "--rate", "1e9"], capsys)
    one_line(code, err, "--rate = 1000000000.0", "(0, 10000]")
    code, _, err = run(["simulate", "--rate", "1e4", "--t-max", "100001"], capsys)
    one_line(code, err, "--t-max = 100001.0", "1e+09 samples", "--t-max <= 100000 s")
    with pytest.raises(ValidationError, match=r"t_max = 100001.0 .*t_max <= 100000 s"):
        etnav.simulate([-2.0, 0.0, 0.0], trigger=etnav.Periodic(rate_hz=1e4), t_max=100001.0)


def test_a_user_trigger_with_a_huge_rate_is_refused_by_simulate():
    @dataclasses.dataclass(frozen=True)
    class Loose(etnav.Periodic):
        def __post_init__(self) -> None:  # no validation of its own
            pass

    with pytest.raises(ValidationError, match=r"Loose: rate_hz = 1000000000.0 .*10000\]"):
        etnav.simulate([-2.0, 0.0, 0.0], trigger=Loose(rate_hz=1e9))


# --- coordinates whose distance float64 cannot resolve --------------------------------


def test_coordinates_beyond_max_coord_are_refused(capsys, no_compute):
    """0.2: ``--goal 1e308 0`` reported ``converged`` with T = 0 (1e308 - 2 == 1e308)."""
    code, _, err = run(["simulate", "--goal", "1e308", "0"], capsys)
    one_line(code, err, "--goal X = 1e+308", "[-1e+08, 1e+08]")
    with pytest.raises(ValidationError, match=r"^goal\[0\] = 1e\+308 .*1e\+08 m"):
        etnav.simulate([-2.0, 0.0, 0.0], goal=[1e308, 0.0])
    with pytest.raises(ValidationError, match=r"^x0 = \[1e\+308, 0.0, 0.0\] .*1e\+08 m"):
        etnav.simulate([1e308, 0.0, 0.0])
    with pytest.raises(ValidationError, match=r"^distance = 100000001.0 .*MAX_COORD"):
        etnav.initial_pose(1e8 + 1, 0.0)
    with pytest.raises(ValidationError, match=r"waypoints\[0, 1\] = -1000000000.0 .*COORD"):
        Mission([[0.0, -1e9]])
    with pytest.raises(ValidationError, match=r"x0\[1\] = \[0.0, 200000000.0, 0.0\] .*MAX_COORD"):
        etnav.simulate_fleet([[0.0, 0.0, 0.0], [0.0, 2e8, 0.0]], Mission([[1.0, 0.0]]))
    res = etnav.simulate([[1e9, 0.0, 0.0], [math.nan, 0.0, 0.0]])  # in a batch: invalid rows
    assert (res.status == etnav.Status.INVALID_INPUT).all()
    assert "positions within +-1e+08 m" in res.messages[0]
    assert "finite values" in res.messages[1]


def test_coordinates_at_max_coord_run():
    """The bound itself: a run around a goal at 1e8 m converges as at the origin."""
    far = etnav.simulate([1e8 - 2.0, 0.0, 0.5], goal=[1e8, 0.0])
    near = etnav.simulate([-2.0, 0.0, 0.5])
    assert far.status[0] == etnav.Status.CONVERGED
    assert far.T[0] == pytest.approx(near.T[0], rel=1e-6)
    assert etnav.initial_pose(1e8, 0.0)[0] == -1e8
    Mission([[1e8, -1e8]])


# --- empty names ------------------------------------------------------------------------


@pytest.mark.parametrize(("option", "choice"), [("--controller", "'efimov'"),
                                                ("--trigger", "'event'"),
                                                ("--observer", "'ekf'"),
                                                ("--stop", "'crossing'")])
def test_an_empty_name_is_refused_with_the_choices(option, choice, capsys, no_compute):
    """0.2: ``--controller ''`` (and the others) silently took the default."""
    code, _, err = run(["simulate", f"{option}="], capsys)
    one_line(code, err, f"{option} = ''", "one of", choice)


# --- complex numbers, registered names and factories ----------------------------------


@pytest.mark.parametrize("call", [
    lambda: etnav.simulate(np.array([-2.0 + 1j, 0.0, 0.0])),
    lambda: etnav.simulate(np.array([-2.0 + 0j, 0.0, 0.0])),
    lambda: etnav.initial_pose(np.array(2.0 + 0j), 0.0),
    lambda: etnav.simulate([-2.0, 0.0, 0.0], goal=np.array([1.0 + 1j, 0.0])),
    lambda: etnav.simulate([-2.0, 0.0, 0.0], eps=np.complex128(0.1)),
    lambda: Mission(np.array([[1.0 + 1j, 0.0]])),
])
def test_a_complex_number_is_refused(call, recwarn):
    """0.2: NumPy's cast dropped the imaginary part (a ComplexWarning at most)."""
    with pytest.raises(ValidationError, match="real, not complex"):
        call()
    assert not [w for w in recwarn if "Complex" in type(w.message).__name__]


@pytest.mark.parametrize("name", ["Bad Name!", "Efimov", "", " efimov", "1law", "a.b"])
def test_a_registered_name_is_a_lower_case_slug(name):
    with pytest.raises(ValidationError, match="lower-case name"):
        registry.register_law(name, etnav.laws.Efimov)
    with pytest.raises(ValidationError, match="lower-case name"):
        registry.register_trigger(name, etnav.Periodic)
    assert name not in registry.laws() and name not in registry.triggers()


def test_every_built_in_name_follows_the_rule():
    for name in [*registry.laws(), *registry.triggers()]:
        assert registry.NAME.fullmatch(name), name


def test_a_factory_that_builds_no_law_or_fails_is_named():
    """0.2: a factory returning 42 passed until simulate; an exception inside one came
    through without the law's name."""
    registry.register_law("returns-42", lambda **params: 42, replace=True)
    registry.register_trigger("returns-law", lambda **params: etnav.laws.Efimov(),
                              replace=True)

    def broken(**params):
        raise RuntimeError("cannot build")

    registry.register_law("broken", broken, replace=True)
    with pytest.raises(ValidationError, match=r"controller 'returns-42' .*returned 42 of type "
                                              r"int"):
        registry.get_law("returns-42")
    with pytest.raises(ValidationError, match=r"controller 'returns-42'"):
        etnav.simulate([-2.0, 0.0, 0.0], controller="returns-42")
    with pytest.raises(ValidationError, match=r"trigger 'returns-law' .*etnav Trigger"):
        registry.get_trigger("returns-law")
    with pytest.raises(ValidationError, match=r"controller 'broken' .*RuntimeError: cannot "
                                              r"build") as exc:
        registry.get_law("broken")
    assert isinstance(exc.value.__cause__, RuntimeError)
    # a bad value or an unknown parameter keeps its own message
    with pytest.raises(ValidationError, match=r"^Gains: k1 = -1"):
        registry.get_law("efimov", k1=-1)
    with pytest.raises(ValidationError, match=r"parameters = \['k9'\]"):
        registry.get_law("efimov", k9=1.0)


# --- seeds: the range of each command -------------------------------------------------


def test_simulate_seed_bounds(capsys):
    """``simulate``'s seed is the stages' (a float64 column): [0, 2**53 - 1]."""
    assert MAX_SEED == 2**53 - 1
    etnav.simulate([-2.0, 0.0, 0.0], seed=MAX_SEED, sensor=etnav.stages.Sensor(noise_xy=0.01))
    with pytest.raises(ValidationError, match=r"seed = 9007199254740992 .*9007199254740991"):
        etnav.simulate([-2.0, 0.0, 0.0], seed=MAX_SEED + 1)
    code, _, err = run(["simulate", "--seed", str(MAX_SEED + 1), "--noise-xy", "0.01"], capsys)
    one_line(code, err, "--seed = 9007199254740992", "9007199254740991")
    code, _out, err = run(["simulate", "--seed", str(MAX_SEED), "--noise-xy", "0.01", "--json"],
                         capsys)
    assert code == 0, err


def test_fleet_seed_bounds(tmp_path, capsys):
    """``fleet``'s seed is the network's Philox key, [0, 2**64 - 1]; with stages the
    stages' [0, 2**53 - 1]: the API and the CLI take the same ranges."""
    assert MAX_FLEET_SEED == 2**64 - 1
    p = tmp_path / "two.toml"
    p.write_text(FLEET)
    base = ["fleet", str(p), "--quiet", "--no-compare", "--json"]
    for seed, staged, ok in [(MAX_FLEET_SEED, False, True), (MAX_FLEET_SEED + 1, False, False),
                             (-1, False, False), (MAX_SEED, True, True),
                             (MAX_SEED + 1, True, False)]:
        argv = [*base, "--seed", str(seed), *(["--noise-xy", "0.01"] if staged else [])]
        code, _, err = run(argv, capsys)
        if ok:
            assert code == 0, err
        else:
            one_line(code, err, f"--seed = {seed}", str(MAX_SEED if staged
                                                          else MAX_FLEET_SEED))
    sc = etnav.load_scenario(str(p))
    with pytest.raises(ValidationError, match=r"^seed = 18446744073709551616 .*2\*\*64 - 1"):
        sc.run(seed=MAX_FLEET_SEED + 1)
    with pytest.raises(ValidationError, match=r"^seed = 9007199254740992 .*2\*\*53 - 1"):
        sc.run(seed=MAX_SEED + 1, sensor=etnav.stages.Sensor(noise_xy=0.01))


# --- a malformed --cases file -----------------------------------------------------------


@pytest.mark.parametrize(("header", "missing"), [("goal_x", "'distance' is missing"),
                                                  ("distance,heading,goal_x", "'goal_y'"),
                                                  ("distance,heading,goal_y", "'goal_x'")])
def test_a_cases_file_missing_columns_is_exit_2_before_any_run(header, missing, tmp_path,
                                                             capsys, no_compute):
    """0.2: a file with ``goal_x`` and no ``goal_y`` exited 1, one failed row each."""
    p = tmp_path / "cases.csv"
    n = header.count(",") + 1
    p.write_text(header + "\n" + ",".join(["1"] * n) + "\n" + ",".join(["2"] * n) + "\n")
    for extra in ([], ["--goal", "3", "3"]):
        code, out, err = run(["simulate", "--cases", str(p), *extra], capsys)
        one_line(code, err, str(p), missing)
        assert out == ""


def test_a_row_goal_overrides_the_command_line_goal(tmp_path, capsys):
    p = tmp_path / "cases.csv"
    p.write_text("distance,heading,goal_x,goal_y\n1,0,1,5\n1,0,,\n")
    code, out, err = run(["simulate", "--cases", str(p), "--goal", "3", "3"], capsys)
    assert code == 0, err
    goals = [__import__("json").loads(line)["goal"] for line in out.splitlines()]
    assert goals == [[1.0, 5.0], [3.0, 3.0]]


# --- the stall message follows what happened --------------------------------------------


def test_a_stall_of_a_trigger_that_never_fires_says_so():
    """0.2: aicardi + relative (1 update, the robot spins in place: the position-only
    rule never fires) said "the sampled control chatters"."""
    res = etnav.simulate(etnav.initial_pose(2.0, math.pi / 2), controller="aicardi",
                         trigger="relative")
    assert res.status[0] == etnav.Status.STALLED and res.updates[0] == 1
    msg = res.messages[0]
    assert "chatters" not in msg
    assert "first command only (1 update in" in msg and "turned in place" in msg
    assert "heading_weight" in msg


def test_a_stall_of_a_trigger_that_rarely_fires_says_so():
    res = etnav.simulate([-4.76717937, 0.0, -0.69583148], trigger="relative")
    assert res.status[0] == etnav.Status.STALLED and 1 < res.updates[0] < res.n_ticks[0] / 100
    msg = res.messages[0]
    assert "chatters" not in msg and "re-sent rarely" in msg and "drove on" in msg


def test_a_real_chatter_still_says_chatter():
    """Turn-then-go with a go band below one turn sample flips its turn every sample (a
    command each tick); with the law's own explanation silenced, the run's record says
    chatter."""
    @dataclasses.dataclass(frozen=True)
    class Quiet(TurnThenGo):
        def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> None:
            return None

    res = etnav.simulate(etnav.initial_pose(2.0, 1.0), controller=Quiet(e_go=1e-3),
                         trigger="periodic")
    assert res.status[0] == etnav.Status.STALLED and res.updates[0] == res.n_ticks[0]
    assert "the sampled control chatters" in res.messages[0]
