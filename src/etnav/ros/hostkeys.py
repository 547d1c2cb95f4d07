"""Which robots a robot host runs, so that it can subscribe to their commands only.

A host that subscribes to every robot's ``cmd_vel`` (``0/*/cmd_vel/**``) receives the
commands of every other host's robots too and drops them: each command crosses the
router once per host. Zenoh's key expressions have no numeric ranges, but ``$*`` matches
the rest of a chunk: ``0/robot_5$*/cmd_vel/**`` takes ``robot_5``, ``robot_50`` ..
``robot_59``, ``robot_500`` .. ``robot_599``, ... So a host whose robots are every robot
of the scenario whose number starts with some digits needs one subscriber per such
prefix. :func:`host_groups` deals the robots ``0 .. n-1`` out to hosts by decimal
prefix (a prefix's robots stay together, split into longer prefixes where there are
more than a host takes; about ``per_host`` robots a host, at most 1.2 times that), and
:func:`key_prefixes` finds the prefixes of a host's robots (None: too many; the host
then takes the wildcard and drops what is not its own).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

__all__ = ["MAX_PREFIXES", "host_groups", "key_prefixes", "prefix_members", "robot_patterns"]

#: The most subscribers a host declares for its commands before it takes the wildcard.
MAX_PREFIXES = 24


def prefix_members(prefix: str, n: int) -> list[int]:
    """The robots ``0 .. n-1`` whose number starts with ``prefix`` (ascending)."""
    if prefix == "0":
        return [0] if n > 0 else []
    out: list[int] = []
    p = int(prefix)
    scale = 1
    while p * scale < n:  # prefix, then prefix0 .. prefix9, then prefix00 .. prefix99...
        out.extend(range(p * scale, min(n, (p + 1) * scale)))
        scale *= 10
    return out


def _blocks(prefix: str, n: int, cap: int) -> list[tuple[str, list[int]]]:
    """``prefix``'s robots in blocks of at most ``cap``: the whole prefix (``$*``) or,
    where it has more, the exact robot ``prefix`` and the blocks of its ten longer
    prefixes."""
    members = prefix_members(prefix, n)
    if not members:
        return []
    if len(members) <= cap or prefix == "0":
        return [(prefix, members)]
    out: list[tuple[str, list[int]]] = [(f"={prefix}", [int(prefix)])]
    for d in "0123456789":
        out += _blocks(prefix + d, n, cap)
    return out


def host_groups(n: int, per_host: int) -> list[list[int]]:
    """The robots ``0 .. n-1`` dealt out to ``ceil(n / per_host)`` hosts or a few more:
    whole decimal prefixes in order (split where one has more than ``per_host``),
    packed up to ``per_host`` each, or a prefix more while at most 1.2 ``per_host``
    (``per_host`` >= 1; every robot once)."""
    blocks = _blocks("0", n, per_host)
    for d in "123456789":
        blocks += _blocks(d, n, per_host)
    cap = max(per_host, int(1.2 * per_host))
    groups: list[list[int]] = []
    cur: list[int] = []
    for _, members in blocks:
        if cur and (len(cur) >= per_host or len(cur) + len(members) > cap):
            groups.append(cur)
            cur = []
        cur = cur + members
    if cur:
        groups.append(cur)
    return groups


def key_prefixes(robots: Iterable[int], n: int) -> list[str] | None:
    """The name patterns of the robots ``robots`` of a scenario of ``n`` robots, each
    ``"<digits>$*"`` (every robot whose number starts with them) or ``"<digits>"`` (that
    robot): together they match these robots and no other robot of the scenario. None
    where more than :data:`MAX_PREFIXES` would be needed."""
    own = set(robots)
    out: list[str] = []

    def walk(prefix: str) -> bool:
        members = prefix_members(prefix, n)
        if not members or own.isdisjoint(members):
            return True
        if prefix == "0" or own.issuperset(members):
            out.append(prefix if prefix == "0" else f"{prefix}$*")
            return len(out) <= MAX_PREFIXES
        if int(prefix) in own:
            out.append(prefix)
        return all(walk(prefix + d) for d in "0123456789") and len(out) <= MAX_PREFIXES

    if not all(walk(d) for d in "0123456789"):
        return None
    return out


def robot_patterns(names: Sequence[str], n_total: int | None) -> list[str]:
    """The robot chunks of the keys a host of the robots ``names`` subscribes to
    (``robot_<prefix>`` per :func:`key_prefixes`), or ``["*"]`` (every robot): without
    ``n_total``, when the host has all of them, when a name is not ``robot_<i>``, or
    when too many prefixes would be needed."""
    if n_total is None:
        return ["*"]
    own = [int(nm[6:]) for nm in names if nm.startswith("robot_") and nm[6:].isdigit()]
    if len(own) != len(names) or set(own) == set(range(n_total)):
        return ["*"]
    pats = key_prefixes(own, n_total)
    return ["*"] if pats is None else [f"robot_{p}" for p in pats]
