"""The report page of an output folder: ``etnav report DIR``.

* :mod:`etnav.report.read`: which command wrote the folder, its tables (each cell
  traced to its file), settings, manifest and the rerun command
  (:mod:`etnav.report.read_stages`: the robustness studies over the stages; a folder may
  hold several studies, of one kind too, and the page shows each).
* :mod:`etnav.report.figures`: the interactive Plotly figures of each kind of folder
  (:mod:`etnav.report.figures_stages`: those of the studies over the stages).
* :mod:`etnav.report.html`: the self-contained page (plotly.js and the data embedded).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["make_report"]


def make_report(folder: str | Path, out: str | Path | None = None, *,
                notes: list[str] | None = None) -> Path:
    """Write the report page of an output folder of ``etnav reproduce``, ``compare``,
    ``fleet --out`` or ``robustness --out`` (any of its three studies, or several in one
    folder).

    Parameters
    ----------
    folder
        The output folder (its kind is found from the files in it).
    out
        The HTML file to write; default ``folder/report.html``.
    notes
        A list the reader's notes on the folder are appended to (:attr:`Folder.notes`:
        no file records, a recorded file missing); they are in the page too.

    Returns
    -------
    Path
        The page written: one file that opens offline (nothing is fetched).

    Raises
    ------
    ValidationError
        Not an output folder of a known kind; a
        :class:`~etnav.errors.ConfigError` where a file of it is damaged or differs from
        what etnav recorded (the message names the file).
    """
    from .figures import figures
    from .html import page, write
    from .read import read_folder

    f = read_folder(folder)
    if notes is not None:
        notes.extend(f.notes)
    target = Path(folder) / "report.html" if out is None else Path(out)
    return write(page(f, figures(f)), target)
