"""Synthetic ZInD tours: determinism, ZInD structure, visible-layout geometry, and image edges vs GT."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from shapely.geometry import Polygon

from gprcli.data.synth import synthesize, tour_id
from gprcli.data.synth_rooms import random_room, visibility_polygon
from gprcli.errors import InputError
from gprcli.geometry.equirect import column_centres, depth_to_boundary_v, v_to_row
from gprcli.geometry.polygon import horizon_depth

SIZE = (256, 128)


@pytest.fixture(scope="module")
def tours(tmp_path_factory) -> list[Path]:
    return synthesize(tmp_path_factory.mktemp("synth"), tours=6, seed=7, size=SIZE)


def _panos(tour: Path) -> list[dict]:
    data = json.loads((tour / "zind_data.json").read_text())
    return [p for cr in data["merger"]["floor_01"].values() for pr in cr.values() for p in pr.values()]


def _local_to_camera(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    return np.stack([-p[:, 0], p[:, 1]], -1)  # ZInD local (x, y) -> our (X, Z) = (-x, y)


def test_same_seed_same_bytes(tmp_path: Path) -> None:
    a = synthesize(tmp_path / "a", tours=2, seed=3, size=SIZE)
    b = synthesize(tmp_path / "b", tours=2, seed=3, size=SIZE, workers=2)
    assert [p.name for p in a] == [tour_id(3, 0), tour_id(3, 1)]
    for ta, tb in zip(a, b, strict=True):
        files_a = sorted(f.relative_to(ta) for f in ta.rglob("*") if f.is_file())
        files_b = sorted(f.relative_to(tb) for f in tb.rglob("*") if f.is_file())
        assert files_a == files_b
        for f in files_a:
            assert (ta / f).read_bytes() == (tb / f).read_bytes(), f
    c = synthesize(tmp_path / "c", tours=1, seed=4, size=SIZE)
    assert (c[0] / "zind_data.json").read_bytes() != (a[0] / "zind_data.json").read_bytes()


def test_zind_structure(tours: list[Path]) -> None:
    for tour in tours:
        data = json.loads((tour / "zind_data.json").read_text())
        assert set(data) >= {"scale_meters_per_coordinate", "merger", "redraw"}
        assert 1.2 <= data["scale_meters_per_coordinate"]["floor_01"] <= 1.7
        panos = _panos(tour)
        assert 2 <= len(panos) <= 5
        for cr_name, cr in data["merger"]["floor_01"].items():
            assert cr_name.startswith("complete_room_")
            for pr_name, pr in cr.items():
                assert pr_name.startswith("partial_room_")
                assert sum(p["is_primary"] for p in pr.values()) == 1
                for pano_name, p in pr.items():
                    assert pano_name.startswith("pano_")
                    assert p["camera_height"] == 1.0 and p["is_inside"] and p["floor_number"] == 1
                    assert 2.3 / 1.7 - 1e-9 <= p["ceiling_height"] <= 3.2 / 1.2 + 1e-9
                    assert p["image_path"] == f"panos/floor_01_{pr_name}_{pano_name}.jpg"
                    assert (tour / p["image_path"]).is_file()
                    img = cv2.imread(str(tour / p["image_path"]))
                    assert img.shape == (SIZE[1], SIZE[0], 3)
                    fpt = p["floor_plan_transformation"]
                    assert set(fpt) == {"translation", "rotation", "scale"} and fpt["scale"] == 1.0
                    for key in ("layout_raw", "layout_complete", "layout_visible"):
                        lay = p[key]
                        assert len(lay["vertices"]) >= 3
                        for kind in ("doors", "windows", "openings"):
                            assert len(lay[kind]) % 3 == 0  # ZInD triples: two end points, (bottom, top) z
                            for z in lay[kind][2::3]:
                                assert -1.0 - 1e-9 <= z[0] < z[1] <= p["ceiling_height"] - 1.0 + 1e-9
                    assert p["layout_complete"]["internal"] == []
                    # the camera is at local (0, 0), inside its partial room and the complete room
                    assert (
                        Polygon(p["layout_raw"]["vertices"])
                        .buffer(1e-6)
                        .contains(Polygon([(0, 0), (1e-9, 0), (0, 1e-9)]))
                    )


def test_complete_room_is_one_polygon_in_the_floor_frame(tours: list[Path]) -> None:
    """Mapping every pano's layout_complete to floor coordinates gives the same polygon (ZInD's invariant)."""
    for tour in tours:
        polys = []
        for p in _panos(tour):
            fpt = p["floor_plan_transformation"]
            r = np.radians(fpt["rotation"])
            rot = np.array([[np.cos(r), -np.sin(r)], [np.sin(r), np.cos(r)]])
            g = fpt["scale"] * np.asarray(p["layout_complete"]["vertices"]) @ rot.T + fpt["translation"]
            polys.append(Polygon(g))
        for q in polys[1:]:
            assert polys[0].symmetric_difference(q).area < 1e-9


def test_layout_visible_inside_complete(tours: list[Path]) -> None:
    for tour in tours:
        for p in _panos(tour):
            vis = Polygon(p["layout_visible"]["vertices"])
            comp = Polygon(p["layout_complete"]["vertices"])
            assert vis.is_valid and comp.is_valid
            assert vis.difference(comp).area < 1e-6 * comp.area
            assert vis.area > 0.05 * comp.area
            assert vis.buffer(1e-6).contains(Polygon([(0, 0), (1e-9, 0), (0, 1e-9)]))


def test_visibility_polygon_of_l_room() -> None:
    room = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], dtype=float)
    vis = Polygon(visibility_polygon(room, np.array([3.0, 1.0])))
    # From (3, 1) the reflex corner (2, 2) hides part of the arm: the ray through (2, 2) meets x = 0 at
    # y = 4, so the visible region is the bottom 4 x 2 rectangle plus the triangle (0,2)-(2,2)-(0,4).
    assert vis.within(Polygon(room).buffer(1e-9))
    assert vis.contains(Polygon([[0.1, 0.1], [3.9, 0.1], [3.9, 1.9], [0.1, 1.9]]))
    assert not vis.contains(Polygon([[1.9, 3.9], [1.95, 3.9], [1.95, 3.95]]))
    assert vis.area == pytest.approx(8.0 + 2.0, rel=1e-5)


def test_random_rooms_vary() -> None:
    corners = set()
    splits = 0
    for i in range(40):
        room = random_room(np.random.default_rng([11, i]))
        corners.add(len(room.complete))
        splits += len(room.partials) == 2
        assert 2 <= len(room.cameras) <= 5
        poly = Polygon(room.complete)
        assert poly.is_valid
        for c in room.cameras:  # at least ~0.4 m from every wall
            assert (
                poly.exterior.distance(Polygon([c, c + 1e-9, c + [0, 1e-9]]).centroid) >= 0.39 / room.camera_m
            )
    assert {4, 6, 8} <= corners
    assert splits >= 3


def test_rendered_edges_match_gt(tours: list[Path]) -> None:
    """Image gradient on the GT floor and ceiling boundary rows is >= 3x the median elsewhere (batch mean)."""
    ratios = []
    u = column_centres(SIZE[0])
    for tour in tours:
        for p in _panos(tour):
            gray = cv2.imread(str(tour / p["image_path"]), cv2.IMREAD_GRAYSCALE).astype(np.float32)
            gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0)
            gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1)
            mag = np.hypot(gx, gy)
            depth = horizon_depth(_local_to_camera(p["layout_visible"]["vertices"]), u)
            rows_f = v_to_row(depth_to_boundary_v(depth, 1.0, floor=True), SIZE[1])
            rows_c = v_to_row(depth_to_boundary_v(depth, p["ceiling_height"] - 1.0, floor=False), SIZE[1])
            cols = np.arange(SIZE[0])
            on = np.zeros_like(mag, dtype=bool)
            vals = []
            for rows in (rows_f, rows_c):
                r = np.clip(np.round(rows).astype(int), 1, SIZE[1] - 2)
                vals.append(np.max(np.stack([mag[r + k, cols] for k in (-1, 0, 1)]), axis=0))
                for k in (-2, -1, 0, 1, 2):
                    on[np.clip(r + k, 0, SIZE[1] - 1), cols] = True
            ratios.append(np.mean(np.concatenate(vals)) / max(np.median(mag[~on]), 1e-3))
    assert np.mean(ratios) >= 3.0, ratios


def test_zind_loader_reads_synthetic_tour(tours: list[Path]) -> None:
    zind = pytest.importorskip("gprcli.data.zind")
    for tour in tours[:2]:
        panos = zind.load_tour(tour, require_images=True)
        assert len(panos) == len(_panos(tour))
        for pano in panos:
            assert pano.image_path is not None and pano.image_path.is_file()
            assert pano.layout_visible is not None and pano.meters_per_unit is not None
        pairs = zind.find_pairs(panos)
        assert len(pairs) >= 1


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(InputError):
        synthesize(tmp_path, tours=0, seed=0)
    with pytest.raises(InputError):
        synthesize(tmp_path, tours=1, seed=0, size=(300, 100))
    with pytest.raises(InputError):
        synthesize(tmp_path, tours=1, seed=0, workers=0)


# --------------------------------------------------------------------------------------------------
# The "homes" world: see-through doors and openings, several rooms per tour
# --------------------------------------------------------------------------------------------------
def test_homes_same_seed_same_bytes(tmp_path: Path) -> None:
    a = synthesize(tmp_path / "a", tours=2, seed=3, size=SIZE, world="homes")
    b = synthesize(tmp_path / "b", tours=2, seed=3, size=SIZE, workers=2, world="homes")
    rooms = synthesize(tmp_path / "r", tours=1, seed=3, size=SIZE)
    for ta, tb in zip(a, b, strict=True):
        files_a = sorted(f.relative_to(ta) for f in ta.rglob("*") if f.is_file())
        assert files_a == sorted(f.relative_to(tb) for f in tb.rglob("*") if f.is_file())
        for f in files_a:
            assert (ta / f).read_bytes() == (tb / f).read_bytes(), f
    assert (a[0] / "zind_data.json").read_bytes() != (rooms[0] / "zind_data.json").read_bytes()
    with pytest.raises(InputError):
        synthesize(tmp_path / "x", tours=1, seed=0, world="castles")


@pytest.fixture(scope="module")
def home_tours(tmp_path_factory) -> list[Path]:
    return synthesize(tmp_path_factory.mktemp("homes"), tours=6, seed=11, size=SIZE, world="homes")


def test_homes_load_as_zind(home_tours: list[Path]) -> None:
    from gprcli.data.zind import find_pairs, load_root

    panos = load_root(home_tours[0].parent)
    assert len(panos) == sum(len(_panos(t)) for t in home_tours)
    assert len({p.key for p in panos}) == len(panos)  # pano names are unique within a tour
    assert len({p.room_key for p in panos}) > len(home_tours)  # some tours have several complete rooms
    pairs = find_pairs(panos)
    assert pairs and all(p.a.room_key == p.b.room_key for p in pairs)
    for tour in home_tours:
        for p in _panos(tour):
            vis = Polygon(p["layout_visible"]["vertices"])
            comp = Polygon(p["layout_complete"]["vertices"])
            assert vis.is_valid and comp.is_valid
            assert vis.difference(comp.buffer(1e-7)).area < 1e-6 * comp.area  # (GEOS: exact twins can fail)
            assert comp.buffer(1e-6).contains(Polygon([(0, 0), (1e-9, 0), (0, 1e-9)]))


def test_home_rooms_never_overlap_and_doorways_lie_on_both_walls() -> None:
    from gprcli.data.synth_homes import random_home
    from gprcli.data.synth_rooms import feature_segments

    for i in range(30):
        home = random_home(np.random.default_rng([5, i]))
        polys = [Polygon(r.complete) for r in home.rooms]
        for j, pj in enumerate(polys):
            assert pj.is_valid
            for pk in polys[j + 1 :]:
                assert pj.distance(pk) > 0.04 / home.camera_m  # walls have a thickness
        for link in home.links:
            seg_a = dict((id(f), s) for f, s in feature_segments(home.rooms[link.a]))
            seg_b = dict((id(f), s) for f, s in feature_segments(home.rooms[link.b]))
            fa = home.rooms[link.a].features[link.feature_a]
            fb = home.rooms[link.b].features[link.feature_b]
            assert fa.kind == fb.kind and fa.kind in ("door", "opening")
            assert (fa.z0, fa.z1) == (fb.z0, fb.z1)
            a, b = seg_a[id(fa)], seg_b[id(fb)]
            # the two faces of one doorway: same width, ``thickness`` apart
            assert np.linalg.norm(a[1] - a[0]) == pytest.approx(np.linalg.norm(b[1] - b[0]), abs=1e-6)
            gap = min(np.linalg.norm(a[0] - b[1]), np.linalg.norm(a[0] - b[0]))
            assert gap == pytest.approx(link.thickness, abs=1e-6)


def test_home_sizes_and_kinds() -> None:
    from gprcli.data.synth_homes import random_home

    kinds: dict[str, int] = {}
    longest, closet_cams, shaped_halls = [], 0, 0
    for i in range(80):
        home = random_home(np.random.default_rng([9, i]))
        assert len(home.rooms[0].cameras) >= 2
        for room, kind in zip(home.rooms, home.kinds, strict=True):
            kinds[kind] = kinds.get(kind, 0) + 1
            rect = Polygon(room.complete).minimum_rotated_rectangle
            xy = np.asarray(rect.exterior.coords)[:4] * home.camera_m
            sides = np.linalg.norm(np.diff(np.vstack([xy, xy[:1]]), axis=0), axis=1)
            assert 0.5 <= sides.min() and sides.max() <= 10.6, (i, kind, sides)
            longest.append(sides.max())
            closet_cams += kind == "closet" and len(room.cameras) > 0
            shaped_halls += kind == "hallway" and len(room.complete) >= 6
    assert {"closet", "hallway", "garage", "living", "bedroom", "bathroom"} <= set(kinds)
    assert closet_cams >= 3 and shaped_halls >= 2
    assert max(longest) > 9.0 and np.mean(np.asarray(longest) > 7.0) > 0.05


def _flat_look(look, rng, wall: float, floor: float) -> None:
    from gprcli.data.synth_textures import mip_pyramid

    look.wall = mip_pyramid(np.full((256, 256, 3), wall, np.float32))
    look.floor = mip_pyramid(np.full((256, 256, 3), floor, np.float32))
    look.ceiling = mip_pyramid(np.full((256, 256, 3), wall, np.float32))
    look.skirting_height = 0.0
    look.decals = [None] * len(look.decals)
    look.box_textures = []


def test_open_door_shows_the_room_behind_at_its_true_distance() -> None:
    """A ray through an open door: the image's floor/wall edge is at the far room's wall, the layout's
    at the door (ZInD closes the room across it)."""
    from gprcli.data.synth import home_looks, render_home
    from gprcli.data.synth_homes import Home, Link
    from gprcli.data.synth_rooms import Room, WallFeature

    # Room A: 4 x 3 with a door (x in [1.5, 2.5]) in its wall y = 0; room B behind it, the wall 0.1 thick,
    # B's far wall at y = -3.1. Camera at (2, 1.5) facing -y (yaw 180: the image centre column).
    room_a = Room(
        complete=np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]]),
        partials=[np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])],
        cut=None,
        ceiling=1.7,
        camera_m=1.5,
        cameras=np.array([[2.0, 1.5], [1.0, 2.0]]),
        yaws_deg=np.array([180.0, 0.0]),
        camera_partial=np.array([0, 0]),
        features=[WallFeature("door", 0, 1.5, 2.5, 0.0, 1.4)],
    )
    b_poly = np.array([[0.5, -3.1], [3.5, -3.1], [3.5, -0.1], [0.5, -0.1]])
    room_b = Room(
        complete=b_poly,
        partials=[b_poly],
        cut=None,
        ceiling=1.7,
        camera_m=1.5,
        cameras=np.zeros((0, 2)),
        yaws_deg=np.zeros(0),
        camera_partial=np.zeros(0, int),
        features=[WallFeature("door", 2, 1.0, 2.0, 0.0, 1.4)],  # edge 2: (3.5, -0.1) -> (0.5, -0.1)
    )
    size = (512, 256)
    for see_through, far in ((True, 4.6), (False, 1.5)):
        home = Home(
            rooms=[room_a, room_b], links=[Link(0, 0, 1, 0, 0.1)] if see_through else [], camera_m=1.5
        )
        rng = np.random.default_rng(0)
        looks = home_looks(home, rng)
        for look in looks:
            _flat_look(look, rng, wall=0.9, floor=0.15)
        if not see_through:  # a closed door, painted flat grey on the wall
            looks[0].decals[0] = np.full((8, 8, 3), 0.9, np.float32)
        merger, images = render_home(home, looks, size, rng)
        pano = merger["complete_room_01"]["partial_room_01"]["pano_1"]
        img = cv2.imdecode(np.frombuffer(images[pano["image_path"]], np.uint8), cv2.IMREAD_GRAYSCALE)
        col = size[0] // 2
        profile = img[size[1] // 2 : int(size[1] * 0.85), col - 1 : col + 2].astype(np.float32).mean(axis=1)
        edge_row = size[1] // 2 + int(np.argmax(-np.diff(profile))) + 0.5
        expected = v_to_row(depth_to_boundary_v(np.array([far]), 1.0, floor=True), size[1])[0]
        assert abs(edge_row - expected) <= 1.5, (see_through, edge_row, expected)
        # the annotation is room A's own polygon, closed across the door, with the door on it
        depth = horizon_depth(_local_to_camera(pano["layout_visible"]["vertices"]), column_centres(size[0]))
        assert depth[col] == pytest.approx(1.5, abs=0.02)
        assert Polygon(pano["layout_complete"]["vertices"]).area == pytest.approx(12.0)
        assert len(pano["layout_complete"]["doors"]) == 3


def test_cli_synth_world_option(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from gprcli.cli import app

    runner = CliRunner()
    res = runner.invoke(
        app, ["synth", str(tmp_path / "h"), "--tours", "1", "--size", "128x64", "--world", "homes"]
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "h" / tour_id(0, 0) / "zind_data.json").is_file()
    res = runner.invoke(
        app, ["synth", str(tmp_path / "x"), "--tours", "1", "--size", "128x64", "--world", "caves"]
    )
    assert res.exit_code != 0 and "--world" in res.output
