"""Synthetic ZInD tours: determinism, ZInD structure, visible-layout geometry, and image edges vs GT."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from gprcli.data.synth import synthesize, tour_id
from gprcli.data.synth.rooms import random_room, visibility_polygon
from gprcli.errors import InputError
from gprcli.geometry.equirect import column_centres, depth_to_boundary_v, lat_to_v, v_to_row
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
    from gprcli.data.synth.homes import random_home
    from gprcli.data.synth.rooms import feature_segments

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
    from gprcli.data.synth.homes import random_home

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


def test_reach_in_closet_cameras_stand_in_its_doorway() -> None:
    """A reach-in closet's cameras stand 1 to 12 cm inside its door line, as in ZInD's closets, so the
    annotation closes across the doorway within that distance; a closet's views come two where they fit,
    so that closets make training pairs (a room with one view makes none)."""
    from gprcli.data.synth.homes import random_home
    from gprcli.data.synth.rooms import feature_segments

    in_doorway = paired = with_cams = 0
    for i in range(60):
        home = random_home(np.random.default_rng([13, i]))
        for link in home.links:
            closet = home.rooms[link.b]
            if home.kinds[link.b] != "closet" or len(closet.cameras) == 0:
                continue
            with_cams += 1
            paired += len(closet.cameras) >= 2
            door = closet.features[link.feature_b]
            p0, p1 = dict((id(f), s) for f, s in feature_segments(closet))[id(door)]
            door_line = LineString([p0, p1])
            poly = Polygon(closet.complete)
            for c in closet.cameras:
                assert poly.contains(Point(c))
                gap = door_line.distance(Point(c)) * home.camera_m
                if gap <= 0.12 + 1e-9:
                    assert gap >= 0.01 - 1e-9 and np.linalg.norm(p1 - p0) * home.camera_m >= 0.65 - 1e-9
                    in_doorway += 1
    assert with_cams >= 10 and paired >= 0.8 * with_cams and in_doorway >= 12


def _flat_look(look, rng, wall: float, floor: float) -> None:
    from gprcli.data.synth.textures import mip_pyramid

    look.wall = mip_pyramid(np.full((256, 256, 3), wall, np.float32))
    look.floor = mip_pyramid(np.full((256, 256, 3), floor, np.float32))
    look.ceiling = mip_pyramid(np.full((256, 256, 3), wall, np.float32))
    look.skirting_height = 0.0
    look.decals = [None] * len(look.decals)
    look.box_textures = []


def test_open_door_shows_the_room_behind_at_its_true_distance() -> None:
    """A ray through an open door: the image's floor/wall edge is at the far room's wall, the layout's
    at the door (ZInD closes the room across it)."""
    from gprcli.data.synth.homes import Home, Link
    from gprcli.data.synth.rooms import Room, WallFeature
    from gprcli.data.synth.tours import home_looks, render_home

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


# --------------------------------------------------------------------------------------------------
# The homes world's look: sun patches, window light, blown-out windows, casings, wall furniture
# --------------------------------------------------------------------------------------------------
def _rounded(value, digits: int = 9):
    """A JSON value with every float rounded to ``digits`` decimals."""
    if isinstance(value, float):
        return round(value, digits) + 0.0  # + 0.0: no -0.0
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v, digits) for v in value]
    return value


def test_rooms_world_is_pinned() -> None:
    """The default world (the shipped weights' training data) renders as before the homes world's look was
    added: its geometry and annotation are pinned, so is the random stream after rendering a panorama
    (the renderer drew nothing more), and its looks carry no homes light. (Pixels are not pinned: OpenCV's
    resampling may change between versions; `gpr synth` byte-identity was checked by hand.)"""
    import hashlib

    from gprcli.data.synth import render_tour
    from gprcli.data.synth.look import make_look
    from gprcli.data.synth.render import render_panorama

    data, _ = render_tour(11, 0, SIZE)
    for cr in data["merger"]["floor_01"].values():
        for pr in cr.values():
            for p in pr.values():
                p.pop("checksum")
    # Rounded to 1e-9: numpy's trigonometry differs in the last bits from one CPU's vector unit to another's.
    assert hashlib.md5(json.dumps(_rounded(data), sort_keys=True).encode()).hexdigest() == "d80d4405e6f6fd16314f62ff48f95ba9"
    rng = np.random.default_rng([11, 0])
    room = random_room(rng)
    look = make_look(room, rng)
    assert look.light is None
    render_panorama(room, look, 0, SIZE, rng)
    assert int(rng.integers(1 << 30)) == 235139356


def _one_room(poly, feature, camera, yaw_deg: float = 0.0):
    """A room of one partial room with one wall feature and one camera."""
    from gprcli.data.synth.rooms import Room

    return Room(
        complete=poly,
        partials=[poly],
        cut=None,
        ceiling=1.7,
        camera_m=1.5,
        cameras=np.array([camera], dtype=np.float64),
        yaws_deg=np.array([yaw_deg]),
        camera_partial=np.array([0]),
        features=[feature],
    )


def _sun_room():
    """A 4 x 3 room, a window in its wall y = 0 (x in [1.5, 2.5], 0.5 to 1.3 high), a camera at (2, 2.2)."""
    from gprcli.data.synth.rooms import WallFeature

    poly = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    return _one_room(poly, WallFeature("window", 0, 1.5, 2.5, 0.5, 1.3), (2.0, 2.2))


def _floor_points(room, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pixel of camera 0: the floor point (x, y) it sees (NaN above the horizon) and its latitude."""
    from gprcli.geometry.equirect import column_to_u, row_to_v, u_to_lon, v_to_lat

    width, height = size
    lon = u_to_lon(column_to_u(np.arange(width), width))
    lat = v_to_lat(row_to_v(np.arange(height), height))
    yaw = np.radians(room.yaws_deg[0])
    lx, ly = -np.sin(lon), np.cos(lon)
    dx, dy = np.cos(yaw) * lx - np.sin(yaw) * ly, np.sin(yaw) * lx + np.cos(yaw) * ly
    with np.errstate(divide="ignore"):
        r = np.where(lat < -0.05, -1.0 / np.tan(lat), np.nan)[:, None]
    t = room.cameras[0]
    return t[0] + r * dx[None], t[1] + r * dy[None], np.broadcast_to(lat[:, None], (height, width))


def test_sun_patch_lights_the_floor_inside_the_projected_window_only() -> None:
    """Sun at 45 degrees straight through the window: the floor is brighter exactly where the window
    projects (x in [1.5, 2.5], y in [0.5, 1.3]: its sill and head heights), and unchanged elsewhere."""
    from gprcli.data.synth.light import SunPatch, sun_floor_map
    from gprcli.data.synth.look import add_home_light, make_look
    from gprcli.data.synth.render import render_panorama

    room = _sun_room()
    rng = np.random.default_rng(0)
    look = make_look(room, rng, painted_open_doors=0.0)
    add_home_light(room, look, rng)
    _flat_look(look, rng, wall=0.6, floor=0.4)
    light = look.light
    light.window_power = np.zeros_like(light.window_power)
    light.bloom = 0.0
    size = (1024, 512)
    images = []
    for sun in ([], [SunPatch(0, np.array([0.0, 1.0]), 1.0, 2.5)]):
        light.sun = sun
        light.sun_map, light.sun_origin = sun_floor_map(room, sun, light.sun_res)
        images.append(render_panorama(room, look, 0, size, np.random.default_rng(1)).astype(np.float32))
    dark, lit = (im.mean(axis=2) for im in images)
    x, y, lat = _floor_points(room, size)
    m = 0.05
    floor = (x > m) & (x < 4 - m) & (y > m) & (y < 3 - m) & (lat > -1.2)  # off the walls and the tripod
    inside = floor & (x > 1.5 + m) & (x < 2.5 - m) & (y > 0.5 + m) & (y < 1.3 - m)
    outside = floor & ~((x > 1.5 - m) & (x < 2.5 + m) & (y > 0.5 - m) & (y < 1.3 + m))
    assert inside.sum() > 500 and outside.sum() > 10_000
    assert np.median(lit[inside] - dark[inside]) > 40
    # outside only the panorama's exposure, which follows its mean level, may move a little
    assert np.percentile(np.abs(lit[outside] - dark[outside]), 99) <= 6


def test_sun_patch_is_clipped_by_the_room() -> None:
    """In an L-shaped room the beam that would reach the other arm crosses a wall: no light there."""
    from gprcli.data.synth.light import SunPatch, sun_floor_map
    from gprcli.data.synth.rooms import WallFeature

    poly = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]])
    window = WallFeature("window", 1, 0.5, 1.5, 0.5, 1.5)  # the wall x = 4, y in [0.5, 1.5]
    room = _one_room(poly, window, (1.0, 1.0))
    travel = np.array([-0.8, 0.6])
    sun_map, origin = sun_floor_map(room, [SunPatch(0, travel, 0.3, 2.0)], 128.0)

    def at(x: float, y: float) -> float:
        j, i = np.round((np.array([x, y]) - origin) * 128.0).astype(int)
        return float(sun_map[i, j]) if 0 <= i < sun_map.shape[0] and 0 <= j < sun_map.shape[1] else 0.0

    # (2.5, 1.9) sees the window along the beam (meets x = 4 at y 0.775, height 0.56): lit
    assert at(2.5, 1.9) == pytest.approx(1.0, abs=0.01)
    # (1.5, 2.5) would meet the window too (y 0.625, height 0.94), but the beam crosses the wall x = 2
    assert at(1.5, 2.5) == 0.0
    assert at(3.0, 1.6) == 0.0  # below the sill: its line meets the wall at height 0.375
    assert at(1.0, 1.0) == 0.0


