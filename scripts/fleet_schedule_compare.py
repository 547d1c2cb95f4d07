"""Fixed against scheduled gains on a shipped fleet scenario; prints JSON.

    PYTHONPATH=src python scripts/fleet_schedule_compare.py              # warehouse20
    PYTHONPATH=src python scripts/fleet_schedule_compare.py --seeds 5 --scenario warehouse20

Methods, each on the scenario's own network (seeds ``seed .. seed + n - 1``: the network's
random numbers) and on a perfect network:

* ``fixed``: the scenario's gains and trigger (warehouse20: ``k1, k2, eta = 2, 1.5, 0.25``,
  event trigger ``alpha = 0.9``, ``gamma = 100``);
* ``scheduled_speed``, ``scheduled_distance``: each leg's ``k1, k2, eta`` and the
  trigger's ``alpha``, ``gamma`` from the shipped table of that priority, looked up at the
  leg's first report (``simulate_fleet(schedule=...)``);
* ``scheduled_speed_law``, ``scheduled_distance_law``: the table's ``k1, k2, eta`` with
  the scenario's ``alpha``, ``gamma`` (``schedule_trigger=False``).

Per method and network: missions completed (of robots x seeds), mean mission time over
the completed missions (s), mean messages per run (commands: trigger updates +
keepalives + repairs) and the updates and keepalives in it, and the mean scheduled
``k1`` and ``gamma`` over the legs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

METHODS: dict[str, dict[str, Any]] = {
    "fixed": {},
    "scheduled_speed": {"schedule": "speed"},
    "scheduled_distance": {"schedule": "distance"},
    "scheduled_speed_law": {"schedule": "speed", "schedule_trigger": False},
    "scheduled_distance_law": {"schedule": "distance", "schedule_trigger": False},
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="warehouse20_open")  # docs: no shelves
    ap.add_argument("--seeds", type=int, default=5, help="network seeds per method")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    from etnav.fleet.network import Network
    from etnav.fleet.scenario import load_scenario

    sc = load_scenario(a.scenario)
    seeds = [sc.seed + j for j in range(a.seeds)]
    out: dict[str, Any] = {"scenario": sc.name, "robots": sc.n_robots, "seeds": seeds,
                           "trigger": {"alpha": float(sc.trigger.alpha),  # type: ignore[attr-defined]
                                       "gamma": float(sc.trigger.gamma)},  # type: ignore[attr-defined]
                           "results": {}}
    for net_name, net in (("scenario_network", None), ("perfect_network", Network())):
        res: dict[str, Any] = {}
        for name, kw in METHODS.items():
            runs = [sc.run(network=net, seed=s, **kw) for s in (seeds if net is None
                                                                 else seeds[:1])]
            done = np.concatenate([r.completed for r in runs])
            times = np.concatenate([r.T[r.completed] for r in runs])
            row: dict[str, Any] = {
                "runs": len(runs),
                "completed": int(done.sum()), "missions": int(done.size),
                "mean_mission_s": round(float(np.mean(times)), 3),
                "messages": float(np.mean([r.n_messages.sum() for r in runs])),
                "updates": float(np.mean([r.updates.sum() for r in runs])),
                "keepalives": float(np.mean([r.keepalives.sum() for r in runs])),
            }
            if runs[0].leg_gains is not None:
                g = runs[0].leg_gains
                ok = ~np.isnan(g["k1"])
                row["mean_leg_k1"] = round(float(np.mean(g["k1"][ok])), 3)
                row["mean_leg_gamma"] = round(float(np.mean(g["gamma"][ok])), 3)
            res[name] = row
        out["results"][net_name] = res
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
