"""Issue 8, items 2-4, engine side: each defect found when 0.1.1 was tried as a new user
would, with a test that fails on 0.1.1.

* the default time limit: converging runs finish, stalls stop early with a cause;
* tick counts and rates that 0.1.1 ran wrongly (``T`` a tick past ``t_max``, a tick
  count that overflowed), ``wrap`` of huge angles, metrics of runs within one sample;
* API checks: ``Gains.from_ratios``, ``GainBoundWarning`` from ``simulate``,
  ``initial_pose``, per-run parameter lengths, one-line messages;
* long batches in parts: the same bits, and Ctrl-C stops them quickly.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import etnav
from etnav.engine import arcs, kernel
from etnav.errors import GainBoundWarning, ValidationError
from etnav.laws import efimov_math as control
from etnav.model.unicycle import wrap_angle
from etnav.results import likely_cause
from etnav.simulate import (
    MAX_TICKS,
    Status,
    default_t_cap,
    default_t_max,
    initial_pose,
    simulate,
    stall_window,
)

SAMPLED = sys.modules["etnav._sampled"]  # where the batch is cut into parts
SRC = Path(__file__).resolve().parents[1] / "src"

FIELDS = ("status", "T", "s", "m_s", "m_d", "m_h", "updates", "tf", "min_iet", "mean_iet",
          "final", "n_ticks")


def _same_bits(a: etnav.SimulationResult, b: etnav.SimulationResult) -> None:
    for f in FIELDS:
        x, y = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        assert x.dtype == y.dtype and x.shape == y.shape, f
        assert x.tobytes() == y.tobytes(), f
    assert a.messages == b.messages


def _valid_event_runs(n: int, seed: int, dmax: float = 1000.0):
    """Random event-triggered runs to ``dmax`` with gains satisfying (7)-(8) (ratios
    1.01-4 of the bounds), ``alpha`` 0.1-1 and ``gamma`` 0.1-10, at the default 5 Hz."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.2, dmax, n)
    head = rng.uniform(-math.pi, math.pi, n)
    k1 = 10 ** rng.uniform(-1.0, 1.3, n)
    k2 = control.k2_min(k1, 0.5, 1.65) * rng.uniform(1.01, 4.0, n)
    eta = control.eta_min(k1, k2, 0.5, 1.65) * rng.uniform(1.01, 4.0, n)
    trig = etnav.EventTriggered(alpha=rng.uniform(0.1, 1.0, n),
                                gamma=10 ** rng.uniform(-1.0, 1.0, n))
    return initial_pose(d, head), etnav.Gains(k1, k2, eta), trig


# --- item 2: the default time limit -------------------------------------------------


def test_issue_case_converges_under_the_default_limit() -> None:
    """The issue's run: valid gains, converges at about 4.75 r0/u1max, past 0.1.1's
    fixed ``30 + 4 r0 / u1max``."""
    d = 806.7
    gains = etnav.Gains(k1=16.05, k2=16.61, eta=20.74)
    assert gains.check() == []
    with warnings.catch_warnings():
        warnings.simplefilter("error", GainBoundWarning)  # valid gains: no warning
        res = simulate(initial_pose(d, np.deg2rad(28.39)), gains=gains,
                       trigger=etnav.EventTriggered(alpha=0.1, gamma=4.46))
    assert res.status[0] == Status.CONVERGED, res.messages[0]
    assert res.T[0] > default_t_max(d, 0.5)  # 0.1.1 stopped it: time_limit
    assert 4.0 < res.T[0] / (d / 0.5) < 6.0


def test_valid_gain_event_runs_to_1km_all_converge() -> None:
    """300 random valid-gain event-triggered runs to 1 km (alpha 0.1-1) all converge
    under the default limit; some of them take longer than 0.1.1's limit (there they
    ended ``time_limit``), none comes near the cap."""
    X, gains, trig = _valid_event_runs(300, seed=2024)
    res = simulate(X, gains=gains, trigger=trig)
    bad = np.flatnonzero(res.status != Status.CONVERGED)
    assert bad.size == 0, [res.messages[i] for i in bad[:3]]
    r0 = np.hypot(X[:, 0], X[:, 1])
    assert (res.T > default_t_max(r0, 0.5)).sum() >= 5
    assert np.max(res.T / default_t_cap(r0, 0.5, 1.65, gains.k1, 0.1)) < 0.5


