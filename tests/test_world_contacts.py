"""Separations and clearances of recorded fleet runs (etnav.world.contacts) against a
brute-force loop over every pair and tick."""

from __future__ import annotations

import numpy as np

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
    assert s["collisions"] == len(pairs) and s["min_gap_m"] == np.min(gap)
    assert "min_gap" in r.to_pandas().columns
    assert sc.run().contacts is None  # not recorded: nothing to measure
