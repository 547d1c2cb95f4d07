"""The redesign keeps 0.1.1's results: the reproduction's tables and the fleet on a
perfect network are the same bits as 0.1.1 (references in ``tests/data/v011.json``,
written by ``scripts/golden_v011.py`` from 0.1.1's source tree)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

# digests of 0.1.1's results pinned
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


ROOT = Path(__file__).resolve().parents[1]
REF = json.loads((ROOT / "tests" / "data" / "v011.json").read_text())


def _load_golden() -> Any:
    path = ROOT / "scripts" / "golden_v011.py"
    spec = importlib.util.spec_from_file_location("golden_v011", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GOLDEN = _load_golden()


def test_references_come_from_0_1_1() -> None:
    assert REF["etnav_version"] == "0.1.1"


def test_reproduce_tables_equal_0_1_1() -> None:
    got = GOLDEN.reproduce_digests()
    assert got == REF["reproduce"]


@pytest.mark.parametrize("case", sorted(REF["fleet"]))
def test_perfect_network_fleet_summary_equals_0_1_1(case: str) -> None:
    name, kind = case.split("/")
    import etnav

    sc = GOLDEN._scenario(name)  # warehouse20 as 0.1.1 shipped it (no shelves)
    trig = sc.trigger if kind == "event" else etnav.Periodic(rate_hz=sc.trigger.rate_hz)
    s = sc.run(trigger=trig, network=etnav.Network()).summary()
    got = {k: v for k, v in s.items() if k not in GOLDEN.UNTIMED}
    assert got == REF["fleet"][case]
