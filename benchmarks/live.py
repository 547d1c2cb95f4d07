"""The live link on loopback: messages per second the supervisor sustains for N robots
at 5 Hz, and the command latency from the supervisor's decision to the robot.

For each N (default 10, 100, 1000) it writes a scenario of N robots (event trigger
(9) at 5 Hz, one far waypoint each, so that every robot drives for the whole run, which
ends at the time limit), starts a Zenoh router in this process, the supervisor
(:func:`etnav.ros.supervisor.run_supervisor`) in a process of its own and the robots in
"robot host" processes (:func:`etnav.ros.host.run_host`: many robots per process and one
Zenoh session per host, 500 robots per host at most: a thousand robot processes do not
fit on a small machine), all at time scale 1 (real time). Prints one JSON object:

* ``reports_per_s``, ``commands_per_s``, ``messages_per_s``: odometry messages the
  supervisor received, commands it sent, their sum, per wall-clock second of the run;
  ``offered_reports_per_s`` = N x 5 is what the robots sent;
* ``late_reports_share``: reports not there half a tick after their tick (the
  supervisor decided without them); ``tick_lateness_ms``: decision instant minus tick;
* ``supervisor_cpu_ms_per_tick`` (its process) and ``supervisor_thread_cpu_ms_per_tick``
  (its Python thread): CPU time per tick of the supervisor's loop, which depends much
  less on the machine's load than the rates do;
* ``decision_to_robot_ms``: arrival at the robot host minus the supervisor's decision
  instant of that tick (after its wait for the reports; includes computing the fleet's
  commands, serialising and publishing the ones before it, the router hop, and the
  host's receive callback); ``publish_to_robot_ms``: arrival minus the put (the
  attachment's source timestamp). p50, p99, max, over every command of the run;
  ``decision_to_robot_start_tick_ms`` and ``decision_to_robot_after_start_ms``: the
  same over the commands of the first tick (every robot's first command, at once:
  ``start_tick_commands``) and over the others.

* with ``--soak``: ``soak``, the resident memory (``VmRSS``) of the supervisor and of
  every robot host sampled every ``--sample-every`` s of wall time, and per process its
  growth after the warm-up (the first ``--warmup`` s): the least-squares slope in MB
  per hour of wall time (``growth_mb_per_h``) and per report the supervisor received
  (``growth_bytes_per_report``), with the first and last sample after the warm-up.

Usage: ``python benchmarks/live.py [--n 10 100 1000] [--duration 20] [--profile FILE]``
(``--profile``: the supervisor runs under cProfile, its statistics written to
``FILE.<n>``; the rates are then not the plain run's);
``python benchmarks/live.py --n 100 --duration 600 --soak`` (10 minutes at 100 robots);
``--time-scale K`` runs the clock K times faster than real time (``--duration`` stays
simulated seconds); ``--bag [--bag-split 100MB]``: the supervisor streams a bag, as
``etnav supervise --bag`` does (``bag``: its parts, messages, bytes and MB per simulated
hour); ``--limit``: after each size, ``benchmarks/zenoh_limit.py`` (Zenoh alone in the
same topology) and ``cpu_ratio_to_limit``, the live link's CPU per report (all
processes over the run, from its start message: ``cpu_us_per_report``; ``cpu_s``
lists each, and the router's with its start-up too) over the limit's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def scenario_toml(n: int, duration: float) -> str:
    """N robots on a grid 3 m apart, each with one waypoint 1 km away (farther for runs
    over 1,600 s: never reached within ``duration``); time limit ``duration`` s;
    warehouse20's gains, limits and event trigger at 5 Hz."""
    lines = [f'name = "bench{n}"', f"t_max = {duration}", "eps = 0.1",
             "[limits]", "u1max = 0.5", "u2max = 1.65",
             "[gains]", "k1 = 2.0", "k2 = 1.5", "eta = 0.25",
             "[trigger]", 'kind = "event"', "alpha = 0.9", "gamma = 100.0", "rate_hz = 5.0",
             "[network]", "watchdog = 0.5"]
    side = int(np.ceil(np.sqrt(n)))
    far = max(1000.0, 0.6 * duration)
    for i in range(n):
        x, y = 3.0 * (i % side), 3.0 * (i // side)
        lines += ["[[robots]]", f"pose = [{x}, {y}, 0.0]",
                  f"waypoints = [[{x + far}, {y + 0.3 * far}]]"]
    return "\n".join(lines) + "\n"


def pct(a: np.ndarray) -> dict[str, float | None]:
    if a.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def role_supervisor(args: argparse.Namespace) -> None:
    from etnav.fleet import load_scenario
    from etnav.ros.link import Endpoint
    from etnav.ros.supervisor import run_supervisor

    sc = load_scenario(args.scenario)
    if args.profile:  # the supervisor's Python work, function by function (cProfile)
        import cProfile

        prof = cProfile.Profile()
        res = prof.runcall(run_supervisor, sc, Endpoint(args.port), run=args.run,
                           time_scale=args.time_scale, wait=300.0)
        prof.dump_stats(f"{args.profile}.{len(sc.x0)}")
    elif args.bag_dir:  # as etnav supervise --bag: the bag streamed, no tracks kept
        from etnav.ros.bagstream import BagStream, parse_split
        from etnav.ros.scenario import robot_names

        bag = BagStream(args.bag_dir, robot_names(sc), metadata={"etnav_link": "live"},
                        split=parse_split("--bag-split", args.bag_split)
                        if args.bag_split else None)
        try:
            res = run_supervisor(sc, Endpoint(args.port), run=args.run,
                                 time_scale=args.time_scale, wait=300.0, record=False, bag=bag)
        finally:
            bag.close()
        res.extra["bag"] = {"parts": len(bag.parts), "messages": bag.messages,
                            "error": bag.error, "bytes": sum(
                                (bag.path / p).stat().st_size for p in bag.parts)}
    else:
        res = run_supervisor(sc, Endpoint(args.port), run=args.run,
                             time_scale=args.time_scale, wait=300.0, record=not args.no_record)
    out = {"summary": res.summary(), "sent_log": res.extra["sent_log"],
           "cpu": [res.extra["cpu_s"], res.extra["loop_cpu_s"], res.extra["ticks"]],
           "bag": res.extra.get("bag")}
    Path(args.out).write_text(json.dumps(out))


def role_host(args: argparse.Namespace) -> None:
    from etnav.fleet import load_scenario
    from etnav.ros.host import run_host
    from etnav.ros.hostkeys import host_groups
    from etnav.ros.link import Endpoint

    sc = load_scenario(args.scenario)
    n = len(sc.x0)  # (as etnav live deals them out: by name prefix)
    idx = host_groups(n, args.per_host)[args.group]
    rep = run_host([f"robot_{i}" for i in idx], sc.x0[idx], 0.2, Endpoint(args.port),
                   run=args.run, time_scale=args.time_scale, watchdog=sc.network.watchdog,
                   lifetime=float(sc.t_max) * 1.5 + 5.0, wait=300.0,
                   command_log=Path(args.out).with_suffix(".csv"), n_total=n)
    Path(args.out).write_text(rep.to_json())


def _merged(sketches: list[dict]) -> dict[str, float | None]:
    """The hosts' quantile sketches (``Quantiles.to_dict``) merged: p50, p99, max."""
    from etnav.ros.stats import Quantiles

    total = Quantiles()
    for d in sketches:
        total.merge(Quantiles.from_dict(d))
    return total.summary()


def _rss_mb(pid: int) -> float | None:
    """Resident memory of process ``pid``, MB (``/proc/<pid>/status``; None once gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _growth(samples: list[tuple[float, float | None]], warmup: float, reports: float,
            wall: float) -> dict:
    """A process's memory after the warm-up: first and last sample, slope (MB/h)."""
    pts = np.array([(t, m) for t, m in samples if m is not None and t >= warmup])
    if len(pts) < 3:
        return {"samples": len(pts), "growth_mb_per_h": None}
    slope = float(np.polyfit(pts[:, 0], pts[:, 1], 1)[0])  # MB per s of wall time
    per_report = slope * 1e6 / (reports / wall) if reports > 0 else None  # bytes
    return {"samples": len(pts), "rss_first_mb": float(pts[0, 1]),
            "rss_last_mb": float(pts[-1, 1]), "growth_mb_per_h": slope * 3600.0,
            "growth_bytes_per_report": per_report,
            # every sample, warm-up included: (wall s, MB)
            "series": [[round(t, 1), round(m, 2)] for t, m in samples if m is not None]}


def host_groups(n: int, per_host: int) -> list[list[int]]:
    from etnav.ros.hostkeys import host_groups as groups

    return groups(n, per_host)


def bench(n: int, duration: float, per_host: int, profile: str | None = None,
          time_scale: float = 1.0, soak: bool = False, every: float = 5.0,
          warmup: float = 30.0, no_record: bool = False, bag: bool = False,
          bag_split: str | None = None) -> dict:
    import zenoh

    from etnav.ros.link import Endpoint, control_key, free_port, session_config

    with tempfile.TemporaryDirectory(prefix="etnav-bench-live-") as tmp:
        scen = Path(tmp) / f"bench{n}.toml"
        scen.write_text(scenario_toml(n, duration))
        ep = Endpoint(free_port())
        run = uuid.uuid4().hex[:8]
        router = zenoh.open(session_config("router", ep))
        env = dict(os.environ)
        env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
        common = ["--scenario", str(scen), "--port", str(ep.port), "--run", run,
                  "--time-scale", repr(time_scale)]
        procs = []
        hosts = []
        cpu_main0 = time.process_time()  # (the router's threads)
        # the router's CPU in the run itself, from the start message to the end message,
        # the window of the supervisor's and the hosts' (and of the limit's router)
        marks: dict[str, float] = {}
        watch = [router.declare_subscriber(
            control_key(run, w), lambda _s, w=w: marks.setdefault(w, time.process_time()))
            for w in ("start", "end")]
        try:
            for j in range(len(host_groups(n, per_host))):
                out = Path(tmp) / f"host{j}.json"
                hosts.append(out)
                procs.append(subprocess.Popen(
                    [sys.executable, __file__, "--role", "host", *common, "--group", str(j),
                     "--per-host", str(per_host), "--out", str(out)], env=env))
            sup_out = Path(tmp) / "sup.json"
            sup = subprocess.Popen([sys.executable, __file__, "--role", "supervisor", *common,
                                    "--out", str(sup_out), *(["--no-record"] if no_record
                                                             else []),
                                    *(["--bag-dir", str(Path(tmp) / "bag")] if bag else []),
                                    *(["--bag-split", bag_split] if bag and bag_split
                                      else []),
                                    *(["--profile", profile] if profile else [])], env=env)
            procs.append(sup)
            rss: dict[str, list[tuple[float, float | None]]] = {
                "supervisor": [], **{f"host{j}": [] for j in range(len(hosts))}}
            t0 = time.time()
            while soak and sup.poll() is None:  # memory of every process as the run goes
                t = time.time() - t0
                rss["supervisor"].append((t, _rss_mb(sup.pid)))
                for j in range(len(hosts)):
                    rss[f"host{j}"].append((t, _rss_mb(procs[j].pid)))
                time.sleep(every)
            for p in procs:
                p.wait(timeout=duration * 3 + 300)
            cpu_router_all = time.process_time() - cpu_main0
            cpu_router = (marks["end"] - marks["start"] if "start" in marks and "end" in marks
                          else cpu_router_all)
            for w in watch:
                w.undeclare()
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
            router.close()
        s = json.loads(sup_out.read_text())
        reps = [json.loads(h.read_text()) for h in hosts]
        cmds = np.vstack([np.loadtxt(h.with_suffix(".csv"), np.int64, delimiter=",",
                                     skiprows=1, ndmin=2).reshape(-1, 4) for h in hosts])
    summ = s["summary"]
    live = summ["live"]
    wall = summ["wall_time_s"]
    dec = dict((int(q), int(t)) for q, t in s["sent_log"] or [])
    d2r = np.array([(c[2] - dec[int(c[0])]) * 1e-6 for c in cmds if int(c[0]) in dec])
    # the start tick, where every robot's first command goes out at once, apart
    t_dec = np.array([dec[int(c[0])] for c in cmds if int(c[0]) in dec], np.int64)
    first = t_dec == t_dec.min() if t_dec.size else np.zeros(0, bool)
    p2r = (cmds[:, 2] - cmds[:, 1]) * 1e-6
    n_cmd = summ["messages"] + live["stop_commands"]
    ticks = sum(r["ticks"] * r["robots"] for r in reps)  # robot-ticks
    # CPU of every process during the run per report the supervisor received, the
    # commands included: the supervisor's and the hosts' from the start message, the
    # router's (this process's) from the start message to the end message, as the
    # limit's router is counted (with its start-up, the declarations of the robots'
    # publishers and graph tokens: router_with_start_up)
    cpu = {"supervisor": s["cpu"][0], "hosts": [r["cpu_s"] for r in reps],
           "router": cpu_router, "router_with_start_up": cpu_router_all}
    cpu_all = cpu["supervisor"] + sum(cpu["hosts"]) + cpu["router"]
    return {
        "robots": n, "rate_hz": 5.0, "duration_s": duration, "wall_s": wall,
        "robot_hosts": len(reps), "robots_per_host": per_host,
        "offered_reports_per_s": n * 5.0,
        "reports_per_s": live["reports_received"] / wall,
        "commands_per_s": n_cmd / wall,
        "messages_per_s": (live["reports_received"] + n_cmd) / wall,
        "late_reports_share": live["late_reports"] / max(1, ticks),
        "tick_lateness_ms": live["tick_lateness_ms"],
        "decision_to_robot_ms": pct(d2r), "publish_to_robot_ms": pct(p2r),
        "decision_to_robot_start_tick_ms": pct(d2r[first]),
        "decision_to_robot_after_start_ms": pct(d2r[~first]),
        "start_tick_commands": int(first.sum()),
        "commands_received": len(cmds), "commands_sent": n_cmd,
        "host_tick_lateness_ms": _merged([r["tick_lateness_ms"] for r in reps]),
        "watchdog_stops": sum(r["watchdog_stops"] for r in reps),
        # CPU time the supervisor used per tick of its loop (the whole process: its
        # Python thread and Zenoh's; and its Python thread alone): what the machine's
        # load does not change much, unlike the rates above
        "supervisor_cpu_ms_per_tick": 1e3 * s["cpu"][0] / max(1, s["cpu"][2]),
        "supervisor_thread_cpu_ms_per_tick": 1e3 * s["cpu"][1] / max(1, s["cpu"][2]),
        "cpu_s": {"all": cpu_all, **cpu},
        "cpu_us_per_report": cpu_all / max(1, live["reports_received"]) * 1e6,
        "time_scale": time_scale, "supervisor_records": not no_record and not bag,
        # the streamed bag (as etnav supervise --bag): its parts, messages and bytes, and
        # the disk it takes per hour of simulated time
        **({"bag": {**s["bag"], "mb_per_sim_hour": s["bag"]["bytes"] / 1e6 * 3600.0
                    / max(1e-9, summ["sim_time_s"] or 0.0)}} if bag else {}),
        **({"soak": {"warmup_s": warmup, "sample_every_s": every, "processes": {
            k: _growth(v, warmup, live["reports_received"], wall) for k, v in rss.items()}}}
           if soak else {}),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated = wall s")
    ap.add_argument("--per-host", type=int, default=500)
    ap.add_argument("--role", choices=["main", "supervisor", "host"], default="main")
    ap.add_argument("--scenario")
    ap.add_argument("--port", type=int)
    ap.add_argument("--run")
    ap.add_argument("--group", type=int)
    ap.add_argument("--out")
    ap.add_argument("--profile", help="write the supervisor's cProfile stats to PROFILE.<n>")
    ap.add_argument("--time-scale", type=float, default=1.0,
                    help="simulated s per wall s (1: real time)")
    ap.add_argument("--no-record", action="store_true",
                    help="the supervisor keeps no tracks (as etnav supervise without --bag); "
                    "no decision_to_robot_ms then")
    ap.add_argument("--limit", action="store_true",
                    help="also run benchmarks/zenoh_limit.py (Zenoh alone, same topology) "
                    "after each size; cpu_ratio_to_limit: CPU per report, live / limit")
    ap.add_argument("--bag", action="store_true",
                    help="the supervisor streams a ROS 2 bag (as etnav supervise --bag) and "
                    "keeps no tracks; no decision_to_robot_ms then")
    ap.add_argument("--bag-split", help="with --bag: a new part at this size or duration")
    ap.add_argument("--bag-dir", help=argparse.SUPPRESS)  # (the supervisor role's)
    ap.add_argument("--soak", action="store_true",
                    help="sample every process's resident memory; its growth in MB/h")
    ap.add_argument("--sample-every", type=float, default=5.0, help="wall s between samples")
    ap.add_argument("--warmup", type=float, default=30.0,
                    help="wall s left out of the growth (start-up)")
    args = ap.parse_args()
    if args.role == "supervisor":
        return role_supervisor(args)
    if args.role == "host":
        return role_host(args)
    t0 = time.time()
    load0 = os.getloadavg()[0]
    if args.time_scale <= 0 or args.sample_every <= 0 or args.warmup < 0:
        ap.error("--time-scale and --sample-every must be > 0, --warmup >= 0")
    rows = []
    for n in args.n:
        row = bench(n, args.duration, args.per_host, args.profile, args.time_scale, args.soak,
                    args.sample_every, args.warmup, args.no_record, args.bag, args.bag_split)
        if args.limit:  # Zenoh alone in the same topology, right after, same window
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            import zenoh_limit

            lim = zenoh_limit.bench(n, args.duration / args.time_scale, args.per_host,
                                    sizes=[len(g) for g in host_groups(n, args.per_host)])
            row["limit"] = lim
            row["cpu_ratio_to_limit"] = row["cpu_us_per_report"] / lim["cpu_us_per_report"]
        rows.append(row)
    print(json.dumps({"benchmark": "live link on loopback", "cpus": os.cpu_count(),
                      "load_avg_1m_at_start": load0, "load_avg_1m_at_end": os.getloadavg()[0],
                      "elapsed_s": time.time() - t0, "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
