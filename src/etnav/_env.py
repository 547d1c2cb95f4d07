"""Environment variables read before anything is compiled (imported first by ``etnav``).

Numba reads ``NUMBA_NUM_THREADS`` when it is imported and raises a bare
``ValueError`` for a value below 1, so ``import etnav`` (and every ``etnav`` command)
would end in a traceback. We check the value first and report it like any other bad
input: a :class:`~etnav.errors.ConfigError` from Python, or, when the process is the
``etnav`` command itself, one line ``error: ...`` on stderr and exit code 2 (the CLI's
``main`` cannot catch it: the package, and Numba with it, is imported before ``main``
runs).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .errors import ConfigError

__all__ = ["check_environment", "numba_threads_error"]


def numba_threads_error(environ: dict[str, str] | os._Environ[str] = os.environ,
                        ) -> ConfigError | None:
    """The error for an invalid ``NUMBA_NUM_THREADS``, or ``None`` if it is unset or valid.

    Parameters
    ----------
    environ
        The environment to read (default: the process's).

    Returns
    -------
    ConfigError or None
        Allowed: an integer >= 1 (Numba accepts more threads than cores, so that is
        not an error; the message names the machine's core count as a guide).
    """
    raw = environ.get("NUMBA_NUM_THREADS")
    if raw is None:
        return None
    try:
        n = int(raw.strip())
    except ValueError:
        n = 0
    if n >= 1:
        return None
    cores = os.cpu_count() or 1
    return ConfigError("NUMBA_NUM_THREADS", raw,
                       f"an integer >= 1, e.g. 1..{cores} (this machine has {cores} CPU cores); "
                       "or leave it unset")


def _is_cli() -> bool:
    """Whether this process is the ``etnav`` command (console script or ``python -m etnav``)."""
    if Path(sys.argv[0]).name in ("etnav", "etnav.exe"):
        return True
    orig = list(getattr(sys, "orig_argv", []))
    if "-m" in orig[:-1]:
        mod = orig[orig.index("-m") + 1]
        return mod == "etnav" or mod.startswith("etnav.")
    return False


def check_environment() -> None:
    """Raise :class:`~etnav.errors.ConfigError` (or, in the CLI, exit 2) on a bad environment."""
    err = numba_threads_error()
    if err is None:
        return
    if _is_cli():
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2)
    raise err


check_environment()
