"""docs/robustness.md quotes scripts/robustness_stages.py: its table equals the one built
from docs/robustness_stages.json, and the JSON's cells equal a fresh run of a study."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "robustness_stages", ROOT / "scripts" / "robustness_stages.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_page_table_is_the_json_table():
    mod = _script()
    data = json.loads((ROOT / "docs" / "robustness_stages.json").read_text())
    page = (ROOT / "docs" / "robustness.md").read_text().splitlines()
    rows = mod.markdown_table(data)
    start = page.index(rows[0])
    assert page[start:start + len(rows)] == rows
    assert len(rows) == 2 + 3 * len(mod.LEVELS)


def test_json_cells_equal_a_fresh_run_of_the_dropout_study():
    from etnav.study.stages_sweep import StageSweepSettings, stage_sweep

    mod = _script()
    data = json.loads((ROOT / "docs" / "robustness_stages.json").read_text())
    st = data["studies"]["p_drop"]
    settings = StageSweepSettings(methods=mod.METHODS, reps=10, seed=0,
                                  headings_deg=(15.0, 55.0, 95.0, 135.0, 175.0),
                                  p_drop=mod.LEVELS["p_drop"])
    assert settings.to_dict() == st["settings"]
    df = stage_sweep(settings)
    fresh = {(r["method"], r["p_drop"], r["distance"]): r for r in df.to_dict("records")}
    assert len(fresh) == len(st["cells"]) == 54
    for cell in st["cells"]:
        r = fresh[(cell["method"], cell["p_drop"], cell["distance"])]
        for k in ("converged", "T", "m_d", "messages_per_s"):
            v = r[k]
            assert (cell[k] is None and not math.isfinite(v)) or cell[k] == round(v, 6), k
    # the findings are derived from the cells: the page's claims about them
    find = mod.findings(df, "p_drop")
    assert find == st["findings"]
    for d in ("0.5", "2", "5"):
        ekf = find[d]["efimov/event/ekf"]["levels"]
        assert len({v["messages_per_s"] for v in ekf.values()}) == 1  # dropouts cost nothing
