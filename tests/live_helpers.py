"""Helpers of the live-link tests: a client session on a router that is still starting."""

from __future__ import annotations

import time
from typing import Any

from etnav.ros.link import Endpoint, session_config


def client_when_up(port: int, timeout: float = 60.0) -> Any:
    """A Zenoh client session on the loopback router at ``port``, opened as soon as the
    router listens (a live run started in another thread opens it); fails the test after
    ``timeout`` s."""
    import zenoh

    t0 = time.time()
    while True:
        try:
            return zenoh.open(session_config("client", Endpoint(port)))
        except zenoh.ZError:
            if time.time() - t0 > timeout:
                raise AssertionError(f"no router on port {port} within {timeout} s") from None
            time.sleep(0.2)


def overhear(port: int, keys: list[str], run: Any, timeout: float = 300.0
             ) -> tuple[Any, list[tuple[str, bytes]]]:
    """Call ``run()`` (a live run whose router listens at ``port``) in a thread while a
    client session records every sample on ``keys``; ``(run's result, [(key,
    payload)])`` in arrival order. Fails the test if the run is not over in ``timeout``."""
    import threading

    out: dict[str, Any] = {}
    th = threading.Thread(target=lambda: out.update(r=run()))
    th.start()
    seen: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on(sample: Any) -> None:
        with lock:
            seen.append((str(sample.key_expr), bytes(sample.payload.to_bytes())))

    sess = client_when_up(port)
    subs = [sess.declare_subscriber(k, on) for k in keys]
    th.join(timeout=timeout)
    assert not th.is_alive(), f"the run was not over within {timeout} s"
    time.sleep(0.2)
    for s in subs:
        s.undeclare()
    sess.close()
    with lock:
        return out["r"], list(seen)
