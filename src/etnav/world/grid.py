"""Occupancy grids: the ROS ``map_server`` map format, and the distance field the
planner and the clearance checks use.

A map is a YAML file (``image``, ``resolution``, ``origin``, ``occupied_thresh``,
``free_thresh``, ``negate``, ``mode``) beside a PGM or PNG image, read with Pillow, as
``map_server`` reads it (https://wiki.ros.org/map_server, "Map format"): a pixel's
occupancy probability is ``p = (255 - v) / 255`` (``v / 255`` with ``negate: 1``) for
a grey level ``v``; ``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, else
unknown (``mode: trinary``, the default; ``mode: scale`` thresholds the same way here,
its intermediate values only matter to costmaps). ``mode: raw`` reads ``v`` as the
occupancy in percent (0-100, anything else unknown). The image's top row is the map's
far edge: row 0 of :attr:`OccupancyGrid.state` is the bottom row (``y`` grows with the
row index), and ``origin`` is the pose ``[x, y, yaw]`` (m, m, rad) of the lower-left
pixel's corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, ValidationError

F = NDArray[np.float64]

FREE, UNKNOWN, OCCUPIED = 0, -1, 100  # nav_msgs/OccupancyGrid's values

#: The built-in maps (``scripts/make_maps.py`` writes them): a name here is a map.
MAPS = Path(__file__).resolve().parent / "maps"

_KEYS = ("image", "resolution", "origin", "occupied_thresh", "free_thresh", "negate", "mode")


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid.

    Attributes
    ----------
    state : (rows, cols) int8 array
        ``0`` free, ``100`` occupied, ``-1`` unknown; row 0 is the bottom row.
    resolution : float
        Cell size, m (> 0).
    origin : (x, y, yaw)
        World pose of the lower-left corner of cell ``(0, 0)``: m, m, rad.
    """

    state: NDArray[np.int8]
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = ""
    _dist: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        st = np.asarray(self.state)
        if st.ndim != 2 or min(st.shape) < 1:
            raise ValidationError("map.state.shape", st.shape, "a non-empty 2-D grid",
                                  where=self.source)
        if not (isinstance(self.resolution, int | float) and math.isfinite(self.resolution)
                and self.resolution > 0):
            raise ValidationError("resolution", self.resolution, "a finite number > 0 (m)",
                                  where=self.source)
        o = tuple(float(v) for v in self.origin)
        if len(o) != 3 or not all(math.isfinite(v) for v in o):
            raise ValidationError("origin", self.origin, "[x, y, yaw], finite (m, m, rad)",
                                  where=self.source)
        object.__setattr__(self, "state", np.ascontiguousarray(st, dtype=np.int8))
        object.__setattr__(self, "origin", o)
        object.__setattr__(self, "resolution", float(self.resolution))
        self.state.setflags(write=False)

    def __getstate__(self) -> dict[str, Any]:
        # without the distance fields it caches: a grid sent to a worker (a study's
        # cells on Dask) is its cells, not 24 bytes more per cell
        return {**self.__dict__, "_dist": {}}

    @property
    def shape(self) -> tuple[int, int]:
        return self.state.shape  # type: ignore[return-value]

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height of the map, m."""
        return self.shape[1] * self.resolution, self.shape[0] * self.resolution

    def to_cell(self, xy: Any) -> NDArray[np.float64]:
        """World points ``(..., 2)`` (m) -> fractional cell coordinates ``(..., 2)`` as
        ``[row, col]``; cell ``(i, j)`` covers ``[i, i + 1) x [j, j + 1)``."""
        p = np.asarray(xy, dtype=np.float64) - self.origin[:2]
        c, s = math.cos(self.origin[2]), math.sin(self.origin[2])
        u = c * p[..., 0] + s * p[..., 1]  # into the map's frame
        v = -s * p[..., 0] + c * p[..., 1]
        return np.stack([v, u], axis=-1) / self.resolution

    def to_world(self, rc: Any) -> NDArray[np.float64]:
        """Fractional cell coordinates ``(..., 2)`` ``[row, col]`` -> world points (m);
        ``rc + 0.5`` is a cell's centre."""
        q = np.asarray(rc, dtype=np.float64) * self.resolution
        c, s = math.cos(self.origin[2]), math.sin(self.origin[2])
        x = c * q[..., 1] - s * q[..., 0] + self.origin[0]
        y = s * q[..., 1] + c * q[..., 0] + self.origin[1]
        return np.stack([x, y], axis=-1)

    def centres(self) -> NDArray[np.float64]:
        """World coordinates of every cell's centre, ``(rows, cols, 2)`` (m)."""
        r, c = np.mgrid[0:self.shape[0], 0:self.shape[1]]
        return self.to_world(np.stack([r + 0.5, c + 0.5], axis=-1))

    def inside(self, xy: Any) -> NDArray[np.bool_]:
        """Whether world points ``(..., 2)`` lie on the map."""
        rc = self.to_cell(xy)
        return ((rc[..., 0] >= 0) & (rc[..., 0] < self.shape[0]) & (rc[..., 1] >= 0)
                & (rc[..., 1] < self.shape[1]))

    def blocked(self, unknown_blocks: bool = True) -> NDArray[np.bool_]:
        """Occupied cells (and unknown ones, by default: a robot does not drive there)."""
        return (self.state == OCCUPIED) | ((self.state == UNKNOWN) & unknown_blocks)

    def distance(self, unknown_blocks: bool = True) -> F:
        """Per cell, the distance (m) from its centre to the nearest blocked cell's
        centre (``scipy.ndimage.distance_transform_edt``); ``inf`` on a map with none.
        Cached per grid."""
        if unknown_blocks not in self._dist:
            from scipy.ndimage import distance_transform_edt

            b = self.blocked(unknown_blocks)
            d = (np.full(self.shape, np.inf) if not b.any() else
                 distance_transform_edt(~b) * self.resolution)
            d.setflags(write=False)
            self._dist[unknown_blocks] = d
        return self._dist[unknown_blocks]

    def cell(self, xy: Any) -> tuple[int, int]:
        """The ``(row, col)`` of the cell holding the world point ``xy`` (m)."""
        r, c = np.floor(self.to_cell(np.asarray(xy, dtype=np.float64)))
        return int(r), int(c)

    def clearance(self, unknown_blocks: bool = True) -> F:
        """Per cell, a lower bound on the distance (m) from any point of it to a blocked
        cell: the distance field less a cell diagonal (a point and a blocked cell's edge
        may be that much closer than the two centres)."""
        key = ("clearance", unknown_blocks)
        if key not in self._dist:
            c = self.distance(unknown_blocks) - self.resolution * math.sqrt(2.0)
            c.setflags(write=False)
            self._dist[key] = c
        return self._dist[key]

    def clearance_at(self, xy: Any, unknown_blocks: bool = True) -> F:
        """:meth:`clearance` at world points ``(..., 2)``; ``-inf`` off the map."""
        rc = np.floor(self.to_cell(xy)).astype(np.int64)
        ok = self.inside(xy)
        r = np.clip(rc[..., 0], 0, self.shape[0] - 1)
        c = np.clip(rc[..., 1], 0, self.shape[1] - 1)
        return np.where(ok, self.clearance(unknown_blocks)[r, c], -np.inf)


