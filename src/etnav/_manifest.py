"""What an output folder records about how it was made: ``manifest.json``.

The commands that write a folder (``etnav reproduce``, ``fleet --out``, ``robustness``)
write :func:`manifest` beside their results, so that ``etnav report`` can show the exact
command and versions and a reader can rerun it.
"""

from __future__ import annotations

import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from ._atomic import atomic_write_text
from ._version import __version__

__all__ = ["MANIFEST", "manifest", "versions", "write_manifest"]

#: The file name of the manifest in an output folder.
MANIFEST = "manifest.json"

#: Distributions whose versions decide the numbers (and the figures) of a run.
_DISTS = ("numpy", "numba", "scipy", "pandas", "pyarrow", "matplotlib", "dask")


def versions() -> dict[str, str]:
    """``{name: version}`` of etnav, Python, the platform and the numerical libraries
    (``"not installed"`` for a missing one)."""
    out = {"etnav": __version__, "python": platform.python_version(),
           "platform": platform.platform()}
    for d in _DISTS:
        try:
            out[d] = metadata.version(d)
        except metadata.PackageNotFoundError:
            out[d] = "not installed"
    return out


def manifest(command: str, rerun: list[str], **extra: Any) -> dict[str, Any]:
    """The manifest of a folder: the ``command`` name, the arguments that rerun it
    (``rerun``, after ``etnav``: the options that decide the results, as given),
    :func:`versions`, and ``extra`` (JSON-ready)."""
    return {"command": command, "rerun": ["etnav", *rerun], "versions": versions(), **extra}


def write_manifest(folder: str | Path, command: str, rerun: list[str], **extra: Any) -> Path:
    """Write :func:`manifest` as ``folder/manifest.json`` (atomically) and return its path."""
    path = Path(folder) / MANIFEST
    atomic_write_text(path, json.dumps(manifest(command, rerun, **extra), indent=1))
    return path
