"""Separations and clearances of recorded fleet runs (etnav.world.contacts) against a
brute-force loop over every pair and tick."""

from __future__ import annotations

import numpy as np
import pytest

from etnav.fleet.scenario import load_scenario
from etnav.world import contacts, empty_grid, obstacles, rasterize


def _brute(P: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, set[tuple[int, int]]]:
    n, ticks = P.shape[:2]
    gap = np.full(n, np.inf)
    pairs = set()
    for t in range(ticks):
        for i in range(n):
            for j in range(i + 1, n):
                if not (np.isfinite(P[i, t]).all() and np.isfinite(P[j, t]).all()):
                    continue
                g = np.hypot(*(P[i, t, :2] - P[j, t, :2])) - r[i] - r[j]
                gap[i] = min(gap[i], g)
                gap[j] = min(gap[j], g)
                if g < 0:
                    pairs.add((i, j))
    return gap, pairs


def test_against_brute_force_with_mixed_radii_and_gaps_in_the_record() -> None:
    rng = np.random.default_rng(7)
    P = rng.uniform(0, 4, (15, 30, 3))
    P[3, 10:] = np.nan  # a robot without poses after tick 10
    r = rng.uniform(0.1, 0.4, 15)
    got = contacts(P, r)
    gap, pairs = _brute(P, r)
    assert np.allclose(got.min_gap, gap)
    assert {tuple(p) for p in got.pairs.tolist()} == pairs
    assert got.collisions.sum() == 2 * len(pairs)
    assert np.isnan(got.min_clearance).all()  # no map


def test_clearance_on_a_map() -> None:
    g = rasterize(empty_grid((0.0, 0.0, 5.0, 5.0), 0.05),
                  obstacles([{"kind": "box", "min": [2.0, 0.0], "max": [3.0, 5.0]}]))
    P = np.array([[[0.5, 2.5, 0.0], [1.0, 2.5, 0.0]],     # 1 m from the box at closest
                  [[1.9, 1.0, 0.0], [1.8, 1.0, 0.0]]])    # inside 0.25 m of it
    ct = contacts(P, 0.25, g)
    assert ct.obstacle_contacts == 1
    assert 0.75 - 3 * 0.05 <= ct.min_clearance[0] <= 0.75  # a lower bound, within 3 cells
    assert ct.min_clearance[1] < 0


def test_a_recorded_scenario_run_carries_its_contacts() -> None:
    sc = load_scenario("warehouse20")
    r = sc.run(record=True)
    assert r.contacts is not None
    gap, pairs = _brute(r.positions, np.full(len(sc.x0), 0.25))
    assert {tuple(p) for p in r.contacts.pairs.tolist()} == pairs
    s = r.summary()["contacts"]
    assert s["collisions"] == len(pairs) == 0  # it runs with avoidance
    assert s["min_gap_m"] == pytest.approx(np.min(gap), rel=1e-12)
    # the certified bound between ticks: below the gaps at the ticks, by at most u1max h
    lo = r.contacts.min_gap_between
    ok = np.isfinite(lo)
    assert ok.any() and np.all(lo[ok] <= gap[ok] + 1e-12)
    assert np.all(lo[ok] >= gap[ok] - 0.5 * 0.2 - 1e-12)
    # from the distance each robot drove: the bound of contacts() with that step
    again = contacts(r.positions, 0.25, step=r.travelled[:, 1:])
    assert np.array_equal(again.min_gap_between, lo, equal_nan=True)
    assert len(r.contacts.unverified) == 0
    assert s["min_gap_between_m"] == pytest.approx(np.min(lo[ok]), rel=1e-12)
    assert "min_gap" in r.to_pandas().columns
    assert sc.run().contacts is None  # not recorded: nothing to measure


def _fine_walk(rng: np.random.Generator, n: int, ticks: int, sub: int, step: float):
    """Random robots sampled ``sub`` times per tick, moving at most ``step`` per tick."""
    P = np.empty((n, ticks * sub + 1, 3))
    P[:, 0, :2] = rng.uniform(0, 3, (n, 2))
    P[..., 2] = 0.0
    for k in range(1, P.shape[1]):
        a = rng.uniform(0, 2 * np.pi, n)
        P[:, k, :2] = P[:, k - 1, :2] + (step / sub) * np.c_[np.cos(a), np.sin(a)]
    return P


def test_bound_between_ticks_against_finely_sampled_motion() -> None:
    """The certified bound is below every gap of a finely sampled motion that moves at
    most ``step`` between ticks, and every contact that the ticks miss is listed."""
    rng = np.random.default_rng(11)
    step, sub = 0.1, 20
    missed_seen = 0
    for _ in range(6):
        P = _fine_walk(rng, 12, 40, sub, step)
        r = rng.uniform(0.1, 0.3, 12)
        ticks = P[:, ::sub]
        got = contacts(ticks, r, step=step)
        fine_gap, fine_pairs = _brute(P, r)
        _, tick_pairs = _brute(ticks, r)
        assert got.min_gap_between is not None and got.unverified is not None
        ok = np.isfinite(got.min_gap_between)
        assert np.all(got.min_gap_between[ok] <= fine_gap[ok] + 1e-12)
        missed = fine_pairs - tick_pairs  # touched only between ticks
        assert missed <= {tuple(p) for p in got.unverified.tolist()}
        missed_seen += len(missed)
    assert missed_seen > 0  # the instances do exercise contacts between ticks


