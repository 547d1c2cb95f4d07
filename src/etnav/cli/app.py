"""The Typer app of the ``etnav`` script, and what its commands share: :func:`command`
(registration with the one place where user errors become ``error: ...`` and exit code
2), :func:`fail`, the checks of output names, and :func:`main`.

The commands live in :mod:`etnav.cli.simulate`, :mod:`etnav.cli.fleet` and
:mod:`etnav.cli.study`; they import this module, and :mod:`etnav.cli` imports them all
(so registering a command is no import loop).
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import typer
import typer.core

from ..errors import EtnavError, ValidationError

_F = TypeVar("_F", bound=Callable[..., Any])

app = typer.Typer(
    name="etnav",
    help="Event-triggered bounded navigation of unicycle robots.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # plain Click help and usage errors: Typer's Rich formatting imports rich.traceback
    # and rich.markdown (0.3 s of every `etnav --help`)
    rich_markup_mode=None,
    # -h as well as --help, on every command (the convention of the tools people know)
    # (the help uses the terminal's width up to 120 columns: Click's default stops at 80)
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 120},
)


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on one line to stderr and exit with code 2."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def deprecated(old: str, new: str) -> None:
    """Say on stderr, in one line, that the spelling ``old`` is deprecated (it still works
    for one release) and which one replaces it."""
    typer.echo(f"warning: {old} is deprecated; use {new}", err=True)


def note(message: str) -> None:
    """A harmless remark about the options given, on stderr: ``note: message``."""
    typer.echo(f"note: {message}", err=True)


def renamed(command: str, args: list[str]) -> list[str]:
    """The command line ``args`` of ``command`` with the deprecated spellings of
    :data:`etnav.cli._vocabulary.DEPRECATED` replaced by the current ones, each with
    one :func:`deprecated` line: an option renamed (``--tau`` -> ``--delay``, also as
    ``--tau=V``), an option that became the positional SCENARIO (``robot --scenario``),
    a flag dropped (``live --no-secure``, the default) and a folder given to a flag
    (``supervise --secure DIR`` -> ``--secure --secure-dir DIR``, only where DIR is an
    existing folder)."""
    from ._vocabulary import DEPRECATED, FOLDER_OF_FLAG

    table = DEPRECATED.get(command, {})
    out: list[str] = []
    tail: list[str] = []
    said: set[str] = set()

    def warn(old: str, new: str) -> None:
        if old not in said:
            said.add(old)
            deprecated(old, new)

    i = 0
    while i < len(args):
        word = args[i]
        if word == "--":
            out += args[i:]
            break
        name, eq, value = word.partition("=")
        if name in table:
            new = table[name]
            warn(name, new or "nothing (it is the default)")
            if new == "SCENARIO":  # the positional argument now
                if eq:
                    tail.append(value)
                elif i + 1 < len(args):
                    tail.append(args[i + 1])
                    i += 1
            elif new:
                out.append(new + eq + value)
        elif (name in FOLDER_OF_FLAG.get(command, {}) and not eq and i + 1 < len(args)
              and Path(args[i + 1]).is_dir()):
            new = FOLDER_OF_FLAG[command][name]
            warn(f"{name} DIR", f"{name} {new} DIR")
            out += [name, new, args[i + 1]]
            i += 1
        else:
            out.append(word)
        i += 1
    return out + tail


class _Command(typer.core.TyperCommand):
    """A command whose command line is :func:`renamed` before Click reads it."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        return super().parse_args(ctx, renamed(self.name or "", list(args)))


def command(name: str | None = None) -> Callable[[_F], _F]:
    """Register a command on :data:`app`, with the user errors handled here, once.

    An :class:`~etnav.errors.EtnavError` prints ``error: <message>``, an ``OSError``
    ``error: <type>: <message>`` (a command that can name the file at fault catches its
    own), both with exit code 2 and no traceback; the same under ``main`` and under
    Typer's test runner. Deprecated spellings of its options are read as the current
    ones, with a warning (:func:`renamed`).
    """

    def register(fn: _F) -> _F:
        @functools.wraps(fn)  # Typer reads the options from the wrapped signature
        def run(*args: Any, **kwargs: Any) -> Any:
            try:
                return fn(*args, **kwargs)
            except EtnavError as exc:
                fail(str(exc))
            except BrokenPipeError:  # stdout closed by the reader (| head): click's case
                raise
            except OSError as exc:
                fail(f"{type(exc).__name__}: {exc}")

        app.command(name, cls=_Command)(run)
        return fn

    return register


def given(name: str) -> bool:
    """Whether the option whose parameter is ``name`` was given on the command line (not
    its default), for options that apply only with another one (``--fps`` with
    ``--mp4``). False outside a command (a direct call from Python)."""
    import typer.main

    # Typer's own click (Typer may vendor one: then the click package is another)
    current = getattr(typer.main, "get_current_context", None)
    if current is None:  # a Typer that uses the click package: typer.main imports it
        current = typer.main.click.get_current_context  # type: ignore[attr-defined]
    ctx = current(silent=True)
    if ctx is None:
        return False
    source = ctx.get_parameter_source(name)
    return source is not None and source.name == "COMMANDLINE"


def requires(option: str, name: str, other: str, present: bool) -> None:
    """Raise when ``option`` (parameter ``name``) is given without ``other``, the option
    it applies to (``present``: whether that one is given)."""
    if given(name) and not present:
        raise ValidationError(option, "given", f"{option} only with {other} (it does "
                              f"nothing without it)")


