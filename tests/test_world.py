"""Maps, obstacles and the planner (etnav.world), against independent references:
pixel values written by hand, brute-force distances, Shapely's exact distances from the
planned segments to the obstacles, and the closed loop's own paths for the corridor."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from PIL import Image

from etnav.errors import ConfigError, ValidationError
from etnav.world import (
    DEFAULT_CORRIDOR,
    OccupancyGrid,
    empty_grid,
    lateral_deviation,
    load_map,
    obstacles,
    plan_path,
    rasterize,
    save_map,
    segment_clearance,
)
from etnav.world.grid import FREE, OCCUPIED, UNKNOWN, builtin_maps


def _write_map(tmp: Path, pixels: np.ndarray, **keys: object) -> Path:
    Image.fromarray(pixels.astype(np.uint8)).save(tmp / "m.pgm")
    doc = {"image": "m.pgm", "resolution": 0.1, "origin": [1.0, -2.0, 0.0], **keys}
    lines = [f"{k}: {v}" for k, v in doc.items()]
    (tmp / "m.yaml").write_text("\n".join(lines) + "\n")
    return tmp / "m.yaml"


def test_map_server_pixels_thresholds_and_frame(tmp_path: Path) -> None:
    # top image row = far edge: row 0 of the grid is the image's last row
    px = np.array([[254, 0, 205], [0, 254, 254]])
    g = load_map(_write_map(tmp_path, px))
    assert g.state.tolist() == [[OCCUPIED, FREE, FREE], [FREE, OCCUPIED, UNKNOWN]]
    assert g.resolution == 0.1 and g.origin == (1.0, -2.0, 0.0)
    # the lower-left pixel's corner is the origin; a centre is half a cell in
    assert np.allclose(g.to_world([0.5, 0.5]), [1.05, -1.95])
    assert np.allclose(g.to_cell(g.to_world([[1.25, 2.75]])), [[1.25, 2.75]])
    neg = load_map(_write_map(tmp_path, px, negate=1))  # p = v / 255 now
    assert neg.state.tolist() == [[FREE, OCCUPIED, OCCUPIED], [OCCUPIED, FREE, OCCUPIED]]
    raw = load_map(_write_map(tmp_path, np.array([[0, 100, 50, 255]]), mode="raw"))
    assert raw.state.tolist() == [[FREE, OCCUPIED, UNKNOWN, UNKNOWN]]


def test_rotated_origin_round_trips() -> None:
    g = OccupancyGrid(state=np.zeros((4, 5), np.int8), resolution=0.5,
                      origin=(2.0, 1.0, math.pi / 2))
    # yaw 90 deg: the map's x axis (columns) points along world y
    assert np.allclose(g.to_world([0.0, 1.0]), [2.0, 1.5])
    pts = np.random.default_rng(0).uniform(-3, 3, (50, 2))
    assert np.allclose(g.to_world(g.to_cell(pts)), pts)


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    st = np.random.default_rng(1).choice([FREE, OCCUPIED, UNKNOWN], (7, 9)).astype(np.int8)
    g = OccupancyGrid(state=st, resolution=0.05, origin=(-1.0, 2.0, 0.0))
    back = load_map(save_map(g, tmp_path / "saved.yaml"))
    assert np.array_equal(back.state, g.state) and back.origin == g.origin


@pytest.mark.parametrize("text, field", [
    ("image: m.pgm\nresolution: 0\norigin: [0, 0, 0]\n", "resolution"),
    ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
    ("image: m.pgm\nresolution: .nan\norigin: [0, 0, 0]\n", "resolution"),
    ("image: m.pgm\norigin: [0, 0, 0]\n", "resolution"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, .inf, 0]\n", "origin"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", "origin"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 2\n",
     "occupied_thresh"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fuzzy\n", "mode"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 3\n", "negate"),
    ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nresolutoin: 1\n", "resolutoin"),
    ("image: nothere.png\nresolution: 0.1\norigin: [0, 0, 0]\n", "image"),
    ("image: [m.pgm\nresolution: 0.1\n", "map"),
    ("- a\n- b\n", "map"),
])
def test_bad_map_files_name_the_field(tmp_path: Path, text: str, field: str) -> None:
    Image.fromarray(np.full((3, 3), 254, np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(ConfigError) as e:
        load_map(tmp_path / "bad.yaml")
    assert e.value.field == field
    assert "\n" not in str(e.value)


def test_a_file_that_is_not_an_image_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").write_bytes(b"P5 not really")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(ConfigError, match="image"):
        load_map(tmp_path / "m.yaml")


def test_distance_field_against_brute_force() -> None:
    rng = np.random.default_rng(3)
    st = np.where(rng.random((12, 15)) < 0.08, OCCUPIED, FREE).astype(np.int8)
    g = OccupancyGrid(state=st, resolution=0.2)
    c = g.centres()
    occ = c[st == OCCUPIED]
    brute = np.min(np.hypot(*(c[:, :, None, :] - occ[None, None]).transpose(3, 0, 1, 2)),
                   axis=-1)
    assert np.allclose(g.distance(), brute)


def test_obstacles_rasterize_conservatively() -> None:
    obs = obstacles([{"kind": "circle", "center": [2.0, 2.0], "radius": 0.7},
                     {"kind": "box", "min": [3.5, 0.5], "max": [4.5, 3.0], "name": "shelf"},
                     {"kind": "polygon", "points": [[0.5, 3.5], [1.5, 3.5], [1.0, 4.5]]}])
    g = rasterize(empty_grid((0.0, 0.0, 5.0, 5.0), 0.1), obs)
    c = g.centres().reshape(-1, 2)
    d = np.array([min(o.distance(x, y) for o in obs) for x, y in c]).reshape(g.shape)
    half = 0.5 * math.sqrt(2) * 0.1
    assert np.all(g.state[d == 0.0] == OCCUPIED)  # every centre inside is occupied
    assert np.all(g.state[d > half + 1e-9] == FREE)  # nothing beyond half a diagonal
    assert obs[1].name == "shelf" and obs[0].name == "obstacles[0]"


@pytest.mark.parametrize("entry, field", [
    ({"kind": "circle", "center": [0, 0], "radius": 0}, "radius"),
    ({"kind": "circle", "center": [0, float("nan")], "radius": 1}, "center"),
    ({"kind": "box", "min": [1, 1], "max": [0, 2]}, "max"),
    ({"kind": "polygon", "points": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "points"),
    ({"kind": "polygon", "points": [[0, 0], [1, 1]]}, "points"),
    ({"kind": "blob", "center": [0, 0]}, "kind"),
    ({"kind": "circle", "center": [0, 0]}, "radius"),
    ({"kind": "circle", "center": [0, 0], "radius": 1, "height": 2}, "height"),
])
def test_bad_obstacles_name_the_field(entry: dict, field: str) -> None:
    with pytest.raises(ConfigError) as e:
        obstacles([entry])
    assert e.value.field == field


def _room_with_door(door: float) -> tuple[OccupancyGrid, list]:
    """A 10 m x 6 m room split by a wall at x = 5 with a door of width ``door``
    centred at y = 3."""
    obs = obstacles([{"kind": "box", "min": [4.9, 0.0], "max": [5.1, 3 - door / 2],
                      "name": "wall (south)"},
                     {"kind": "box", "min": [4.9, 3 + door / 2], "max": [5.1, 6.0],
                      "name": "wall (north)"}])
    return rasterize(empty_grid((0.0, 0.0, 10.0, 6.0), 0.05), obs), obs


def _exact_clearance(plan, obs) -> float:
    pts = np.vstack([plan.start, plan.waypoints])
    union = shapely.union_all([o.geometry for o in obs])
    return min(float(shapely.distance(union, shapely.LineString([a, b])))
               for a, b in itertools.pairwise(pts))


def test_straight_line_on_an_empty_map() -> None:
    g = empty_grid((0.0, 0.0, 10.0, 10.0), 0.1)
    p = plan_path(g, [1.0, 1.0], [8.0, 5.0])
    assert p.waypoints.tolist() == [[8.0, 5.0]]
    assert p.length == pytest.approx(math.hypot(7.0, 4.0))


def test_the_plan_goes_through_the_door_with_its_corridor() -> None:
    g, obs = _room_with_door(1.6)
    p = plan_path(g, [1.0, 1.0], [9.0, 1.0], obstacles=obs)
    assert p.corridor == DEFAULT_CORRIDOR
    # Shapely's exact distance from every segment to the walls keeps the footprint and
    # the corridor (the grid's bound is below the exact value)
    exact = _exact_clearance(p, obs)
    assert exact >= p.radius + p.corridor - 1e-9
    assert p.clearance <= exact + 1e-9
    assert len(p.waypoints) <= 4  # pruned: not a cell path
    # no shorter than the way through the door's opening
    assert p.length >= math.hypot(4.0, 2.0) + math.hypot(4.0, 2.0) - 1.0


def test_a_narrow_door_keeps_the_radius_but_not_the_corridor() -> None:
    g, obs = _room_with_door(0.8)  # 2 * 0.25 < 0.8 < 2 * (0.25 + 0.2) + cells
    p = plan_path(g, [1.0, 3.0], [9.0, 3.0], obstacles=obs)
    assert p.corridor == 0.0
    assert _exact_clearance(p, obs) >= p.radius - 1e-9


@pytest.mark.parametrize(("door", "start", "goal"), [
    (1.6, [1.0, 1.0], [9.0, 1.0]), (0.8, [1.0, 3.0], [9.0, 3.0]),
    (0.3, [1.0, 3.0], [9.0, 3.0])])
def test_skipping_unreachable_tries_gives_the_plan_of_searching_every_try(
        monkeypatch, door, start, goal) -> None:
    """The planner skips the search of a try whose start and goal are not 8-connected;
    with the labelling made to say "connected" everywhere every try is searched, and the
    plan (or the error) is the same, with searches only where a path was found."""
    import scipy.ndimage
    import skimage.graph

    g, obs = _room_with_door(door)
    built: list[int] = []
    real = skimage.graph.MCP_Geometric

    class Counted(real):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **kw):
            built.append(1)
            super().__init__(*a, **kw)

    def outcome():
        built.clear()
        try:
            p = plan_path(g, start, goal, obstacles=obs)
        except ValidationError as e:
            return ("error", str(e)), len(built)
        return (p.waypoints.tolist(), p.path.tolist(), p.corridor, p.clearance), len(built)

    monkeypatch.setattr(skimage.graph, "MCP_Geometric", Counted)
    skipping, n_skipping = outcome()
    monkeypatch.setattr(scipy.ndimage, "label",
                        lambda a, structure=None: (np.ones(np.shape(a), np.int32), 1))
    every, n_every = outcome()
    assert skipping == every
    assert n_skipping == (0 if skipping[0] == "error" else 1)
    assert n_every >= n_skipping and (door == 1.6 or n_every > n_skipping)


def test_planner_errors_name_the_point_and_the_obstacle() -> None:
    g, obs = _room_with_door(0.3)  # too narrow for a 0.25 m robot
    with pytest.raises(ValidationError, match="reachable") as e:
        plan_path(g, [1.0, 3.0], [9.0, 3.0], obstacles=obs)
    assert e.value.field == "goal"
    with pytest.raises(ValidationError, match=r"wall \(south\)") as e:
        plan_path(g, [5.0, 1.0], [9.0, 3.0], obstacles=obs)
    assert e.value.field == "start"
    with pytest.raises(ValidationError, match="on the map") as e:
        plan_path(g, [1.0, 3.0], [12.0, 3.0])
    assert e.value.field == "goal"
    for bad in ({"radius": 0.0}, {"radius": float("nan")}, {"corridor": -0.1}):
        with pytest.raises(ValidationError, match=next(iter(bad))):
            plan_path(g, [1.0, 3.0], [2.0, 3.0], **bad)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="start"):
        plan_path(g, [1.0, float("inf")], [2.0, 3.0])


def test_segment_clearance_is_a_lower_bound() -> None:
    g, obs = _room_with_door(1.0)
    rng = np.random.default_rng(5)
    union = shapely.union_all([o.geometry for o in obs])
    for _ in range(40):
        a, b = rng.uniform([0.3, 0.3], [9.7, 5.7], (2, 2))
        exact = float(shapely.distance(union, shapely.LineString([a, b])))
        assert segment_clearance(g, a, b) <= exact + 1e-9


def test_farthest_in_sight_is_the_scan_of_segment_clearance() -> None:
    # the reference: from the far end, the first point whose segment keeps `need`
    from etnav.world.planner import farthest_in_sight

    g, _ = _room_with_door(1.0)
    rot = OccupancyGrid(state=g.state, resolution=g.resolution, origin=(0.3, -0.2, 0.4))
    rng = np.random.default_rng(11)
    seen = set()
    for grid in (g, rot):
        for _ in range(30):
            # a random walk, partly off the map, against thresholds around the field's
            path = np.cumsum(rng.normal(0.0, 0.6, (int(rng.integers(3, 40)), 2)), axis=0)
            path += rng.uniform([0.5, 0.5], [9.0, 5.0])
            need = float(rng.uniform(0.0, 0.6))
            for i in range(len(path) - 1):
                ref = next((j for j in range(len(path) - 1, i + 1, -1) if segment_clearance(
                    grid, path[i], path[j]) >= need), i + 1)
                seen.add("next" if ref == i + 1 else "end" if ref == len(path) - 1
                         else "between")
                for batch in (1, 5, 64):
                    assert farthest_in_sight(grid, path, i, need, batch=batch) == ref
    assert seen == {"next", "between", "end"}


def test_the_default_corridor_covers_law_5s_lateral_deviation() -> None:
    e = np.radians(np.arange(0.0, 181.0, 15.0))
    dev = lateral_deviation(e[:, None], np.array([0.5, 2.0, 8.0])[None, :])
    assert dev.shape == (e.size, 3)
    assert np.all(dev[0] < 1e-9)  # no turn: the path is the segment
    assert dev.max() <= DEFAULT_CORRIDOR
    assert dev.max() > 0.5 * DEFAULT_CORRIDOR  # the corridor is not arbitrary


def test_the_builtin_warehouse_map() -> None:
    assert "warehouse" in builtin_maps()
    g = load_map("warehouse")
    assert g.resolution == 0.05 and g.origin == (-2.0, -5.0, 0.0)
    # a rack between two aisles: the plan goes around it, not through
    p = plan_path(g, [5.0, 3.0], [7.0, 3.0])  # rack 2 at x 5.6-6.4
    assert p.length > 4.0