def _number(doc: dict[str, Any], key: str, where: str, low: float, high: float,
            default: float | None = None) -> float:
    v = doc.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
            or not low <= v <= high:
        raise ConfigError(key, v, f"a number in [{low:g}, {high:g}]", where=where)
    return float(v)


def builtin_maps() -> list[str]:
    """Names of the built-in maps (``etnav plan warehouse ...``)."""
    return sorted(p.stem for p in MAPS.glob("*.yaml"))


def load_map(path: str | Path) -> OccupancyGrid:
    """Read a ``map_server`` YAML file and its image (see module doc); a name without a
    suffix that is a built-in map (:func:`builtin_maps`) reads that one.

    Raises
    ------
    ConfigError
        A missing or unreadable file, malformed YAML, an unknown key, a missing
        ``image``/``resolution``/``origin``, a non-positive resolution, thresholds outside
        [0, 1] or ``free_thresh >= occupied_thresh``, an unknown ``mode``, an image
        Pillow cannot read; the message names the file and the field.
    """
    import yaml
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    if not p.suffix and not p.exists() and str(path) in builtin_maps():
        p = MAPS / f"{path}.yaml"
    where = str(path)
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError("map", str(path), f"a readable map YAML file ({exc.strerror}) or "
                          "a built-in map: " + ", ".join(builtin_maps())) from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError("map", str(p), f"valid YAML ({first})") from None
    if not isinstance(doc, dict):
        raise ConfigError("map", type(doc).__name__, "a YAML mapping of "
                          + ", ".join(_KEYS), where=where)
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise ConfigError(unknown[0], doc[unknown[0]], "one of the map_server keys "
                          + ", ".join(_KEYS), where=where)
    for key in ("image", "resolution", "origin"):
        if key not in doc:
            raise ConfigError(key, "missing", "present in a map_server YAML", where=where)
    if not isinstance(doc["image"], str) or not doc["image"]:
        raise ConfigError("image", doc["image"], "an image file name", where=where)
    res = doc["resolution"]
    if isinstance(res, bool) or not isinstance(res, int | float) or not math.isfinite(res) \
            or res <= 0:
        raise ConfigError("resolution", res, "a finite number > 0 (m per cell)", where=where)
    origin = doc["origin"]
    if not (isinstance(origin, list) and len(origin) == 3 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in origin)):
        raise ConfigError("origin", origin, "[x, y, yaw], finite numbers (m, m, rad)",
                          where=where)
    occ = _number(doc, "occupied_thresh", where, 0.0, 1.0, 0.65)
    free = _number(doc, "free_thresh", where, 0.0, 1.0, 0.196)
    if not free < occ:
        raise ConfigError("free_thresh", free, f"below occupied_thresh = {occ:g}", where=where)
    negate = doc.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise ConfigError("negate", negate, "0 or 1", where=where)
    mode = doc.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise ConfigError("mode", mode, "one of 'trinary', 'scale', 'raw'", where=where)
    img_path = (p.parent / doc["image"]) if not Path(doc["image"]).is_absolute() \
        else Path(doc["image"])
    try:
        with Image.open(img_path) as im:
            has_alpha = "A" in im.getbands()
            grey = np.asarray(im.convert("LA" if has_alpha else "L"), dtype=np.float64)
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError,
            Image.DecompressionBombError) as exc:  # Pillow's errors for a damaged file
        raise ConfigError("image", str(img_path), f"a PGM or PNG image Pillow reads "
                          f"({type(exc).__name__})", where=where) from None
    v = grey[..., 0] if grey.ndim == 3 else grey
    if mode == "raw":
        state = np.where(v <= 100, np.where(v > occ * 100, OCCUPIED, np.where(
            v < free * 100, FREE, UNKNOWN)), UNKNOWN)
    else:
        prob = v / 255.0 if negate else (255.0 - v) / 255.0
        state = np.where(prob > occ, OCCUPIED, np.where(prob < free, FREE, UNKNOWN))
        if grey.ndim == 3:  # a transparent pixel is unknown (map_server's rule)
            state = np.where(grey[..., 1] == 0, UNKNOWN, state)
    return OccupancyGrid(state=np.flipud(state).astype(np.int8), resolution=float(res),
                         origin=(float(origin[0]), float(origin[1]), float(origin[2])),
                         source=where)


def save_map(grid: OccupancyGrid, path: str | Path) -> Path:
    """Write ``grid`` as a ``map_server`` YAML file and a PGM image beside it (free 254,
    occupied 0, unknown 205, as ``map_saver`` writes them); returns the YAML's path."""
    import yaml
    from PIL import Image

    p = Path(path)
    img = np.full(grid.shape, 205, np.uint8)
    img[grid.state == FREE] = 254
    img[grid.state == OCCUPIED] = 0
    Image.fromarray(np.flipud(img)).save(p.with_suffix(".pgm"))
    doc = {"image": p.with_suffix(".pgm").name, "resolution": grid.resolution,
           "origin": list(grid.origin), "negate": 0, "occupied_thresh": 0.65,
           "free_thresh": 0.196, "mode": "trinary"}
    p.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return p
