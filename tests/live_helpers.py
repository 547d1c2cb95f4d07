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