def test_stall_rule_stops_early_and_names_the_cause() -> None:
    """At 0.5 Hz these gains overshoot every sample (k1 u1max h = 16): the robot makes
    no progress. The default limit stops it as STALLED after the stall window, long
    before the cap, and says the rate is too low; a given t_max is a hard limit with no
    stall rule."""
    gains = etnav.Gains(k1=16.0, k2=16.6, eta=20.7)
    trig = etnav.EventTriggered(rate_hz=0.5)
    x0 = initial_pose(40.0, 2.0)
    res = simulate(x0, gains=gains, trigger=trig)
    assert res.status[0] == Status.STALLED
    msg = res.messages[0]
    assert msg.startswith("stalled") and "rate_hz = 0.5 Hz is too low" in msg
    assert "\n" not in msg
    win = float(stall_window(16.0, 0.5, 1.65, 2.0))
    cap = float(default_t_cap(40.0, 0.5, 1.65, 16.0, 0.1))
    assert win <= res.T[0] < 0.2 * cap
    assert res.summary()["status"] == "stalled"
    hard = simulate(x0, gains=gains, trigger=trig, t_max=2 * res.T[0])
    assert hard.status[0] == Status.TIME_LIMIT and hard.T[0] == pytest.approx(2 * res.T[0])
    assert "t_max = " in hard.messages[0]


def test_likely_cause_names_gains_before_rate() -> None:
    cause = likely_cause(5.0, 0.5, 0.25, 0.5, 1.65, 0.2, 0.1, "crossing")
    assert cause is not None and "(7) or (8)" in cause
    assert likely_cause(2.0, 1.5, 0.25, 0.5, 1.65, 0.2, 0.1, "crossing") is None
    cause = likely_cause(2.0, 1.5, 0.25, 0.5, 1.65, 0.2, 0.05, "tick")
    assert cause is not None and "stop='tick'" in cause


def test_stall_rule_leaves_converging_runs_bit_identical() -> None:
    """Only the stop rule differs between the default limit and a given one: runs that
    converge under both have the same bits."""
    X, gains, trig = _valid_event_runs(120, seed=7, dmax=60.0)
    a = simulate(X, gains=gains, trigger=trig)
    b = simulate(X, gains=gains, trigger=trig, t_max=1e5)
    assert a.converged.all() and b.converged.all()
    _same_bits(a, b)


def test_status_codes_are_appended_not_renumbered() -> None:
    assert (kernel.CONVERGED, kernel.TIME_LIMIT, kernel.INVALID_INPUT) == (0, 1, 2)
    assert Status.STALLED == kernel.STALLED == 3


# --- item 2: tick counts, rates and T -----------------------------------------------


@pytest.mark.parametrize("t_max", [None, 46.0])
def test_a_rate_slower_than_the_time_limit_is_rejected(t_max) -> None:
    """0.1.1 ran one 1e9 s sample and reported T = 1e9 s with t_max = 46 s."""
    with pytest.raises(ValidationError, match=r"rate_hz = 1e-09 .*rate_hz >= "):
        simulate([-2.0, 0.0, 0.0], trigger=etnav.Periodic(rate_hz=1e-9), t_max=t_max)


def test_time_limit_overshoots_by_less_than_a_sample() -> None:
    """A run ends at the first tick at or after t_max (documented): T < t_max + h."""
    x0 = initial_pose(np.full(3, 20.0), 0.0)
    for t_max, rate in [(1.55, 5.0), (3.0, 0.4), (2.0, 0.5)]:
        res = simulate(x0, trigger=etnav.Periodic(rate_hz=rate), t_max=t_max)
        assert (res.status == Status.TIME_LIMIT).all()
        assert (res.T >= t_max - 1e-12).all() and (res.T < t_max + 1.0 / rate).all()


