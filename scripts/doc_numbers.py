"""Generate every number the docs quote, and check or update the docs against them.

    python scripts/doc_numbers.py                 # compute, write docs/numbers.json
    python scripts/doc_numbers.py --update-docs   # ... and rewrite the marked numbers
    python scripts/doc_numbers.py --check         # exit 1 if a doc disagrees

The numbers come from the default reproduction (``etnav.study.sweep.sweep`` with the default
``SweepSettings``: the same chunks as ``etnav reproduce``, ~2 s once compiled) and from
running the docs' own snippets. Markers in the Markdown (HTML comments, invisible when
rendered) say what is generated:

- ``<!--n:KEY-->3.19``: the number after the marker is ``values[KEY]`` of
  ``docs/numbers.json``, shown with as many decimals as written (``361,746``: with a
  thousands separator);
- ``<!--table:NAME-->`` on the line before a Markdown table: every row is the row of
  ``tables[NAME]`` with the same leading key cells (the header must match too);
- ``<!--run:GROUP-->`` before a fenced ``python`` or ``console`` block: the block is run
  (Python blocks of a group in one fresh interpreter, in order; a console block's
  ``$ etnav ...`` lines as commands); ``<!--out-->`` before the next fenced block marks
  it as that block's exact output (``outputs`` of the JSON file).

``tests/test_trust_docs.py`` checks the docs against the JSON file, the JSON file
against a fresh computation, and the snippets against their shown output.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NUMBERS = ROOT / "docs" / "numbers.json"

NUM_RE = re.compile(r"<!--n:([A-Za-z0-9_.\-]+)-->([-+]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?)")
TABLE_RE = re.compile(r"^<!--table:([A-Za-z0-9_]+)-->\s*$")
RUN_RE = re.compile(r"^<!--run:([A-Za-z0-9_\-]+)-->\s*$")
OUT_RE = re.compile(r"^<!--out-->\s*$")
SENTINEL = "----8<---- etnav doc block ----8<----"

# --- numbers from the reproduction --------------------------------------------------------


def _f(x: Any) -> float:
    return float(x)


def compute(result: Any = None) -> dict[str, Any]:
    """``{"values": {...}, "tables": {...}}`` from the default sweep (run if not given)."""
    sys.path.insert(0, str(ROOT / "src"))
    import etnav
    from etnav.study import table1 as t1
    from etnav.study.analysis import tradeoff
    from etnav.study.settings import SweepSettings
    from etnav.study.sweep import sweep

    s = SweepSettings()
    res = sweep(s) if result is None else result
    v: dict[str, float] = {}
    # the size of the evaluation
    v["sweep.conditions"] = s.n_conditions
    v["sweep.gain_sets"] = s.n_gains
    v["sweep.pairs"] = s.n_pairs
    v["sweep.periodic_runs"] = len(res.runs)
    v["sweep.event_runs"] = len(res.event_runs)
    # the defaults of the API and the CLI
    for cls, name in ((etnav.Gains, "gains"), (etnav.Limits, "limits"),
                      (etnav.EventTriggered, "event"), (etnav.Periodic, "periodic")):
        for f in fields(cls):
            if isinstance(f.default, int | float) and not isinstance(f.default, bool):
                v[f"default.{name}.{f.name}"] = f.default
    import inspect

    sig = inspect.signature(etnav.simulate).parameters
    v["default.simulate.eps"] = sig["eps"].default
    # Table I, ours and the paper's, and the largest differences per group
    ours = t1.table1(res)
    paper = t1.paper_table1()
    cmp = t1.compare(ours, paper)
    for tab, pre in ((ours, "table1"), (paper, "paper")):
        for r in tab.to_dict("records"):
            for col, val in r.items():
                if col in ("d_m", "priority", "controller") or not math.isfinite(val):
                    continue
                v[f"{pre}.{_f(r['d_m']):g}.{r['priority']}.{r['controller']}.{col}"] = _f(val)
    metrics = cmp[cmp.column != "avg_tf_hz"]
    for (ctl, pr), g in metrics.groupby(["controller", "priority"]):
        v[f"table1.max_rel_pct.{ctl}.{pr}"] = 100 * _f(g.rel_diff.abs().max())
    for r in cmp.itertuples():
        v[f"table1.rel_pct.{r.d_m:g}.{r.priority}.{r.controller}.{r.column}"] = \
            100 * _f(r.rel_diff)
    et = ours[ours.controller == "et"]
    far = et[et.d_m >= 2.0].avg_tf_hz
    v["table1.et_tf_far.min"], v["table1.et_tf_far.max"] = _f(far.min()), _f(far.max())
    pf = paper[(paper.controller == "et") & (paper.d_m >= 2.0)].avg_tf_hz
    v["paper.et_tf_far.min"], v["paper.et_tf_far.max"] = _f(pf.min()), _f(pf.max())
    b = res.best[(res.best.controller == "et") & (res.best.d >= 2.0)]
    v["best.et_far.conditions"] = len(b)
    v["best.et_far.alpha1"] = int((b.alpha == 1.0).sum())
    # what a communication weight buys
    trade = tradeoff(res)
    rows = {}
    for r in trade.to_dict("records"):
        key = f"{r['w_c']:g}.{r['d']:g}"
        pre = f"tradeoff.{r['priority']}.{key}"
        v[f"{pre}.tf"] = _f(r["tf"])
        v[f"{pre}.saved_pct"] = 100 * _f(r["messages_saved"])
        for m in ("m_s", "m_d", "m_h"):
            v[f"{pre}.{m}"] = _f(r[m])
        if r["priority"] == "speed":
            rows[key] = (f"| {r['w_c']:g} | {r['d']:g} | {r['tf']:.2f} | "
                         f"{100 * r['messages_saved']:.1f} % | {r['m_s']:.3f} | "
                         f"{r['m_d']:.3f} | {r['m_h']:.3f} |")
    t1_lines = [ln for ln in t1.to_markdown(ours, cmp).splitlines() if ln.startswith("|")]
    tables = {
        "table1": {"keys": 3, "header": t1_lines[:2], "rows": t1_lines[2:]},
        "tradeoff_speed": {
            "keys": 2,
            "header": ["| w_c | d (m) | TF (Hz) | messages saved | m_s | m_d | m_h |",
                       "|---|---|---|---|---|---|---|"],
            "rows": list(rows.values()),
        },
    }
    return {"values": {k: (int(x) if isinstance(x, int) else float(x)) for k, x in v.items()},
            "tables": tables}


# --- the docs' markers ----------------------------------------------------------------------


def _fences(lines: list[str], i: int) -> tuple[int, int, str]:
    """The fenced block starting at or after line ``i``: (open, close, info string)."""
    j = i
    while not lines[j].startswith("```"):
        j += 1
    k = j + 1
    while not lines[k].startswith("```"):
        k += 1
    return j, k, lines[j][3:].strip()


def blocks(text: str) -> list[dict[str, Any]]:
    """The ``run`` blocks of a page: group, kind, code, and the output block shown."""
    lines = text.splitlines()
    out = []
    for i, ln in enumerate(lines):
        m = RUN_RE.match(ln)
        if not m:
            continue
        j, k, info = _fences(lines, i + 1)
        b: dict[str, Any] = {"group": m.group(1), "kind": info, "code": "\n".join(lines[j + 1:k]),
                             "shown": None}
        n = k + 1
        while n < len(lines) and not lines[n].strip():
            n += 1
        if n < len(lines) and OUT_RE.match(lines[n]):
            j2, k2, _ = _fences(lines, n + 1)
            b["shown"] = "\n".join(lines[j2 + 1:k2]) + "\n"
            b["shown_at"] = (j2 + 1, k2)
        out.append(b)
    return out


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    env["COLUMNS"] = "80"  # rich tables: the width the docs show
    env.pop("FORCE_COLOR", None)
    env["NO_COLOR"] = "1"
    return env


def run_blocks(page: Path) -> list[str]:
    """Run a page's ``run`` blocks; the stdout of each, in order."""
    bs = blocks(page.read_text(encoding="utf-8"))
    res: list[str | None] = [None] * len(bs)
    with tempfile.TemporaryDirectory() as tmp:
        groups: dict[str, list[int]] = {}
        for i, b in enumerate(bs):
            if b["kind"] == "python":
                groups.setdefault(b["group"], []).append(i)
            elif b["kind"] == "console":
                text = ""
                for ln in b["code"].splitlines():
                    if not ln.startswith("$ etnav "):
                        continue
                    cmd = [sys.executable, "-m", "etnav", *shlex.split(ln[8:].split("  #")[0])]
                    p = subprocess.run(cmd, cwd=tmp, env=_env(), capture_output=True,
                                       text=True, timeout=300)
                    text += p.stdout
                res[i] = text
            else:
                raise ValueError(f"{page.name}: cannot run a {b['kind']!r} block")
        for ids in groups.values():
            script = "".join(bs[i]["code"] + f"\nprint({SENTINEL!r}, flush=True)\n"
                             for i in ids)
            f = Path(tmp) / "snippet.py"
            f.write_text(script, encoding="utf-8")
            p = subprocess.run([sys.executable, str(f)], cwd=tmp, env=_env(),
                               capture_output=True, text=True, timeout=600)
            if p.returncode != 0:
                raise RuntimeError(f"{page.name}: a snippet failed:\n{p.stderr}")
            parts = p.stdout.split(SENTINEL + "\n")
            for i, part in zip(ids, parts, strict=False):
                res[i] = part
    return [r or "" for r in res]


