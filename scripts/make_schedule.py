"""Make the default gain schedules shipped with etnav (``src/etnav/data/schedule_*.csv``).

Runs ``etnav reproduce`` at its default settings into ``--out`` (reusing a folder that
already holds them) and writes, for the speed and the distance priorities, the
event-trigger rows of its ``best.csv`` as a :class:`etnav.laws.schedule.GainSchedule`
table: ``k1, k2, eta`` (the periodic sweep's best gains) and ``alpha, gamma`` (the
event-trigger sweep's best pair at those gains) per (distance, heading) condition.

    PYTHONPATH=src python scripts/make_schedule.py --out /tmp/etnav-reproduce
"""

from __future__ import annotations

import argparse
from pathlib import Path

from etnav import SweepSettings, reproduce
from etnav.laws.schedule import PRIORITIES, GainSchedule

DATA = Path(__file__).resolve().parents[1] / "src" / "etnav" / "data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="etnav-reproduce", help="reproduce output folder")
    args = ap.parse_args()
    reproduce(args.out, SweepSettings(), figures=False, notify=print)
    for p in PRIORITIES:
        sched = GainSchedule.from_reproduce(args.out, priority=p, controller="et")
        path = DATA / f"schedule_{p}.csv"
        sched.to_csv(path)
        print(f"wrote {path} ({sched.k1.size} nodes)")


if __name__ == "__main__":
    main()
