"""Exports of a FloorPlan: room JSON, SVG, DXF, mesh, PNG preview, write_all and atomic writes.

Sections follow the modules of gprcli/export. Test rooms: an L with its notch (the missing quarter) at +X +Z,
i.e. right/forward of view 0, which must show top-right in an unmirrored plan; and the same L rotated,
shifted and given clockwise.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import ezdxf
import numpy as np
import pytest
import trimesh
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from gprcli.atomic import check_output_path, write_text
from gprcli.errors import GeometryError, InputError
from gprcli.export import (
    plan_image,
    read_room_json,
    render_plan_png,
    write_all,
    write_dxf,
    write_mesh,
    write_room_json,
    write_svg,
)
from gprcli.export.dxf import LAYERS
from gprcli.export.png import FLOOR_RGB
from gprcli.export.room_json import nice_length, plan_outline, signed_area
from gprcli.export.svg import plan_sheet
from gprcli.fusion import FloorPlan
from gprcli.geometry.equirect import rotate_xz, to_right_handed
from gprcli.geometry.pose import Pose

SVG_NS = "{http://www.w3.org/2000/svg}"
# Counter-clockwise in (X, Z); the notch [0.5, 2] x [0.5, 2] is missing at +X +Z.
L_SHAPE = np.array([(-2.0, -2.0), (2.0, -2.0), (2.0, 0.5), (0.5, 0.5), (0.5, 2.0), (-2.0, 2.0)])
L_AREA = 16.0 - 1.5 * 1.5


def l_plan(camera_height_m: float = 1.6, known: bool = False, extra: dict | None = None) -> FloorPlan:
    pose1 = Pose(30.0, (1.0, -1.0))
    square = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    return FloorPlan(
        polygon=L_SHAPE.copy(),
        height=1.6,
        poses=[Pose.identity(), pose1],
        view_polygons=[L_SHAPE * 0.95, pose1.apply(square)],
        names=["pano_a.jpg", "pano_b.jpg"],
        camera_height_m=camera_height_m,
        camera_height_known=known,
        extra=extra or {},
    )


def rotated_plan() -> FloorPlan:
    """The L rotated by 37 degrees, shifted, and listed clockwise; a measured 1.45 m camera height."""
    poly = rotate_xz(L_SHAPE, math.radians(37.0)) + np.array([0.7, -0.3])
    return FloorPlan(
        polygon=poly[::-1].copy(),
        height=1.9,
        poses=[Pose.identity(), Pose(-120.0, (0.2, 0.9)), Pose(75.0, (-1.0, 0.1))],
        view_polygons=[],
        names=["a.jpg", "b.jpg", "c.jpg"],
        camera_height_m=1.45,
        camera_height_known=True,
    )


PLANS = {"l": l_plan, "rotated": rotated_plan}


def ccw(points: np.ndarray) -> np.ndarray:
    return points if signed_area(points) > 0 else points[::-1]


# --------------------------------------------------------------------------------------------------
# Plan checks and room JSON
# --------------------------------------------------------------------------------------------------
def test_plan_outline_keeps_ccw_and_reverses_cw():
    np.testing.assert_array_equal(plan_outline(l_plan()), L_SHAPE)
    out = plan_outline(rotated_plan())
    assert signed_area(out) > 0
    np.testing.assert_allclose(out, rotated_plan().polygon[::-1])


def test_plan_outline_drops_closing_vertex():
    plan = FloorPlan(np.vstack([L_SHAPE, L_SHAPE[:1]]), 1.5, [Pose.identity()], [], ["a"])
    np.testing.assert_array_equal(plan_outline(plan), L_SHAPE)


@pytest.mark.parametrize(
    "polygon, height, error",
    [
        (np.array([[0.0, 0.0], [1.0, 0.0]]), 1.5, GeometryError),
        (np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), 1.5, GeometryError),  # zero area
        (np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]), 1.5, GeometryError),  # bow tie
        (np.array([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]]), 1.5, GeometryError),
        (L_SHAPE, 0.0, GeometryError),
        (L_SHAPE, float("nan"), GeometryError),
    ],
)
def test_bad_plans_raise(tmp_path, polygon, height, error):
    plan = FloorPlan(polygon, height, [Pose.identity()], [], ["a"])
    for writer, name in ((write_svg, "p.svg"), (write_dxf, "p.dxf"), (write_mesh, "p.obj"),
                         (write_room_json, "p.json")):
        with pytest.raises(error):
            writer(plan, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_bad_camera_height_is_input_error(tmp_path):
    with pytest.raises(InputError, match="camera height"):
        write_room_json(l_plan(camera_height_m=0.0), tmp_path / "p.json")


def test_view_count_mismatch_raises(tmp_path):
    plan = FloorPlan(L_SHAPE, 1.5, [Pose.identity()], [], ["a", "b"])
    with pytest.raises(GeometryError, match="names"):
        write_svg(plan, tmp_path / "p.svg")


def test_nice_length():
    assert [nice_length(t) for t in (0.7, 1.0, 1.9, 2.0, 4.99, 7.0, 23.0)] == [0.5, 1.0, 1.0, 2.0, 2.0, 5.0, 20.0]


@pytest.mark.parametrize("name", PLANS)
def test_room_json_fields(tmp_path, name):
    plan = PLANS[name]()
    path = write_room_json(plan, tmp_path / "room.json", extra={"source": "test", "score": np.float32(0.5)})
    doc = json.loads(path.read_text())
    s = plan.camera_height_m
    assert doc["format"] == "gpr-room/1" and doc["units"] == "camera_height"
    assert doc["camera_height_m"] == s and doc["camera_height_known"] == plan.camera_height_known
    poly = ccw(np.asarray(plan.polygon))
    np.testing.assert_allclose(doc["polygon"], poly)
    np.testing.assert_allclose(doc["polygon_m"], poly * s)
    assert doc["height"] == plan.height
    assert doc["height_m"] == pytest.approx(plan.height * s)
    assert doc["area_m2"] == pytest.approx(L_AREA * s * s)
    assert doc["perimeter_m"] == pytest.approx(16.0 * s)
    assert [v["name"] for v in doc["views"]] == plan.names
    assert [v["a_from_view"] for v in doc["views"]] == [p.to_dict() for p in plan.poses]
    np.testing.assert_allclose([v["position_m"] for v in doc["views"]], plan.camera_positions * s)
    assert doc["source"] == "test" and doc["score"] == 0.5


@pytest.mark.parametrize("name", PLANS)
def test_room_json_round_trip(tmp_path, name):
    plan = PLANS[name]()
    back = read_room_json(write_room_json(plan, tmp_path / "room.json"))
    np.testing.assert_allclose(back.polygon, ccw(np.asarray(plan.polygon)))
    assert back.height == plan.height
    assert back.poses == plan.poses
    assert back.names == plan.names
    assert back.camera_height_m == plan.camera_height_m
    assert back.camera_height_known == plan.camera_height_known
    for q_back, q in zip(back.view_polygons, plan.view_polygons or [np.zeros((0, 2))] * len(plan.poses),
                         strict=True):
        np.testing.assert_allclose(q_back, q)
    # Writing what was read gives the same document.
    again = write_room_json(back, tmp_path / "again.json")
    assert json.loads(again.read_text()) == json.loads((tmp_path / "room.json").read_text())


def test_room_json_plan_extra_is_kept(tmp_path):
    back = read_room_json(write_room_json(l_plan(extra={"method": "gprnet"}), tmp_path / "r.json"))
    assert back.extra == {"method": "gprnet"}


def test_room_json_extra_may_not_replace_required_keys(tmp_path):
    with pytest.raises(InputError, match="polygon"):
        write_room_json(l_plan(), tmp_path / "r.json", extra={"polygon": []})
    with pytest.raises(InputError, match="serialisable"):
        write_room_json(l_plan(), tmp_path / "r.json", extra={"x": object()})
    assert list(tmp_path.iterdir()) == []


def test_read_room_json_bad_files(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        read_room_json(tmp_path / "missing.json")
    (tmp_path / "a.json").write_text("{not json")
    with pytest.raises(InputError, match="not JSON"):
        read_room_json(tmp_path / "a.json")
    (tmp_path / "b.json").write_text(json.dumps({"format": "gpr-pose/1"}))
    with pytest.raises(InputError, match="gpr-room/1"):
        read_room_json(tmp_path / "b.json")
    (tmp_path / "c.json").write_text(json.dumps({"format": "gpr-room/1", "polygon": [[0, 0]]}))
    with pytest.raises(InputError, match="malformed"):
        read_room_json(tmp_path / "c.json")


# --------------------------------------------------------------------------------------------------
# SVG
# --------------------------------------------------------------------------------------------------
def _svg_walls(root: ET.Element) -> np.ndarray:
    walls = [el for el in root.iter(f"{SVG_NS}path") if el.get("id") == "walls"]
    assert len(walls) == 1
    d = walls[0].get("d")
    assert d.startswith("M ") and d.endswith(" Z")
    assert d.count(" L ") == len(re.findall(r"-?[\d.]+,-?[\d.]+", d)) - 1
    return np.array([[float(c) for c in m.split(",")] for m in re.findall(r"-?[\d.]+,-?[\d.]+", d)])


@pytest.mark.parametrize("name", PLANS)
def test_svg_parses_with_walls_in_metres(tmp_path, name):
    plan = PLANS[name]()
    root = ET.parse(write_svg(plan, tmp_path / "plan.svg")).getroot()
    pts = _svg_walls(root)
    assert len(pts) == len(plan.polygon)
    poly_m = ccw(np.asarray(plan.polygon)) * plan.camera_height_m
    np.testing.assert_allclose(pts, poly_m * [1.0, -1.0], atol=1e-4)
    # Every wall vertex and camera lies inside the viewBox.
    x0, y0, w, h = map(float, root.get("viewBox").split())
    assert (pts[:, 0] > x0).all() and (pts[:, 0] < x0 + w).all()
    assert (pts[:, 1] > y0).all() and (pts[:, 1] < y0 + h).all()
    circles = list(root.iter(f"{SVG_NS}circle"))
    assert len(circles) == len(plan.poses)
    cams = np.array([[float(c.get("cx")), float(c.get("cy"))] for c in circles])
    np.testing.assert_allclose(cams, plan.camera_positions * plan.camera_height_m * [1.0, -1.0], atol=1e-4)
    outlines = [el.get("id") for el in root.iter(f"{SVG_NS}polygon") if el.get("id", "").startswith("view-")]
    assert outlines == [f"view-{i}" for i, q in enumerate(plan.view_polygons) if len(q)]
    texts = [t.text for t in root.iter(f"{SVG_NS}text")]
    assert all(n in texts for n in plan.names)
    assert any(re.fullmatch(r"[\d.]+ m", t or "") for t in texts)  # the scale bar's label


def test_svg_states_camera_height_source(tmp_path):
    for known, words in ((False, "default, not measured"), (True, "measured")):
        root = ET.parse(write_svg(l_plan(1.7, known=known), tmp_path / "p.svg")).getroot()
        note = next(t for t in root.iter(f"{SVG_NS}text") if t.get("id") == "scale-note").text
        assert note == f"camera height 1.70 m: {words}"


def test_svg_escapes_names(tmp_path):
    plan = FloorPlan(L_SHAPE, 1.5, [Pose.identity()], [], ["<a & b>.jpg"])
    root = ET.parse(write_svg(plan, tmp_path / "p.svg")).getroot()
    assert "<a & b>.jpg" in [t.text for t in root.iter(f"{SVG_NS}text")]


def test_convention_svg_unmirrored(tmp_path):
    """The notch at +X +Z (right, forward of view 0) is top-right in SVG coordinates (y down)."""
    pts = _svg_walls(ET.parse(write_svg(l_plan(), tmp_path / "p.svg")).getroot())
    notch_corner = pts[3]  # (0.5, 0.5) camera heights: the inner corner of the L
    assert notch_corner[0] > 0 and notch_corner[1] < 0  # right of and above the camera at (0, 0)
    top_right = pts[np.argmax(pts[:, 0] - pts[:, 1])]  # the vertex furthest right and up
    np.testing.assert_allclose(top_right, [2.0 * 1.6, -0.5 * 1.6])  # it is cut by the notch


# --------------------------------------------------------------------------------------------------
# DXF
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", PLANS)
def test_dxf_audit_layers_and_outline(tmp_path, name):
    plan = PLANS[name]()
    doc = ezdxf.readfile(write_dxf(plan, tmp_path / "plan.dxf"))
    auditor = doc.audit()
    assert not auditor.has_errors and not auditor.has_fixes
    assert doc.header["$INSUNITS"] == 6
    names = {layer.dxf.name for layer in doc.layers}
    assert {"WALLS", "CAMERAS", "ROOM"} <= names and set(LAYERS) <= names
    msp = doc.modelspace()
    poly_m = ccw(np.asarray(plan.polygon)) * plan.camera_height_m
    for layer in ("WALLS", "ROOM"):
        plines = msp.query(f'LWPOLYLINE[layer=="{layer}"]')
        assert len(plines) == 1
        pl = plines[0]
        assert pl.closed
        np.testing.assert_allclose(np.array(pl.get_points("xy")), poly_m, atol=1e-9)
    circles = msp.query('CIRCLE[layer=="CAMERAS"]')
    centres = [(c.dxf.center.x, c.dxf.center.y) for c in circles]
    np.testing.assert_allclose(centres, plan.camera_positions * plan.camera_height_m)
    labels = {t.dxf.text for t in msp.query('TEXT[layer=="CAMERAS"]')}
    numbers = {str(i) for i in range(len(plan.names))}  # at the cameras; the legend names them
    assert labels == numbers | {f"{i}  {name}" for i, name in enumerate(plan.names)}
    n_views = sum(1 for q in plan.view_polygons if len(q))
    assert len(msp.query('LWPOLYLINE[layer=="VIEWS"]')) == n_views


def test_convention_dxf_unmirrored(tmp_path):
    """DXF is math orientation (y up): the room is counter-clockwise and the notch is at +x +y."""
    doc = ezdxf.readfile(write_dxf(l_plan(), tmp_path / "p.dxf"))
    pts = np.array(doc.modelspace().query('LWPOLYLINE[layer=="WALLS"]')[0].get_points("xy"))
    assert signed_area(pts) > 0
    np.testing.assert_allclose(pts[3], [0.5 * 1.6, 0.5 * 1.6])


# --------------------------------------------------------------------------------------------------
# Mesh
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".obj", ".glb", ".ply"])
@pytest.mark.parametrize("name", PLANS)
def test_mesh_reads_back_watertight(tmp_path, name, suffix):
    plan = PLANS[name]()
    path = write_mesh(plan, tmp_path / f"room{suffix}")
    mesh = trimesh.load(path, force="mesh")
    assert mesh.is_watertight and mesh.is_winding_consistent
    s = plan.camera_height_m
    expected = L_AREA * s * s * plan.height_m
    assert mesh.volume == pytest.approx(expected, rel=0.01)  # positive: normals point outward
    assert mesh.bounds[0][1] == pytest.approx(0.0, abs=1e-5)
    assert mesh.bounds[1][1] == pytest.approx(plan.height_m, rel=1e-5)
    assert [p.name for p in tmp_path.iterdir()] == [f"room{suffix}"]  # no .mtl, no temp file


@pytest.mark.parametrize("name", PLANS)
def test_convention_mesh_right_handed_y_up(tmp_path, name):
    """Floor vertices are the plan's (X, 0, Z) through to_right_handed: (X, 0, -Z), in metres."""
    plan = PLANS[name]()
    mesh = trimesh.load(write_mesh(plan, tmp_path / "room.glb"), force="mesh")
    floor = mesh.vertices[np.abs(mesh.vertices[:, 1]) < 1e-5]
    poly_m = np.asarray(plan.polygon) * plan.camera_height_m
    expected = to_right_handed(np.stack([poly_m[:, 0], np.zeros(len(poly_m)), poly_m[:, 1]], -1))
    assert len(floor) == len(expected)
    dist = np.linalg.norm(floor[:, None, :] - expected[None, :, :], axis=-1)
    assert dist.min(axis=1).max() < 1e-5 and dist.min(axis=0).max() < 1e-5
    # Floor faces look down (-Y), ceiling faces up (+Y): outward.
    normals, centres = mesh.face_normals, mesh.triangles_center
    flat = np.abs(normals[:, 1]) > 0.99
    low = centres[:, 1] < plan.height_m / 2
    assert (normals[flat & low, 1] < 0).all() and (normals[flat & ~low, 1] > 0).all()


