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