def test_casing_frames_the_door() -> None:
    """A trim a few centimetres wide is painted beside and above a door and nowhere else."""
    from gprcli.data.synth.look import add_home_light, make_look
    from gprcli.data.synth.render import render_panorama
    from gprcli.data.synth.rooms import WallFeature

    poly = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
    # facing -y: the door is at the image centre
    room = _one_room(poly, WallFeature("door", 0, 1.5, 2.5, 0.0, 1.4), (2.0, 1.5), yaw_deg=180.0)
    rng = np.random.default_rng(0)
    look = make_look(room, rng, painted_open_doors=0.0)
    add_home_light(room, look, rng)
    _flat_look(look, rng, wall=0.8, floor=0.2)
    look.light.casing_colour = np.full(3, 0.2, np.float32)
    size = (1024, 512)
    images = []
    for has in (False, True):
        look.light.casing = [has]
        images.append(render_panorama(room, look, 0, size, np.random.default_rng(1)).astype(np.float32))
    diff = np.abs(images[1] - images[0]).mean(axis=2) > 40
    rows, cols = np.nonzero(diff)
    assert len(rows) > 200
    # the columns that changed see the wall y = 0 at x within the casing beside the door
    lon = np.arctan2(cols + 0.5 - size[0] / 2, size[0] / (2 * np.pi))
    x = 2.0 + 1.5 * np.tan(lon)
    c = look.light.casing_width
    assert 0.05 / 1.5 - 1e-9 <= c <= 0.08 / 1.5 + 1e-9
    assert np.all((x > 1.5 - c - 0.02) & (x < 2.5 + c + 0.02))
    assert np.mean(np.abs(x - 2.0) > 0.45) > 0.6  # mostly the two sides; the top crosses the door
    lat = np.pi / 2 - (rows + 0.5) * np.pi / size[1]
    height = 1.0 + 1.5 / np.cos(lon) * np.tan(lat)  # on the wall y = 0
    assert height.max() < 1.4 + c + 0.03


