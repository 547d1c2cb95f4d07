"""Produce the real outputs ``docs/compare.md`` shows: run ``etnav compare --fleet
clutter`` on the default grids (every law and trigger registered now), copy its figures
to ``docs/img/compare_pareto.png`` and ``docs/img/compare_trajectories.png``, and replace
the text between ``<!--compare:summary-->`` and ``<!--/compare:summary-->`` in
``docs/compare.md`` with the run's ``summary.md`` (its title dropped) up to its fleet
section, and the block ``<!--compare:fleet-->`` with that section.

    python scripts/compare_docs.py                  # a temporary folder
    python scripts/compare_docs.py --out results    # keep the folder (resumable)
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "compare.md"
BLOCK = re.compile(r"(<!--compare:summary-->\n).*?(<!--/compare:summary-->)", re.S)
FLEET = re.compile(r"(<!--compare:fleet-->\n).*?(<!--/compare:fleet-->)", re.S)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="output folder of the run (default: a temporary one)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    from etnav.study.compare import compare
    from etnav.study.compare_fleet import FleetCompare
    from etnav.study.compare_settings import CompareSettings

    with tempfile.TemporaryDirectory(prefix="etnav-compare-docs-") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        rep = compare(out, CompareSettings(fleet=FleetCompare("clutter")),
                      notify=lambda m: print(m, file=sys.stderr))
        for name in ("pareto", "trajectories"):
            shutil.copyfile(out / f"{name}.png", ROOT / "docs" / "img" / f"compare_{name}.png")
        summary = (out / "summary.md").read_text(encoding="utf-8")
    summary, fleet = summary.split("\n## Fleet: ", 1)
    body = summary.split("\n", 2)[2].replace("\n## ", "\n### ")  # under the page's headings
    fleet = fleet.split("\n", 2)[2]  # the section's heading is the page's
    text = PAGE.read_text(encoding="utf-8")
    for block, name in ((BLOCK, "summary"), (FLEET, "fleet")):
        if not block.search(text):
            raise SystemExit(f"{PAGE}: no <!--compare:{name}--> block")
    text = BLOCK.sub(lambda m: m.group(1) + body + m.group(2), text)
    PAGE.write_text(FLEET.sub(lambda m: m.group(1) + fleet + m.group(2), text),
                    encoding="utf-8")
    print(f"{len(rep.stats['pairs'])} pairs in {rep.stats['total_s']:.1f} s; "
          f"updated {PAGE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
