"""Bags streamed as a live run goes (etnav.ros.bagstream): the same messages as the bag
written from the run's tracks at the end, split into parts listed in one metadata.yaml,
readable after every part, and a bag that stops on a failed write (the file size limit
of the process, as a full disk) while the rest goes on."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

from etnav.errors import ValidationError
from etnav.ros.bagstream import BagSplit, BagStream, parse_split


def _content(path: Path) -> dict[str, Counter]:  # type: ignore[type-arg]
    """Per topic, the multiset of (bag time, the message's fields) (``/tf``: one item per
    transform; order left out: a stream writes as the supervisor handles them)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, Counter] = {}  # type: ignore[type-arg]
    with AnyReader([path]) as rd:
        for conn, ts, raw in rd.messages():
            m = rd.deserialize(raw, conn.msgtype)
            c = out.setdefault(conn.topic, Counter())
            if conn.topic == "/tf":
                for tf in m.transforms:
                    tr, q = tf.transform.translation, tf.transform.rotation
                    c[(ts, tf.header.frame_id, tf.child_frame_id, tr.x, tr.y, q.z, q.w)] += 1
            elif conn.topic == "/clock":
                c[(ts, m.clock.sec, m.clock.nanosec)] += 1
            elif conn.topic.endswith("/odom"):
                p, tw = m.pose.pose, m.twist.twist
                c[(ts, p.position.x, p.position.y, p.orientation.z, p.orientation.w,
                   tw.linear.x, tw.angular.z)] += 1
            elif conn.topic.endswith("/cmd_vel"):
                c[(ts, m.linear.x, m.angular.z)] += 1
            elif conn.topic.endswith("/goal"):
                c[(ts, m.pose.position.x, m.pose.position.y)] += 1
            else:  # /diagnostics
                c[(ts, tuple((s.level, s.name, s.message,
                              tuple((v.key, v.value) for v in s.values))
                             for s in m.status))] += 1
    return out


@pytest.fixture(scope="module")
def live_bags(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, BagStream, Path]:
    import zenoh

    from etnav.fleet import load_scenario
    from etnav.ros.bag import write_bag
    from etnav.ros.host import run_host
    from etnav.ros.link import Endpoint, free_port, session_config
    from etnav.ros.supervisor import run_supervisor

    d = tmp_path_factory.mktemp("stream")
    from scenarios import TWO_LIVE

    (d / "two.toml").write_text(TWO_LIVE)
    sc = load_scenario(str(d / "two.toml"))
    ep = Endpoint(free_port())
    router = zenoh.open(session_config("router", ep))
    th = threading.Thread(target=run_host, args=(["robot_0", "robot_1"], sc.x0, 0.2, ep),
                          kwargs={"run": "stream", "time_scale": 5.0, "lifetime": 200.0})
    bag = BagStream(d / "streamed", ["robot_0", "robot_1"], metadata={"etnav_link": "live"},
                    split=BagSplit(max_duration=1.0))
    try:
        th.start()
        res = run_supervisor(sc, ep, run="stream", time_scale=5.0, wait=120.0, bag=bag)
        bag.close()
        th.join(timeout=60)
    finally:
        router.close()
    assert res.status == ["completed", "completed"]
    write_bag(d / "written", res.tracks, res.diag_t, {"etnav_link": "live"})
    return res, bag, d


def test_the_stream_has_the_written_bags_messages(live_bags: tuple) -> None:  # type: ignore[type-arg]
    _res, bag, d = live_bags
    streamed, written = _content(d / "streamed"), _content(d / "written")
    assert set(streamed) == set(written)
    for topic in written:
        assert streamed[topic] == written[topic], topic
    assert sum(streamed["/robot_0/goal"].values()) == 2  # (both legs started)
    assert bag.error is None