def test_a_tick_count_beyond_the_engine_is_rejected() -> None:
    """0.1.1 overflowed the tick count for d = 1e30 and reported T = 0 (a distance beyond
    MAX_COORD now; a start beyond MAX_TICKS samples is one at a fast rate)."""
    with pytest.raises(ValidationError, match=r"^distance = 1e\+30 .*MAX_COORD"):
        initial_pose(1e30, 0.0)
    fast = etnav.EventTriggered(rate_hz=1e4)  # 1e9 samples cover 5e4 m
    with pytest.raises(ValidationError, match=r"^x0 distance = 10000000.0 .*at most"):
        simulate(initial_pose(1e7, 0.0), trigger=fast)
    X = initial_pose(np.array([2.0, 1e7]), 0.0)
    with pytest.raises(ValidationError, match=r"x0\[1\] distance"):
        simulate(X, throw=True, trigger=fast)
    res = simulate(X, trigger=fast)  # in a batch: that row is invalid, the others run
    assert res.status.tolist() == [Status.CONVERGED, Status.INVALID_INPUT]
    assert res.messages[1].startswith("invalid input: x0[1] distance = 10000000.0")
    assert np.isnan(res.T[1]) and np.isnan(res.final[1]).all()
    with pytest.raises(ValidationError, match=r"^t_max = 1e\+30 .*t_max <= "):
        simulate([-2.0, 0.0, 0.0], t_max=1e30)
    assert MAX_TICKS * 0.2 < 1e30
    # a tiny u2max makes the default cap huge: capped at MAX_TICKS, not rejected
    with pytest.warns(GainBoundWarning):
        res = simulate([-2.0, 0.0, 0.0], limits=etnav.Limits(0.5, 1e-12),
                       gains=etnav.Gains(k1=1e3, k2=1e16, eta=1e-12))
    assert res.status[0] == Status.CONVERGED


# --- item 2: wrap -----------------------------------------------------------------------


def _wrap_inputs() -> np.ndarray:
    rng = np.random.default_rng(5)
    mags = 10 ** rng.uniform(-6, 300, 20000) * rng.choice([-1.0, 1.0], 20000)
    ordinary = rng.uniform(-20.0, 20.0, 20000)
    special = np.array([1e16, 1e20, -1e20, 1e300, -1.7e308, 2.0**20, -(2.0**20),
                        np.nextafter(2.0**20, 3e6), math.pi, -math.pi, 3 * math.pi,
                        np.nextafter(3 * math.pi, 0.0), np.nextafter(-math.pi, -4.0), 0.0])
    return np.concatenate([special, mags, ordinary])


def test_wrap_lands_in_range_and_kernel_matches_numpy_bit_for_bit() -> None:
    """0.1.1: ``arcs.wrap(1e20)`` = 1.6e20, ``wrap(1e16)`` outside [-pi, pi)."""
    a = _wrap_inputs()
    w = wrap_angle(a)
    k = np.array([arcs.wrap(float(v)) for v in a])
    assert w.tobytes() == k.tobytes()
    assert (w >= -math.pi).all() and (w < math.pi).all()
    assert abs(arcs.wrap(1e20)) < math.pi and abs(arcs.wrap(1e16)) < math.pi
    assert wrap_angle(math.pi) == -math.pi and isinstance(wrap_angle(1.0), np.floating)
    # the engine's per-sample fast path is the same product form on ordinary angles
    small = a[np.abs(a) < 10.0]
    fast = np.array([arcs.wrap_fast(float(v)) for v in small])
    inside = (fast >= -math.pi) & (fast < math.pi)
    assert inside.mean() > 0.999 and fast[inside].tobytes() == w[np.abs(a) < 10.0][inside].tobytes()


