"""Sensor, observer and actuator stages (issues 9 and 11) and the counter-based draws."""

from __future__ import annotations

import sys

import numba
import numpy as np
import pytest
import scipy.stats as ss
from hypothesis import given, settings
from hypothesis import strategies as st

from etnav import EventTriggered, Periodic, initial_pose, simulate
from etnav.engine import rng
from etnav.errors import ValidationError
from etnav.stages import Actuator, Observer, Sensor

SIM = sys.modules["etnav.simulate"]
SAMPLED = sys.modules["etnav._sampled"]
#: False-alarm rate of each statistical test below (fixed seeds: the outcome is fixed,
#: this is the chance that a correct engine would have failed it)
ALPHA = 1e-3


def _poses(n: int, seed: int = 0) -> np.ndarray:
    g = np.random.default_rng(seed)
    return initial_pose(g.uniform(0.5, 5.0, n), g.uniform(-3.0, 3.0, n))


def _same(a, b) -> None:
    for f in ("status", "T", "s", "m_h", "updates", "final", "n_ticks"):
        assert np.asarray(getattr(a, f)).tobytes() == np.asarray(getattr(b, f)).tobytes(), f


# ------------------------------------------------------------------ counter-based draws


@settings(max_examples=40, deadline=None)
@given(st.tuples(*[st.integers(0, 2**64 - 1)] * 4), st.integers(0, 2**64 - 1),
       st.integers(0, 2**64 - 1))
def test_philox_blocks_equal_numpys_philox_bit_for_bit(ctr, k0, k1) -> None:
    mine = rng.philox(*(np.uint64(v) for v in ctr), np.uint64(k0), np.uint64(k1))
    # NumPy's Philox increments its 256-bit counter before each block
    c = (sum(v << (64 * j) for j, v in enumerate(ctr)) - 1) % 2**256
    prev = np.array([(c >> (64 * j)) & (2**64 - 1) for j in range(4)], np.uint64)
    ref = np.random.Philox(counter=prev, key=np.array([k0, k1], np.uint64)).random_raw(4)
    assert [int(v) for v in mine] == [int(v) for v in ref]


def test_uniforms_have_their_distribution() -> None:
    # (the normal deviates: tests/test_rng_normal.py)
    w = np.random.Philox(key=7).random_raw(20_000)
    u = np.array([rng.uniform(np.uint64(a)) for a in w])
    assert u.min() > 0.0 and u.max() <= 1.0
    assert ss.kstest(u, "uniform").pvalue > ALPHA


# ------------------------------------------------------------------ identity and seeds


def test_identity_stages_are_the_stage_free_run_bit_for_bit(monkeypatch) -> None:
    X = _poses(60)
    for trig in (EventTriggered(), Periodic()):
        plain = simulate(X, trigger=trig)
        # the default objects are recognised as the identity: the stage-free engine
        _same(plain, simulate(X, trigger=trig, sensor=Sensor(), actuator=Actuator(),
                              observer=Observer("none"), seed=9))
        # and the staged engine with identity stages gives the same bits
        monkeypatch.setattr(SIM, "_stages", lambda *a: (Sensor(), Actuator(), Observer(), 0))
        _same(plain, simulate(X, trigger=trig))
        monkeypatch.undo()


def test_same_seed_same_bits_on_any_thread_count_and_chunking(monkeypatch) -> None:
    X = _poses(40, 1)
    kw = {"sensor": Sensor(noise_xy=0.03, noise_theta=0.02, p_drop=0.1),
          "actuator": Actuator(disturbance=(0.05, 0.1), slip=0.95, delay=0.3),
          "observer": Observer("ekf"), "seed": 11}
    a = simulate(X, **kw)
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        b = simulate(X, **kw)
    finally:
        numba.set_num_threads(old)
    _same(a, b)
    monkeypatch.setattr(SAMPLED, "CHUNK_WORK", 300)
    _same(a, simulate(X, **kw))
    c = simulate(X, **{**kw, "seed": 12})
    assert not np.array_equal(a.T, c.T)


# ------------------------------------------------------------------ sensor


