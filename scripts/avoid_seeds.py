"""Safety and liveness of the onboard collision avoidance over network seeds: the
numbers of ``docs/world.md``, "Over seeds".

    python scripts/avoid_seeds.py [--seeds 10]      # about 40 s on 2 cores

Each built-in world scenario with avoidance on (the filter's defaults), its own network
and 10 % bursty loss both ways (``Network.lossy(0.1, 0.05)``), seeds 0 .. N-1 (the
network's draws): robots that did not complete (and without the supervisor's
replanning, ``replan_window = 0``), colliding pairs and obstacle contacts (from the
recorded poses at the ticks, ``FleetResult.contacts``), the worst certified gap between
ticks (from the arc each robot drove per interval; "no pair near": no two robots came
close enough to touch between ticks), deadlocks and replans. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from etnav import Network, load_scenario

NAMES = ("swap16", "swap64", "corridor", "clutter", "warehouse20")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    a = ap.parse_args()
    if a.seeds < 1:
        raise SystemExit(f"--seeds must be at least 1, got {a.seeds}")
    print("| scenario | network | robots not completed | without replanning | colliding "
          "pairs | obstacle contacts | smallest gap between ticks (m) | deadlocks | replans |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in NAMES:
        sc = load_scenario(name)
        for label, net in (("its own", None), ("10 % loss", Network.lossy(0.1, 0.05))):
            inc = inc0 = col = obs = dead = rep = 0
            no_replan = dataclasses.replace(sc.avoidance, replan_window=0.0)
            low = np.inf
            for seed in range(a.seeds):
                r = sc.run(avoidance=True, network=net, seed=seed, record=True)
                c = r.contacts
                inc += int((~r.completed).sum())
                col += len(c.pairs)
                obs += c.obstacle_contacts
                dead += int(r.avoidance.deadlocks.sum())
                rep += int(r.avoidance.replans.sum())
                r0 = sc.run(avoidance=no_replan, network=net, seed=seed)
                inc0 += int((~r0.completed).sum())
                lo = c.min_gap_between[np.isfinite(c.min_gap_between)]
                low = min(low, float(lo.min()) if lo.size else np.inf)
            print(f"| {name} | {label} | {inc} of {a.seeds * len(sc.x0)} | {inc0} | {col} | "
                  f"{obs} | {f'{low:.3f}' if np.isfinite(low) else 'no pair near'} | "
                  f"{dead} | {rep} |", flush=True)


if __name__ == "__main__":
    main()
