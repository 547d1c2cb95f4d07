"""docs/ros.md says what each bag's ``/diagnostics`` holds: the values of every status in a
bag written by ``simulate``, by a fleet run and by a live run are the keys the page's
table lists for that bag, in its order (issue 25, section 4)."""

from __future__ import annotations

import re
from pathlib import Path

import etnav
from etnav.fleet import load_scenario
from etnav.ros.bag import write_fleet_bag, write_run_bag
from etnav.ros.link import free_port
from etnav.ros.live import run_live

ROOT = Path(__file__).resolve().parents[1]

# one robot, two legs (a pass-through one): short in simulated time
TINY = """
name = "tiny_bag"
[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.5, 0.0], [1.5, 1.0]]
radius = [0.4, 0.1]
pass_through = [true, false]
"""


def doc_values() -> dict[str, list[str]]:
    """bag -> the value keys docs/ros.md lists, from the table after "statuses differ by
    bag" (columns: bag, levels, values)."""
    text = (ROOT / "docs" / "ros.md").read_text()
    start = text.index("statuses differ by bag")
    rows: dict[str, list[str]] = {}
    for ln in text[start:].splitlines()[1:]:
        if not ln.startswith("|"):
            if rows:
                break
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", ln.strip().strip("|"))]
        if cells[0] in ("bag", "---"):
            continue
        assert len(cells) == 3, ln
        rows[cells[0].strip("`")] = re.findall(r"`([^`]+)`", cells[2])
    return rows


def bag_values(path: Path) -> list[list[str]]:
    """The value keys of every status of every ``/diagnostics`` message (rosbags'
    reader)."""
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        assert conns, "a /diagnostics topic"
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out += [[kv.key for kv in st.values] for st in msg.status]
    assert out
    return out


def check(bag: str, path: Path) -> None:
    want = doc_values()[bag]
    got = bag_values(path)
    assert all(keys == want for keys in got), (bag, want, got[:3])


def test_doc_lists_three_bags() -> None:
    assert set(doc_values()) == {"simulate", "fleet", "live"}


def test_simulate_bag_has_the_documented_values(tmp_path: Path) -> None:
    res = etnav.simulate([2.0, -0.5, 2.0], record=True)
    check("simulate", write_run_bag(tmp_path / "run", res))


def test_fleet_bag_has_the_documented_values(tmp_path: Path) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    res = load_scenario(str(p)).run(record=True)
    check("fleet", write_fleet_bag(tmp_path / "fleet", res, scenario="tiny_bag"))


def test_live_bag_has_the_documented_values(tmp_path: Path) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    s = run_live(str(p), 1, time_scale=5.0, bag=tmp_path / "live", port=free_port(),
                 timeout=240.0)
    assert s["completed"] == 1
    check("live", tmp_path / "live")