def test_measurement_noise_has_the_configured_mean_and_covariance() -> None:
    sig = np.array([0.05, 0.05, 0.02])
    bias = np.array([0.01, -0.02, 0.005])
    r = simulate(_poses(60, 2), trigger=Periodic(), record=True, seed=4,
                 sensor=Sensor(noise_xy=sig[0], noise_theta=sig[2], bias=tuple(bias)))
    err = []
    for i in range(60):
        tr = r.trajectory(i)
        d = tr.observed - tr.X[:-1]
        d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
        err.append(d)
    e = np.concatenate(err)
    n = len(e)
    assert n > 1000
    # mean: each axis's z-score against N(bias, sigma^2 / n)
    z = (e.mean(0) - bias) / (sig / np.sqrt(n))
    assert (np.abs(z) < ss.norm.isf(ALPHA / 6)).all()
    # variance: (n - 1) s^2 / sigma^2 ~ chi2(n - 1) per axis
    q = (n - 1) * e.var(0, ddof=1) / sig**2
    lo, hi = ss.chi2.ppf([ALPHA / 6, 1 - ALPHA / 6], n - 1)
    assert ((q > lo) & (q < hi)).all()
    # independent axes, and Gaussian
    assert abs(np.corrcoef(e.T)[0, 1]) < 4 / np.sqrt(n)
    for j in range(3):
        assert ss.kstest((e[:, j] - bias[j]) / sig[j], "norm").pvalue > ALPHA


def test_dropouts_happen_at_the_configured_rate_and_hold_the_measurement() -> None:
    p = 0.3
    r = simulate(_poses(20, 3), trigger=Periodic(), record=True, seed=2,
                 sensor=Sensor(noise_xy=0.01, p_drop=p))
    held = total = 0
    for i in range(20):
        o = r.trajectory(i).observed
        same = (o[1:] == o[:-1]).all(axis=1)  # no new measurement: the last one is kept
        held += int(same.sum())
        total += len(same)
    assert ss.binomtest(held, total, p).pvalue > ALPHA


# ------------------------------------------------------------------ actuator and observer


@pytest.mark.parametrize("ticks", [1, 2, 3])
def test_predictor_reproduces_the_undelayed_loop_bit_for_bit(ticks) -> None:
    """A delay of whole samples with the predictor: the robot's state at t + tau is the
    undelayed loop's at t, exactly (same arcs, same inputs)."""
    X = _poses(25, 4)
    trig = EventTriggered(alpha=0.8)
    u = simulate(X, trigger=trig, record=True)
    d = simulate(X, trigger=trig, record=True, actuator=Actuator(delay=ticks * 0.2),
                 observer="predictor")
    assert (d.status == 0).all()
    np.testing.assert_allclose(d.T, u.T + ticks * 0.2, rtol=0, atol=1e-12)
    for i in range(25):
        tu, td = u.trajectory(i), d.trajectory(i)
        k = len(tu.X) - 1
        assert td.X[ticks:ticks + k].tobytes() == tu.X[:k].tobytes()
        # the robot stands still until the first command arrives
        assert (td.X[:ticks + 1] == X[i]).all()


def test_predictor_with_a_delay_inside_a_sample_matches_to_round_off() -> None:
    X = _poses(25, 5)
    trig = EventTriggered(alpha=0.8, tie="hold")
    u = simulate(X, trigger=trig)
    d = simulate(X, trigger=trig, actuator=Actuator(delay=0.33), observer="predictor")
    assert (d.status == 0).all()
    np.testing.assert_allclose(d.T, u.T + 0.33, atol=1e-9)
    np.testing.assert_allclose(d.final, u.final, atol=1e-9)


def test_a_long_delay_needs_the_predictor() -> None:
    X = initial_pose(np.full(12, 3.0), np.linspace(-3.0, 3.0, 12))
    act = Actuator(delay=1.0)
    plain = simulate(X, actuator=act, t_max=300.0)
    pred = simulate(X, actuator=act, observer="predictor", t_max=300.0)
    assert (pred.status == 0).all()
    assert (plain.status != 0).any() or plain.T.mean() > 1.5 * (pred.T.mean() - 1.0)


def test_commanded_velocities_stay_in_bounds_under_every_stage() -> None:
    r = simulate(_poses(30, 6), record=True, seed=3, observer="ekf",
                 sensor=Sensor(noise_xy=0.1, noise_theta=0.1, p_drop=0.2),
                 actuator=Actuator(disturbance=(0.2, 0.5), slip=(1.3, 0.7), delay=0.25))
    for i in range(30):
        U = r.trajectory(i).U
        assert (np.abs(U[:, 0]) <= 0.5).all() and (np.abs(U[:, 1]) <= 1.65).all()
    assert r.u_applied_max is not None
    # the applied ones may exceed the bounds (slip 1.3 and a disturbance): reported
    assert (r.u_applied_max[:, 0] <= 1.3 * 0.5 + 0.2 + 1e-12).all()
    assert r.u_applied_max[:, 0].max() > 0.5


