"""Robot hosts by name prefix (etnav.ros.hostkeys): every robot in one host, hosts of
about the size asked, and key patterns that take a host's robots and no other robot,
checked against a matcher written from Zenoh's ``$*`` rule and against a real router;
two hosts of a live run receive no command of the other's robots."""

from __future__ import annotations

import threading
import time

from hypothesis import given, settings
from hypothesis import strategies as st

from etnav.ros.hostkeys import MAX_PREFIXES, host_groups, key_prefixes, prefix_members


def _matches(pattern: str, i: int) -> bool:
    """Zenoh's rule for one chunk: ``p$*`` is p and anything after it, ``p`` is p."""
    s = str(i)
    return s.startswith(pattern[:-2]) if pattern.endswith("$*") else s == pattern


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12_000), st.integers(1, 800))
def test_groups_partition_and_their_patterns_are_exact(n: int, per_host: int) -> None:
    groups = host_groups(n, per_host)
    assert sorted(i for g in groups for i in g) == list(range(n))
    assert all(1 <= len(g) <= max(per_host, int(1.2 * per_host)) for g in groups)
    # about n / per_host hosts: never more than twice as many, plus one
    assert len(groups) <= 2 * -(-n // per_host) + 1
    if per_host >= 20:  # (tiny hosts split prefixes into many exact names)
        for g in groups:
            pats = key_prefixes(g, n)
            assert pats is not None and len(pats) <= MAX_PREFIXES
            own = set(g)
            for i in range(n):
                assert any(_matches(p, i) for p in pats) == (i in own), (n, per_host, i)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 3000), st.data())
def test_patterns_of_any_set_are_exact_or_none(n: int, data: st.DataObject) -> None:
    a = data.draw(st.integers(0, n - 1))
    b = data.draw(st.integers(a + 1, n))
    pats = key_prefixes(range(a, b), n)
    if pats is not None:
        assert len(pats) <= MAX_PREFIXES
        for i in range(n):
            assert any(_matches(p, i) for p in pats) == (a <= i < b)


def test_prefix_members() -> None:
    assert prefix_members("5", 1000) == [5, *range(50, 60), *range(500, 600)]
    assert prefix_members("0", 10) == [0]
    assert prefix_members("12", 130) == [12, *range(120, 130)]
    assert prefix_members("7", 7) == []


def test_a_real_router_delivers_each_host_its_robots_only() -> None:
    import zenoh

    from etnav.ros import messages as M
    from etnav.ros.link import Endpoint, free_port, open_client, session_config, topic_key

    n = 1200
    groups = host_groups(n, 500)
    assert len(groups) >= 2
    ep = Endpoint(free_port())
    router = zenoh.open(session_config("router", ep))
    try:
        pub = open_client(ep)
        hosts = [open_client(ep) for _ in groups]
        got: list[list[str]] = [[] for _ in groups]
        lock = threading.Lock()
        subs = []
        for j, (h, g) in enumerate(zip(hosts, groups, strict=True)):
            pats = key_prefixes(g, n)
            assert pats is not None

            def on(s, j: int = j) -> None:  # type: ignore[no-untyped-def]
                with lock:
                    got[j].append(str(s.key_expr).split("/")[1])
            subs += [h.declare_subscriber(f"0/robot_{p}/cmd_vel/**", on) for p in pats]
        time.sleep(0.5)
        for i in range(n):
            pub.put(topic_key(f"/robot_{i}/cmd_vel", M.TWIST if i % 2 else M.TWIST_STAMPED),
                    b"x")
        t0 = time.time()
        while sum(map(len, got)) < n and time.time() - t0 < 20:
            time.sleep(0.05)
        time.sleep(0.3)
        for j, g in enumerate(groups):
            assert sorted(got[j]) == sorted(f"robot_{i}" for i in g)  # each once, no other
        for s in subs:
            s.undeclare()
        for sess in [pub, *hosts]:
            sess.close()
    finally:
        router.close()