def test_wrap_of_huge_angles_is_an_exact_reduction() -> None:
    """Beyond 2**20 the result is ``a - n 2pi`` exactly (``2pi`` the float), for an
    integer ``n``; below, within an ulp of ``|a|`` of that."""
    two_pi = Fraction(2.0 * math.pi)
    for v in _wrap_inputs()[:4000]:
        n = (Fraction(float(v)) - Fraction(arcs.wrap(float(v)))) / two_pi
        if abs(v) > arcs.WRAP_BIG:
            assert n.denominator == 1, v
        else:
            assert abs(n - round(n)) * two_pi <= Fraction(np.spacing(abs(v) + 4.0)), v


# --- item 2: metrics of runs that end within the first sample --------------------------


@pytest.mark.parametrize("heading", [0.0, 0.5, 3.0])
def test_start_just_outside_eps_has_sensible_tf_and_m_d(heading) -> None:
    """0.1.1: a start 1 ulp outside eps gave tf = 9e15 Hz and m_d = 0.645 < 1."""
    for d in (np.nextafter(0.1, 1.0), 0.1 + 1e-12, 0.1 + 1e-6, 0.1 + 1e-3):
        res = simulate(initial_pose(d, heading))
        assert res.status[0] == Status.CONVERGED and res.T[0] < 0.2
        assert res.tf[0] == pytest.approx(5.0)  # one message over one sample period
        assert np.isnan(res.m_d[0]) or res.m_d[0] >= 1.0
        if d - 0.1 >= 1e-6:
            assert 1.0 <= res.m_d[0] < 1.01  # a short arc: close to its chord
    assert np.isnan(simulate(initial_pose(np.nextafter(0.1, 1.0), heading)).m_d[0])


def test_m_d_is_never_below_one_on_straight_runs() -> None:
    res = simulate(initial_pose(np.linspace(0.2, 30.0, 200), 0.0))
    assert res.converged.all() and (res.m_d >= 1.0).all()
    assert res.m_d == pytest.approx(1.0, rel=1e-9)


# --- item 3: API checks -----------------------------------------------------------------


def test_from_ratios_rejects_ratios_below_one() -> None:
    """0.1.1 clamped both ratios to 1 + 1e-9 without a word."""
    with pytest.raises(ValidationError, match=r"k2_ratio = 0\.5 .*\[1, inf\)"):
        etnav.Gains.from_ratios(2, 0.5, 0.3)
    with pytest.raises(ValidationError, match=r"eta_ratio = 0\.3 "):
        etnav.Gains.from_ratios(2, 1.5, 0.3)
    with pytest.raises(ValidationError, match=r"k2_ratio\[1\] = 0\.9"):
        etnav.Gains.from_ratios(np.array([1.0, 2.0]), np.array([1.2, 0.9]), 1.5)
    g = etnav.Gains.from_ratios(2, 1, 1)  # exactly 1: nudged inside the strict bounds
    assert g.check() == []
    assert g.k2 == pytest.approx(float(control.k2_min(2.0)), rel=1e-8)


def test_simulate_warns_when_gains_violate_the_bounds() -> None:
    """0.1.1 ran ``Gains(k1=5)`` (k2 < k2_min) without a word in Python."""
    with pytest.warns(GainBoundWarning, match=r"condition \(8\) violated: k2 = 1\.5 .*; "
                                              r"condition \(7\) violated: eta = 0\.25"):
        simulate(initial_pose(2.0, 0.5), gains=etnav.Gains(k1=5))
    k1 = np.array([1.0, 3.0, 3.5, 1.0])  # (7) fails at 1 and 2, (8) holds
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        simulate(initial_pose(np.full(4, 2.0), 0.5), gains=etnav.Gains(k1=k1))
    gb = [w for w in got if issubclass(w.category, GainBoundWarning)]
    assert len(gb) == 1  # one warning for the batch, not one per run
    assert "in 2 of 4 runs (first at index 1)" in str(gb[0].message)
    assert gb[0].filename == __file__  # points at the caller