def test_convention_mesh_notch_seen_from_above(tmp_path):
    """In the right-handed file, seen from +Y with -Z forward, the notch is at +X and forward (-Z)."""
    mesh = trimesh.load(write_mesh(l_plan(), tmp_path / "room.obj"), force="mesh")
    top = mesh.face_normals[:, 1] > 0.99  # ceiling faces, seen from above
    # A viewer looking down -Y with -Z up the screen shows (x, -z) with x right: the unmirrored plan.
    footprint = unary_union([Polygon(t[:, [0, 2]] * [1.0, -1.0]) for t in mesh.triangles[top]])
    s = 1.6
    assert footprint.area == pytest.approx(L_AREA * s * s)
    assert footprint.contains(Point(-1.0 * s, 1.0 * s)) and footprint.contains(Point(1.0 * s, -1.0 * s))
    assert not footprint.contains(Point(1.2 * s, 1.2 * s))  # the notch, right and forward


def test_mesh_bad_suffix(tmp_path):
    with pytest.raises(InputError, match=r"\.stl.*\.obj, \.glb, \.ply"):
        write_mesh(l_plan(), tmp_path / "room.stl")
    with pytest.raises(InputError, match="without suffix"):
        write_mesh(l_plan(), tmp_path / "room")
    assert list(tmp_path.iterdir()) == []


