"""Larger grid fleets made from the shipped ``scale1000`` scenario, for the benchmarks.

``grid_scenario(rows, cols)`` writes a copy of ``scale1000.toml`` (same loop missions,
trigger and lossy network; robots 4 m apart) with a ``rows x cols`` grid to a temporary
file and returns its path, which :func:`etnav.fleet.scenario.load_scenario` reads. It
finds the TOML inside whichever ``etnav`` is imported, so ``benchmarks/ab.py`` can build
the same 10,000-robot fleet for two versions of the package.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path


def grid_scenario(rows: int, cols: int) -> Path:
    """Path of a ``scale1000`` copy with ``rows x cols`` robots (named ``scaleN``)."""
    import etnav

    if rows < 1 or cols < 1:
        raise ValueError(f"rows and cols must be at least 1, got {rows} and {cols}")
    pkg = Path(etnav.__file__).parent
    src = next(pkg.rglob("scale1000.toml"))
    text = src.read_text()
    n = rows * cols
    for pat, new in ((r"(?m)^rows = \d+$", f"rows = {rows}"),
                     (r"(?m)^cols = \d+$", f"cols = {cols}"),
                     (r'(?m)^name = "scale1000"$', f'name = "scale{n}"')):
        text, count = re.subn(pat, new, text)
        if count != 1:
            raise RuntimeError(f"{src}: expected one line matching {pat!r}")
    out = Path(tempfile.mkdtemp(prefix="etnav-bench-")) / f"scale{n}.toml"
    out.write_text(text)
    return out
