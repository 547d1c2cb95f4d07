"""Write the regression references of ``tests/test_v011_equivalence.py`` from an etnav
source tree (run it with 0.1.1's: ``git worktree add --detach /tmp/v011 4ce64c6`` then
``PYTHONPATH=/tmp/v011/src python scripts/golden_v011.py > tests/data/v011.json``).

It records, with the version that produced them: the summaries of both shipped fleet
scenarios on a perfect network (event trigger and periodic), less the wall-clock
``realtime_factor``; and a SHA-256 digest of the values of the reproduction's Parquet
tables (``runs``, ``event_runs``, ``best``) and of ``table1.csv``, as
:func:`table_digest` computes it.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

#: Wall-clock figures that differ from run to run.
UNTIMED = ("realtime_factor", "wall_time_s")



def _scenario(name: str) -> object:
    """The scenario ``name`` as 0.1.1 shipped it: since 0.2 ``warehouse20`` has shelves,
    and its open-floor version is ``warehouse20_open``."""
    import etnav

    try:
        from etnav.fleet.scenario import builtin_scenarios
    except ImportError:  # 0.1.1 itself
        return etnav.load_scenario(name)
    return etnav.load_scenario(f"{name}_open" if f"{name}_open" in builtin_scenarios()
                               else name)

def table_digest(df: pd.DataFrame) -> str:
    """SHA-256 of a table's column names and values (floats by their bits, categories and
    strings by their text), independent of the categories' order and of pandas' dtypes."""
    h = hashlib.sha256()
    for name in df.columns:
        col = df[name]
        h.update(str(name).encode())
        if col.dtype.kind in "fiub":
            h.update(np.ascontiguousarray(col.to_numpy(np.float64)).tobytes())
        else:
            h.update("\x00".join(col.astype(str)).encode())
    return h.hexdigest()


def fleet_summaries() -> dict[str, Any]:
    import etnav

    out: dict[str, Any] = {}
    for name in ("warehouse20", "scale1000"):
        sc: Any = _scenario(name)
        for kind in ("event", "periodic"):
            trig = sc.trigger if kind == "event" else etnav.Periodic(rate_hz=sc.trigger.rate_hz)
            s = sc.run(trigger=trig, network=etnav.Network()).summary()
            out[f"{name}/{kind}"] = {k: v for k, v in s.items() if k not in UNTIMED}
    return out


def _paper_columns(csv: bytes) -> bytes:
    """``table1.csv`` as 0.1.1 wrote it: the paper's columns. Since 0.2.0 one more
    column (``avg_tf_hold_hz``, the TF under ``tie="hold"``) ends each line; it is cut
    here (no field of the table holds a comma), 0.1.1's own bytes pass unchanged."""
    lines = csv.split(b"\n")
    if not lines[0].endswith(b",avg_tf_hold_hz"):
        return csv
    return b"\n".join(ln.rsplit(b",", 1)[0] if ln else ln for ln in lines)


def reproduce_digests() -> dict[str, str]:
    import etnav

    with tempfile.TemporaryDirectory() as d:
        etnav.reproduce(d)
        out = {f: table_digest(pd.read_parquet(Path(d) / f"{f}.parquet"))
               for f in ("runs", "event_runs", "best")}
        out["table1.csv"] = hashlib.sha256(_paper_columns(
            (Path(d) / "table1.csv").read_bytes())).hexdigest()
    return out


def main() -> None:
    import etnav

    json.dump({"etnav_version": etnav.__version__, "fleet": fleet_summaries(),
               "reproduce": reproduce_digests()}, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