def test_the_parts_are_listed_in_one_metadata(live_bags: tuple) -> None:  # type: ignore[type-arg]
    _res, bag, d = live_bags
    meta = yaml.safe_load((d / "streamed" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    # about 6 simulated s in parts of at most 1 s (each ends at the first tick past it)
    assert len(bag.parts) >= 3
    assert info["relative_file_paths"] == bag.parts == [f"streamed_{i}.mcap"
                                                        for i in range(len(bag.parts))]
    assert sorted(p.name for p in (d / "streamed").iterdir()) == sorted(
        [*bag.parts, "metadata.yaml"])  # (the staging folder is gone)
    assert info["message_count"] == bag.messages == sum(f["message_count"]
                                                         for f in info["files"])
    total = sum(sum(c.values()) for t, c in _content(d / "streamed").items() if t != "/tf")
    tfs = sum(t["message_count"] for t in info["topics_with_message_count"]
              if t["topic_metadata"]["name"] == "/tf")
    assert total + tfs == bag.messages
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in info["files"]]
    assert starts == sorted(starts)
    from mcap.reader import make_reader

    last = -1
    for name in bag.parts:  # each part's ticks (its /clock): after the part before's,
        with open(d / "streamed" / name, "rb") as fh:  # about 1 s of them
            clock = [m.log_time for _, ch, m in make_reader(fh).iter_messages()
                     if ch.topic == "/clock"]
        assert clock and clock == sorted(clock) and clock[0] > last
        # (1 s from the part's first tick; a report of a later tick may come in before
        # the supervisor's tick that ends the part when it runs late: slack of 1 s)
        assert clock[-1] - clock[0] <= 2.0e9
        last = clock[-1]
    assert info["custom_data"] == {"etnav_link": "live"}


def _feed(bag: BagStream, k: int) -> None:
    t = 0.2 * k
    bag.reports(np.array([0, 1]), np.array([t, t]), np.array([[t, 0.0, 0.1], [0.0, t, 0.2]]),
                np.array([[0.5, 0.1], [0.4, -0.1]]))
    bag.commands(np.array([1]), t, np.array([[0.3, 0.2]]))
    bag.tick(t)


def test_a_bag_reads_back_after_every_part_while_the_run_goes_on(tmp_path: Path) -> None:
    bag = BagStream(tmp_path / "b", ["robot_0", "robot_1"], split=BagSplit(max_duration=1.0))
    seen = []
    for k in range(30):
        _feed(bag, k)
        if (tmp_path / "b" / "metadata.yaml").exists():
            c = _content(tmp_path / "b")  # (as a reader would, mid-run)
            seen.append(sum(c["/robot_0/odom"].values()))
    bag.close()
    # every part of 1 s (6 ticks) complete on disk, and readable, as soon as it ends
    assert seen[0] == 6 and seen[-1] == 30 - 30 % 6 and seen == sorted(seen)
    assert sum(_content(tmp_path / "b")["/robot_0/odom"].values()) == 30


def test_split_by_size(tmp_path: Path) -> None:
    bag = BagStream(tmp_path / "b", ["robot_0", "robot_1"], split=BagSplit(max_bytes=40_000))
    for k in range(2000):
        _feed(bag, k)
    bag.close()
    empty = BagStream(tmp_path / "e", ["robot_0", "robot_1"]).close() / "e_0.mcap"
    sizes = [(tmp_path / "b" / p).stat().st_size - empty.stat().st_size for p in bag.parts]
    assert len(sizes) >= 3
    # a part ends at the first tick after its messages reached the size; the file holds
    # them, the schemas (an empty part's file) and their index (< 20 % more here)
    assert all(40_000 <= s <= 48_000 for s in sizes[:-1])
    assert sum(_content(tmp_path / "b")["/robot_1/cmd_vel"].values()) == 2000


@pytest.mark.parametrize(("text", "split"), [
    ("500MB", BagSplit(max_bytes=500 * 10**6)), ("1GiB", BagSplit(max_bytes=2**30)),
    ("2.5gb", BagSplit(max_bytes=2_500_000_000)), ("600s", BagSplit(max_duration=600.0)),
    ("10min", BagSplit(max_duration=600.0)), ("1.5h", BagSplit(max_duration=5400.0))])
def test_split_values(text: str, split: BagSplit) -> None:
    assert parse_split("--bag-split", text) == split


@pytest.mark.parametrize("text", ["", "10", "MB", "0s", "-5min", "100KB", "1e999MB",
                                  "10 parsecs", "nanMB", "5m"])
def test_bad_split_values(text: str) -> None:
    with pytest.raises(ValidationError) as e:
        parse_split("--bag-split", text)
    msg = str(e.value)
    assert "--bag-split" in msg and repr(text) in msg and "500MB" in msg


def test_a_full_disk_stops_the_bag_not_the_run(tmp_path: Path) -> None:
    # once three parts are complete the process may write no file past 0.5 MB
    # (RLIMIT_FSIZE, SIGXFSZ ignored): the bag's next 1 MiB chunk fails with EFBIG, as a
    # full disk fails it with ENOSPC, the same OSError
    script = textwrap.dedent(f"""
        import resource, signal, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_ros_bagstream import _feed
        from etnav.ros.bagstream import BagSplit, BagStream
        bag = BagStream({str(tmp_path / "b")!r}, ["robot_0", "robot_1"],
                        split=BagSplit(max_bytes=1_200_000))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        for k in range(40_000):
            _feed(bag, k)
            if len(bag.parts) == 3 and k % 1000 == 0:
                resource.setrlimit(resource.RLIMIT_FSIZE, (500_000, resource.RLIM_INFINITY))
        bag.close()
        print("ran", k + 1, "ticks;", len(bag.parts), "parts;", bag.error)
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert "ran 40000 ticks; 3 parts;" in r.stdout and "File too large" in r.stdout
    assert r.stderr.count("stopped") == 1 and "3 complete part(s) kept" in r.stderr
    b = tmp_path / "b"
    meta = yaml.safe_load((b / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["b_0.mcap", "b_1.mcap", "b_2.mcap"]
    assert (b / "b_3.mcap.incomplete").stat().st_size > 0
    odom = sum(_content(b)["/robot_0/odom"].values())
    assert odom == meta["message_count"] // 5 > 0  # (5 messages a tick: every one there)


def test_the_folder_must_be_new(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match="does not exist yet"):
        BagStream(tmp_path, ["robot_0"])


def test_etnav_live_streams_a_split_bag(tmp_path: Path) -> None:
    import json

    from scenarios import TWO_LIVE

    p = tmp_path / "two.toml"
    p.write_text(TWO_LIVE)
    r = subprocess.run([sys.executable, "-m", "etnav", "live", str(p), "--time-scale", "5",
                        "--bag", str(tmp_path / "bag"), "--bag-split", "2s", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["completed"] == 2
    b = s["live"]["bag"]
    assert b["error"] is None and b["parts"] >= 2 and Path(b["path"]).name == "bag"
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert len(info["relative_file_paths"]) == b["parts"]
    assert info["message_count"] == b["messages"]
    c = _content(tmp_path / "bag")
    n_cmd = sum(sum(c[f"/robot_{i}/cmd_vel"].values()) for i in range(2))
    assert n_cmd == s["messages"] + s["live"]["stop_commands"]
    assert info["custom_data"]["etnav_link"] == "live"


@pytest.mark.parametrize(("argv", "says"), [
    (["--bag-split", "5MB"], "--bag-split = '5MB' is not allowed; expected --bag-split with "
                             "--bag FOLDER"),
    (["--bag", "{tmp}/b", "--bag-split", "5 parsecs"], "--bag-split = '5 parsecs' is not "
                                                         "allowed; expected a part size"),
    (["--bag", "{tmp}/b", "--bag-split", "0s"], "--bag-split = '0s'"),
])
@pytest.mark.parametrize("cmd", ["supervise", "live"])
def test_bad_bag_split_is_one_line_before_the_run(cmd: str, argv: list[str], says: str,
                                                  tmp_path: Path) -> None:
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    r = subprocess.run([sys.executable, "-m", "etnav", cmd, "warehouse20",
                        *argv, "--timeout", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert not (tmp_path / "b").exists()  # nothing made, nothing run


def test_ctrl_c_while_the_bag_closes_waits_for_the_part(tmp_path: Path, monkeypatch) -> None:
    import os
    import signal

    bag = BagStream(tmp_path / "b", ["robot_0", "robot_1"])
    for k in range(20):
        _feed(bag, k)
    real = BagStream._close_part

    def interrupted(self: BagStream) -> None:
        os.kill(os.getpid(), signal.SIGINT)  # (the user's Ctrl-C, in the middle)
        real(self)

    monkeypatch.setattr(BagStream, "_close_part", interrupted)
    bag.close()  # no KeyboardInterrupt: the part is finished first
    assert bag.interrupted and bag.parts == ["b_0.mcap"]
    assert sum(_content(tmp_path / "b")["/robot_0/odom"].values()) == 20
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