def test_ekf_is_consistent_monte_carlo_nees() -> None:
    """Bar-Shalom's test: at each tick the NEES averaged over M independent runs lies in
    the two-sided 95 % band of chi2(3 M) / M at (about) 95 % of the ticks."""
    M = 100
    X = np.tile(initial_pose(5.0, 1.5), (M, 1))
    r = simulate(X, trigger=Periodic(), record=True, seed=8, observer="ekf",
                 sensor=Sensor(noise_xy=0.05, noise_theta=0.05),
                 actuator=Actuator(disturbance=(0.05, 0.1)))
    K = int(r.n_ticks.min())
    nees = np.empty((M, K))
    for i in range(M):
        tr = r.trajectory(i)
        e = tr.estimate[:K] - tr.X[:K]
        e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
        nees[i] = np.einsum("ki,kij,kj->k", e, np.linalg.inv(tr.covariance[:K]), e)
    avg = nees.mean(0)
    lo, hi = ss.chi2.ppf([0.025, 0.975], 3 * M) / M
    inside = ((avg > lo) & (avg < hi)).mean()
    assert K > 40 and inside >= 0.85
    assert 0.85 < avg.mean() / 3.0 < 1.15


def test_ekf_removes_spurious_events_of_a_noisy_sensor() -> None:
    X = initial_pose(np.full(20, 2.0), np.linspace(-3.0, 3.0, 20))
    sens = Sensor(noise_xy=0.05, noise_theta=0.05)
    clean = simulate(X)
    raw = simulate(X, sensor=sens, seed=1)
    ekf = simulate(X, sensor=sens, observer="ekf", seed=1)
    assert (raw.status == 0).all() and (ekf.status == 0).all()
    assert raw.tf.mean() > clean.tf.mean() and ekf.tf.mean() < raw.tf.mean()


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize("make, field", [
    (lambda: Sensor(noise_xy=-0.1), "noise_xy"),
    (lambda: Sensor(noise_theta=float("nan")), "noise_theta"),
    (lambda: Sensor(p_drop=1.0), "p_drop"),
    (lambda: Sensor(bias=(0.0, 1.0)), "bias"),
    (lambda: Actuator(slip=0.0), "slip[0]"),
    (lambda: Actuator(disturbance=(0.1, -1.0)), "disturbance[1]"),
    (lambda: Actuator(delay=float("inf")), "delay"),
    (lambda: Observer("kalman"), "observer"),
    (lambda: Observer("ekf", q_v=-1.0), "q_v"),
    (lambda: simulate(initial_pose(1.0, 0.0), seed=-1), "seed"),
    (lambda: simulate(initial_pose(1.0, 0.0), seed=1.5), "seed"),
    (lambda: simulate(initial_pose(1.0, 0.0), sensor="noisy"), "sensor"),
    (lambda: simulate(initial_pose(1.0, 0.0), trigger="continuous",
                      sensor=Sensor(noise_xy=0.1)), "trigger"),
])
def test_bad_stage_values_name_the_field(make, field) -> None:
    with pytest.raises(ValidationError) as exc:
        make()
    assert exc.value.field == field


def test_stages_page_quotes_the_script_numbers() -> None:
    """docs/stages.md's table equals docs/stages.json, and the JSON equals a fresh run of
    scripts/stages_doc.py's computation."""
    import importlib.util
    import json
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    data = json.loads((root / "docs" / "stages.json").read_text())
    spec = importlib.util.spec_from_file_location("stages_doc", root / "scripts" / "stages_doc.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    fresh = mod.compute()
    assert fresh == data
    page = (root / "docs" / "stages.md").read_text()
    rows = [r for r in page.splitlines() if r.startswith("| ") and re.search(r"\d\.\d{3}", r)]
    assert len(rows) == len(data)
    for row, (_, v) in zip(rows, data.items(), strict=True):
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        assert [float(c) for c in cells] == [v["T"], v["m_d"], v["messages_per_s"],
                                              v["reports_per_s"]]