def test_home_furniture_is_not_in_the_layout() -> None:
    """Sofas, beds, counters and shelves stand in the rooms, clear of the cameras, and leave every
    annotation (layouts, doors, windows, openings) exactly as without them."""
    import dataclasses

    from gprcli.data.synth.homes import random_home
    from gprcli.data.synth.rooms import pano_annotations

    counters = shelves = sofas = beams = 0
    for i in range(30):
        home = random_home(np.random.default_rng([5, i]))
        for room in home.rooms:
            m = home.camera_m
            poly = Polygon(room.complete).buffer(1e-9)
            for b in room.boxes:
                fp = Polygon(b.footprint())
                assert poly.contains(fp)
                if b.kind == "beam":  # hanging from the ceiling, above every camera
                    assert b.height == pytest.approx(room.ceiling) and 1.0 < b.bottom < b.height
                    beams += 1
                    continue
                for c in room.cameras:
                    assert fp.distance(Polygon([c, c + 1e-9, c + [0, 1e-9]]).centroid) >= 0.29 / m
                counters += abs(b.height * m - 0.9) < 0.05 and abs(2 * b.half_depth * m - 0.6) < 0.06
                shelves += b.height * m > 1.5 and 2 * b.half_depth * m <= 0.4
                sofas += b.kind == "part"
            if len(room.cameras) == 0:
                continue
            paths = [f"p{j}.jpg" for j in range(len(room.cameras))]
            bare = dataclasses.replace(room, boxes=[])
            assert pano_annotations(room, paths) == pano_annotations(bare, paths)
    assert counters >= 3 and shelves >= 3 and sofas >= 3 and beams >= 3