def test_gains_checked_by_the_caller_are_not_warned_twice() -> None:
    """The CLI checks (and prints) the bounds itself; simulate then stays quiet."""
    g, lim = etnav.Gains(k1=5), etnav.Limits()
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        assert len(g.check(lim)) == 2  # (8) and (7)
        simulate(initial_pose(2.0, 0.5), gains=g, limits=lim)
        simulate(initial_pose(2.0, 0.5), gains=g)  # equal (default) limits
    assert len([w for w in got if issubclass(w.category, GainBoundWarning)]) == 2
    with pytest.warns(GainBoundWarning):  # other limits: not checked yet
        simulate(initial_pose(2.0, 0.5), gains=g, limits=etnav.Limits(u2max=2.0))


def test_cli_prints_one_gain_warning(capsys) -> None:
    from etnav.cli import main

    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        with pytest.raises(SystemExit) as exc:
            main(["simulate", "--distance", "2", "--k1", "5", "--json"])
    assert exc.value.code == 0
    assert not [w for w in got if issubclass(w.category, GainBoundWarning)]
    out, _ = capsys.readouterr()
    assert out.count("condition (8)") == 1


def test_initial_pose_rejects_what_it_would_get_wrong() -> None:
    """0.1.1: ``initial_pose(-2, 0.1)`` gave heading error -3.04 rad; ``(2, 120)``
    (degrees) passed; ``("abc", 1)`` raised a raw error."""
    with pytest.raises(ValidationError, match=r"^distance = -2\.0 .*>= 0"):
        initial_pose(-2, 0.1)
    with pytest.raises(ValidationError, match=r"heading_error = 120\.0 .*np\.deg2rad"):
        initial_pose(2, 120)
    with pytest.raises(ValidationError, match=r"^distance = 'abc' "):
        initial_pose("abc", 1)
    with pytest.raises(ValidationError, match=r"distance\[1\] = nan"):
        initial_pose([1.0, np.nan], 0.0)
    with pytest.raises(ValidationError, match=r"heading_error\[0, 1\] = -4\.0"):
        initial_pose(2.0, [[0.0, -4.0]])
    with pytest.raises(ValidationError, match=r"heading_error\.shape"):
        initial_pose([1.0, 2.0], [0.0, 1.0, 2.0])
    x0 = initial_pose([0.0, 2.0], [math.pi, -math.pi])  # the closed ends are allowed
    assert x0.shape == (2, 3) and x0[1, 0] == -2.0


# --- item 4: one-line errors instead of raw ones ----------------------------------------


def test_per_run_trigger_parameters_of_the_wrong_length() -> None:
    x0 = initial_pose(np.full(3, 2.0), 0.5)
    with pytest.raises(ValidationError, match=r"EventTriggered: alpha\.shape = \(2,\) .*\(3,\) "
                                              r"for 3 runs \(got 2 values\)"):
        simulate(x0, trigger=etnav.EventTriggered(alpha=[0.5, 1.0]))
    with pytest.raises(ValidationError, match=r"^EventTriggered: alpha = \[\] .*non-empty"):
        etnav.EventTriggered(alpha=[])
    with pytest.raises(ValidationError, match=r"gamma\.shape = \(2,\)"):
        simulate(x0, trigger=etnav.EventTriggered(gamma=[1.0, 2.0]))
    # one value per run, or a single one, still runs
    assert simulate(x0, trigger=etnav.EventTriggered(alpha=[0.5])).converged.all()


def test_empty_batch_and_bad_flags() -> None:
    for rec in (False, True):
        res = simulate(np.zeros((0, 3)), record=rec)
        assert len(res) == 0 and res.T.shape == (0,)
    with pytest.raises(ValidationError, match=r"^record = array\(\[\[1\., 1\.\], \[1\., 1\.\]\]\) "
                                              r"is not allowed; expected True or False$"):
        simulate([-2.0, 0.0, 0.0], record=np.ones((2, 2)))
    with pytest.raises(ValidationError, match=r"^throw = 'yes' "):
        simulate([-2.0, 0.0, 0.0], throw="yes")
    with pytest.raises(ValidationError, match=r"Gains\.check: limits = 'x' .*etnav\.Limits"):
        etnav.Gains().check("x")
    with pytest.raises(ValidationError, match=r"limits = 3"):
        etnav.Gains().k2_min(3)