def outputs() -> dict[str, list[str]]:
    """Every page's run outputs (pages without run blocks left out)."""
    return {p.relative_to(ROOT).as_posix(): run_blocks(p) for p in DOCS
            if blocks(p.read_text(encoding="utf-8"))}


def fmt_like(value: float, shown: str) -> str:
    """``value`` written as ``shown`` is: same decimals, thousands separator if any."""
    nd = len(shown.split(".")[1]) if "." in shown else 0
    text = f"{value:,.{nd}f}" if "," in shown else f"{value:.{nd}f}"
    return ("+" + text) if shown.startswith("+") and not text.startswith("-") else text


def _table_rows(lines: list[str], i: int) -> list[int]:
    out = []
    j = i + 1
    while j < len(lines) and lines[j].startswith("|"):
        out.append(j)
        j += 1
    return out


def _cells(row: str, k: int) -> tuple[str, ...]:
    return tuple(c.strip() for c in row.strip().strip("|").split("|")[:k])


def check_page(page: Path, numbers: dict[str, Any], *, fix: bool = False) -> list[str]:
    """Problems of one page against ``numbers`` (``fix``: rewrite the page instead)."""
    rel = page.relative_to(ROOT).as_posix()
    text = page.read_text(encoding="utf-8")
    problems: list[str] = []
    values = numbers["values"]

    def num(m: re.Match[str]) -> str:
        key, shown = m.group(1), m.group(2)
        if key not in values:
            problems.append(f"{rel}: unknown number {key!r}")
            return m.group(0)
        want = fmt_like(values[key], shown)
        if want != shown:
            problems.append(f"{rel}: {key} is {shown}, the reproduction gives {want}")
        return f"<!--n:{key}-->{want}"

    text = NUM_RE.sub(num, text)
    lines = text.splitlines()
    for i, ln in enumerate(lines):
        m = TABLE_RE.match(ln)
        if not m:
            continue
        tab = numbers["tables"].get(m.group(1))
        if tab is None:
            problems.append(f"{rel}: unknown table {m.group(1)!r}")
            continue
        by_key = {_cells(r, tab["keys"]): r for r in tab["rows"]}
        rows = _table_rows(lines, i)
        for n, j in enumerate(rows):
            if n < 2:
                want = tab["header"][n]
            else:
                want = by_key.get(_cells(lines[j], tab["keys"]))
                if want is None:
                    problems.append(f"{rel}:{j + 1}: no generated row {lines[j][:40]!r}")
                    continue
            if lines[j] != want:
                problems.append(f"{rel}:{j + 1}: table {m.group(1)} row differs:\n"
                                f"  doc: {lines[j]}\n  gen: {want}")
                lines[j] = want
    outs = numbers.get("outputs", {}).get(rel)
    bs = blocks("\n".join(lines))
    for b, got in zip(bs, outs or [], strict=False):
        if b["shown"] is None:
            continue
        if b["shown"] != got:
            problems.append(f"{rel}:{b['shown_at'][0]}: output differs:\n  doc: "
                            f"{b['shown']!r}\n  gen: {got!r}")
    if fix:
        # rewrite shown outputs from the last block up, so line numbers stay valid
        for b, got in reversed(list(zip(bs, outs or [], strict=False))):
            if b["shown"] is not None and b["shown"] != got:
                a, z = b["shown_at"]
                lines[a:z] = got.rstrip("\n").split("\n")
        page.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return problems


def check(numbers: dict[str, Any], *, fix: bool = False) -> list[str]:
    return [p for page in DOCS for p in check_page(page, numbers, fix=fix)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="compare only; exit 1 on a difference")
    ap.add_argument("--update-docs", action="store_true", help="rewrite the marked numbers")
    ap.add_argument("--out", type=Path, default=NUMBERS)
    a = ap.parse_args(argv)
    numbers = compute()
    numbers["outputs"] = outputs()
    if a.check:
        problems = check(numbers)
        for p in problems:
            print(p)
        return 1 if problems else 0
    a.out.write_text(json.dumps(numbers, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {a.out}")
    problems = check(numbers, fix=a.update_docs)
    for p in problems:
        print(("fixed: " if a.update_docs else "") + p)
    return 0 if a.update_docs or not problems else 1


if __name__ == "__main__":
    sys.exit(main())