def test_mesh_suffix_case_insensitive(tmp_path):
    mesh = trimesh.load(write_mesh(l_plan(), tmp_path / "room.PLY"), file_type="ply", force="mesh")
    assert mesh.is_watertight


# --------------------------------------------------------------------------------------------------
# PNG preview
# --------------------------------------------------------------------------------------------------
def _pixel(plan: FloorPlan, image: np.ndarray, xz_heights) -> np.ndarray:
    sheet = plan_sheet(plan)
    k = image.shape[1] / sheet.width
    x, z = np.asarray(xz_heights) * plan.camera_height_m
    return image[int(round((-z - sheet.y0) * k)), int(round((x - sheet.x0) * k))]


def test_convention_png_unmirrored():
    """Floor colour at (-1, +1.5) (forward-left), background white in the notch at (+1.2, +1.2)."""
    plan = l_plan()
    img = plan_image(plan, size=600)
    assert img.dtype == np.uint8 and img.ndim == 3 and max(img.shape[:2]) == 600
    np.testing.assert_array_equal(_pixel(plan, img, (1.2, 1.2)), [255, 255, 255])
    np.testing.assert_array_equal(_pixel(plan, img, (-1.0, 1.5)), FLOOR_RGB)


def test_render_plan_png(tmp_path):
    import cv2

    path = render_plan_png(l_plan(), tmp_path / "plan.png", size=400)
    img = cv2.imread(str(path))
    assert img is not None and max(img.shape[:2]) == 400
    with pytest.raises(InputError, match="encode"):
        render_plan_png(l_plan(), tmp_path / "plan.nope")
    assert [p.name for p in tmp_path.iterdir()] == ["plan.png"]


