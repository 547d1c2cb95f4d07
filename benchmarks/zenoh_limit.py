"""The limit of the live link: Zenoh alone, in the live link's topology, with the
fastest pattern measured here, and no etnav code.

One router on 127.0.0.1 (in this process); ``ceil(n / per_host)`` publisher processes,
each with its ``per_host`` keys ``bench/h<j>/r<i>/odom`` declared as publishers in a
session that receives nothing, putting a 700-byte payload (an ``Odometry``'s size) on
every key in one burst per tick at 5 Hz; one receiving process that takes every report
from a wildcard FIFO subscriber with blocking ``recv`` in a session that publishes
nothing, and answers each one with a 48-byte put (a ``Twist``'s size) on the key's
``.../cmd`` through publishers declared in a second session; each publisher process
subscribes to its own keys' replies only (``bench/h<j>/*/cmd``). Multicast and gossip
scouting off, as on the live link. The payload's first 8 bytes are the send instant
(wall ns), the reply's too.

Prints one JSON object: ``reports_per_s`` received of ``offered_reports_per_s``,
``replies_per_s``, ``report_ms`` (send to receipt) and ``reply_ms`` (report sent to
reply received) p50 / p99 / max, and ``cpu_us_per_report``: the CPU time of every
process during the run (from its first tick to its last; the router's: this
process's) per report received, the replies included. ``benchmarks/live.py --limit``
runs it in the same invocation as the live link and reports the live link's CPU per
report as a ratio to it.

Usage: ``python benchmarks/zenoh_limit.py [--n 1000] [--duration 20] [--per-host 500]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPORT_BYTES, REPLY_BYTES, RATE_HZ = 700, 48, 5.0
STOP = "bench/stop/stop/odom"  # (the end of the run, put by the router's process)


def _config(mode: str, port: int):  # type: ignore[no-untyped-def]
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    loc = f"tcp/127.0.0.1:{port}"
    if mode == "router":
        c.insert_json5("listen/endpoints", json.dumps([loc]))
    else:
        c.insert_json5("connect/endpoints", json.dumps([loc]))
        c.insert_json5("listen/endpoints", "[]")
    return c


def _cpu_s(who: int = resource.RUSAGE_SELF) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def _pct(v: list[float] | np.ndarray) -> dict[str, float | None]:
    a = np.asarray(v, float)
    if a.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def role_pub(port: int, host: int, first: int, last: int, t0: float, duration: float,
             out: str) -> None:
    import zenoh

    rx = zenoh.open(_config("client", port))
    tx = zenoh.open(_config("client", port))
    keys = [f"bench/h{host}/r{i}" for i in range(first, last)]
    pubs = [tx.declare_publisher(f"{k}/odom") for k in keys]
    sub = rx.declare_subscriber(f"bench/h{host}/*/cmd", zenoh.handlers.FifoChannel(1 << 16))
    pad = b"\x00" * (REPORT_BYTES - 8)
    lat: list[float] = []
    sent = 0
    k = 0
    time.sleep(max(0.0, t0 - time.time()))
    cpu0 = _cpu_s()  # (the run's CPU only: not the start-up's)
    while (tk := t0 + k / RATE_HZ) < t0 + duration:
        while (left := tk - time.time()) > 0:  # (replies drained while waiting)
            while (s := sub.try_recv()) is not None:
                lat.append((time.time_ns() - struct.unpack_from("<q", s.payload.to_bytes())[0])
                           * 1e-6)
            time.sleep(min(left, 5e-4))
        for p in pubs:  # one burst per tick
            p.put(struct.pack("<q", time.time_ns()) + pad)
        sent += len(pubs)
        k += 1
    cpu = _cpu_s() - cpu0
    stop = time.time() + 0.5  # (the last replies)
    while time.time() < stop:
        while (s := sub.try_recv()) is not None:
            lat.append((time.time_ns() - struct.unpack_from("<q", s.payload.to_bytes())[0])
                       * 1e-6)
        time.sleep(5e-4)
    Path(out).write_text(json.dumps({"sent": sent, "replies": len(lat), "reply_ms": lat,
                                     "cpu_s": cpu}))
    sub.undeclare()
    rx.close()
    tx.close()


def role_sub(port: int, cuts: list[int], t0: float, duration: float, out: str) -> None:
    import zenoh

    rx = zenoh.open(_config("client", port))
    tx = zenoh.open(_config("client", port))
    reply = {}
    for j in range(len(cuts) - 1):
        for i in range(cuts[j], cuts[j + 1]):
            k = f"bench/h{j}/r{i}"
            reply[f"{k}/odom"] = tx.declare_publisher(f"{k}/cmd")
    sub = rx.declare_subscriber("bench/*/*/odom", zenoh.handlers.FifoChannel(1 << 16))
    pad = b"\x00" * (REPLY_BYTES - 8)
    lat: list[float] = []
    time.sleep(max(0.0, t0 - time.time()))
    cpu0 = _cpu_s()
    while True:
        s = sub.recv()  # (blocking: the channel wakes this thread per sample)
        now = time.time_ns()
        key = str(s.key_expr)
        if key == STOP:
            break
        raw = s.payload.to_bytes()
        lat.append((now - struct.unpack_from("<q", raw)[0]) * 1e-6)
        reply[key].put(raw[:8] + pad)
    Path(out).write_text(json.dumps({"received": len(lat), "report_ms": lat,
                                     "cpu_s": _cpu_s() - cpu0}))
    rx.close()
    tx.close()


def bench(n: int, duration: float, per_host: int = 500,
          sizes: list[int] | None = None) -> dict:
    """The limit run (see the module doc): its JSON as a dict. ``sizes``: the keys of
    each publisher process (default: ``per_host`` each, the last one the rest)."""
    import tempfile

    import zenoh

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    router = zenoh.open(_config("router", port))
    t0 = time.time() + 4.0  # (the processes start and declare before it)
    with tempfile.TemporaryDirectory(prefix="etnav-zenoh-limit-") as tmp:
        common = ["--port", str(port), "--t0", repr(t0), "--duration", repr(duration)]
        outs = []
        procs = []
        if sizes is None:
            sizes = [min(per_host, n - a) for a in range(0, n, per_host)]
        cuts = np.cumsum([0, *sizes])
        for j in range(len(sizes)):
            outs.append(Path(tmp) / f"pub{j}.json")
            procs.append(subprocess.Popen([sys.executable, __file__, "--role", "pub", *common,
                                           "--host", str(j), "--first", str(cuts[j]),
                                           "--last", str(cuts[j + 1]), "--out",
                                           str(outs[-1])]))
        sub_out = Path(tmp) / "sub.json"
        procs.append(subprocess.Popen([sys.executable, __file__, "--role", "sub", *common,
                                       "--n", str(n), "--cuts", ",".join(map(str, cuts)),
                                       "--out", str(sub_out)]))
        time.sleep(max(0.0, t0 - time.time()))
        cpu0 = _cpu_s()  # (the router's threads: this process's CPU during the run)
        time.sleep(duration)
        router_cpu = _cpu_s() - cpu0
        for p in procs[:-1]:
            p.wait(timeout=120)
        router.put(STOP, b"")
        procs[-1].wait(timeout=60)
        router.close()
        pubs = [json.loads(o.read_text()) for o in outs]
        sub = json.loads(sub_out.read_text())
    cpu = router_cpu + sub["cpu_s"] + sum(p["cpu_s"] for p in pubs)
    received = sub["received"]
    return {
        "benchmark": "zenoh limit (live link topology, no etnav code)",
        "robots": n, "duration_s": duration, "publisher_processes": len(pubs),
        "offered_reports_per_s": n * RATE_HZ, "reports_per_s": received / duration,
        "replies_per_s": sum(p["replies"] for p in pubs) / duration,
        "report_ms": _pct(sub["report_ms"]),
        "reply_ms": _pct([v for p in pubs for v in p["reply_ms"]]),
        "cpu_s": {"all": cpu, "router": router_cpu, "receiver": sub["cpu_s"],
                  "publishers": [p["cpu_s"] for p in pubs]},
        "cpu_us_per_report": cpu / max(1, received) * 1e6,
        "cpus": os.cpu_count(), "zenoh": _zenoh_version(),
    }


def _zenoh_version() -> str:
    from importlib.metadata import version

    return version("eclipse-zenoh")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--role", choices=["main", "pub", "sub"], default="main")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--per-host", type=int, default=500)
    ap.add_argument("--port", type=int)
    ap.add_argument("--t0", type=float)
    ap.add_argument("--host", type=int)
    ap.add_argument("--first", type=int)
    ap.add_argument("--last", type=int)
    ap.add_argument("--out")
    ap.add_argument("--cuts")
    a = ap.parse_args()
    if a.role == "pub":
        return role_pub(a.port, a.host, a.first, a.last, a.t0, a.duration, a.out)
    if a.role == "sub":
        return role_sub(a.port, [int(c) for c in a.cuts.split(",")], a.t0, a.duration, a.out)
    if a.n < 1 or a.per_host < 1 or not (a.duration > 0 and math.isfinite(a.duration)):
        ap.error("--n and --per-host must be >= 1, --duration > 0")
    print(json.dumps(bench(a.n, a.duration, a.per_host), indent=1))


if __name__ == "__main__":
    main()