def _writable_folder(option: str, value: str, folder: Path) -> None:
    """Raise unless a file can be created in ``folder`` (tried, not guessed: ``os.access``
    says yes to root on a read-only file system)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".etnav-probe-", dir=folder)
    except OSError as exc:
        raise ValidationError(option, value, f"a writable folder (cannot create a file in "
                              f"{folder}: {exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def check_out_file(option: str, value: str, suffixes: tuple[str, ...]) -> Path:
    """Validate an output file name before any work is done, so a long run is not lost.

    Parameters
    ----------
    option
        The option's name (``"--out"``), for the message.
    value
        The name as given.
    suffixes
        Allowed extensions, lower case with the dot (``(".csv", ".parquet")``).

    Returns
    -------
    Path
        The path. Its folder exists and is writable; it is not itself a folder. An
        existing file is overwritten.

    Raises
    ------
    ValidationError
        Empty name, another extension, a folder, or a folder that is missing or
        read-only.
    """
    allowed = "a file name ending in " + ", ".join(suffixes)
    if not value.strip():
        raise ValidationError(option, value, allowed)
    p = Path(value)
    if p.suffix.lower() not in suffixes:
        raise ValidationError(option, value, allowed)
    if p.is_dir():
        raise ValidationError(option, value, "a file name, not a folder")
    parent = p.parent
    if not parent.is_dir():
        raise ValidationError(option, value, f"a file in an existing folder ({parent} "
                              f"{'is not a folder' if parent.exists() else 'does not exist'})")
    _writable_folder(option, value, parent)
    return p


def check_out_folder(option: str, value: str) -> Path:
    """Validate an output folder before any work is done (it is created later, by the writer).

    Parameters
    ----------
    option
        The option's name (``"--out"``), for the message.
    value
        The folder as given.

    Returns
    -------
    Path
        The folder: an existing writable folder, or a name whose nearest existing
        ancestor is a writable folder.

    Raises
    ------
    ValidationError
        Empty name, an existing file, a file on the way, or a read-only place.
    """
    if not value.strip():
        raise ValidationError(option, value, "a folder name")
    p = Path(value)
    if p.exists() and not p.is_dir():
        raise ValidationError(option, value, "a folder (this is an existing file)")
    base = p.absolute()
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise ValidationError(option, value, f"a folder ({base} is a file, not a folder)")
    _writable_folder(option, value, base)
    return p


def check_bag_folder(option: str, value: str) -> Path:
    """The new folder of a ROS 2 bag (``--bag``), checked before any run: it does not
    exist yet, its parent is a folder and a file can be created there (tried); else
    ``error: --bag = PATH could not be written: <reason>`` and exit code 2."""
    from ..ros.bag import check_bag_path

    path = check_bag_path(option, value)
    parent = path.absolute().parent
    try:  # tried, not guessed (see _writable_folder)
        fd, probe = tempfile.mkstemp(prefix=".etnav-probe-", dir=parent)
    except OSError as exc:
        fail(f"{option} = {value!r} could not be written: cannot create a file in {parent} "
             f"({exc.strerror})")
    os.close(fd)
    os.unlink(probe)
    return path


@contextlib.contextmanager
def write_failure(option: str, value: str) -> Iterator[None]:
    """Writing the output of ``option``: an ``OSError`` is ``error: OPTION = VALUE could
    not be written: <reason>`` and exit code 2 (the disk filled up, a permission)."""
    try:
        yield
    except OSError as exc:
        fail(f"{option} = {value!r} could not be written: {exc}")


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``etnav`` script.

    Usage errors (unknown option, bad value type) print one line ``error: ...`` and exit
    with code 2, as etnav's own errors do (:func:`command`). A bad ``NUMBA_NUM_THREADS``
    is reported the same way, by :mod:`etnav._env` when the package is imported (before
    this runs). A broken installed plugin is one ``warning: ...`` line (its run goes on).
    """
    from .. import registry

    registry.warning_lines()
    with _ctrl_c_seen() as seen:
        try:
            rv = app(args=argv, standalone_mode=False)
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(130)
        except Exception as exc:
            # click's UsageError/ClickException (typer may vendor click, so match by shape)
            if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
                typer.echo(f"error: {exc.format_message()}", err=True)
                sys.exit(2)
            if seen:
                # the error followed a Ctrl-C whose KeyboardInterrupt was lost: llvmlite's
                # ctypes callbacks swallow it during a compile, and Numba then fails with
                # "no compiled object yet" (docs/performance.md, "Cold start")
                typer.echo("error: interrupted", err=True)
                sys.exit(130)
            raise
    if rv == 130:  # Typer turns Ctrl-C into Exit(130), which comes back here as a code
        typer.echo("error: interrupted", err=True)
    sys.exit(rv if isinstance(rv, int) else 0)


@contextlib.contextmanager
def _ctrl_c_seen() -> Iterator[list[bool]]:
    """A list that becomes non-empty when SIGINT arrives inside the block; the signal
    still raises KeyboardInterrupt as Python's own handler does. Only where that handler
    is the one in place, in the main thread (elsewhere the list stays empty)."""
    import signal
    import threading

    seen: list[bool] = []
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield seen
        return

    def note(signum: int, frame: Any) -> None:
        seen.append(True)
        signal.default_int_handler(signum, frame)

    signal.signal(signal.SIGINT, note)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _print_version(value: bool) -> None:
    if value:
        from .._version import __version__

        typer.echo(f"etnav {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", help="Print etnav's version and exit.",
                                 is_eager=True, callback=_print_version),
) -> None:
    """Event-triggered bounded navigation of unicycle robots (etnav)."""

