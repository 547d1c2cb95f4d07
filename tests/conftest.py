"""Test configuration: a deterministic Hypothesis profile and the slow-test sample.

Slow-test policy
----------------
Tests marked ``@pytest.mark.slow`` are exhaustive. By default only a deterministic
quarter of them runs: an item is kept when the SHA-256 of its node id is divisible by 4
(stable across runs, machines and Python hash seeds); the others are reported as
deselected. ``ETNAV_SLOW=1`` runs all of them. Slow tests are parametrized into many
small items so that the sample is a fair cross-section.
"""

from __future__ import annotations

import hashlib
import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "etnav",
    derandomize=True,
    max_examples=150,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "etnav-thorough",
    derandomize=True,
    max_examples=2000,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("ETNAV_HYPOTHESIS_PROFILE", "etnav"))

SLOW_SAMPLE_EVERY = 4


def slow_item_kept(nodeid: str) -> bool:
    """Whether a slow test item belongs to the default deterministic sample."""
    digest = hashlib.sha256(nodeid.encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") % SLOW_SAMPLE_EVERY == 0


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("ETNAV_SLOW", "") == "1":
        return
    kept: list[pytest.Item] = []
    dropped: list[pytest.Item] = []
    for item in items:
        if item.get_closest_marker("slow") is None or slow_item_kept(item.nodeid):
            kept.append(item)
        else:
            dropped.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = kept
