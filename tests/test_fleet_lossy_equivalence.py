"""Issue 9: on the shipped lossy scenarios the counter-based draws change a run's bits, so
the fleet must instead be statistically 0.1.1's: over the same number of network seeds
every mission completes, and the mean messages and mean mission times are within
:data:`TOL` of 0.1.1's (references in ``tests/data/v011_lossy.json``, written by
``scripts/golden_v011_lossy.py`` from 0.1.1's source tree: 50 seeds of ``warehouse20``,
20 of ``scale1000``).

Per-seed spread in 0.1.1 (standard error of the mean over the seeds): messages 0.15 %
(warehouse20) and 0.02 % (scale1000), mean mission time 0.12 % and 0.02 %; a 2 %
tolerance is more than ten standard errors of the difference of two such means, and
still far below what a wrong loss, jitter or burst rate moves (``docs/fleet.md``).
The loss counts, which depend on the draws most directly, are held to 6 %: their
standard error is up to 1.2 % (warehouse20).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

# pinned statistics of the lossy scenarios
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


ROOT = Path(__file__).resolve().parents[1]
REF = json.loads((ROOT / "tests" / "data" / "v011_lossy.json").read_text())

#: Largest relative difference of the means over the seeds, per summary field.
TOL = {"messages": 0.02, "mean_mission_s": 0.02, "updates": 0.03, "keepalives": 0.03,
       "lost_commands": 0.06, "lost_reports": 0.06, "watchdog_stops": 0.06}


def _load_golden() -> Any:
    path = ROOT / "scripts" / "golden_v011_lossy.py"
    spec = importlib.util.spec_from_file_location("golden_v011_lossy", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GOLDEN = _load_golden()


def test_references_come_from_0_1_1_with_the_stated_seeds() -> None:
    assert REF["etnav_version"] == "0.1.1"
    for name, (first, count) in GOLDEN.SEEDS.items():
        assert [r["seed"] for r in REF["scenarios"][name]] == list(range(first, first + count))
    assert GOLDEN.SEEDS["warehouse20"][1] >= 50 and GOLDEN.SEEDS["scale1000"][1] >= 20


@pytest.mark.parametrize("name", sorted(GOLDEN.SEEDS))
def test_lossy_scenario_means_match_0_1_1(name: str) -> None:
    ref = REF["scenarios"][name]
    got = GOLDEN.seed_figures(name, *GOLDEN.SEEDS[name])
    # every mission of every seed completes, as in 0.1.1
    assert all(r["completed"] == r["robots"] for r in ref)
    assert all(r["completed"] == r["robots"] and r["time_limit"] == 0 for r in got)
    # the draws did change (else this test would prove nothing)
    assert [r["messages"] for r in got] != [r["messages"] for r in ref]
    for field, tol in TOL.items():
        a = np.mean([r[field] for r in got])
        b = np.mean([r[field] for r in ref])
        assert abs(a / b - 1.0) < tol, (field, a, b)