# --------------------------------------------------------------------------------------------------
# write_all and atomic writes
# --------------------------------------------------------------------------------------------------
def test_checking_formats_imports_no_writer_and_the_writers_load_on_a_thread():
    """check_formats runs before any long work, so it must not pay for trimesh or ezdxf;
    load_writers_in_background imports them."""
    import subprocess
    import sys

    code = (
        "import sys, gprcli.export as e\n"
        "e.check_formats('room.obj'); e.check_formats('room.glb')\n"
        "assert 'trimesh' not in sys.modules and 'ezdxf' not in sys.modules\n"
        "e.load_writers_in_background().join()\n"
        "assert 'trimesh' in sys.modules and 'ezdxf' in sys.modules and 'gprcli.export.svg' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_write_all_beside_mesh(tmp_path):
    written = write_all(l_plan(), tmp_path / "out" / "room.glb")
    assert [p.name for p in written] == ["room.glb", "room.svg", "room.dxf", "room.json"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(p.name for p in written)


def test_write_all_switches_and_renames(tmp_path):
    written = write_all(l_plan(), tmp_path / "room.obj", svg=None, dxf=tmp_path / "cad" / "plan.dxf",
                        json=False, png=True)
    assert written == [tmp_path / "room.obj", tmp_path / "cad" / "plan.dxf", tmp_path / "room.png"]
    assert all(p.is_file() for p in written)
    assert not (tmp_path / "room.svg").exists() and not (tmp_path / "room.json").exists()


def test_write_all_checks_before_writing(tmp_path):
    with pytest.raises(InputError):
        write_all(l_plan(), tmp_path / "room.stl")
    bad = FloorPlan(L_SHAPE[:2], 1.5, [Pose.identity()], [], ["a"])
    with pytest.raises(GeometryError):
        write_all(bad, tmp_path / "room.obj")
    assert list(tmp_path.iterdir()) == []


def _fail_midway(path) -> None:
    Path(path).write_bytes(b"half a file")
    raise RuntimeError("disk full")


def _patch_mesh(monkeypatch):
    monkeypatch.setattr(trimesh.Trimesh, "export", lambda self, path, **kw: _fail_midway(path))


def _patch_dxf(monkeypatch):
    monkeypatch.setattr(ezdxf.document.Drawing, "saveas", lambda self, path, **kw: _fail_midway(path))


def _patch_text(monkeypatch):
    def half_then_fail(self: Path, data: bytes) -> None:
        with open(self, "wb") as fh:
            fh.write(data[: len(data) // 2])
        raise RuntimeError("disk full")

    monkeypatch.setattr(Path, "write_bytes", half_then_fail)


@pytest.mark.parametrize(
    "writer, name, patch",
    [
        (write_mesh, "room.obj", _patch_mesh),
        (write_mesh, "room.glb", _patch_mesh),
        (write_dxf, "plan.dxf", _patch_dxf),
        (write_svg, "plan.svg", _patch_text),
        (write_room_json, "room.json", _patch_text),
        (render_plan_png, "plan.png", _patch_text),
    ],
)
def test_failed_write_keeps_previous_file(tmp_path, monkeypatch, writer, name, patch):
    good = writer(l_plan(), tmp_path / name)
    before = good.read_bytes()
    patch(monkeypatch)
    with pytest.raises(RuntimeError, match="disk full"):
        writer(rotated_plan(), tmp_path / name)
    monkeypatch.undo()
    assert good.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temp file left


@pytest.mark.parametrize("writer, name", [(write_mesh, "room.obj"), (write_dxf, "plan.dxf"),
                                          (write_svg, "plan.svg"), (write_room_json, "room.json")])
def test_a_directory_as_target_is_an_input_error(tmp_path, writer, name):
    (tmp_path / name).mkdir()
    with pytest.raises(InputError, match=f"{re.escape(str(tmp_path / name))}: is a directory, not a file"):
        writer(l_plan(), tmp_path / name)
    assert [p.name for p in tmp_path.iterdir()] == [name] and not any((tmp_path / name).iterdir())


def test_atomic_writes_make_missing_folders_but_not_through_a_file(tmp_path):
    write_text(tmp_path / "a" / "b" / "c.txt", "hello")
    assert (tmp_path / "a" / "b" / "c.txt").read_text() == "hello"
    with pytest.raises(InputError, match=r"c\.txt is not a directory"):
        write_text(tmp_path / "a" / "b" / "c.txt" / "d" / "e.txt", "no")
    with pytest.raises(InputError, match="is a directory"):
        check_output_path(tmp_path / "a")
    assert check_output_path(tmp_path / "x" / "y.json") == tmp_path / "x" / "y.json"
    assert sorted(p.name for p in (tmp_path / "a" / "b").iterdir()) == ["c.txt"]


def test_the_pose_json_writer_does_not_load_the_mesh_and_dxf_libraries():
    """`gpr register` writes only the pose JSON; trimesh and ezdxf cost most of a second to import."""
    import subprocess
    import sys

    code = "import sys, gprcli.export.pose_json, gprcli.export; print('trimesh' in sys.modules, 'ezdxf' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
    code = "import sys; from gprcli.export import write_svg; print(callable(write_svg), 'ezdxf' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "False"]  # a writer loads its own module, not the others