def test_messages_stay_on_one_line_for_array_values() -> None:
    cases = [
        lambda: simulate(np.ones((40, 3)), record=np.ones((10, 10))),
        lambda: simulate([[1.0, 2.0, 3.0], [1.0, 2.0]]),
        lambda: etnav.Gains(k1=np.r_[np.ones(50), np.nan]),
        lambda: simulate(initial_pose(np.full(5, 2.0), 0.0), eps=np.ones((3, 3))),
        lambda: simulate([-2.0, 0.0, 0.0], trigger=np.eye(4)),
    ]
    for f in cases:
        with pytest.raises(ValidationError) as exc:
            f()
        assert "\n" not in str(exc.value), str(exc.value)
    with pytest.raises(ValidationError, match=r"^Gains: k1\[50\] = nan "):
        cases[2]()
    assert "array of shape (10, 10) [1, 1, 1, ...]" in str(
        ValidationError("record", np.ones((10, 10)), "True or False"))


# --- item 4: long batches in parts --------------------------------------------------------


@pytest.mark.parametrize("record", [False, True])
def test_chunked_batch_equals_one_call_bit_for_bit(monkeypatch, record) -> None:
    rng = np.random.default_rng(3)
    X = initial_pose(rng.uniform(0.05, 30.0, 90), rng.uniform(-3.0, 3.0, 90))
    X[5] = [np.nan, 0.0, 0.0]
    trig = etnav.EventTriggered(alpha=rng.uniform(0.2, 1.0, 90))
    one = simulate(X, trigger=trig, record=record, throw=False)
    monkeypatch.setattr(SAMPLED, "CHUNK_WORK", 500)
    assert len(SAMPLED._chunks(X, np.full(90, 0.5), np.full(90, 1.65), np.full(90, 0.2),
                           np.full(90, 1e4))) > 10
    parts = simulate(X, trigger=trig, record=record, throw=False)
    _same_bits(one, parts)
    if record:
        for i in (0, 17, 89):
            a, b = one.trajectory(i), parts.trajectory(i)
            assert a.X.tobytes() == b.X.tobytes() and a.U.tobytes() == b.U.tobytes()


def test_record_with_a_long_default_limit_runs_twice_to_the_same_bits(monkeypatch) -> None:
    """A record sized for the default cap would be huge: the batch runs once for its
    tick counts, then again with exactly that room."""
    X = initial_pose(np.array([3.0, 8.0, 1.0]), np.array([0.3, -2.0, 1.0]))
    plain = simulate(X)
    monkeypatch.setattr(SAMPLED, "REC_BYTES", 1000)
    rec = simulate(X, record=True)
    _same_bits(plain, rec)
    assert rec._record is not None and rec._record[1].shape[1] == plain.n_ticks.max() + 2
    for i in range(3):
        tr = rec.trajectory(i)
        assert tr.X[-1].tobytes() == rec.final[i].tobytes() and tr.t[-1] == rec.T[i]


def test_ctrl_c_stops_a_long_batch_within_seconds(tmp_path) -> None:
    """0.1.1 ran the whole kernel (95 s for 200,000 runs) before Ctrl-C took effect.
    Here a batch of about 2e8 robot-samples (tens of seconds on two cores) gets a real
    SIGINT once it runs, and must be gone within a few seconds, by KeyboardInterrupt."""
    script = tmp_path / "big.py"
    script.write_text(textwrap.dedent("""
        import numpy as np, etnav
        etnav.simulate(etnav.initial_pose(2.0, 1.0))  # load the compiled engine
        X = etnav.initial_pose(np.full(300_000, 100.0), np.linspace(-3.0, 3.0, 300_000))
        print("start", flush=True)
        etnav.simulate(X)
        print("done", flush=True)
    """))
    env = {"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}
    import os

    env.update({k: v for k, v in os.environ.items() if k.startswith(("NUMBA", "HOME"))})
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "start"
        time.sleep(1.0)
        assert proc.poll() is None  # still running
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        waited = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "KeyboardInterrupt" in err and "done" not in out
    assert waited < 5.0, waited
