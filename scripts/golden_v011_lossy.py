"""Write the per-seed figures of the shipped lossy fleet scenarios, the reference of
``tests/test_fleet_rng.py``'s statistical equivalence test, from an etnav source tree.

The fleet's random numbers changed from NumPy pre-drawn words to counter-based Philox
draws inside the kernel, so a lossy run is no longer 0.1.1's bit for bit; what must hold
is the same statistics over many seeds. Run it with 0.1.1's tree::

    git worktree add --detach /tmp/v011 4ce64c6
    PYTHONPATH=/tmp/v011/src python scripts/golden_v011_lossy.py > tests/data/v011_lossy.json

Per scenario (its own event trigger and lossy network) and per network seed it records
the summary's counts and times (:data:`FIELDS`); the scenario's own seed still places the
robots (``scale1000``'s headings), only the network's seed changes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from golden_v011 import _scenario  # scripts/ is not a package: the same scenario choice

#: Scenario -> network seeds (first, count): many seeds for the 20-robot scenario, fewer
#: for the 1,000-robot one (its per-seed means already average 1,000 missions).
SEEDS: dict[str, tuple[int, int]] = {"warehouse20": (1, 50), "scale1000": (1, 20)}

#: Summary fields kept per seed.
FIELDS = ("robots", "completed", "time_limit", "mean_mission_s", "time_s", "messages",
          "updates", "keepalives", "repairs", "lost_commands", "lost_reports",
          "watchdog_stops", "dropped")




def seed_figures(name: str, first: int, count: int) -> list[dict[str, Any]]:
    """The summary :data:`FIELDS` of scenario ``name`` for seeds ``first .. first+count-1``."""

    sc: Any = _scenario(name)
    out = []
    for seed in range(first, first + count):
        s = sc.run(seed=seed).summary()
        out.append({"seed": seed, **{k: s[k] for k in FIELDS}})
    return out


def main() -> None:
    import etnav

    data = {"etnav_version": etnav.__version__,
            "scenarios": {name: seed_figures(name, *fc) for name, fc in SEEDS.items()}}
    json.dump(data, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