def test_bound_with_the_distance_each_robot_drove_per_interval() -> None:
    """With the arc length each robot drove over each interval (robots of varying
    speeds, many nearly still) the bound is still below every gap of the finely sampled
    motion, every contact the ticks miss is listed, and it is at least the bound of the
    largest step (tighter)."""
    rng = np.random.default_rng(5)
    sub, n, ticks = 20, 12, 40
    for _ in range(6):
        speed = rng.uniform(0.0, 0.1, (n, ticks)) * (rng.uniform(size=(n, ticks)) < 0.6)
        P = np.zeros((n, ticks * sub + 1, 3))
        P[:, 0, :2] = rng.uniform(0, 3, (n, 2))
        for k in range(1, P.shape[1]):
            a = rng.uniform(0, 2 * np.pi, n)
            d = speed[:, (k - 1) // sub] / sub
            P[:, k, :2] = P[:, k - 1, :2] + d[:, None] * np.c_[np.cos(a), np.sin(a)]
        seg = np.hypot(*np.diff(P[..., :2], axis=1).transpose(2, 0, 1))
        drove = seg.reshape(n, ticks, sub).sum(axis=2)  # (n, intervals)
        r = rng.uniform(0.1, 0.3, n)
        ticks_P = P[:, ::sub]
        got = contacts(ticks_P, r, step=drove)
        coarse = contacts(ticks_P, r, step=0.1)
        fine_gap, fine_pairs = _brute(P, r)
        _, tick_pairs = _brute(ticks_P, r)
        ok = np.isfinite(got.min_gap_between)
        assert np.all(got.min_gap_between[ok] <= fine_gap[ok] + 1e-12)
        assert fine_pairs - tick_pairs <= {tuple(p) for p in got.unverified.tolist()}
        both = ok & np.isfinite(coarse.min_gap_between)
        assert np.all(got.min_gap_between[both] >= coarse.min_gap_between[both] - 1e-12)
        assert {tuple(p) for p in got.unverified.tolist()} <= {
            tuple(p) for p in coarse.unverified.tolist()}


def test_a_recorded_run_records_the_distance_each_robot_drove() -> None:
    """``travelled``: at least the straight distance between the ticks' positions, at
    most ``u1max h`` (the bound of the command), summing to the legs' path lengths."""
    sc = load_scenario("corridor")
    r = sc.run(record=True)
    tr = r.travelled
    assert tr is not None and tr.shape == r.positions.shape[:2]
    assert np.all(tr[:, 0] == 0.0)
    chord = np.hypot(*np.diff(r.positions[..., :2], axis=1).transpose(2, 0, 1))
    assert np.all(tr[:, 1:] >= chord - 1e-9)
    assert np.all(tr[:, 1:] <= r.u1max[:, None] * r.h * (1 + 1e-9))
    legs = np.nansum(r.leg_s, axis=1)
    assert np.allclose(tr.sum(axis=1), legs, rtol=1e-9, atol=1e-9)
    assert (tr[:, 1:] < 0.5 * r.u1max[:, None] * r.h).mean() > 0.05  # robots slow down


def test_bound_between_ticks_is_exact_head_on() -> None:
    """Two robots closing head-on at full speed: the gap falls linearly, and the bound
    equals the gap at the later tick (closed form)."""
    s = 0.1
    k = np.arange(13)
    P = np.zeros((2, 13, 3))
    P[0, :, 0] = s * k
    P[1, :, 0] = 3.0 - s * k
    got = contacts(P, 0.25, step=s)
    g_last = 3.0 - 2 * s * 12 - 0.5  # 0.1 m
    assert np.allclose(got.min_gap_between, g_last) and len(got.unverified) == 0


def test_bad_step_names_the_field() -> None:
    from etnav.errors import ValidationError

    P = np.zeros((2, 3, 3))
    P[1, :, 0] = 1.0
    for bad in (-0.1, float("nan"), float("inf"), np.zeros((2, 3)),
                np.full((2, 2), -1.0)):
        with pytest.raises(ValidationError, match="step"):
            contacts(P, 0.25, step=bad)


def test_the_exported_ticks_reproduce_the_contacts_between_ticks(tmp_path) -> None:
    """``etnav fleet --out``'s ticks table (poses and ``travelled``) gives, read back
    with pandas, the summary's contacts between the ticks."""
    import json

    import pandas as pd
    from typer.testing import CliRunner

    from etnav.cli import app

    res = CliRunner().invoke(app, ["fleet", "warehouse20", "--out", str(tmp_path), "--json",
                                   "--no-compare", "--no-animation", "-q"])
    assert res.exit_code == 0, res.output
    c = json.loads(res.output)["contacts"]
    ticks = pd.read_parquet(tmp_path / "warehouse20_event_ticks.parquet")
    ticks = ticks.sort_values(["robot", "t"])
    n = ticks.robot.nunique()
    P = ticks[["x", "y", "theta"]].to_numpy().reshape(n, -1, 3)
    drove = ticks.travelled.to_numpy().reshape(n, -1)
    got = contacts(P, 0.25, step=drove[:, 1:])
    assert c["unverified_between"] == len(got.unverified) == 0
    assert c["min_gap_between_m"] == pytest.approx(np.nanmin(got.min_gap_between),
                                                   rel=1e-12)
    assert c["min_gap_between_m"] > 0  # certified: no contact between two ticks
    # the bound of the largest step is not conclusive on the same record
    coarse = contacts(P, 0.25, step=0.5 * 0.2)
    assert np.nanmin(coarse.min_gap_between) < c["min_gap_between_m"]
