"""docs/robustness.md quotes its scripts: the stage-axes table equals the one built from
docs/robustness_stages.json (scripts/robustness_stages.py), the noise and delay tables
equal those built from docs/robustness.json (scripts/robustness_findings.py), whose
findings agree with its cells, and the stage JSON's cells equal a fresh run of a study."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str = "robustness_stages") -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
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


def _page_block(rows: list[str]) -> list[str]:
    """The page's table that starts with ``rows``' header, to its last ``|`` line."""
    page = (ROOT / "docs" / "robustness.md").read_text().splitlines()
    start = page.index(rows[0])
    end = start
    while end < len(page) and page[end].startswith("|"):
        end += 1
    return page[start:end]


def test_page_noise_and_delay_tables_are_the_json_tables():
    mod = _script("robustness_findings")
    data = json.loads((ROOT / "docs" / "robustness.json").read_text())
    noise, delay = mod.noise_table(data), mod.delay_table(data)
    assert _page_block(noise) == noise
    assert _page_block(delay) == delay
    assert len(noise) == 2 + 3 * len(mod.NOISE)  # every distance and noise level
    assert len(delay) == 2 + len(mod.DELAY_METHODS)


def test_findings_json_agrees_with_its_cells():
    """The tables are built from the findings; the findings must say what the cells
    say (checked here by a plain loop over the cells, not the script's pandas code)."""
    mod = _script("robustness_findings")
    data = json.loads((ROOT / "docs" / "robustness.json").read_text())
    studies = data["studies"]
    labels = {0: "efimov/event/none", 1: "efimov/event/ekf",
              2: "efimov/event/none" + mod.HOLD, 3: "efimov/event/ekf" + mod.HOLD,
              4: "efimov/periodic/none"}
    noise_cells = studies["noise"]["cells"]
    # the cells come method by method in the settings' order, 15 (3 x 5) each
    assert len(noise_cells) == 15 * len(labels)
    for i, cell in enumerate(noise_cells):
        f = data["noise_findings"][f"{cell['distance']:g}"][labels[i // 15]]
        got = f[f"{cell['noise_xy']:g}"]
        assert got["messages_per_s"] == cell["messages_per_s"]
        assert got["messages_per_s_ci"] == [cell["messages_per_s_lo"], cell["messages_per_s_hi"]]
        assert got["m_d"] == cell["m_d"]
        assert got["m_d_ci"] == [cell["m_d_lo"], cell["m_d_hi"]]
    for study in ("delay", "delay_noisy"):
        for meth, entry in data[f"{study}_findings"].items():
            for d, v in entry["per_distance"].items():
                cells = sorted((c for c in studies[study]["cells"]
                                if c["method"] == meth and f"{c['distance']:g}" == d),
                               key=lambda c: c["delay"])
                assert len(cells) == len(mod.DELAYS)
                bad = [c["delay"] for c in cells if c["converged"] < mod.THRESHOLD]
                first = bad[0] if bad else None
                assert v["stops_at_s"] == first
                ok = [c["delay"] for c in cells if first is None or c["delay"] < first]
                assert v["last_converging_s"] == (max(ok) if ok else None)
                t0 = cells[0]["T"]
                slow = [c["delay"] for c in cells if c["T"] is None or c["T"] > 2 * t0]
                assert v["T_doubles_at_s"] == (slow[0] if slow else None)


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