def _first_view(home, looks, size) -> tuple[dict, np.ndarray]:
    """The first panorama of ``home`` rendered with ``looks``: its annotation (no checksum) and grey image."""
    from gprcli.data.synth.tours import render_home

    merger, images = render_home(home, looks, size, np.random.default_rng(1))
    pano = merger["complete_room_01"]["partial_room_01"]["pano_1"]
    pano.pop("checksum")
    img = cv2.imdecode(np.frombuffer(images[pano["image_path"]], np.uint8), cv2.IMREAD_GRAYSCALE)
    return pano, img.astype(np.float32)


def test_a_beam_hides_only_the_ceiling_side_and_leaves_the_annotation() -> None:
    """A beam across a room hangs above the camera: with it the picture changes above the horizon only,
    the beam's underside is where it hangs, and the annotation is the same."""
    import dataclasses

    from gprcli.data.synth.homes import Home
    from gprcli.data.synth.rooms import Box, Room
    from gprcli.data.synth.tours import home_looks

    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    # A beam along x at y = 3 (0.3 wide), from 1.6 down to 1.4 camera heights; the camera at (2, 1.5)
    # looks along +y (yaw 0: the image centre column) and sees its underside 1.5 ahead, 0.4 above.
    beam = Box(np.array([2.0, 3.0]), np.array([1.0, 0.0]), 1.99, 0.15, 1.6, "beam", 1.4)
    room = Room(complete=square, partials=[square], cut=None, ceiling=1.6, camera_m=1.5,
                cameras=np.array([[2.0, 1.5], [1.0, 1.0]]), yaws_deg=np.array([0.0, 0.0]),
                camera_partial=np.array([0, 0]))
    size = (512, 256)
    home = Home(rooms=[dataclasses.replace(room, boxes=[beam])], links=[], camera_m=1.5)
    rng = np.random.default_rng(0)
    looks = home_looks(home, rng)
    for look in looks:
        _flat_look(look, rng, wall=0.9, floor=0.15)
        look.box_textures = [np.full((64, 64, 3), 0.2, np.float32)]
    out = []
    for boxes in ([], [beam]):
        variant = Home(rooms=[dataclasses.replace(room, boxes=boxes)], links=[], camera_m=1.5)
        kept = [dataclasses.replace(look, box_textures=look.box_textures[: len(boxes)]) for look in looks]
        out.append(_first_view(variant, kept, size))
    (bare, plain), (with_beam, beamed) = out
    assert bare == with_beam
    changed = np.abs(beamed - plain) > 40
    assert changed.any() and not changed[size[1] // 2 :].any()
    # the centre column sees the beam from its near face's top (0.6 up, 1.35 ahead) to its underside's
    # far edge (0.4 up, 1.65 ahead)
    rows = np.nonzero(changed[:, size[0] // 2])[0]
    top, bottom = (v_to_row(lat_to_v(np.arctan2(up, ahead)), size[1]) for up, ahead in ((0.6, 1.35), (0.4, 1.65)))
    assert abs(rows.min() - top) <= 2.0 and abs(rows.max() - bottom) <= 2.0, (rows.min(), rows.max(), top, bottom)


def test_home_tour_layouts_do_not_see_the_furniture() -> None:
    """Rendered tours: removing every box changes the pictures but not one coordinate of zind_data.json."""
    import dataclasses

    from gprcli.data.synth.homes import random_home
    from gprcli.data.synth.tours import home_looks, render_home

    for i in range(3):
        mergers = []
        for strip in (False, True):
            rng = np.random.default_rng([8, i])
            home = random_home(rng)
            if strip:
                assert any(r.boxes for r in home.rooms)
                home.rooms = [dataclasses.replace(r, boxes=[]) for r in home.rooms]
            merger, _ = render_home(home, home_looks(home, rng), (128, 64), rng)
            for cr in merger.values():
                for pr in cr.values():
                    for p in pr.values():
                        p.pop("checksum")
            mergers.append(merger)
        assert mergers[0] == mergers[1]


def test_home_windows_are_blown_out_and_glow() -> None:
    """Windows are drawn far above the tone curve's shoulder most of the time (else a faint view near
    it), come out white, and light the wall just beside them (the glow)."""
    from gprcli.data.synth.look import add_home_light, make_look
    from gprcli.data.synth.render import render_panorama
    from gprcli.data.synth.textures import blown_window_decal

    levels = [float(np.median(blown_window_decal(np.random.default_rng(i), 1.2, 1.2))) for i in range(40)]
    assert 0.5 < np.mean(np.asarray(levels) > 2.0) < 0.9 and min(levels) > 0.9

    room = _sun_room()
    room.yaws_deg = np.array([180.0])  # facing the window: x in [1.5, 2.5] is column 512 -+ 36
    rng = np.random.default_rng(0)
    look = make_look(room, rng, painted_open_doors=0.0)
    add_home_light(room, look, rng)
    _flat_look(look, rng, wall=0.5, floor=0.2)
    look.decals[0] = np.full((8, 8, 3), 3.0, np.float32)
    look.light.window_power = np.zeros_like(look.light.window_power)
    look.light.sun, look.light.sun_map = [], None
    look.light.bloom = 0.3
    images = []
    for bloom in (0.0, 0.3):
        look.light.bloom = bloom
        gray = cv2.cvtColor(
            render_panorama(room, look, 0, (1024, 512), np.random.default_rng(1)), cv2.COLOR_BGR2GRAY
        )
        images.append(gray.astype(np.float32))
    row = int(512 / 2 + 512 / np.pi * np.arctan(0.1 / 2.2))  # 0.9 above the floor, on the window's wall
    assert images[0][row, 505:520].min() > 245  # the window is white
    beside = np.r_[462:470, 555:563]  # the wall 0.1 to 0.2 beyond the window's sides
    assert np.mean(images[1][row, beside] - images[0][row, beside]) > 8
    assert np.abs(images[1][row, 100:200] - images[0][row, 100:200]).mean() < 3  # far away: no glow


def test_second_floor_covers_only_its_side_of_the_cut_and_leaves_the_annotation() -> None:
    """A room of two partial rooms with another flooring left of the line between them: looking across
    the line, the floor changes at the line's distance and nowhere above the horizon; the annotation
    is the same."""
    import dataclasses

    from gprcli.data.synth.homes import Home
    from gprcli.data.synth.look import SecondFloor, make_look
    from gprcli.data.synth.rooms import Room
    from gprcli.data.synth.textures import mip_pyramid
    from gprcli.geometry.equirect import column_to_u, u_to_lon

    rect = np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]])
    left, right = rect.copy(), rect.copy()
    left[[1, 2], 0], right[[0, 3], 0] = 3.0, 3.0
    cut = np.array([[3.0, 0.0], [3.0, 4.0]])  # going +y: its left side is x < 3, the camera's partial room
    room = Room(complete=rect, partials=[left, right], cut=cut, ceiling=1.6, camera_m=1.5,
                cameras=np.array([[1.5, 2.0], [4.5, 2.0]]), yaws_deg=np.array([0.0, 0.0]),
                camera_partial=np.array([0, 1]))
    home = Home(rooms=[room], links=[], camera_m=1.5)
    size = (512, 256)
    rng = np.random.default_rng(0)
    look = make_look(room, rng)  # without the homes world's light, whose exposure follows the image's level
    _flat_look(look, rng, wall=0.5, floor=0.15)
    out = []
    for second in (None, SecondFloor(cut, mip_pyramid(np.full((64, 64, 3), 0.9, np.float32)), 1.0, 0.0)):
        out.append(_first_view(home, [dataclasses.replace(look, second_floor=second)], size))
    (plain_pano, plain), (second_pano, second) = out
    assert plain_pano == second_pano
    changed = np.abs(second - plain) > 40
    assert not changed[: size[1] // 2 + 2].any()
    # the column looking along +x (yaw 0: floor direction (-sin lon, cos lon)) crosses the line 1.5 ahead
    lon = u_to_lon(column_to_u(np.arange(size[0]), size[0]))
    column = int(np.argmax(-np.sin(lon)))
    for distance, inside in ((1.1, True), (2.2, False)):
        row = int(round(v_to_row(lat_to_v(np.arctan2(-1.0, distance)), size[1])))
        assert changed[row, column] == inside, (distance, row)
    # looking along -x the floor is the second one right up to the wall, 1.5 away
    column = int(np.argmax(np.sin(lon)))
    row = int(round(v_to_row(lat_to_v(np.arctan2(-1.0, 1.3)), size[1])))
    assert changed[row, column]


def test_open_plan_header_hangs_along_the_cut() -> None:
    """The header between two partial rooms lies along their line, under the ceiling, inside the room."""
    from shapely.geometry import box as shapely_box

    from gprcli.data.synth import homes as synth_homes
    from gprcli.data.synth.homes import _cut_header, _Space
    from gprcli.data.synth.rooms import _split, _vertices

    footprint = shapely_box(0.0, 0.0, 8.0, 5.0)
    assert _split(np.random.default_rng(0), footprint, chance=0.0) == ([footprint], None)
    parts, cut = _split(np.random.default_rng(0), footprint, chance=1.0)
    assert len(parts) == 2 and cut is not None
    space = synth_homes._Space(_vertices(footprint), "living", "living room", 2.6)
    assert isinstance(space, _Space)
    headers = []
    for seed in range(20):
        headers += _cut_header(np.random.default_rng(seed), space, cut)
    assert 0 < len(headers) < 20  # about half of the time
    line = LineString(cut.coords)
    for header in headers:
        assert header.kind == "beam" and header.height == 2.6 and 2.6 - 0.45 <= header.bottom <= 2.6 - 0.15
        assert line.distance(Point(header.centre)) < 1e-9
        assert abs(abs(float(np.dot(header.axis, np.subtract(cut.coords[-1], cut.coords[0])))) - line.length) < 1e-9
        assert Polygon(header.footprint()).within(footprint.buffer(1e-6))


def test_spaces_joined_by_an_opening_are_one_complete_room_seen_through_the_opening() -> None:
    """As in ZInD: a kitchen and the hallway it opens onto are two partial rooms of one complete room; a
    view's visible layout runs on through the opening (beyond its own partial room) and every pano of the
    room has the same complete layout; each partial room's own layout lists the opening."""
    from shapely.geometry import Polygon as ShapelyPolygon

    from gprcli.data.synth.homes import random_home
    from gprcli.data.synth.merge import opening_groups
    from gprcli.data.synth.tours import render_home_tour

    home = random_home(np.random.default_rng([7, 5]))
    (group,) = [g for g in opening_groups(home) if len(g) > 1]
    assert [home.kinds[r] for r in group] == ["kitchen", "hallway"]
    assert all(len(home.rooms[r].cameras) for r in group)
    data, _ = render_home_tour(7, 5, SIZE)
    rooms = data["merger"]["floor_01"]
    joined = [cr for cr in rooms.values() if len(cr) >= 2]
    assert len(joined) == 1
    panos = [p for pr in joined[0].values() for p in pr.values()]
    assert len(panos) == len(home.rooms[group[0]].cameras) + len(home.rooms[group[1]].cameras)
    assert {p["label"] for p in panos} >= {"hallway"} and len({p["label"] for p in panos}) == 2
    complete = [ShapelyPolygon(p["layout_complete"]["vertices"]) for p in panos]
    # One complete room: the same outline in every pano's frame (the same area, every local frame).
    assert np.ptp([c.area for c in complete]) < 1e-6
    beyond = []
    for p in panos:
        raw, visible = ShapelyPolygon(p["layout_raw"]["vertices"]), ShapelyPolygon(p["layout_visible"]["vertices"])
        assert len(p["layout_raw"]["openings"]) >= 3  # the opening onto the other partial room
        beyond.append(visible.difference(raw.buffer(1e-3)).area)
    assert max(beyond) > 0.5  # some view sees well into the other partial room
    # Closets stay rooms of their own.
    closets = [r for r, kind in enumerate(home.kinds) if kind == "closet"]
    assert all(len(g) == 1 for g in opening_groups(home) if set(g) & set(closets))
