"""Colours and label placement the figures share.

:data:`PALETTE` is the Okabe-Ito palette without its light colours (yellow, sky blue,
orange), completed with two of Paul Tol's dark colours: distinguishable with the common
colour-vision deficiencies, and each at least :data:`MIN_CONTRAST` against white
(WCAG 2.1, non-text contrast). :func:`place_labels` offsets annotations so that they do
not overlap each other or the points they must not hide.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from matplotlib.colors import to_rgb
from matplotlib.transforms import Bbox

__all__ = ["MIN_CONTRAST", "PALETTE", "contrast_on_white", "marker_boxes", "place_labels"]

#: Colours of lines and markers on white, in order of use.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#000000", "#882255", "#999933",
           "#332288")
#: WCAG 2.1's smallest contrast ratio for graphical objects (success criterion 1.4.11).
MIN_CONTRAST = 3.0


def contrast_on_white(colour: Any) -> float:
    """WCAG 2.1 contrast ratio of ``colour`` (any Matplotlib colour) against white:
    ``1.05 / (L + 0.05)`` with ``L`` the relative luminance of the sRGB colour."""
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in to_rgb(colour)]
    lum = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]
    return 1.05 / (lum + 0.05)


#: Offsets (points) tried in turn for a label, with its alignment.
_OFFSETS = ((6, 6, "left", "bottom"), (6, -6, "left", "top"), (-6, 6, "right", "bottom"),
            (-6, -6, "right", "top"), (10, 16, "left", "bottom"), (10, -16, "left", "top"),
            (-10, 16, "right", "bottom"), (-10, -16, "right", "top"),
            (18, 0, "left", "center"), (-18, 0, "right", "center"))


def place_labels(ax: Any, renderer: Any, xy: Sequence[tuple[float, float]],
                 texts: Sequence[str], *, avoid: Sequence[Bbox] = (), skip: bool = True,
                 **kw: Any) -> list[Any]:
    """Annotate each point ``xy[i]`` with ``texts[i]`` at the first offset of a fixed
    list where the label overlaps no label placed before, none of ``avoid`` (display
    boxes, e.g. of markers) and stays inside the axes. A label with no free offset is
    left out when ``skip``, else drawn at the first offset. Returns the annotations
    drawn; ``kw`` goes to :meth:`~matplotlib.axes.Axes.annotate`."""
    taken = list(avoid)
    frame = ax.get_window_extent(renderer)
    drawn = []
    for p, s in zip(xy, texts, strict=True):
        placed = None
        for dx, dy, ha, va in _OFFSETS:
            t = ax.annotate(s, p, xytext=(dx, dy), textcoords="offset points", ha=ha,
                            va=va, **kw)
            box = t.get_window_extent(renderer).expanded(1.06, 1.15)
            inside = (frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0
                      and box.y1 <= frame.y1)
            if inside and not any(box.overlaps(b) for b in taken):
                placed = t
                taken.append(box)
                break
            t.remove()
        if placed is None and not skip:
            dx, dy, ha, va = _OFFSETS[0]
            placed = ax.annotate(s, p, xytext=(dx, dy), textcoords="offset points", ha=ha,
                                 va=va, **kw)
            taken.append(placed.get_window_extent(renderer))
        if placed is not None:
            drawn.append(placed)
    return drawn


def marker_boxes(ax: Any, x: Any, y: Any, half: float = 4.0) -> list[Bbox]:
    """Display boxes ``2 half`` pixels wide around the data points ``(x, y)``."""
    import numpy as np

    pts = ax.transData.transform(np.column_stack([np.asarray(x, float), np.asarray(y, float)]))
    return [Bbox.from_bounds(px - half, py - half, 2 * half, 2 * half) for px, py in pts]
